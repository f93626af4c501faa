"""A stand-in for PhaseSpace's ``owl`` module, for tests only.

Written from the documented OWL 2 Python API (``Context``, ``open``, ``initialize``,
``streaming``, ``nextEvent``, ``done``, ``close``; FRAME events carrying ``markers`` with
``id, flags, time, x, y, z, cond``); it is not PhaseSpace's module and shares no code with it.
Tests steer it through :data:`SCENARIO` and inspect :data:`CONTEXTS`.

Frames: ``SCENARIO['frames']`` is a list of frame counters to deliver (default 0..9); frame
``n`` has ``SCENARIO['marker_count']`` markers with id ``i``, position
``(100 n + i, 200 + i, 300 + i)`` mm and cond 1.0, except marker ids in
``SCENARIO['untracked']`` (cond -1, position 0).
"""

import copy
import time

DEFAULTS = {
    'reachable': True,           # open() returns 1, else -1
    'initialize_status': 1,
    'frames': list(range(10)),
    'marker_count': 4,
    'untracked': (2,),
    'error_after': None,         # an ERROR event after this many frames
    'close_after': None,         # isOpen() becomes False after this many frames
    'frequency': None,           # what property('frequency') reports (None: as requested)
    'pace_s': 0.0,               # wait this long (at most the timeout) before each frame
}
SCENARIO = copy.deepcopy(DEFAULTS)
CONTEXTS = []


def reset():
    SCENARIO.clear()
    SCENARIO.update(copy.deepcopy(DEFAULTS))
    CONTEXTS.clear()


class Type:
    ERROR = 0
    FRAME = 21


class Marker:
    def __init__(self, id, flags, time, x, y, z, cond):  # noqa: A002 - the documented names
        self.id = id
        self.flags = flags
        self.time = time
        self.x = x
        self.y = y
        self.z = z
        self.cond = cond


class Event:
    def __init__(self, type_id, name, time, **data):
        self.type_id = type_id
        self.name = name
        self.time = time
        self._data = data
        for key, value in data.items():
            setattr(self, key, value)

    def __contains__(self, key):
        return key in self._data


class Context:
    def __init__(self):
        self.calls = []
        self.opened = False
        self.streaming_mode = 0
        self.requested_frequency = None
        self._queue = []
        self._delivered = 0
        CONTEXTS.append(self)

    def open(self, host, options=''):
        self.calls.append(('open', host, options))
        if not SCENARIO['reachable']:
            return -1
        self.opened = True
        return 1

    def initialize(self, options=''):
        self.calls.append(('initialize', options))
        for item in options.split():
            key, _, value = item.partition('=')
            if key == 'frequency':
                self.requested_frequency = float(value)
        return SCENARIO['initialize_status']

    def streaming(self, mode=None):
        self.calls.append(('streaming', mode))
        if mode is not None:
            self.streaming_mode = mode
            self._queue = list(SCENARIO['frames'])
        return self.streaming_mode

    def property(self, name):
        if name == 'frequency':
            return SCENARIO['frequency'] or self.requested_frequency
        if name == 'initialized':
            return 1 if self.opened else 0
        raise KeyError(name)

    def isOpen(self):  # noqa: N802 - the documented name
        close_after = SCENARIO['close_after']
        if close_after is not None and self._delivered >= close_after:
            return False
        return self.opened

    def lastError(self):  # noqa: N802 - the documented name
        return '' if SCENARIO['reachable'] else 'connection refused'

    def nextEvent(self, timeout=0):  # noqa: N802 - the documented name
        self.calls.append(('nextEvent', timeout))
        error_after = SCENARIO['error_after']
        if error_after is not None and self._delivered == error_after:
            SCENARIO['error_after'] = None
            return Event(Type.ERROR, 'fatal', 0, str='stand-in error')
        if not self._queue or not self.streaming_mode:
            return None
        if SCENARIO['pace_s']:
            time.sleep(min(SCENARIO['pace_s'], timeout * 1e-6))
        counter = self._queue.pop(0)
        self._delivered += 1
        markers = []
        for i in range(SCENARIO['marker_count']):
            if i in SCENARIO['untracked']:
                markers.append(Marker(i, 0, counter, 0.0, 0.0, 0.0, -1.0))
            else:
                markers.append(Marker(i, 0, counter, 100.0 * counter + i, 200.0 + i,
                                      300.0 + i, 1.0))
        return Event(Type.FRAME, 'frame', counter, markers=markers)

    def done(self, options=''):
        self.calls.append(('done',))
        return 1

    def close(self):
        self.calls.append(('close',))
        self.opened = False
        return 1
