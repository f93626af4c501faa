"""The simulated gripper: servo -> winch -> CSTM -> link, in a straight, bent or moving arm.

Each gripper joint is one chain, sampled at the control period ``dt`` with the command held
constant over the sample (zero-order hold):

1. **MX-28 servo** (position loop): the servo angle ``s`` (joint-equivalent radians, the unit of
   ``actuator_bank/command``) follows the saturated command as a first-order response with
   time constant ``servo.time_constant_s`` and a rate limit ``servo.rate_limit``.
2. **Winch**: the tendon input displacement is ``x_in = moment_arm_mm * s`` (mm).
3. **CSTM**: the modified Bouc-Wen model of paper Eqs. 1-3 (:mod:`spot_gripper.cstm`), updated
   exactly for the step's monotone input change; its parameters depend on the sheath bend
   (below). The sheath's path length changes with the bend too: ``path_length_mm_per_rad`` mm
   of tendon are released at the output per radian of total arm bend, counted from the arm's
   configuration at reset (the experiment zeroes the servos in the configuration it starts in).
4. **Link**: the output tendon displacement maps back through the moment arm to the angle the
   tendon allows, ``c = x_out / moment_arm_mm``. The torsion spring keeps the cable taut and
   drives the link in the opening direction; output play (joint backlash and the friction the
   spring must overcome) makes a dead band of total width ``play``: the link's rest angle
   ``p`` moves only when ``c`` pushes it from one edge of the band (the flat dead zones of the
   paper's hysteresis loops at each reversal). The further open, the weaker the spring and
   the wider the band (``spring.play_exponent``; the paper's bent arm "becomes less
   responsive as the reference approaches -70 deg"). The link follows ``p`` as a
   second-order system (``link.natural_frequency_rad_s``, ``link.damping_ratio``), integrated
   exactly.
5. **Measurement**: PhaseSpace-like: the angle ``measurement.latency_samples`` samples old, plus
   white Gaussian noise of standard deviation ``measurement.noise``.

Arm configurations (shoulder, elbow, wrist):

- ``straight``: all 0 (least sheath bend, least friction): the ``straight`` CSTM and play.
- ``bent``: all ``bent_arm`` (90 deg; most friction): the ``bent`` CSTM and play.
- ``moving``: all three sweep ``low -> high -> low`` (0 -> 90 deg) with period
  ``moving.period_s`` from ``moving.start_s`` on; the CSTM parameters and the play are
  interpolated between ``straight`` and ``bent`` by the bend fraction (mean arm angle over
  ``bent_arm``); the arm's motion shakes the sheath, which shrinks the dead zones by
  ``moving.play_reduction`` at full sweep speed and adds a band-limited jitter of standard
  deviation ``moving.jitter`` (scaled by the sweep speed) to the link.

Trial-to-trial variation (``variation``): each reset draws the play scale, the initial
hysteresis state and the joint's zero offset from the seeded generator, so trials differ the
way the paper's five did (visibly without control, imperceptibly with integral action).

The servo state's effort is the torsion spring's pull through the tendon:
``spring.load_per_rad * (angle - spring.rest)``, clipped to [-1, 1].

Parameters come from ``config/plant.yaml`` (``mock_hardware: ros__parameters: plant:``); see
:func:`load_plant_parameters`. Radians and seconds inside; ``*_deg`` and ``*_mm`` keys are named.
"""

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from spot_gripper.config import (
    ConfigError,
    config_path,
    load_yaml,
    node_parameters,
    reject_unknown,
    require,
)
from spot_gripper.cstm import BoucWenParameters, transition, zeta_update
from spot_gripper.joints import ARM_JOINTS, GRIPPER_JOINTS, check_gripper_joint
from spot_gripper.yaml_text import replace_values

ARM_CONFIGURATIONS: tuple[str, ...] = ('straight', 'bent', 'moving')

_NOISE_BLOCK = 2048


@dataclass(frozen=True)
class ServoParameters:
    """The MX-28 position loop, in joint-equivalent radians."""

    time_constant_s: float = 0.03
    rate_limit_rad_s: float = math.radians(300.0)
    min_rad: float = math.radians(-150.0)
    max_rad: float = math.radians(150.0)

    def __post_init__(self) -> None:
        _positive(self, 'time_constant_s', 'rate_limit_rad_s')
        if not self.max_rad > self.min_rad:
            raise ValueError('servo max must be greater than servo min')


@dataclass(frozen=True)
class LinkParameters:
    """The link's response to the tendon, a second-order system."""

    natural_frequency_rad_s: float = 10.0
    damping_ratio: float = 0.7

    def __post_init__(self) -> None:
        _positive(self, 'natural_frequency_rad_s', 'damping_ratio')


@dataclass(frozen=True)
class FrictionCase:
    """The CSTM and the output play in one static arm configuration."""

    cstm: BoucWenParameters
    play_rad: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.play_rad) and self.play_rad >= 0.0):
            raise ValueError(f'play must be >= 0, got {self.play_rad!r}')


@dataclass(frozen=True)
class MovingArmParameters:
    """How the arm sweeps in the ``moving`` configuration, and what the motion does."""

    low_rad: float = 0.0
    high_rad: float = math.radians(90.0)
    period_s: float = 40.0
    start_s: float = 20.0
    path_length_mm_per_rad: float = 0.0
    play_reduction: float = 0.0
    jitter_rad: float = 0.0
    jitter_bandwidth_hz: float = 2.0

    def __post_init__(self) -> None:
        _positive(self, 'period_s', 'jitter_bandwidth_hz')
        if not 0.0 <= self.play_reduction <= 1.0:
            raise ValueError('moving.play_reduction must be within [0, 1]')
        if not self.jitter_rad >= 0.0:
            raise ValueError('moving.jitter must be >= 0')


@dataclass(frozen=True)
class MeasurementParameters:
    """PhaseSpace-like measurement of the joint angles."""

    noise_rad: float = math.radians(0.1)
    latency_samples: int = 1

    def __post_init__(self) -> None:
        if not self.noise_rad >= 0.0:
            raise ValueError('measurement noise must be >= 0')
        if self.latency_samples < 0:
            raise ValueError('measurement latency_samples must be >= 0')


@dataclass(frozen=True)
class TrialVariation:
    """What differs between trials (each drawn once per reset).

    ``play_fraction``: relative std of the play; ``zeta0_mm``: the initial hysteresis state,
    uniform in +-this; ``zero_offset_rad``: std of the joint's zero after the start-up (the
    tendon's pretension differs from one power-up to the next), which stays for the trial.
    """

    play_fraction: float = 0.0
    zeta0_mm: float = 0.0
    zero_offset_rad: float = 0.0

    def __post_init__(self) -> None:
        if not (self.play_fraction >= 0.0 and self.zeta0_mm >= 0.0
                and self.zero_offset_rad >= 0.0):
            raise ValueError('variation values must be >= 0')


@dataclass(frozen=True)
class SpringParameters:
    """The joint's torsion spring: its pull on the servo, and how it sizes the dead band.

    The spring opens the joint against the friction; the further open, the weaker its torque
    (``angle - rest_rad``), so the dead band grows: the play is scaled by
    ``((nominal_rad - rest_rad) / (angle - rest_rad)) ** play_exponent`` (0: no effect).
    """

    rest_rad: float = math.radians(-90.0)
    load_per_rad: float = 0.3
    nominal_rad: float = math.radians(-57.5)
    play_exponent: float = 0.0

    def __post_init__(self) -> None:
        if not self.nominal_rad > self.rest_rad:
            raise ValueError('spring nominal angle must be above its rest angle')
        if not self.play_exponent >= 0.0:
            raise ValueError('spring play_exponent must be >= 0')


@dataclass(frozen=True)
class PlantParameters:
    """Everything the simulated gripper needs (shared by the four gripper joints)."""

    straight: FrictionCase
    bent: FrictionCase
    moment_arm_mm: float = 10.0
    servo: ServoParameters = field(default_factory=ServoParameters)
    link: LinkParameters = field(default_factory=LinkParameters)
    bent_arm_rad: float = math.radians(90.0)
    moving: MovingArmParameters = field(default_factory=MovingArmParameters)
    measurement: MeasurementParameters = field(default_factory=MeasurementParameters)
    variation: TrialVariation = field(default_factory=TrialVariation)
    spring: SpringParameters = field(default_factory=SpringParameters)
    seed: int = 0

    def __post_init__(self) -> None:
        _positive(self, 'moment_arm_mm', 'bent_arm_rad')


def _positive(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise ValueError(f'{name} must be > 0, got {value!r}')


class _JointChain:
    """One gripper joint's servo, tendon, CSTM, play and link (scalar state, lean stepping)."""

    __slots__ = ('goal', 'servo', 'servo_velocity', 'x_in', 'zeta', 'rest', 'angle', 'rate',
                 'play_scale', 'jitter', 'zero_offset')

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Return to rest at zero with the nominal play."""
        self.goal = 0.0
        self.servo = 0.0
        self.servo_velocity = 0.0
        self.x_in = 0.0
        self.zeta = 0.0
        self.rest = 0.0
        self.angle = 0.0
        self.rate = 0.0
        self.play_scale = 1.0
        self.jitter = 0.0
        self.zero_offset = 0.0


class GripperPlant:
    """The simulated gripper and arm, advanced one control sample at a time.

    Parameters
    ----------
    params
        The plant's parameters (:func:`load_plant_parameters`).
    arm
        ``'straight'``, ``'bent'`` or ``'moving'``.
    seed
        Seed of the noise and trial variation (``numpy.random.Generator``); ``None`` uses
        ``params.seed``.
    joints
        The gripper joints to simulate (default all four); others read NaN.

    Notes
    -----
    One cycle is ``y = plant.measure(); u = controller(...); plant.step({joint: u}, dt)``:
    the measurement describes the state ``latency_samples`` samples ago.

    """

    def __init__(self, params: PlantParameters, arm: str = 'straight', seed: int | None = None,
                 joints: tuple[str, ...] = GRIPPER_JOINTS) -> None:
        if arm not in ARM_CONFIGURATIONS:
            raise ValueError(f'arm must be one of {ARM_CONFIGURATIONS}, got {arm!r}')
        self.params = params
        self.arm = arm
        self.joints = tuple(check_gripper_joint(j) for j in joints)
        self._chains = {j: _JointChain() for j in self.joints}
        self._discrete_cache: dict[float, tuple[float, ...]] = {}
        self.reset(seed)

    # ----------------------------------------------------------------------------- state
    def reset(self, seed: int | None = None) -> None:
        """Return to t = 0 at rest, with a new trial drawn from ``seed``."""
        self.seed = self.params.seed if seed is None else int(seed)
        self._rng = np.random.default_rng(self.seed)
        self.time_s = 0.0
        self._steps = 0
        variation = self.params.variation
        self._bend0 = self._bend(0.0)
        for chain in self._chains.values():
            chain.reset()
            chain.play_scale = max(0.0, 1.0 + variation.play_fraction
                                   * float(self._rng.standard_normal()))
            chain.zeta = variation.zeta0_mm * float(self._rng.uniform(-1.0, 1.0))
            chain.zero_offset = variation.zero_offset_rad * float(self._rng.standard_normal())
            chain.angle = chain.zeta / self.params.moment_arm_mm + chain.zero_offset
            chain.rest = chain.angle
        self._noise: list[list[float]] = []
        self._noise_row = _NOISE_BLOCK
        n = len(ALL_MEASURED)
        self._history = [self._true_vector()] * (self.params.measurement.latency_samples + 1)
        self._measured = _add(self._history[0], self._draw_noise(n))

    def _draw_noise(self, n: int) -> list[float]:
        if self._noise_row >= _NOISE_BLOCK:
            block = self._rng.standard_normal((_NOISE_BLOCK, n + len(self.joints)))
            block[:, :n] *= self.params.measurement.noise_rad
            self._noise = block.tolist()
            self._noise_row = 0
        row = self._noise[self._noise_row]
        self._noise_row += 1
        self._jitter_noise = row[n:]
        return row[:n]

    def arm_angles(self, t: float | None = None) -> dict[str, float]:
        """Return the arm joint angles (rad) at ``t`` (default: now)."""
        value = self._arm_angle(self.time_s if t is None else t)
        return {name: value for name in ARM_JOINTS}

    def _arm_angle(self, t: float) -> float:
        if self.arm == 'straight':
            return 0.0
        if self.arm == 'bent':
            return self.params.bent_arm_rad
        m = self.params.moving
        if t <= m.start_s:
            return m.low_rad
        phase = 2.0 * math.pi * (t - m.start_s) / m.period_s
        return m.low_rad + (m.high_rad - m.low_rad) * 0.5 * (1.0 - math.cos(phase))

    def _arm_speed(self, t: float) -> float:
        if self.arm != 'moving':
            return 0.0
        m = self.params.moving
        if t <= m.start_s:
            return 0.0
        w = 2.0 * math.pi / m.period_s
        return abs((m.high_rad - m.low_rad) * 0.5 * w * math.sin(w * (t - m.start_s)))

    def _bend(self, t: float) -> float:
        """Return the total sheath bend (rad): the sum of the three arm angles."""
        return len(ARM_JOINTS) * self._arm_angle(t)

    def bend_fraction(self, t: float | None = None) -> float:
        """Return where the sheath is between straight (0) and bent (1) at ``t``."""
        angle = self._arm_angle(self.time_s if t is None else t)
        return min(1.0, max(0.0, angle / self.params.bent_arm_rad))

    def cstm_parameters(self, t: float | None = None) -> BoucWenParameters:
        """Return the Bouc-Wen parameters in force at ``t`` (interpolated by the bend)."""
        s = self.bend_fraction(t)
        a, b = self.params.straight.cstm, self.params.bent.cstm
        return BoucWenParameters(**{k: (1.0 - s) * v + s * b.as_dict()[k]
                                    for k, v in a.as_dict().items()})

    def angles(self) -> dict[str, float]:
        """Return the true angles (rad) of all seven joints now (NaN if not simulated)."""
        return dict(zip(ALL_MEASURED, self._true_vector(), strict=True))

    def _true_vector(self) -> list[float]:
        values = [self._arm_angle(self.time_s)] * len(ARM_JOINTS)
        chains = self._chains
        for name in GRIPPER_JOINTS:
            chain = chains.get(name)
            values.append(chain.angle if chain is not None else math.nan)
        return values

    def true_angle(self, joint: str) -> float:
        """Return the true angle (rad) of one simulated gripper joint now."""
        return self._chains[joint].angle

    def arm_angle(self, t: float | None = None) -> float:
        """Return the common angle (rad) of the shoulder, elbow and wrist at ``t`` (now)."""
        return self._arm_angle(self.time_s if t is None else t)

    def measure(self) -> dict[str, float]:
        """Return the PhaseSpace-like measurement of all seven joints (rad): delayed, noisy."""
        return dict(zip(ALL_MEASURED, self._measured, strict=True))

    def measure_joint(self, joint: str) -> float:
        """Return the measurement of one joint (rad); the fast path of :meth:`measure`."""
        return self._measured[_INDEX[joint]]

    def servo_state(self) -> dict[str, tuple[float, float, float]]:
        """Return ``{joint: (position_rad, velocity_rad_s, effort)}`` of the simulated servos.

        Position and velocity are joint-equivalent; effort is the load as a fraction of the
        maximum: the torsion spring's pull through the tendon, clipped to [-1, 1].
        """
        p = self.params
        state = {}
        for name, chain in self._chains.items():
            load = p.spring.load_per_rad * (chain.angle - p.spring.rest_rad)
            state[name] = (chain.servo, chain.servo_velocity, min(1.0, max(-1.0, load)))
        return state

    # ----------------------------------------------------------------------------- step
    def _discrete(self, dt: float) -> tuple[float, ...]:
        cached = self._discrete_cache.get(dt)
        if cached is None:
            cached = self._discrete_cache[dt] = sample_constants(self.params, dt)
        return cached

    def step(self, commands: Mapping[str, float], dt: float) -> None:
        """Advance by ``dt`` seconds with ``commands`` (rad, per joint) held over the sample.

        A joint missing from ``commands`` (or commanded NaN) keeps its last servo goal.
        """
        if not dt > 0.0:
            raise ValueError(f'dt must be > 0, got {dt!r}')
        p = self.params
        f00, f01, f10, f11, servo_decay, jitter_decay = self._discrete(dt)
        t_next = self.time_s + dt
        s = self.bend_fraction(t_next)
        a, b = p.straight.cstm, p.bent.cstm
        alpha1 = a.alpha1 + s * (b.alpha1 - a.alpha1)
        alpha2 = a.alpha2 + s * (b.alpha2 - a.alpha2)
        big_a = a.A + s * (b.A - a.A)
        nu = a.nu + s * (b.nu - a.nu)
        delta = a.delta + s * (b.delta - a.delta)
        play = p.straight.play_rad + s * (p.bent.play_rad - p.straight.play_rad)
        moving = p.moving
        speed = 0.0
        if self.arm == 'moving':
            peak = 0.5 * (moving.high_rad - moving.low_rad) * 2.0 * math.pi / moving.period_s
            speed = self._arm_speed(t_next) / peak if peak > 0.0 else 0.0
            play *= 1.0 - moving.play_reduction * speed
        released_mm = moving.path_length_mm_per_rad * (self._bend(t_next) - self._bend0)
        arm_mm = p.moment_arm_mm
        servo = p.servo
        rate_step = servo.rate_limit_rad_s * dt
        n = len(ALL_MEASURED)
        noise = self._draw_noise(n)
        spring = p.spring
        spring_exponent = spring.play_exponent
        spring_span = spring.nominal_rad - spring.rest_rad
        jitter_gain = moving.jitter_rad * speed * math.sqrt(1.0 - jitter_decay * jitter_decay)
        for index, (name, chain) in enumerate(self._chains.items()):
            goal = commands.get(name, math.nan)
            if goal != goal:  # missing or NaN: keep the last goal
                goal = chain.goal
            goal = servo.min_rad if goal < servo.min_rad else (
                servo.max_rad if goal > servo.max_rad else goal)
            chain.goal = goal
            # servo: first-order response with a rate limit
            move = (goal - chain.servo) * (1.0 - servo_decay)
            if move > rate_step:
                move = rate_step
            elif move < -rate_step:
                move = -rate_step
            chain.servo += move
            chain.servo_velocity = move / dt
            # winch -> CSTM (Eqs. 1-3, exact along the monotone step)
            x_in = arm_mm * chain.servo
            dx = x_in - chain.x_in
            chain.zeta = zeta_update(chain.zeta, dx, big_a, nu, delta)
            chain.x_in = x_in
            x_out = transition(dx / dt, alpha1, alpha2) * x_in + chain.zeta - released_mm
            allowed = x_out / arm_mm + chain.zero_offset
            # output play: a dead band of total width `play` around the tendon's angle,
            # wider where the spring is weaker
            half = 0.5 * play * chain.play_scale
            if spring_exponent > 0.0:
                opening = max(chain.rest - spring.rest_rad, 0.05 * spring_span)
                half *= (spring_span / opening) ** spring_exponent
            if chain.rest < allowed - half:
                chain.rest = allowed - half
            elif chain.rest > allowed + half:
                chain.rest = allowed + half
            # sheath jitter while the arm moves (first-order filtered noise)
            chain.jitter = jitter_decay * chain.jitter + jitter_gain * self._jitter_noise[index]
            target = chain.rest + chain.jitter
            # link: exact second-order response to the held rest angle
            error = chain.angle - target
            velocity = chain.rate
            chain.angle = target + f00 * error + f01 * velocity
            chain.rate = f10 * error + f11 * velocity
        self.time_s = t_next
        self._steps += 1
        self._history.append(self._true_vector())
        del self._history[0]
        self._measured = _add(self._history[0], noise)


def sample_constants(params: PlantParameters, dt: float) -> tuple[float, ...]:
    """Return the per-sample constants of a period ``dt``.

    ``(f00, f01, f10, f11, servo_decay, jitter_decay)``: the link's exact transition matrix
    over ``dt``, the servo's first-order decay and the sheath jitter filter's decay.
    """
    link = params.link
    w, z = link.natural_frequency_rad_s, link.damping_ratio
    system = np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]])
    transition = _expm2(system * dt)
    servo_decay = math.exp(-dt / params.servo.time_constant_s)
    jitter_decay = math.exp(-2.0 * math.pi * params.moving.jitter_bandwidth_hz * dt)
    return (*transition.ravel().tolist(), servo_decay, jitter_decay)


ALL_MEASURED: tuple[str, ...] = ARM_JOINTS + GRIPPER_JOINTS
_INDEX = {name: i for i, name in enumerate(ALL_MEASURED)}


def _add(values: list[float], noise: list[float]) -> list[float]:
    return [v + n for v, n in zip(values, noise, strict=True)]
def _expm2(matrix: np.ndarray) -> np.ndarray:
    """Return the matrix exponential of a 2x2 matrix (scaling and squaring of a Taylor sum)."""
    norm = float(np.abs(matrix).sum())
    squarings = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    scaled = matrix / (2 ** squarings)
    result = np.eye(2)
    term = np.eye(2)
    for k in range(1, 20):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


# --------------------------------------------------------------------------------- loading
def _deg(params: Mapping[str, Any], key: str, where: str, default: float) -> float:
    return math.radians(require(params, key, float, where)) if key in params else default


def _float(params: Mapping[str, Any], key: str, where: str, default: float) -> float:
    return require(params, key, float, where) if key in params else default


def _section(params: Mapping[str, Any], key: str, where: str) -> Mapping[str, Any]:
    if key not in params:
        return {}
    value = params[key]
    if not isinstance(value, Mapping):
        raise ConfigError(f'key {where}.{key!r} must be a mapping')
    return value


def _friction_case(params: Mapping[str, Any], where: str) -> FrictionCase:
    reject_unknown(params, {'alpha1', 'alpha2', 'A', 'nu', 'delta', 'play_deg'}, where)
    try:
        cstm = BoucWenParameters(**{k: require(params, k, float, where)
                                    for k in ('alpha1', 'alpha2', 'A', 'nu', 'delta')})
        return FrictionCase(cstm, math.radians(require(params, 'play_deg', float, where)))
    except ValueError as error:
        if isinstance(error, ConfigError):
            raise
        raise ConfigError(f'{where}: {error}') from error


_PLANT_KEYS = frozenset({'seed', 'moment_arm_mm', 'servo', 'link', 'straight', 'bent',
                         'bent_arm_deg', 'moving', 'measurement', 'variation', 'spring'})


def plant_parameters_from_mapping(params: Mapping[str, Any], where: str = 'plant'
                                  ) -> PlantParameters:
    """Build :class:`PlantParameters` from the ``plant`` mapping of a parameter file.

    ``straight`` and ``bent`` are required; everything else has a default. Unknown keys and
    bad values raise :class:`~spot_gripper.config.ConfigError` naming the key path.
    """
    reject_unknown(params, _PLANT_KEYS, where)
    for key in ('straight', 'bent'):
        if key not in params:
            raise ConfigError(f'missing key {where}.{key!r}')
    try:
        servo_p = _section(params, 'servo', where)
        w = f'{where}.servo'
        reject_unknown(servo_p, {'time_constant_s', 'rate_limit_deg_s', 'min_deg', 'max_deg'}, w)
        d = ServoParameters()
        servo = ServoParameters(
            time_constant_s=_float(servo_p, 'time_constant_s', w, d.time_constant_s),
            rate_limit_rad_s=_deg(servo_p, 'rate_limit_deg_s', w, d.rate_limit_rad_s),
            min_rad=_deg(servo_p, 'min_deg', w, d.min_rad),
            max_rad=_deg(servo_p, 'max_deg', w, d.max_rad))
        link_p = _section(params, 'link', where)
        w = f'{where}.link'
        reject_unknown(link_p, {'natural_frequency_rad_s', 'damping_ratio'}, w)
        dl = LinkParameters()
        link = LinkParameters(
            natural_frequency_rad_s=_float(link_p, 'natural_frequency_rad_s', w,
                                           dl.natural_frequency_rad_s),
            damping_ratio=_float(link_p, 'damping_ratio', w, dl.damping_ratio))
        mov_p = _section(params, 'moving', where)
        w = f'{where}.moving'
        reject_unknown(mov_p, {'low_deg', 'high_deg', 'period_s', 'start_s',
                               'path_length_mm_per_rad', 'play_reduction', 'jitter_deg',
                               'jitter_bandwidth_hz'}, w)
        dm = MovingArmParameters()
        moving = MovingArmParameters(
            low_rad=_deg(mov_p, 'low_deg', w, dm.low_rad),
            high_rad=_deg(mov_p, 'high_deg', w, dm.high_rad),
            period_s=_float(mov_p, 'period_s', w, dm.period_s),
            start_s=_float(mov_p, 'start_s', w, dm.start_s),
            path_length_mm_per_rad=_float(mov_p, 'path_length_mm_per_rad', w,
                                          dm.path_length_mm_per_rad),
            play_reduction=_float(mov_p, 'play_reduction', w, dm.play_reduction),
            jitter_rad=_deg(mov_p, 'jitter_deg', w, dm.jitter_rad),
            jitter_bandwidth_hz=_float(mov_p, 'jitter_bandwidth_hz', w,
                                       dm.jitter_bandwidth_hz))
        meas_p = _section(params, 'measurement', where)
        w = f'{where}.measurement'
        reject_unknown(meas_p, {'noise_deg', 'latency_samples'}, w)
        dme = MeasurementParameters()
        measurement = MeasurementParameters(
            noise_rad=_deg(meas_p, 'noise_deg', w, dme.noise_rad),
            latency_samples=(require(meas_p, 'latency_samples', int, w)
                             if 'latency_samples' in meas_p else dme.latency_samples))
        var_p = _section(params, 'variation', where)
        w = f'{where}.variation'
        reject_unknown(var_p, {'play_fraction', 'zeta0_mm', 'zero_offset_deg'}, w)
        variation = TrialVariation(
            play_fraction=_float(var_p, 'play_fraction', w, 0.0),
            zeta0_mm=_float(var_p, 'zeta0_mm', w, 0.0),
            zero_offset_rad=_deg(var_p, 'zero_offset_deg', w, 0.0))
        spring_p = _section(params, 'spring', where)
        w = f'{where}.spring'
        reject_unknown(spring_p, {'rest_deg', 'load_per_rad', 'nominal_deg', 'play_exponent'},
                       w)
        ds = SpringParameters()
        spring = SpringParameters(
            rest_rad=_deg(spring_p, 'rest_deg', w, ds.rest_rad),
            load_per_rad=_float(spring_p, 'load_per_rad', w, ds.load_per_rad),
            nominal_rad=_deg(spring_p, 'nominal_deg', w, ds.nominal_rad),
            play_exponent=_float(spring_p, 'play_exponent', w, ds.play_exponent))
        return PlantParameters(
            straight=_friction_case(_section(params, 'straight', where), f'{where}.straight'),
            bent=_friction_case(_section(params, 'bent', where), f'{where}.bent'),
            moment_arm_mm=_float(params, 'moment_arm_mm', where, 10.0),
            servo=servo, link=link,
            bent_arm_rad=_deg(params, 'bent_arm_deg', where, math.radians(90.0)),
            moving=moving, measurement=measurement, variation=variation,
            spring=spring,
            seed=require(params, 'seed', int, where) if 'seed' in params else 0)
    except ConfigError:
        raise
    except ValueError as error:
        raise ConfigError(f'{where}: {error}') from error


def load_plant_parameters(path: str | os.PathLike | None = None,
                          node_name: str = 'mock_hardware') -> PlantParameters:
    """Load the plant from a parameter file (default ``config/plant.yaml``).

    The file holds ``<node_name>: ros__parameters: plant: {...}``.
    """
    source = path if path is not None else config_path('plant.yaml')
    section = node_parameters(load_yaml(source), node_name, str(source))
    if 'plant' not in section:
        raise ConfigError(f'{source}: missing key {node_name}.ros__parameters.plant')
    plant = section['plant']
    if not isinstance(plant, Mapping):
        raise ConfigError(f'{source}: key plant must be a mapping')
    return plant_parameters_from_mapping(plant)


def plant_text_with_cstm(path: str | os.PathLike, arm: str, cstm: BoucWenParameters,
                         header: str = '', node_name: str = 'mock_hardware') -> str:
    """Return the text of the plant file ``path`` with the CSTM of ``arm`` replaced.

    ``arm`` is ``'straight'`` or ``'bent'`` (the moving arm interpolates between them). The
    five Bouc-Wen values are replaced on their own lines, so every other key, the comments and
    the file's node key stay as they are; ``header`` (comment lines) goes first. The result is
    checked by loading it: :class:`ConfigError` if the file's layout does not allow the edit.
    """
    if arm not in ('straight', 'bent'):
        raise ConfigError(f"the CSTM is fitted for the straight or the bent arm, not {arm!r}")
    values = {key: float(value) for key, value in cstm.as_dict().items()}
    text = header + replace_values(Path(path).read_text(encoding='utf-8'), ('plant', arm),
                                   values, str(path))
    document = yaml.safe_load(text)
    section_params = node_parameters(document, node_name, str(path))
    check = plant_parameters_from_mapping(section_params.get('plant', {}))
    if getattr(check, arm).cstm != cstm:
        raise ConfigError(f'{path}: the {arm} CSTM could not be replaced in place')
    return text


def with_seed(params: PlantParameters, seed: int) -> PlantParameters:
    """Return ``params`` with another default seed."""
    return replace(params, seed=int(seed))
