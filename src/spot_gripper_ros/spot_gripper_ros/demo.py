"""The README's first command: the node suite on the mock hardware, once per controller.

For each controller the whole suite runs as separate processes (``mock_hardware`` in lockstep
time, ``joint_estimator``, ``joint_controller`` with ``config/controllers/<c>.yaml``,
``maneuver``) on its own DDS domain, tracking the paper's hold maneuver on the left proximal
joint with the straight arm; the four suites run side by side. The demo listens to
``joint_states`` and ``gripper/reference``, and when the maneuver ends prints the metrics table
of :mod:`spot_gripper.analysis.metrics` (the same metrics as ``spot-gripper simulate``).

Sped up: the hold maneuver is shortened to one reference cycle (72 s) of the transient phase
and 160 s in all, so that it finishes in a few minutes; ``--paper`` runs the paper's 500 s with
four cycles.

A second table compares the paper's gains with the tuned presets
(``config/controllers/tuned/``, written by ``spot-gripper tune``) on all three arm cases,
five trials each, in the offline batch simulation (:mod:`spot_gripper.presets`; seconds, no
ROS). Tuned gains are a starting point for the hardware, found on a model.

``--plant FILE`` runs the ROS suites on that plant file (an identified one: a rehearsal).

    python -m spot_gripper_ros.demo [--controllers none pid indirect l1] [--paper] [--plant F]
"""

import argparse
import json
import math
import os
import sys
import tempfile
import time
from typing import Any

import numpy as np
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription
from sensor_msgs.msg import JointState, PointCloud2

from spot_gripper.analysis.metrics import tracking_metrics
from spot_gripper.commands.summary import json_safe
from spot_gripper.controllers import CONTROLLER_TYPES
from spot_gripper.maneuvers import load_maneuver
from spot_gripper_ros.bringup import Bringup, bringup_nodes
from spot_gripper_ros.suite_description import (
    ARMS,
    JOINT_STATES_TOPIC,
    MANEUVERS,
    MARKERS_TOPIC,
    REFERENCE_TOPIC,
)
from spot_gripper_ros.testing import Probe

JOINT = 'left_proximal'
SHOWN = ('max_abs_error_deg', 'rms_error_deg', 'phase_lag_s', 'steady_state_error_deg',
         'overshoot_deg')


class Case:
    """One controller's run of the suite: its processes, its listener and its samples."""

    def __init__(self, controller: str, arm: str, maneuver: str, duration_s: float, seed: int,
                 domain_id: int, log_dir: str, transient_cycles: int | None = None,
                 plant: str = '') -> None:
        self.controller = controller
        self.maneuver = maneuver
        self.duration_s = duration_s
        self.transient_cycles = transient_cycles
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
        env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        nodes = bringup_nodes(controller, arm, maneuver, use_mock_hardware=True,
                              time_mode='lockstep', seed=seed, duration_s=duration_s,
                              plant=plant)
        if transient_cycles is not None:
            next(n for n in nodes if n.executable == 'maneuver').parameters[
                'transient_cycles'] = int(transient_cycles)
        # the mock starts stepping once this listener hears its markers too: no lost start
        nodes[0].parameters['lockstep.marker_subscribers'] = 2
        self.probe = Probe(f'demo_listener_{controller}', domain_id=domain_id)
        # Best effort matches every publisher; the queues hold a whole run and the samples are
        # kept as bytes (no work per message), so a listener that falls behind on a loaded
        # machine loses none. The markers only gate the start: dropped once the run is on.
        scored = QoSProfile(depth=10000, reliability=QoSReliabilityPolicy.BEST_EFFORT)
        self._markers: Subscription | None = self.probe.node.create_subscription(
            PointCloud2, MARKERS_TOPIC, lambda _data: None,
            QoSProfile(depth=1, reliability=QoSReliabilityPolicy.BEST_EFFORT), raw=True)
        self._states = self.probe.subscribe(JOINT_STATES_TOPIC, JointState, scored, raw=True)
        self._references = self.probe.subscribe(REFERENCE_TOPIC, JointState, scored,
                                                raw=True)
        self.bringup = Bringup(nodes, env=env, log_dir=os.path.join(log_dir, controller))
        self.started = time.monotonic()
        self.wall_s = math.nan
        self.bringup.start()

    def progress(self) -> str:
        """Return how far the run is, for the progress line."""
        if not math.isnan(self.wall_s):
            return f'{self.controller} done'
        t = deserialize_message(self._states[-1], JointState).header.stamp.sec \
            if self._states else 0
        return f'{self.controller} {min(t, self.duration_s):3.0f} s'

    def poll(self) -> bool:
        """Return True once the maneuver has ended; raise RuntimeError if a node died."""
        if not math.isnan(self.wall_s):
            return True
        if self._markers is not None and self._states:  # stepping: no longer needed
            self.probe.node.destroy_subscription(self._markers)
            self._markers = None
        try:
            done = self.bringup.maneuver_done()
        except RuntimeError as error:
            raise RuntimeError(f'{self.controller}: {error}') from None
        if done:
            self.wall_s = time.monotonic() - self.started
            self.bringup.stop()  # free the cores for the suites still running
        return done

    def stop(self) -> None:
        """Stop the processes and the listener."""
        self.bringup.stop()
        self.probe.close()

    def result(self) -> dict:
        """Return the metrics of the run."""
        states = [deserialize_message(data, JointState) for data in list(self._states)]
        references = [deserialize_message(data, JointState) for data in list(self._references)]
        return score(states, references, self.maneuver,
                     self.duration_s, self.transient_cycles) | {
                         'controller': self.controller, 'wall_s': self.wall_s}


def run_cases(controllers: list[str], arm: str, maneuver: str, duration_s: float, seed: int,
              log_dir: str, progress: bool = True,
              transient_cycles: int | None = None, plant: str = '') -> list[dict]:
    """Run the suite for every controller at once, each on its own DDS domain.

    ``plant``: the simulated robot's plant file (default ``config/plant.yaml``).
    """
    base = int(os.environ.get('ROS_DOMAIN_ID', '42'))
    cases = []
    try:
        for index, controller in enumerate(controllers):
            cases.append(Case(controller, arm, maneuver, duration_s, seed,
                              (base + 1 + index) % 233, log_dir, transient_cycles, plant))
        deadline = time.monotonic() + 120.0 + 4.0 * duration_s * len(cases)
        # a terminal gets one line redrawn in place, a log a line every 20 s
        interactive = sys.stdout.isatty()
        last_line = -math.inf
        while not all(case.poll() for case in cases):
            if time.monotonic() > deadline:
                raise RuntimeError(f'the maneuvers did not finish in time; logs in {log_dir}')
            line = '  ' + '   '.join(c.progress() for c in cases) + f'  (of {duration_s:.0f} s)'
            if progress and interactive:
                print(f'\r{line}  ', end='', flush=True)
            elif progress and time.monotonic() - last_line > 20.0:
                print(line, flush=True)
                last_line = time.monotonic()
            time.sleep(0.5)
        if progress and interactive:
            print()
        return [case.result() for case in cases]
    finally:
        for case in cases:
            case.stop()


def score(states: list[JointState], references: list[JointState], maneuver: str,
          duration_s: float, transient_cycles: int | None = None) -> dict:
    """Score the left proximal joint: measurement against the reference of the same stamp."""
    reference_at = {}
    for msg in references:
        if JOINT in msg.name:
            reference_at[_ns(msg)] = msg.position[list(msg.name).index(JOINT)]
    t, r, y = [], [], []
    for msg in states:
        if JOINT not in msg.name or _ns(msg) not in reference_at:
            continue
        t.append(_ns(msg) * 1e-9)
        r.append(reference_at[_ns(msg)])
        y.append(msg.position[list(msg.name).index(JOINT)])
    overrides: dict[str, Any] = {} if transient_cycles is None else {
        'transient_cycles': transient_cycles}
    plan = load_maneuver(kind=maneuver, duration_s=duration_s, **overrides)
    if len(t) < 10:
        raise RuntimeError(f'only {len(t)} scored samples: the suite did not run')
    metrics = tracking_metrics(np.array(t), np.array(r), np.array(y), start_s=plan.start_s,
                               transient=plan.transient_window(), steady=plan.steady_window())
    return {'metrics': metrics, 'samples': len(t), 'nan_samples': int(np.isnan(y).sum())}


def _ns(msg: JointState) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _cell(value: float) -> str:
    return '-' if value is None or not math.isfinite(value) else f'{value:.2f}'


def main(argv: list[str] | None = None) -> int:
    """Run the demo; return the exit status."""
    parser = argparse.ArgumentParser(prog='demo', description=__doc__.splitlines()[0])
    parser.add_argument('--controllers', nargs='+', choices=CONTROLLER_TYPES,
                        default=list(CONTROLLER_TYPES))
    parser.add_argument('--arm', choices=ARMS, default='straight')
    parser.add_argument('--maneuver', choices=MANEUVERS, default='hold')
    parser.add_argument('--duration', type=float, default=160.0,
                        help='simulated seconds of the maneuver (default 160)')
    parser.add_argument('--transient-cycles', type=int, default=1,
                        help='hold maneuver: reference cycles before the steady state '
                             '(default 1)')
    parser.add_argument('--paper', action='store_true',
                        help="the paper's full maneuver: 500 s, 4 cycles (takes longer)")
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--plant', default='', metavar='FILE',
                        help='plant file of the simulated robot in the ROS run, e.g. one '
                             '`spot-gripper identify --plant-out` wrote (default '
                             'config/plant.yaml; the offline table stays on config/plant.yaml)')
    parser.add_argument('--logs', default=None, help='directory for the node logs')
    parser.add_argument('--offline-trials', type=int, default=5, metavar='N',
                        help="trials per case of the offline table, paper's gains vs the "
                             'tuned presets (default 5; 0 skips it)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    args = parser.parse_args(argv)
    if args.paper:
        args.duration, args.transient_cycles = 500.0, None
    if not args.duration > 30.0:
        parser.error('--duration must be > 30 s (the controller switches on at 20 s)')
    log_dir = args.logs or tempfile.mkdtemp(prefix='spot_gripper_demo_')
    if not args.json:
        cycles = 'the paper\'s cycles' if args.transient_cycles is None else (
            f'{args.transient_cycles} transient cycle(s)')
        print(f'spot_gripper demo: {args.maneuver} maneuver ({cycles}), {args.arm} arm, {JOINT}, '
              f'{args.duration:.0f} s simulated, lockstep on the mock hardware, '
              f'{len(args.controllers)} suites side by side; logs in {log_dir}', flush=True)
    started = time.monotonic()
    try:
        results = run_cases(args.controllers, args.arm, args.maneuver, args.duration,
                            args.seed, log_dir, progress=not args.json,
                            transient_cycles=args.transient_cycles, plant=args.plant)
    except (RuntimeError, ValueError) as error:
        print(f'demo: {error}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('\ndemo: interrupted; every node was stopped', file=sys.stderr)
        return 130
    wall_s = time.monotonic() - started
    offline = []
    if args.offline_trials > 0:
        from spot_gripper.presets import compare, comparison_rows
        offline = comparison_rows(compare(seeds=range(args.seed, args.seed + args.offline_trials),
                                          duration_s=args.duration))
    if args.json:
        print(json.dumps({'arm': args.arm, 'maneuver': args.maneuver, 'joint': JOINT,
                          'duration_s': args.duration, 'seed': args.seed,
                          'results': [{**r, 'metrics': {k: (v if math.isfinite(v) else None)
                                                        for k, v in r['metrics'].items()}}
                                      for r in results],
                          'offline_paper_vs_tuned': json_safe(offline)}, indent=2))
        return 0
    header = f'{"controller":10s}' + ''.join(f'{name:>24s}' for name in SHOWN)
    print(f'\n{header}')
    for r in results:
        print(f'{r["controller"]:10s}' + ''.join(f'{_cell(r["metrics"][n]):>24s}'
                                                 for n in SHOWN))
    print(f'\n{len(results)} suites, {args.duration:.0f} s simulated each, in {wall_s:.0f} s '
          'wall time')
    print('samples scored (a measurement and the reference of its stamp, both heard): '
          + ', '.join(f'{r["controller"]} {r["samples"]}' for r in results))
    if offline:
        print_offline(offline, args.offline_trials, args.duration)
    return 0


def print_offline(rows: list[dict], trials: int, duration_s: float) -> None:
    """Print the paper's gains beside the tuned presets (offline batch, three arm cases)."""
    print(f'\npaper gains vs tuned presets (config/controllers/tuned/), offline batch, {trials} '
          f'trials per case, {duration_s:.0f} s; straight and bent arms hold, moving arm sine.'
          '\nmax |error| (deg) and phase lag (s) of the trials\' mean trajectory (the paper\'s '
          'reading), ± the per-trial spread; the paper\'s published figure last.')
    print(f'{"law":9s}{"arm":9s}{"paper max":>16s}{"tuned max":>16s}{"paper lag":>11s}'
          f'{"tuned lag":>11s}  published')
    for row in rows:
        paper, tuned = row['paper'], row['tuned']
        print(f'{row["law"]:9s}{row["arm"]:9s}'
              f'{_spread(paper):>16s}{_spread(tuned):>16s}'
              f'{_cell(paper["phase_lag_s"]):>11s}{_cell(tuned["phase_lag_s"]):>11s}'
              f'  {row["published_note"] or "-"}')
    print('tuned gains are a starting point for the hardware, found on a model '
          '(spot-gripper tune; each file records how it was found)')


def _spread(figures: dict) -> str:
    return (f'{_cell(figures["max_abs_error_deg"])} ± '
            f'{_cell(figures["max_abs_error_deg_trial_std"])}')



if __name__ == '__main__':
    sys.exit(main())
