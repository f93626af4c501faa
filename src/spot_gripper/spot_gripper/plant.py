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
5. **Measurement**: PhaseSpace-like: the angle ``measurement.latency_s`` seconds old (the
   state of the sample nearest that age, so the delay is the same at any sample period), plus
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
:mod:`spot_gripper.plant_parameters`. Radians and seconds inside.
"""

from collections.abc import Mapping
import math

import numpy as np

from spot_gripper.cstm import BoucWenParameters, transition, zeta_update
from spot_gripper.joints import ARM_JOINTS, GRIPPER_JOINTS, check_gripper_joint
from spot_gripper.plant_parameters import LinkParameters, PlantParameters
from spot_gripper.topics import ARMS as ARM_CONFIGURATIONS

_NOISE_BLOCK = 2048
#: Sample times closer than this are the same time (they accumulate rounding, ``t += dt``).
_TIME_TOLERANCE_S = 1e-9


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
    the measurement describes the state ``measurement.latency_s`` seconds ago (the sample
    nearest that age; before the start, the state at reset).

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
        # (time, true angles) of the samples the measurement may still show, oldest first
        self._history: list[tuple[float, list[float]]] = [(0.0, self._true_vector())]
        self._measured = _add(self._history[0][1], self._draw_noise(n))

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
        self._measured = _add(self._delayed(t_next), noise)

    def _delayed(self, now: float) -> list[float]:
        """Return the true angles of the sample nearest ``latency_s`` before ``now``.

        Halfway between two samples, the older one; before the start, the state at reset.
        """
        history = self._history
        history.append((now, self._true_vector()))
        target = now - self.params.measurement.latency_s
        while len(history) > 1 and history[1][0] <= target + _TIME_TOLERANCE_S:
            del history[0]  # targets only grow: an older sample is never the nearest again
        if len(history) > 1 and (history[1][0] - target
                                 < target - history[0][0] - _TIME_TOLERANCE_S):
            return history[1][1]
        return history[0][1]


def sample_constants(params: PlantParameters, dt: float) -> tuple[float, ...]:
    """Return the per-sample constants of a period ``dt``.

    ``(f00, f01, f10, f11, servo_decay, jitter_decay)``: the link's exact transition matrix
    over ``dt``, the servo's first-order decay and the sheath jitter filter's decay.
    """
    servo_decay = math.exp(-dt / params.servo.time_constant_s)
    jitter_decay = math.exp(-2.0 * math.pi * params.moving.jitter_bandwidth_hz * dt)
    return (*link_transition(params.link, dt), servo_decay, jitter_decay)


def link_transition(link: LinkParameters, dt: float) -> tuple[float, float, float, float]:
    """Return ``(f00, f01, f10, f11)``: the link's exact transition matrix over ``dt``.

    The state is (angle - rest angle, rate) of the second-order link with the rest angle held.
    """
    w, z = link.natural_frequency_rad_s, link.damping_ratio
    system = np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]])
    f00, f01, f10, f11 = _expm2(system * dt).ravel().tolist()
    return f00, f01, f10, f11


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


