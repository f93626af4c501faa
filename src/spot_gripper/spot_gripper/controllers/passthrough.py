"""``none``: no feedback; the reference is passed to the actuator (paper Sec. V.B.2).

The only state is a bumpless-transfer offset: when ``none`` takes over from a law whose
command differed from the reference, the difference decays to zero with the time constant
``transfer_time`` instead of jumping (``transfer_time: 0`` passes the reference at once).
"""

import math

from spot_gripper.controllers.base import Controller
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
