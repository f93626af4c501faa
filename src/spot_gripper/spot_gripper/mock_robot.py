"""The simulated robot behind the ``mock_hardware`` node: plant, motion capture and servos.

:class:`MockRobot` wraps a :class:`~spot_gripper.plant.GripperPlant` and turns its measured
joint angles into a PhaseSpace marker frame through the forward kinematics
(:func:`~spot_gripper.kinematics.marker_frame`), with optional extra marker noise and
occlusion bursts (:class:`Occlusion`), so the real joint estimator has real work to do.
The plant's measurement already carries its latency and angle noise; ``marker_noise_m`` adds
position noise per LED on top. Time is an argument (``dt``); nothing here reads a clock.

:data:`MOCK_ROBOT_SPECS` are the ``mock_hardware`` node's parameters that describe the robot
(files, arm, seed, base pose, marker noise, occlusion, and how its servos really sit:
``truth.<joint>.*``); :func:`mock_robot_from_parameters` builds the robot from them.

The truth of the servos (:class:`ServoTruth`, devices mode): the actuator bank maps ticks to
joint-equivalent radians through its own file's transmission (zero, ratio with its sign), as
calibrated. A real gripper never matches its file exactly, so the emulated servos can sit
differently on the simulated plant: ``truth.<joint>.zero_offset_ticks`` (the true zero, in
ticks from the file's), ``truth.<joint>.direction`` (the true winding direction, +1 or -1) and
``truth.<joint>.ratio`` (the true servo rad per joint-equivalent rad, its size). Each default
is the bank file's (offset 0, direction and ratio 0 = as the file says), so by default the
file is the truth; with, e.g., a zero 114 ticks off, the markers and the servo disagree by 10
degrees as they do on the robot before calibration.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
import math
from typing import Any

import numpy as np

from spot_gripper.dynamixel.transmission import Transmission
from spot_gripper.geometry import Geometry, default_geometry, load_geometry
from spot_gripper.joints import GRIPPER_JOINTS
from spot_gripper.kinematics import marker_frame
from spot_gripper.plant import GripperPlant
from spot_gripper.plant_parameters import PlantParameters, load_plant_parameters
from spot_gripper.schema import ParamSpec, check_params
from spot_gripper.topics import ARMS


@dataclass(frozen=True)
class Occlusion:
    """Occlusion bursts: an LED disappears for ``burst_frames`` frames at a time.

    Attributes
    ----------
    probability
        Chance per frame and LED that a burst starts (0 disables occlusion).
    burst_frames
        Length of a burst in frames.
    markers
        The LED ids that can be occluded (empty: every LED).

    """

    probability: float = 0.0
    burst_frames: int = 5
    markers: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if not 0.0 <= self.probability <= 1.0:
            raise ValueError(f'occlusion probability must be in [0, 1], got {self.probability}')
        if self.burst_frames < 1:
            raise ValueError(f'occlusion burst_frames must be >= 1, got {self.burst_frames}')


@dataclass(frozen=True)
class ServoTruth:
    """How one emulated servo really sits on the simulated plant (devices mode).

    Attributes
    ----------
    zero_offset_ticks
        The servo's true ticks at joint-equivalent 0, relative to the bank file's ``zero``.
    direction
        The true winding direction: +1 or -1; 0 takes the sign of the bank file's ratio.
    ratio
        The true servo radians per joint-equivalent radian (> 0, its size); 0 takes the bank
        file's.

    """

    zero_offset_ticks: int = 0
    direction: int = 0
    ratio: float = 0.0

    def __post_init__(self) -> None:
        if self.direction not in (-1, 0, 1):
            raise ValueError(f'direction must be -1, 1 or 0 (the file\'s), got {self.direction}')
        if not (math.isfinite(self.ratio) and self.ratio >= 0.0):
            raise ValueError(f'ratio must be > 0, or 0 (the file\'s), got {self.ratio}')

    def transmission(self, calibrated: Transmission) -> Transmission:
        """Return the true transmission of a servo whose bank file says ``calibrated``."""
        sign = self.direction or (1 if calibrated.ratio > 0.0 else -1)
        size = self.ratio or abs(calibrated.ratio)
        return replace(calibrated, ratio=sign * size,
                       zero=calibrated.zero + self.zero_offset_ticks)


class MockRobot:
    """The simulated gripper and arm as the motion capture and the servo bank see them.

    Parameters
    ----------
    plant_params
        The plant (:func:`spot_gripper.plant_parameters.load_plant_parameters`).
    arm
        ``'straight'``, ``'bent'`` or ``'moving'``.
    seed
        Seeds the plant's noise and this robot's marker noise and occlusion.
    geometry
        Marker geometry; default :func:`spot_gripper.geometry.default_geometry`.
    base_pose
        ``(x0, y0, yaw)`` of the platform on the table (m, m, rad).
    marker_noise_m
        Standard deviation of extra LED position noise (m), per axis.
    occlusion
        Occlusion bursts.

    """

    def __init__(self, plant_params: PlantParameters, arm: str = 'straight', seed: int = 0,
                 geometry: Geometry | None = None,
                 base_pose: Sequence[float] = (1.2, 1.2, 0.0), marker_noise_m: float = 0.0,
                 occlusion: Occlusion = Occlusion()) -> None:
        if not marker_noise_m >= 0.0:
            raise ValueError(f'marker_noise_m must be >= 0, got {marker_noise_m}')
        self.plant = GripperPlant(plant_params, arm=arm, seed=seed)
        self.geometry = default_geometry() if geometry is None else geometry
        self.base_pose = tuple(float(v) for v in base_pose)
        self.marker_noise_m = float(marker_noise_m)
        self.occlusion = occlusion
        # A generator of its own, so marker noise does not change the plant's trial.
        self._rng = np.random.default_rng([int(seed), 1])
        self._hidden: dict[int, int] = {}
        self.frame_number = 0

    @property
    def time_s(self) -> float:
        """Simulated time (s)."""
        return self.plant.time_s

    def step(self, commands: Mapping[str, float], dt: float) -> None:
        """Hold ``commands`` (joint-equivalent rad per joint) for ``dt`` seconds."""
        self.plant.step(commands, dt)

    def marker_frame(self) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(frame number, ids, cond, xyz m)`` of the markers now; advance the count.

        Occluded LEDs have cond -1 and NaN positions, as PhaseSpace reports them.
        """
        hidden = self._occluded()
        ids, cond, xyz = marker_frame(self.plant.measure(), self.base_pose, self.geometry,
                                      untracked=hidden)
        if self.marker_noise_m > 0.0:
            xyz[:, :2] += self._rng.normal(0.0, self.marker_noise_m, (len(ids), 2))
        number = self.frame_number
        self.frame_number += 1
        return number, ids, cond, xyz

    def _occluded(self) -> set[int]:
        occlusion = self.occlusion
        if occlusion.probability <= 0.0:
            return set()
        candidates = occlusion.markers or self.geometry.marker_ids
        starts = self._rng.random(len(candidates)) < occlusion.probability
        for marker, start in zip(candidates, starts, strict=True):
            if start and marker not in self._hidden:
                self._hidden[int(marker)] = occlusion.burst_frames
        hidden = set(self._hidden)
        for marker in list(self._hidden):
            self._hidden[marker] -= 1
            if self._hidden[marker] <= 0:
                del self._hidden[marker]
        return hidden

    def servo_state(self) -> dict[str, tuple[float, float, float]]:
        """Return ``{joint: (position rad, velocity rad/s, load fraction)}`` of the servos."""
        return self.plant.servo_state()


#: The robot's parameters of the ``mock_hardware`` node (flat dotted names), all read-only.
MOCK_ROBOT_SPECS: dict[str, ParamSpec] = {
    'plant_file': ParamSpec(str, '', 'plant parameter file; empty = config/plant.yaml',
                            read_only=True),
    'geometry_file': ParamSpec(str, '', 'marker geometry file; empty = config/geometry.yaml',
                               read_only=True),
    'arm': ParamSpec(str, 'straight', 'arm configuration', choices=ARMS, read_only=True),
    'seed': ParamSpec(int, 0, 'seed of the plant noise, trial variation, marker noise and '
                      'occlusion', minimum=0, maximum=2**31 - 1, read_only=True),
    'marker_noise_mm': ParamSpec(float, 0.0, 'extra LED position noise (std per axis, mm)',
                                 minimum=0.0, maximum=10.0, read_only=True),
    'occlusion.probability': ParamSpec(float, 0.0, 'chance per frame and LED that an occlusion '
                                       'starts', minimum=0.0, maximum=1.0, read_only=True),
    'occlusion.burst_frames': ParamSpec(int, 5, 'frames an occlusion lasts', minimum=1,
                                        maximum=100000, read_only=True),
    'occlusion.markers': ParamSpec('ints', [-1], 'LED ids that can be occluded; [-1] = every '
                                   'LED', read_only=True),
    'base_pose.x': ParamSpec(float, 1.2, 'platform base point x on the table (m)',
                             read_only=True),
    'base_pose.y': ParamSpec(float, 1.2, 'platform base point y on the table (m)',
                             read_only=True),
    'base_pose.yaw_deg': ParamSpec(float, 0.0, 'platform yaw on the table (deg)',
                                   read_only=True),
    **{f'truth.{joint}.{key}': spec for joint in GRIPPER_JOINTS for key, spec in {
        'zero_offset_ticks': ParamSpec(int, 0, 'devices mode: the emulated servo\'s true zero, '
                                       'ticks from the actuator bank file\'s (within a turn)',
                                       minimum=-4095, maximum=4095, read_only=True),
        'direction': ParamSpec(int, 0, 'devices mode: the true winding direction, +1 or -1; '
                               '0 = the bank file\'s (its ratio\'s sign)', choices=(-1, 0, 1),
                               read_only=True),
        'ratio': ParamSpec(float, 0.0, 'devices mode: the true servo rad per joint-equivalent '
                           'rad (its size); 0 = the bank file\'s', minimum=0.0, maximum=10.0,
                           read_only=True),
    }.items()},
}


def mock_robot_from_parameters(params: Mapping[str, Any], where: str = '') -> MockRobot:
    """Build the :class:`MockRobot` of the ``mock_hardware`` node's robot parameters.

    ``params`` is flat (dotted names; the node's other keys are ignored), checked against
    :data:`MOCK_ROBOT_SPECS`. A negative LED id in ``occlusion.markers`` (the default
    ``[-1]``) stands for every LED.
    """
    return mock_robot_from_values(check_params(
        MOCK_ROBOT_SPECS, {k: v for k, v in params.items() if k in MOCK_ROBOT_SPECS}, where))


def servo_truths(p: Mapping[str, Any]) -> dict[str, ServoTruth]:
    """Return each gripper joint's :class:`ServoTruth` from values checked by the specs."""
    return {joint: ServoTruth(p[f'truth.{joint}.zero_offset_ticks'],
                              p[f'truth.{joint}.direction'], p[f'truth.{joint}.ratio'])
            for joint in GRIPPER_JOINTS}


def mock_robot_from_values(p: Mapping[str, Any]) -> MockRobot:
    """Build the :class:`MockRobot` of values checked by :data:`MOCK_ROBOT_SPECS`."""
    return MockRobot(
        load_plant_parameters(p['plant_file'] or None), arm=p['arm'], seed=p['seed'],
        geometry=load_geometry(p['geometry_file'] or None),
        base_pose=(p['base_pose.x'], p['base_pose.y'], math.radians(p['base_pose.yaw_deg'])),
        marker_noise_m=p['marker_noise_mm'] * 1e-3,
        occlusion=Occlusion(p['occlusion.probability'], p['occlusion.burst_frames'],
                            tuple(m for m in p['occlusion.markers'] if m >= 0)))
