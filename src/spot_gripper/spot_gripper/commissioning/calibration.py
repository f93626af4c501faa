"""The zero and direction calibration from the markers: a servo's transmission fitted.

The actuator bank maps a servo's ticks to a joint-equivalent angle through its file:
``ticks = zero + ratio * angle / RAD_PER_TICK`` (:mod:`spot_gripper.dynamixel.transmission`).
The calibration steps one servo through a span, lets it settle at each step, and pairs the
servo's position (ticks) with the joint angle the markers measure. The CSTM's hysteresis and
the output play put the link behind the servo on the way up and ahead of it on the way down,
by about half the dead band each, so the steps go up the span and back down and the fit
(:func:`fit_transmission`, linear least squares) is::

    measured - offset_rad = slope * ticks + offset + half_play * (+1 rising, -1 falling)

from which ``ratio = gain * RAD_PER_TICK / slope`` (its sign the winding direction), ``zero``
the ticks where the two branches' middle crosses 0, ``play = 2 |half_play|`` (the dead band
and the hysteresis together, in measured angle) and the RMS residual; ``gain`` and
``offset_rad`` are the CSTM's own at rest (:class:`CstmStatics`, from the plant file).
The first step is where the servo is brought from where it holds, reached from either side:
it is not a sample. :func:`step_targets` gives the steps (never outside the span),
:func:`calibrated_bank_text` the bank file with the fitted ``ratio`` and ``zero`` written into
each calibrated joint's line. Nothing here moves a servo or reads a clock.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
import re

import numpy as np

from spot_gripper.config import ConfigError
from spot_gripper.dynamixel.control_table import RAD_PER_TICK

#: The first line of a calibrated copy of the bank file (what ``calibrate --out`` replaces).
CALIBRATED_HEADER = ('# actuator_bank parameters: calibrated from the markers by '
                     'spot-gripper calibrate')
#: Fewest settled steps a fit takes (both branches, three apart at least).
MIN_SAMPLES = 6


@dataclass(frozen=True)
class CalibrationSample:
    """One settled step: the servo's ticks, the measured joint angle, the way it came."""

    ticks: float
    measured_rad: float
    rising: bool


@dataclass(frozen=True)
class TransmissionFit:
    """A fitted transmission: ``ratio`` (signed), ``zero`` ticks, ``play_rad``, residual."""

    joint: str
    ratio: float
    zero: int
    play_rad: float
    residual_rad: float
    samples: int

    @property
    def direction(self) -> int:
        """The winding direction, +1 or -1 (the sign of the ratio)."""
        return 1 if self.ratio > 0 else -1

    def line(self, ratio_before: float, zero_before: int) -> str:
        """Return the fit as one line beside what the file said."""
        return (f'{self.joint}: zero {self.zero} ticks (file {zero_before}, '
                f'{self.zero - zero_before:+d}), direction {self.direction:+d} (file '
                f'{1 if ratio_before > 0 else -1:+d}), ratio {self.ratio:+.4f} (file '
                f'{ratio_before:+.4f}), play {math.degrees(self.play_rad):.2f} deg, residual '
                f'{math.degrees(self.residual_rad):.3f} deg RMS over {self.samples} steps')


def step_targets(low_rad: float, high_rad: float,
                 steps: int) -> list[tuple[float, bool | None]]:
    """Return ``(target, rising)``: ``low``, then ``steps`` intervals up to ``high`` and down.

    The first target, ``low``, is where the servo is brought from where it holds, reached
    from either side: ``rising`` is None there (not a sample). Every target lies in
    ``[low, high]``.
    """
    if not (math.isfinite(low_rad) and math.isfinite(high_rad)) or low_rad >= high_rad:
        raise ValueError(f'the span must be low < high, got {low_rad!r} .. {high_rad!r}')
    if steps < 2:
        raise ValueError(f'steps must be at least 2, got {steps!r}')
    up = [low_rad + (high_rad - low_rad) * k / steps for k in range(steps + 1)]
    targets: list[tuple[float, bool | None]] = [(up[0], None)]
    return targets + [(t, True) for t in up[1:]] + [(t, False) for t in reversed(up[:-1])]


@dataclass(frozen=True)
class CstmStatics:
    """What the CSTM does at rest, from its Bouc-Wen parameters (paper Eqs. 1-3).

    At rest (no input rate) Eq. 2 gives ``gain = (alpha1 + alpha2) / 2`` and the hysteresis
    state settles at ``(A sgn(dx) + delta) / nu`` after a move of sign ``dx``: midway between
    the branches the output sits ``delta / nu`` (tendon length) above ``gain * input``, an
    angle ``offset_rad`` through the moment arm. The link angle the markers see is
    ``gain * joint-equivalent angle + offset_rad`` between the branches; the calibration
    takes both out, so that ``ratio`` stays the winch's (servo rad per joint-equivalent rad)
    and the CSTM's own gain stays the plant's. ``CstmStatics()`` takes out nothing.
    """

    gain: float = 1.0
    offset_rad: float = 0.0

    @classmethod
    def of(cls, alpha1: float, alpha2: float, nu: float, delta: float,
           moment_arm_mm: float) -> 'CstmStatics':
        """Return the statics of a CSTM case (a plant file's ``straight`` or ``bent``)."""
        return cls((alpha1 + alpha2) / 2.0, delta / nu / moment_arm_mm)


def fit_transmission(joint: str, samples: Sequence[CalibrationSample],
                     cstm: CstmStatics = CstmStatics()) -> TransmissionFit:
    """Fit ratio, zero and play to settled steps; raise ValueError if they cannot say.

    ``cstm``: the transmission's statics, taken out of the measured angle (see
    :class:`CstmStatics`). Needs :data:`MIN_SAMPLES` finite steps on both branches, the
    servo moving at least 20 ticks over them.
    """
    kept = [s for s in samples if math.isfinite(s.ticks) and math.isfinite(s.measured_rad)]
    if len(kept) < MIN_SAMPLES or {s.rising for s in kept} != {True, False}:
        raise ValueError(f'{joint}: {len(kept)} settled steps with a measured angle; at least '
                         f'{MIN_SAMPLES}, rising and falling, are needed (are its LEDs '
                         'tracked?)')
    ticks = np.array([s.ticks for s in kept])
    if ticks.max() - ticks.min() < 20:
        raise ValueError(f'{joint}: the servo moved {ticks.max() - ticks.min():.0f} ticks over '
                         'the span; it did not follow (torque off? a wider span?)')
    measured = np.array([s.measured_rad for s in kept]) - cstm.offset_rad
    branch = np.array([1.0 if s.rising else -1.0 for s in kept])
    centre = float(ticks.mean())
    design = np.column_stack([ticks - centre, np.ones_like(ticks), branch])
    (slope, offset, half_play), *_ = np.linalg.lstsq(design, measured, rcond=None)
    if abs(slope) < 1e-12:
        raise ValueError(f'{joint}: the measured angle does not change with the servo')
    residual = measured - design @ np.array([slope, offset, half_play])
    ratio = cstm.gain * RAD_PER_TICK / slope
    zero = centre - offset / slope
    return TransmissionFit(joint, float(ratio), int(round(zero)), float(2.0 * abs(half_play)),
                           float(np.sqrt(np.mean(residual ** 2))), len(kept))


def reachable_range(fit: TransmissionFit, min_rad: float, max_rad: float,
                    tick_limits: tuple[int, int]) -> tuple[float, float]:
    """Return ``[min, max]`` narrowed to what the servo's ticks reach with the fitted transmission.

    A new zero or ratio can put a command limit past the servo's own range (a zero 200 ticks
    off with a ratio of 1.1 maps +-150 deg beyond 0..4095): the limit comes in to the last
    whole tick inside, never out.
    """
    ends = sorted(((tick - fit.zero) * RAD_PER_TICK / fit.ratio)
                  for tick in (tick_limits[0] + 1, tick_limits[1] - 1))
    return max(min_rad, math.floor(ends[0] * 1000.0) / 1000.0 + 0.001), \
        min(max_rad, math.ceil(ends[1] * 1000.0) / 1000.0 - 0.001)


def calibrated_bank_text(text: str, fits: Mapping[str, TransmissionFit], source: str,
                         limits: Mapping[str, tuple[float, float]] | None = None) -> str:
    """Return the bank file ``text`` with each fitted joint's ``ratio`` and ``zero`` replaced.

    Each joint must be given on one line as a flow mapping (``left_proximal: {id: 1, ratio:
    1.0, zero: 2048, min: -2.618, max: 2.618}``, the shipped file's form); the line gets a
    comment with the fit. ``limits``: a joint's ``(min, max)`` to write as well (narrowed by
    :func:`reachable_range`). The copy starts with :data:`CALIBRATED_HEADER` and names
    ``source``. Raises :class:`ConfigError` naming a joint whose line is not found.
    """
    lines = text.splitlines()
    for joint, fit in fits.items():
        pattern = re.compile(rf'^(\s*){re.escape(joint)}:\s*\{{(.*)\}}\s*(#.*)?$')
        found = [i for i, line in enumerate(lines) if pattern.match(line)]
        if len(found) != 1:
            raise ConfigError(f'{source}: {joint} is not given on one line as '
                              f'"{joint}: {{id: ..., ratio: ..., zero: ...}}"; calibrate '
                              'writes only into that form')
        match = pattern.match(lines[found[0]])
        assert match is not None
        fields = _flow_fields(match.group(2), joint, source)
        fields['ratio'] = f'{fit.ratio:.4f}'
        fields['zero'] = str(fit.zero)
        if limits and joint in limits:
            fields['min'], fields['max'] = (f'{value:.3f}' for value in limits[joint])
        body = ', '.join(f'{key}: {value}' for key, value in fields.items())
        lines[found[0]] = (f'{match.group(1)}{joint}: {{{body}}}  # calibrated: play '
                           f'{math.degrees(fit.play_rad):.2f} deg, residual '
                           f'{math.degrees(fit.residual_rad):.3f} deg')
    made = f'# from {source}'
    return '\n'.join([CALIBRATED_HEADER, made, *lines]) + '\n'


def _flow_fields(body: str, joint: str, source: str) -> dict[str, str]:
    fields = {}
    for item in body.split(','):
        key, sep, value = item.partition(':')
        if not sep:
            raise ConfigError(f'{source}: {joint}: cannot read {item.strip()!r}')
        fields[key.strip()] = value.strip()
    for key in ('id', 'ratio', 'zero'):
        fields.setdefault(key, '1.0' if key == 'ratio' else '')
    if not fields['id']:
        raise ConfigError(f'{source}: {joint} has no id')
    return fields
