"""Runtime assurance of one joint: monitors that catch a law going wrong, and its fallback.

The Simplex arrangement: the joint's law (the high-performance controller) runs watched by
monitors; when one trips, the joint switches bumplessly (the loop's switch-on rule, from the
command in force) to a verified safe fallback and stays there, latched, until an operator
re-arms it (:meth:`spot_gripper.controllers.loop.JointLoop.rearm`; on the robot the
``~/<joint>/rearm`` service or ``<joint>.supervisor.armed: true``). The monitors, checked in
this order on every sample the law runs (the thresholds are the joint's ``supervisor``
section, :data:`SUPERVISOR_SPECS`):

``non_finite``
    the law's command, from finite inputs, is not finite: its state has broken down
    (non-finite *measurements* are the loop's holds, not a trip);
``range``
    the measured angle more than ``range_margin`` outside ``[command_min, command_max]``
    for longer than ``range_time_s``;
``oscillation``
    the error ``measured - reference`` swings across zero beyond ``+-swing_min``,
    each swing starting within ``swing_window_s`` of the previous one, and a swing
    reaches ``swing_growth`` times the peaks of both swings before it (the one of the
    other sign, and the same-sign one a cycle before): a ring that does not die away (a
    decaying switch-on ring does not trip). Half a cycle sooner for the law (not the
    fallback, which takes over mid-ring): where the second swing overshot the step that
    began the chain by more than ``swing_overshoot`` of it, the third reaching
    ``swing_third`` times the second;
``limited``
    the limits or the rate limit cut every command for longer than ``limited_time_s``;
``pinned``
    an adaptive estimate (or the PID's integral) at its bound for longer than
    ``pinned_time_s``;
``tracking``
    ``|error|`` beyond ``error_max`` for longer than ``error_time_s``.

A law without feedback (``none``) is watched by ``non_finite`` and ``range`` only. The
fallback: with ``fallback: pid`` an adaptive law (``indirect``, ``l1``) hands over to the
joint's ``pid`` section; a ``pid`` or ``none`` law, and the fallback PID when it trips in
turn, hold at the position the actuator reports (:class:`Hold`; offline, where no report
comes, at the command in force). ``fallback: hold`` always holds. A held joint is watched no
further.

The monitors are one definition for both loops: :func:`observe` is written in operators and
the functions of :mod:`.rules` only, so :class:`Supervisor` runs it on floats for one joint
(the node, every sample) and :class:`BatchSupervisor` on numpy columns for a batch
(:func:`spot_gripper.batch.run_batch`). Per sample it costs a few dozen float operations.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any

import numpy as np

from spot_gripper.controllers.base import BatchLaw, Controller, twin_of
from spot_gripper.controllers.pid import Pid
from spot_gripper.controllers.rules import ARRAYS, FLOATS, Arithmetic
from spot_gripper.schema import ParamSpec, check_params

#: The monitors, in the order they are checked; a trip's code is the index + 1.
MONITORS: tuple[str, ...] = ('non_finite', 'range', 'oscillation', 'limited', 'pinned',
                             'tracking')
#: The trip of an operator who sets ``armed: false`` at run time.
OPERATOR = 'operator'
#: What runs a joint: its law, the fallback PID, or the hold.
LAW, FALLBACK, HOLD = 'law', 'fallback pid', 'hold'
#: The laws that hand over to the fallback PID (the others hold).
ADAPTIVE_LAWS: tuple[str, ...] = ('indirect', 'l1')

_DEG = math.pi / 180.0

#: The keys of a joint's ``supervisor`` section (in a file: ``<joint>.supervisor``); each
#: description says why its default is what it is (``bench/supervisor.py`` measures them).
SUPERVISOR_SPECS: dict[str, ParamSpec] = {
    'enabled': ParamSpec(bool, True, 'watch the law with the monitors; false: nothing trips '
                         '(a latched trip stays until re-armed)'),
    'armed': ParamSpec(bool, True, 'true: the law runs, watched; a trip sets it false (the '
                       'fallback runs, latched); set true to re-arm (as ~/<joint>/rearm does); '
                       'false sends the joint to its fallback'),
    'fallback': ParamSpec(str, 'pid', "on a trip an adaptive law hands over to the joint's pid "
                          "section (the paper's PID unless the file sets one: steady to 8 extra "
                          'samples of latency, where the tuned PID oscillates +-3 deg); a pid '
                          "or none law holds where the servo reports; 'hold' always holds",
                          choices=('pid', 'hold')),
    'error_max': ParamSpec(float, 0.35, '|error| beyond this (rad) for '
                                    'error_time_s trips: 20 deg, which the slowest shipped '
                                    "law (the paper's L1) leaves behind within 2.8 s of the "
                                    "maneuvers' 45-deg switch-on step", minimum=0.01,
                                    maximum=2.0 * math.pi),
    'error_time_s': ParamSpec(float, 6.0, 'how long (s) |error| may stay beyond '
                                 'error_max: twice the slowest shipped law\'s 2.8 s',
                                 minimum=0.1, maximum=60.0),
    'swing_min': ParamSpec(float, 0.035, 'a swing of the error counts beyond '
                                       '+-this (rad): 2 deg, above the marker noise and sheath '
                                       'jitter of the tune\'s doubled-noise plants, below the '
                                       'tuned PID\'s +-3 deg limit cycle at 8 extra samples',
                                       minimum=0.001, maximum=1.0),
    'swing_window_s': ParamSpec(float, 2.0, 'each swing must start within this (s) of '
                                      'the previous one: periods up to 4 s count (the limit '
                                      'cycles seen run at 0.6-1.3 Hz); the sine maneuver\'s '
                                      'error reverses every 36 s and never counts',
                                      minimum=0.05, maximum=30.0),
    'swing_growth': ParamSpec(float, 0.8, 'a swing reaching this share of both '
                                    'swings before it, the same-sign one a cycle before too, '
                                    'trips (a ring that does not die away); the shipped sets\' '
                                    'switch-on rings reach at most 0.70 on the tune\'s plants',
                                    minimum=0.1, maximum=2.0),
    'swing_overshoot': ParamSpec(float, 0.25, 'a step overshot by more than this share of it '
                                 "makes the law's third swing count half a cycle sooner (see "
                                 'swing_third): the tuned indirect gains overshoot the '
                                 'switch-on step by up to 0.60 with 5 extra samples of latency; '
                                 'on the nominal plant the adaptive sets by at most 0.07',
                                 minimum=0.0, maximum=10.0),
    'swing_third': ParamSpec(float, 0.93, 'after such an overshoot the third swing reaching this '
                             "share of it trips (a full cycle's evidence comes half a cycle "
                             'later): 0.97-1.08 in the tuned indirect ring with 5 extra samples, '
                             "at most 0.88 in the decaying rings on the tune's plants, 0.53 for "
                             'the tuned PID', minimum=0.1, maximum=2.0),
    'limited_time_s': ParamSpec(float, 1.0, 'the limits or the rate limit cutting every '
                                'command for longer than this (s) trips: a law that rides '
                                'its limits tracks nothing; the shipped sets\' longest cut is '
                                '0.04 s (the switch-on step)', minimum=0.02, maximum=60.0),
    'pinned_time_s': ParamSpec(float, 10.0, 'an estimate (or the PID integral) at its bound '
                               'for longer than this (s) trips: the plant has left the model '
                               'the law adapts; the shipped sets touch a bound for 0.14 s at '
                               'most on the tune\'s plants', minimum=0.1, maximum=600.0),
    'range_margin': ParamSpec(float, 0.26, 'the measured angle more than this (rad) outside '
                              '[command_min, command_max] trips after range_time_s: 15 deg; a '
                              'joint sits within a few deg of its command (hysteresis about 5 '
                              'deg, play 1-2 deg)', minimum=0.0, maximum=2.0 * math.pi),
    'range_time_s': ParamSpec(float, 0.2, 'how long (s) the measured angle may stay outside '
                              'the range: one bad marker fit is no trip', minimum=0.0,
                              maximum=10.0),
}


# ---------------------------------------------------------------------- the monitors
class Thresholds:
    """The monitors' thresholds of one joint (floats) or of a batch (one array element each)."""

    def __init__(self, settings: Sequence[Mapping[str, Any]],
                 limits: Sequence[Mapping[str, Any]], ops: Arithmetic) -> None:
        def value(key: str, where: Sequence[Mapping[str, Any]] = settings) -> Any:
            values = [float(s[key]) for s in where]
            return values[0] if ops is FLOATS else np.array(values)

        self.error_max = value('error_max')
        self.error_time_s = value('error_time_s')
        self.swing_min = value('swing_min')
        self.window_s = value('swing_window_s')
        self.growth = value('swing_growth')
        self.overshoot = value('swing_overshoot')
        self.third = value('swing_third')
        self.limited_time_s = value('limited_time_s')
        self.pinned_time_s = value('pinned_time_s')
        self.range_time_s = value('range_time_s')
        margin = value('range_margin')
        self.range_low = value('command_min', limits) - margin
        self.range_high = value('command_max', limits) + margin


class MonitorState:
    """What the monitors remember between samples: floats, or one array element a trial."""

    FIELDS = ('tracking_s', 'limited_s', 'pinned_s', 'outside_s', 'sign', 'peak',
              'previous_peak', 'cycle_peak', 'lobe_start_s', 'reversals')
    # how long each condition has held (s)
    tracking_s: Any
    limited_s: Any
    pinned_s: Any
    outside_s: Any
    # the oscillation's lobes: the last lobe's sign and peak, the peaks of the two before it
    # (0: none in the chain), when the last began, how many reversals the chain holds
    sign: Any
    peak: Any
    previous_peak: Any
    cycle_peak: Any
    lobe_start_s: Any
    reversals: Any

    def __init__(self, ops: Arithmetic, size: int = 1) -> None:
        self.ops = ops
        self.size = size
        for name in self.FIELDS:
            setattr(self, name, self._initial(name))

    def _initial(self, name: str) -> Any:
        value = -math.inf if name == 'lobe_start_s' else 0.0
        return value if self.ops is FLOATS else np.full(self.size, value)

    def reset(self, where: Any = True) -> None:
        """Start afresh (where ``where`` is True: the columns of a batch)."""
        for name in self.FIELDS:
            setattr(self, name, self.ops.where(where, self._initial(name), getattr(self, name)))


def observe(m: MonitorState, s: Thresholds, ops: Arithmetic, now_s: float, dt: float,
            error: Any, measurement: Any, cut: Any, pinned: Any, invalid: Any, feedback: Any,
            watched: Any = True, own_law: Any = True) -> Any:
    """Advance the monitors by one sample; return the trip code (0: none, else MONITORS + 1).

    ``error`` is ``measured - reference`` (rad), ``cut`` whether the limits cut the command,
    ``pinned`` whether an estimate is at its bound, ``invalid`` whether the law's command was
    not finite, ``feedback`` whether the running law uses the measurement (the ``none`` law
    is watched by ``non_finite`` and ``range`` only), ``watched`` where the monitors may trip
    at all, ``own_law`` where the joint runs its configured law (not the fallback PID, which
    takes over mid-ring: its chain's first swing is no step). ``now_s`` is the monitors'
    clock (seconds of watched samples). The rule of
    :data:`.rules.RULES`: operators and ``ops`` only, the same for floats and columns.
    """
    where, maximum = ops.where, ops.maximum
    magnitude = abs(error)
    # how long each condition has held: a timer times True (1) goes on, times False (0) stops
    m.tracking_s = (m.tracking_s + dt) * (magnitude > s.error_max)
    m.limited_s = (m.limited_s + dt) * cut
    m.pinned_s = (m.pinned_s + dt) * pinned
    m.outside_s = (m.outside_s + dt) * ((measurement < s.range_low)
                                        | (measurement > s.range_high))
    # oscillation: lobes of the error beyond +-swing_min, alternating in sign; a lobe is
    # chained to the one before if it starts within the window of it
    sign = (error > s.swing_min) * 1.0 - (error < -s.swing_min) * 1.0
    growing: Any = False
    if ops.any(sign != 0.0):   # within +-swing_min nothing of the lobes changes
        new = (sign != 0.0) & (sign != m.sign)
        chained = new & (now_s - m.lobe_start_s <= s.window_s)
        m.cycle_peak = where(new, where(chained, m.previous_peak, 0.0), m.cycle_peak)
        m.previous_peak = where(new, where(chained, m.peak, 0.0), m.previous_peak)
        m.peak = where(new, magnitude, where(sign != 0.0, maximum(m.peak, magnitude), m.peak))
        m.lobe_start_s = where(new, now_s, m.lobe_start_s)
        m.reversals = where(new, where(chained, m.reversals + 1.0, 0.0), m.reversals)
        m.sign = where(sign != 0.0, sign, m.sign)
        # a ring that does not die away: a lobe reaching `growth` times both lobes before it;
        # the law's third lobe (the cycle before it is the step that began the chain) half a
        # cycle sooner: `third` times the lobe before it, where that overshot the step by
        # more than `overshoot` of it
        third = ((m.reversals == 2.0) & own_law
                 & (m.previous_peak > s.overshoot * m.cycle_peak))
        reach = where(third, s.third * m.previous_peak,
                      s.growth * maximum(m.cycle_peak, m.previous_peak))
        growing = (sign != 0.0) & (m.cycle_peak > 0.0) & (magnitude >= reach)
    trips = (invalid & watched, (m.outside_s > s.range_time_s) & watched,
             growing & feedback & watched,
             (m.limited_s > s.limited_time_s) & feedback & watched,
             (m.pinned_s > s.pinned_time_s) & feedback & watched,
             (m.tracking_s > s.error_time_s) & feedback & watched)
    if not ops.any(trips[0] | trips[1] | trips[2] | trips[3] | trips[4] | trips[5]):
        return 0
    code: Any = 0
    for index in range(len(trips) - 1, -1, -1):
        code = where(trips[index], index + 1, code)
    return code


# ---------------------------------------------------------------------- one joint
@dataclass(frozen=True)
class Trip:
    """One trip: which monitor, when (the sample's time, s), the law it stopped, the figures."""

    monitor: str
    time_s: float
    law: str
    fallback: str
    figures: str = ''

    def summary(self) -> dict[str, Any]:
        """Return the trip as a JSON-friendly dictionary (``simulate --json``)."""
        return {'monitor': self.monitor,
                'time_s': None if not math.isfinite(self.time_s) else self.time_s,
                'law': self.law, 'fallback': self.fallback, 'figures': self.figures}


class Supervisor:
    """The monitors of one joint on floats (:func:`observe`), with the figures of a trip."""

    def __init__(self, settings: Mapping[str, Any], limits: Mapping[str, Any]) -> None:
        self.state = MonitorState(FLOATS)
        self.clock_s = 0.0
        self.configure(settings, limits)

    def configure(self, settings: Mapping[str, Any], limits: Mapping[str, Any]) -> None:
        """Take new thresholds (the monitors' state is kept)."""
        self.settings = dict(settings)
        self.thresholds = Thresholds([settings], [limits], FLOATS)

    def reset(self) -> None:
        """Start the monitors afresh (a start, a switch, a trip, a re-arm)."""
        self.state.reset()

    def observe(self, error: float, measurement: float, dt: float, cut: bool, pinned: bool,
                invalid: bool, feedback: bool, own_law: bool = True) -> str:
        """Advance by one sample the law ran; return the monitor that trips ('' for none)."""
        self.clock_s += dt
        code = observe(self.state, self.thresholds, FLOATS, self.clock_s, dt, error,
                       measurement, cut, pinned, invalid, feedback, True, own_law)
        return MONITORS[code - 1] if code else ''

    def figures(self, monitor: str, error: float, measurement: float) -> str:
        """Return what the tripping monitor saw, in degrees and seconds (for diagnostics)."""
        m, s = self.state, self.thresholds
        if monitor == 'non_finite':
            return 'the law\'s command from finite inputs was not finite'
        if monitor == 'range':
            return (f'measured {measurement / _DEG:.1f} deg outside [{s.range_low / _DEG:.1f}, '
                    f'{s.range_high / _DEG:.1f}] deg for {m.outside_s:.2f} s')
        if monitor == 'oscillation' and m.reversals == 2.0:
            return (f'error swung to {abs(error) / _DEG:.1f} deg, at least {s.third:.0%} of '
                    f'the {m.previous_peak / _DEG:.1f}-deg swing before it, which overshot the '
                    f'{m.cycle_peak / _DEG:.1f}-deg first by more than {s.overshoot:.0%} of it: '
                    f'3 swings beyond +-{s.swing_min / _DEG:.1f} deg each within '
                    f'{s.window_s:g} s')
        if monitor == 'oscillation':
            return (f'error swung to {abs(error) / _DEG:.1f} deg after swings of '
                    f'{m.cycle_peak / _DEG:.1f} and {m.previous_peak / _DEG:.1f} deg (at least '
                    f'{s.growth:.0%} of both), {m.reversals:.0f} reversals beyond +-'
                    f'{s.swing_min / _DEG:.1f} deg each within {s.window_s:g} s')
        if monitor == 'limited':
            return f'every command cut by the limits or the rate limit for {m.limited_s:.2f} s'
        if monitor == 'pinned':
            return f'an estimate at its bound for {m.pinned_s:.2f} s'
        if monitor == 'tracking':
            return (f'|error| {abs(error) / _DEG:.1f} deg, beyond '
                    f'{s.error_max / _DEG:.1f} deg for {m.tracking_s:.2f} s')
        return 'set by the operator (armed: false)'


def next_stage(stage: str, law: str, fallback: str) -> str:
    """Return what runs a joint after a trip of ``stage`` (``law``: the configured law's type)."""
    if stage == LAW and fallback == 'pid' and law in ADAPTIVE_LAWS:
        return FALLBACK
    return HOLD


# ---------------------------------------------------------------------- the hold
class Hold(Controller):
    """The last fallback: hold one position (where the actuator reported, else the command)."""

    kind = 'hold'
    uses_measurement = False

    def _reset_law(self) -> None:
        self._target = math.nan

    def _initialize(self, reference: float, measurement: float, command: float) -> None:
        self._target = command

    def _step(self, reference: float, measurement: float, dt: float, prime: bool) -> float:
        if math.isfinite(self._target):
            return self._target
        # never started (the loop always starts it): where the last command or the joint is
        return self._last_command if self._last_command is not None else measurement

    def _law_state(self) -> dict[str, float]:
        return {'hold_target': self._target}


@twin_of(Hold)
class _HoldBatch(BatchLaw):
    """:class:`Hold` over a batch of trials."""

    STATE = ('target',)

    def initialize(self, r, y, command):
        self.target = np.array(command, copy=True)

    def step(self, r, y, dt):
        return self.target

    def commit(self, command, raw):
        return None


# ---------------------------------------------------------------------- a batch
def _twin(law: type[Controller]) -> type[BatchLaw]:
    if law.twin is None:
        raise ValueError(f'the {law.kind} law has no vectorised twin')
    return law.twin


class BatchSupervisor:
    """The supervisor of every trial of a batch: :func:`observe` on columns, and the fallbacks.

    Per trial (column, ordered by law: the adaptive laws contiguous): ``laws`` its law type,
    ``sections`` its ``supervisor`` section (None: the schema's defaults), ``fallbacks`` its
    fallback ``pid`` section (None: the paper's PID), ``limits`` its limits; ``dt`` the
    period. ``stage`` holds each trial's running path (0 the law, 1 the fallback PID, 2 the
    hold) and ``trips`` the (monitor code, time) of each trip.
    """

    def __init__(self, laws: Sequence[str], sections: Sequence[Mapping[str, Any] | None],
                 fallbacks: Sequence[Mapping[str, Any] | None],
                 limits: Sequence[Mapping[str, Any]], dt: float) -> None:
        n = len(laws)
        settings = [check_params(SUPERVISOR_SPECS, section, 'supervisor') for section in sections]
        self.laws = list(laws)
        self.thresholds = Thresholds(settings, limits, ARRAYS)
        self.state = MonitorState(ARRAYS, n)
        self.clock_s = 0.0
        self.enabled = np.array([bool(s['enabled']) for s in settings])
        self.feedback = np.array([law != 'none' for law in laws])
        self.to_pid = np.array([s['fallback'] == 'pid' and law in ADAPTIVE_LAWS
                                for s, law in zip(settings, laws, strict=True)])
        armed = np.array([bool(s['armed']) for s in settings])
        self.stage = np.where(armed, 0, np.where(self.to_pid, 1, 2))
        self.fresh = np.zeros(n, dtype=bool)    # to be started from the command in force
        self.trips: list[list[tuple[int, float]]] = [[] for _ in range(n)]
        # the fallback PID of every adaptive column (contiguous), each set built once
        adaptive = [i for i, law in enumerate(laws) if law in ADAPTIVE_LAWS]
        self.pid_columns = slice(adaptive[0], adaptive[-1] + 1) if adaptive else slice(0, 0)
        if len(adaptive) != len(range(n)[self.pid_columns]):
            raise ValueError('the adaptive laws of a batch must be contiguous columns')
        built: dict[tuple, Pid] = {}
        pids = []
        for i in adaptive:
            params = {**(fallbacks[i] or {}), **limits[i]}
            key = tuple(sorted((k, tuple(v) if isinstance(v, list) else v)
                               for k, v in params.items()))
            if key not in built:
                built[key] = Pid(params, 'supervisor.fallback pid')
            pids.append(built[key])
        self.pid = _twin(Pid)(pids, dt) if pids else None
        self.hold = _HoldBatch([], dt)
        self.hold.target = np.zeros(n)
        self.off_law = bool(np.any(self.stage != 0))

    def start(self, r: np.ndarray, y: np.ndarray, command: np.ndarray) -> None:
        """Start every trial's running path from the command in force (the switch-on)."""
        self.fresh[:] = True
        self._start_fresh(r, y, command)

    def _start_fresh(self, r: np.ndarray, y: np.ndarray, command: np.ndarray) -> None:
        if self.pid is not None:
            sl = self.pid_columns
            start = self.fresh[sl] & (self.stage[sl] == 1)
            if start.any():
                self.pid.initialize_where(start, r[sl], y[sl], command[sl])
        self.hold.target = np.where(self.fresh & (self.stage == 2), command, self.hold.target)
        self.state.reset(self.fresh)
        self.fresh[:] = False

    def select(self, raw: np.ndarray, r: np.ndarray, y: np.ndarray, u: np.ndarray,
               dt: float) -> np.ndarray:
        """Return the raw commands with each trial's fallback where it is off its law."""
        if not self.off_law:
            return raw
        if self.fresh.any():
            self._start_fresh(r, y, u)
        out = np.where(self.stage == 2, self.hold.target, raw)
        if self.pid is not None:
            sl = self.pid_columns
            on_pid = self.stage[sl] == 1
            if on_pid.any():
                out[sl] = np.where(on_pid, self.pid.step(r[sl], y[sl], dt), out[sl])
        return out

    def commit(self, command: np.ndarray, raw: np.ndarray) -> None:
        """Take in the commands sent (the fallback PID's anti-windup)."""
        if self.off_law and self.pid is not None:
            sl = self.pid_columns
            if np.any(self.stage[sl] == 1):
                self.pid.commit(command[sl], raw[sl])

    def pinned(self, law_pinned: np.ndarray) -> np.ndarray:
        """Return where the running path has an estimate at its bound."""
        if not self.off_law:
            return law_pinned
        out = np.where(self.stage == 0, law_pinned, False)
        if self.pid is not None and hasattr(self.pid, 'integral'):
            sl = self.pid_columns
            out[sl] |= (self.stage[sl] == 1) & self.pid.pinned()
        return out

    def observe(self, time_s: float, dt: float, error: np.ndarray, measurement: np.ndarray,
                cut: np.ndarray, pinned: np.ndarray, invalid: np.ndarray) -> None:
        """Advance the monitors by one sample; switch the trials that trip (next sample)."""
        self.clock_s += dt
        watched = self.enabled & (self.stage != 2)
        feedback = self.feedback | (self.stage == 1)
        code = observe(self.state, self.thresholds, ARRAYS, self.clock_s, dt, error,
                       measurement, cut, pinned, invalid, feedback, watched, self.stage == 0)
        if isinstance(code, int):
            return
        for i in np.nonzero(code)[0]:
            self.trips[i].append((int(code[i]), time_s))
            self.stage[i] = 1 if self.stage[i] == 0 and self.to_pid[i] else 2
            self.fresh[i] = True
        self.off_law = True

    def trial_trips(self, column: int) -> list[Trip]:
        """Return a column's trips as the scalar loop records them (no figures)."""
        out = []
        law = self.laws[column]
        for code, time_s in self.trips[column]:
            to_pid = law in ADAPTIVE_LAWS and bool(self.to_pid[column])
            out.append(Trip(MONITORS[code - 1], time_s, law,
                            'pid' if to_pid and law != 'pid' else 'hold'))
            law = 'pid' if to_pid and law != 'pid' else 'hold'
        return out
