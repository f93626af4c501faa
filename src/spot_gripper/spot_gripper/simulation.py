"""The offline closed loop: one joint's control loop on the simulated plant, no ROS.

The loop reproduces the paper's experiment (Sec. V.B.1) for one gripper joint (the
left-proximal joint by default) and drives :class:`spot_gripper.controllers.loop.JointLoop`
exactly as the ``joint_controller`` node does, one step per measurement. Each sample ``k`` of
period ``dt`` (``t_k = k dt``):

1. the plant's measurement ``y`` (one sample old, noisy) and the reference ``r(t_k)`` are
   read;
2. ``u = loop.step(r, y, dt, enabled=maneuver.controller_on(t_k), holding=servo,
   time_s=t_k)``: ``dt`` is ``None`` at the first sample, ``enabled`` is the maneuver's
   ON/OFF switch (the maneuver node's service call: OFF, the reference passed through,
   before ``start_s``; ON from it), and ``holding`` is the plant's servo position, the
   command the actuator holds, which starts the loop (the node reads it from
   ``actuator_bank/state``); every rule of the loop (reference clip, holds, switch-on,
   limits, rate limit, the supervisor and its fallback) is the loop's, see
   :mod:`spot_gripper.controllers.loop`;
3. the plant advances by ``dt`` with ``u`` held.

The supervisor's trips (which monitor, when) are the result's :attr:`SimulationResult.trips`.

Time is simulated (the loop never sleeps), so a 500 s run takes a fraction of a second.
"""

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
import math
import os
from typing import Any

import numpy as np

from spot_gripper.analysis.metrics import summarize, tracking_metrics
from spot_gripper.config import config_path
from spot_gripper.controllers import CONTROLLER_TYPES, read_joint_settings
from spot_gripper.controllers.loop import JointLoop
from spot_gripper.controllers.supervisor import Trip
from spot_gripper.maneuvers import Maneuver, load_maneuver
from spot_gripper.plant import ARM_CONFIGURATIONS, GripperPlant
from spot_gripper.plant_parameters import PlantParameters, load_plant_parameters


@dataclass
class SimulationResult:
    """One closed-loop run: the recorded signals (rad, s), the metrics (deg, s), the trips."""

    controller: str
    arm: str
    maneuver: str
    seed: int
    joint: str
    t: np.ndarray
    reference: np.ndarray
    measured: np.ndarray
    true_angle: np.ndarray
    command: np.ndarray
    arm_angle: np.ndarray
    metrics: dict[str, float] = field(default_factory=dict)
    start_s: float = 20.0
    transient: tuple[float, float] | None = None
    steady: tuple[float, float] | None = None
    settle_s: float = 10.0
    #: the supervisor's trips in this run (monitor, time, the law it stopped, the fallback)
    trips: list[Trip] = field(default_factory=list)

    def score(self, measured: np.ndarray | None = None) -> dict[str, float]:
        """Return the metrics of ``measured`` (default this run's) against this reference."""
        return tracking_metrics(self.t, self.reference,
                                self.measured if measured is None else measured,
                                start_s=self.start_s, settle_s=self.settle_s,
                                transient=self.transient, steady=self.steady)

    def summary(self) -> dict[str, Any]:
        """Return the run's description and metrics as a JSON-friendly dictionary."""
        return {'controller': self.controller, 'arm': self.arm, 'maneuver': self.maneuver,
                'seed': self.seed, 'joint': self.joint, 'duration_s': float(self.t[-1]),
                'metrics': dict(self.metrics),
                'supervisor_trips': [trip.summary() for trip in self.trips]}


def run_closed_loop(controller_kind: str, arm: str, maneuver: str | Maneuver,
                    params_file: str | os.PathLike | None = None, duration: float | None = None,
                    seed: int = 0, dt: float = 0.02, *,
                    plant: PlantParameters | str | os.PathLike | None = None,
                    joint: str = 'left_proximal', controller: Any = None,
                    settle_s: float = 10.0,
                    maneuver_file: str | os.PathLike | None = None) -> SimulationResult:
    """Run one controller on the simulated plant; return the signals and the metrics.

    Parameters
    ----------
    controller_kind
        ``'none'``, ``'pid'``, ``'indirect'`` or ``'l1'``.
    arm
        ``'straight'``, ``'bent'`` or ``'moving'``.
    maneuver
        ``'hold'`` or ``'sine'`` (from ``config/maneuver.yaml``), or a :class:`Maneuver`.
    params_file
        The controller parameter file (default ``config/controllers/<kind>.yaml``).
    duration
        Simulated seconds (default: the maneuver's, 500 s).
    seed
        Seed of the plant's noise and trial variation.
    dt
        Control period (s); 0.02 s is the paper's 50 Hz.
    plant
        Plant parameters, or a plant parameter file (default ``config/plant.yaml``).
    joint
        The gripper joint that follows the maneuver.
    controller
        A ready controller object to run instead of the law ``controller_kind`` of the file
        (the file still gives the pass-through used before ``start_s``).
    settle_s
        Seconds after the switch-on (and after the start of the steady phase) not scored.
    maneuver_file
        The maneuver parameter file a maneuver name is read from (default
        ``config/maneuver.yaml``; e.g. one with ``speed_meaning: ramp_rate``).

    """
    if arm not in ARM_CONFIGURATIONS:
        raise ValueError(f'arm must be one of {ARM_CONFIGURATIONS}, got {arm!r}')
    if controller_kind not in CONTROLLER_TYPES:
        raise ValueError(f'controller must be one of {CONTROLLER_TYPES}, got '
                         f'{controller_kind!r}')
    if not dt > 0.0:
        raise ValueError(f'dt must be > 0, got {dt!r}')
    if isinstance(maneuver, str):
        overrides = {} if duration is None else {'duration_s': float(duration)}
        maneuver_obj = load_maneuver(maneuver_file, kind=maneuver, **overrides)
    else:
        maneuver_obj = maneuver
    if duration is None:
        duration = maneuver_obj.duration_s
    if not isinstance(plant, PlantParameters):
        plant = load_plant_parameters(plant)
    path = params_file if params_file is not None else config_path(
        f'controllers/{controller_kind}.yaml')
    settings = read_joint_settings(path, joint, controller_kind)
    if dt > settings.limits['max_dt']:
        raise ValueError(f'dt {dt:g} s exceeds max_dt {settings.limits["max_dt"]:g} s: every '
                         'sample would hold')
    loop = JointLoop(joint, settings, law=controller)
    sim = GripperPlant(plant, arm=arm, seed=seed, joints=(joint,))

    steps = int(round(duration / dt)) + 1
    t = np.arange(steps) * dt
    reference = maneuver_obj.references(t)
    measured = np.empty(steps)
    true_angle = np.empty(steps)
    command = np.empty(steps)
    arm_angle = np.empty(steps)
    start = maneuver_obj.start_s
    controller_on = maneuver_obj.controller_on
    step_loop = loop.step
    measure = sim.measure_joint
    step = sim.step
    # the loop reads the position the actuator holds only to start (the first sample)
    start_position = sim.servo_state()[joint][0]
    holding: float | None = start_position
    commands: dict[str, float] = {joint: start_position}
    interval: float | None = None
    for k in range(steps):
        y = measure(joint)
        time_s = float(t[k])
        u = step_loop(float(reference[k]), y, interval, controller_on(time_s), holding,
                      time_s=time_s)
        if u is not None:
            commands[joint] = u
        interval, holding = dt, None
        measured[k] = y
        true_angle[k] = sim.true_angle(joint)
        command[k] = commands[joint]
        arm_angle[k] = sim.arm_angle()
        step(commands, dt)
    result = SimulationResult(controller=controller_kind, arm=arm, maneuver=maneuver_obj.kind,
                              seed=seed, joint=joint, t=t, reference=reference,
                              measured=measured, true_angle=true_angle, command=command,
                              arm_angle=arm_angle, start_s=start,
                              transient=maneuver_obj.transient_window(),
                              steady=maneuver_obj.steady_window(), settle_s=settle_s,
                              trips=list(loop.trips))
    result.metrics = result.score()
    return result


def trial_runs(controller_kind: str, arm: str, maneuver: str | Maneuver, trials: int = 5,
               seed: int = 0, **kwargs: Any) -> Iterator[SimulationResult]:
    """Yield ``trials`` closed loops with seeds ``seed, seed + 1, ...``, one at a time.

    ``kwargs`` go to :func:`run_closed_loop`; the plant file is read once. A caller that
    keeps only each run's summary (:class:`TrialsSummary`) holds one run at a time, however
    many trials it asks for.
    """
    if trials < 1:
        raise ValueError('trials must be >= 1')
    plant = kwargs.pop('plant', None)
    if not isinstance(plant, PlantParameters):
        plant = load_plant_parameters(plant)
    for i in range(trials):
        yield run_closed_loop(controller_kind, arm, maneuver, seed=seed + i, plant=plant,
                              **kwargs)


class TrialsSummary:
    """The summary of trials added one run at a time, without keeping the runs.

    ``per_trial``: each metric's mean and std over the trials; ``mean_trajectory``: the
    metrics of the trials' mean measured trajectory (the paper plots and discusses the mean of
    five trials). Kept: each run's metrics, the running sum of the measured trajectories and
    the first run (its time base, reference and windows score the mean).
    """

    def __init__(self) -> None:
        self.metrics: list[Mapping[str, float]] = []
        self._first: SimulationResult | None = None
        self._measured_sum: np.ndarray | None = None

    def add(self, run: SimulationResult) -> None:
        """Add one run (of the same maneuver and duration as the others)."""
        self.metrics.append(dict(run.metrics))
        if self._first is None or self._measured_sum is None:
            self._first = run
            self._measured_sum = np.array(run.measured, dtype=float)
        else:
            self._measured_sum += run.measured

    @classmethod
    def of(cls, runs: Iterable[SimulationResult]) -> dict[str, Any]:
        """Return the summary of ``runs``."""
        summary = cls()
        for run in runs:
            summary.add(run)
        return summary.summary()

    def summary(self) -> dict[str, Any]:
        """Return ``{'trials', 'per_trial', 'mean_trajectory'}``."""
        if self._first is None or self._measured_sum is None:
            raise ValueError('no trial was added')
        count = len(self.metrics)
        return {'trials': count, 'per_trial': summarize(self.metrics),
                'mean_trajectory': self._first.score(self._measured_sum / count)}


def run_trials(controller_kind: str, arm: str, maneuver: str | Maneuver, trials: int = 5,
               seed: int = 0, **kwargs: Any) -> tuple[list[SimulationResult], dict[str, Any]]:
    """Run ``trials`` closed loops (:func:`trial_runs`); return the runs and their summary.

    The summary is :class:`TrialsSummary`'s: ``per_trial`` and ``mean_trajectory``.
    """
    runs = list(trial_runs(controller_kind, arm, maneuver, trials, seed, **kwargs))
    return runs, TrialsSummary.of(runs)


def finite_or_none(metrics: Mapping[str, float]) -> dict[str, float | None]:
    """Return ``metrics`` with NaN replaced by None (for JSON)."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in metrics.items()}
