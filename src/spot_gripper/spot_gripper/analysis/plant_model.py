"""The simulated plant of one static arm, driven by a recorded command: what identification fits.

:class:`RunModel` is :class:`spot_gripper.plant.GripperPlant` for one joint in the straight
or bent arm, without noise, written as stages so that a fit can redo only the stage a
parameter enters (:mod:`spot_gripper.analysis.identification`):

1. **servo** (not fitted: the file's MX-28 time constant, rate limit and range): the servo
   angle ``s_k`` follows the command ``c_k`` in force over the sample ending at ``k``;
2. **transmission** (``alpha1``, ``alpha2``, ``A``, ``nu``, ``delta``, the zero offset):
   ``x_k = r s_k``, Eq. 3 exactly along each step, Eq. 1 with Eq. 2's rate switch, and the
   angle the tendon allows, ``a_k = x_out / r + offset``;
3. **play** (``play_deg``, widened by the spring as the plant does): the link's rest angle
   is pushed from one edge of the dead band around ``a_k``;
4. **link and measurement** (``natural_frequency_rad_s``, ``damping_ratio``, ``latency_s``):
   the link's exact second-order response to its rest angle (a linear filter), seen
   ``latency_s`` late (interpolated between samples, so the latency is a continuous
   parameter; the plant itself takes the nearest sample).

The run starts at rest: the first measured level is the link's angle and the centre of its
dead band, which fixes the hysteresis state at the start (the plant draws it per trial).
Sample for sample this is the plant's measurement without noise, at a whole number of
samples of latency (``test_analysis_identification.py``).
"""

from dataclasses import dataclass
import math

import numpy as np

from spot_gripper.cstm import BoucWenParameters
from spot_gripper.plant import link_transition
from spot_gripper.plant_parameters import LinkParameters, PlantParameters

#: The arm configurations a run can identify (the moving arm interpolates between them).
STATIC_ARMS: tuple[str, ...] = ('straight', 'bent')


@dataclass(frozen=True)
class RecordedRun:
    """One run on a uniform sample grid: the command in force and the measured angle (rad).

    ``command[k]`` is the command in force over the sample that ends at ``k`` (what the bag's
    ``actuator_bank/command`` stamped before measurement ``k`` says); ``measured[k]`` the
    angle measured at ``k`` (NaN where the run has no sample); ``scored`` the samples a fit
    compares; ``initial_rad`` the angle at rest before the command first moves.
    """

    name: str
    arm: str
    dt: float
    command: np.ndarray
    measured: np.ndarray
    scored: np.ndarray
    initial_rad: float

    @property
    def t(self) -> np.ndarray:
        """Return the sample times from the run's first sample, s."""
        return np.arange(len(self.command)) * self.dt


class RunModel:
    """The plant's noise-free measurement of one recorded run, stage by stage."""

    def __init__(self, run: RecordedRun, plant: PlantParameters) -> None:
        if run.arm not in STATIC_ARMS:
            raise ValueError(f'a run identifies the straight or the bent arm, not {run.arm!r}')
        self.run = run
        self.dt = run.dt
        self.arm_mm = plant.moment_arm_mm
        servo = plant.servo
        decay = math.exp(-run.dt / servo.time_constant_s)
        rate_step = servo.rate_limit_rad_s * run.dt
        position = float(np.clip(run.command[0], servo.min_rad, servo.max_rad))
        angles = [position]
        for goal in np.clip(run.command[1:], servo.min_rad, servo.max_rad).tolist():
            move = (goal - position) * (1.0 - decay)
            position += min(rate_step, max(-rate_step, move))
            angles.append(position)
        self.x_in = self.arm_mm * np.array(angles)
        self.dx = np.diff(self.x_in, prepend=self.x_in[0])
        self.abs_dx = np.abs(self.dx)
        self.rising = self.dx > 0.0
        self.tanh_rate = np.tanh(self.dx / run.dt)
        self.spring = plant.spring

    def allowed(self, cstm: BoucWenParameters, offset_rad: float) -> np.ndarray:
        """Return the angle the tendon allows at each sample (rad): Eqs. 1-3 and the offset."""
        decay = np.exp(-cstm.nu * self.abs_dx)
        target = np.where(self.rising, cstm.A + cstm.delta, -cstm.A + cstm.delta) / cstm.nu
        gain = (1.0 - decay) * target
        mid = 0.5 * (cstm.alpha1 + cstm.alpha2)
        # at rest at the start: the output is the measured level
        zeta = self.arm_mm * (self.run.initial_rad - offset_rad) - mid * self.x_in[0]
        states: list[float] = []
        append = states.append
        for a, b in zip(decay.tolist(), gain.tolist(), strict=True):
            zeta = a * zeta + b
            append(zeta)
        alpha = mid + 0.5 * (cstm.alpha1 - cstm.alpha2) * self.tanh_rate
        return (alpha * self.x_in + np.array(states)) / self.arm_mm + offset_rad

    def rest(self, allowed: np.ndarray, play_rad: float) -> np.ndarray:
        """Return the link's rest angle (rad): pushed from the edges of the dead band."""
        spring = self.spring
        span = spring.nominal_rad - spring.rest_rad
        least = 0.05 * span
        exponent = spring.play_exponent
        half = 0.5 * play_rad
        rest = self.run.initial_rad
        spring_rest = spring.rest_rad
        out: list[float] = []
        append = out.append
        for centre in allowed.tolist():
            width = half
            if exponent > 0.0:
                opening = rest - spring_rest
                width = half * (span / (opening if opening > least else least)) ** exponent
            if rest < centre - width:
                rest = centre - width
            elif rest > centre + width:
                rest = centre + width
            append(rest)
        return np.array(out)

    def measured(self, rest: np.ndarray, link: LinkParameters, latency_s: float
                 ) -> np.ndarray:
        """Return the measured angle (rad): the link's response to ``rest``, ``latency_s`` late."""
        from scipy.signal import lfilter  # here, so that importing this module is cheap

        f00, f01, f10, f11 = link_transition(link, self.dt)
        # state x_k = F x_(k-1) + g u_k, angle_k = [1 0] x_k, as GripperPlant.step: a
        # second-order filter of the rest angle about the start
        trace, det = f00 + f11, f00 * f11 - f01 * f10
        g0, g1 = 1.0 - f00, -f10
        numerator = [g0, f01 * g1 - f11 * g0]
        denominator = [1.0, -trace, det]
        start = self.run.initial_rad
        angle = start + lfilter(numerator, denominator, rest - start)
        shift = latency_s / self.dt
        whole = int(math.floor(shift + 1e-9))
        part = shift - whole if shift - whole > 1e-9 else 0.0
        padded = np.concatenate([np.full(whole + 1, start), angle])
        late = padded[1:len(angle) + 1]                  # angle_(k - whole)
        if part == 0.0:
            return late
        older = padded[:len(angle)]                      # angle_(k - whole - 1)
        return (1.0 - part) * late + part * older
