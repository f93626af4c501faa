"""``none``: no feedback; the reference is passed to the actuator (paper Sec. V.B.2).

The only state is a bumpless-transfer offset: when ``none`` takes over from a law whose
command differed from the reference, the difference decays to zero with the time constant
``transfer_time`` instead of jumping (``transfer_time: 0`` passes the reference at once).
Its vectorised twin is ``PassThrough.twin``.
"""

import math

import numpy as np

from spot_gripper.controllers.base import BatchLaw, Controller, twin_of
from spot_gripper.schema import ParamSpec


class PassThrough(Controller):
    """Command = reference (plus a decaying bumpless-transfer offset)."""

    kind = 'none'
    uses_measurement = False
    SPECS = {
        'transfer_time': ParamSpec(float, 0.5, 'time constant (s) over which a switch to '
                                   'pass-through fades from the previous command to the '
                                   'reference; 0 switches at once; at most 100 s',
                                   minimum=0.0, maximum=100.0),
    }

    def _reset_law(self) -> None:
        self._offset = 0.0

    def _initialize(self, reference: float, measurement: float, command: float) -> None:
        self._offset = command - reference

    def _step(self, reference: float, measurement: float, dt: float, prime: bool) -> float:
        tau = self.params['transfer_time']
        self._next_offset = 0.0 if tau == 0.0 else self._offset * math.exp(-dt / tau)
        return reference + self._next_offset

    def _commit(self, command: float, raw: float) -> None:
        self._offset = self._next_offset

    def _law_state(self) -> dict[str, float]:
        return {'transfer_offset': self._offset}


@twin_of(PassThrough)
class _PassThroughBatch(BatchLaw):
    """:class:`PassThrough` over a batch of trials (the offset a column)."""

    STATE = ('offset',)

    def __init__(self, controllers, dt):
        super().__init__(controllers, dt)
        tau = self.column('transfer_time')
        self.decay = np.array([0.0 if x == 0.0 else math.exp(-dt / x) for x in tau])
        self.instant = tau == 0.0

    def initialize(self, r, y, command):
        self.offset = command - r

    def step(self, r, y, dt):
        self.next_offset = np.where(self.instant, 0.0, self.offset * self.decay)
        return r + self.next_offset

    def commit(self, command, raw):
        self.offset = self.next_offset
