"""The loop's rules as functions of plain numbers: one definition for one joint and for a batch.

:class:`~spot_gripper.controllers.loop.JointLoop` (one joint, floats, the node's 240 Hz on a
Pi) and :func:`spot_gripper.batch.run_batch` (thousands of trials as numpy columns) call the
same functions for the rules they share, each with the arithmetic of its values: ``FLOATS``
(Python's own ``min``, ``max`` and a conditional) or ``ARRAYS`` (numpy's element-wise
forms). A rule is written once, in operators and those few functions only, so a float and a
column give the same number (IEEE arithmetic is the same in both); the parity test
(``test_twins.py``) runs every entry of :data:`RULES` both ways.

The rules here (the numbers are the loop's, :mod:`spot_gripper.controllers.loop`):

- rule 1, :func:`clip` of the reference to ``[command_min, command_max]``;
- rule 2b, the start command: :func:`clip` of where the actuator holds;
- rules 5 and 6, :func:`limit_command`: the law's raw command clipped to the limits, then
  moved at most ``command_rate_max * dt`` from the command in force;
- the supervisor's monitors (:func:`spot_gripper.controllers.supervisor.observe`).
"""

from collections.abc import Callable
import math
from typing import Any

import numpy as np


class Arithmetic:
    """The few functions a rule needs beyond operators, for one kind of value."""

    def __init__(self, name: str, minimum: Callable[[Any, Any], Any],
                 maximum: Callable[[Any, Any], Any], where: Callable[[Any, Any, Any], Any],
                 any_of: Callable[[Any], bool]) -> None:
        self.name = name
        self.minimum = minimum
        self.maximum = maximum
        self.where = where
        self.any = any_of

    def __repr__(self) -> str:
        return f'Arithmetic({self.name!r})'


def _where(condition: Any, if_true: Any, if_false: Any) -> Any:
    return if_true if condition else if_false


#: One joint's values: floats and bools.
FLOATS = Arithmetic('floats', min, max, _where, bool)
#: A batch's values: numpy arrays, one element a trial.
ARRAYS = Arithmetic('arrays', np.minimum, np.maximum, np.where,
                    lambda value: bool(np.any(value)))

#: ``step`` of :func:`limit_command` for a law without a rate limit.
NO_RATE_LIMIT = math.inf


def clip(value: Any, low: Any, high: Any, ops: Arithmetic = FLOATS) -> Any:
    """Return ``value`` limited to ``[low, high]`` (rules 1, 2b and 5; NaN stays NaN)."""
    return ops.minimum(ops.maximum(value, low), high)


def limit_command(raw: Any, previous: Any, low: Any, high: Any, step: Any,
                  ops: Arithmetic = FLOATS) -> tuple[Any, Any]:
    """Return ``(clipped, command)``: rule 5 (the limits), then rule 6 (the rate limit).

    ``previous`` is the command in force, ``step`` the most a command may move in this
    sample (``command_rate_max * dt``, :data:`NO_RATE_LIMIT` for none). The raw command was
    saturated where ``clipped != raw`` and rate limited where ``command != clipped``.
    """
    minimum, maximum = ops.minimum, ops.maximum   # clip twice, without the calls
    clipped = minimum(maximum(raw, low), high)
    return clipped, minimum(maximum(clipped, previous - step), previous + step)


def rate_step(rate: Any, dt: float, ops: Arithmetic = FLOATS) -> Any:
    """Return ``step`` of :func:`limit_command`: ``rate * dt``, no limit where ``rate`` is 0."""
    return ops.where(rate > 0.0, rate * dt, NO_RATE_LIMIT)


#: Every rule both loops call, by name: the parity test runs each on floats and on arrays.
RULES: dict[str, Callable[..., Any]] = {
    'clip': clip,
    'limit_command': limit_command,
    'rate_step': rate_step,
}
