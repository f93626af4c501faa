"""The ``experiment`` executable: one case (controller, arm, maneuver) x N trials, as bags.

Each trial runs the suite (:func:`spot_gripper_ros.bringup.bringup_nodes`) with a ``recorder``
writing the experiment topics to ``<out>/<case>_trial<k>/`` (a rosbag2 bag labelled with the
case) and saves the trial's parameters beside it (``<case>_trial<k>.yaml``: the case, the
seed and every parameter file the nodes were started with, copied as they were). On the mock
(the default) the trial runs in lockstep time with seed ``seed + k``; on the robot
(``--robot``) it runs in real time against the bridge and the actuator bank, which it starts,
activates for the trial and leaves with torque off after it. A progress line shows the
simulated time done (mock) or the real time done of the maneuver's total, and the wall time.
When the trials are done, ``spot-gripper analyze`` scores them and draws the paper's figure for
the case (without latency figures on the mock: in lockstep a message's receipt and its stamp
are the same simulated instant). ``--plant FILE`` runs the simulated robot on that plant file
(an identified one: a rehearsal of the robot's trials). When a trial's recording ends before
its maneuver (the recorder cannot open or keep writing its bag), the trial is stopped there,
every node with it, and ``experiment`` exits 1 naming the recording: a trial that is not
recorded is not run to its end. Ctrl-C stops the trial's nodes cleanly (exit 130). A trial
that failed or was interrupted keeps what it recorded, renamed so it cannot pass for a trial:
``<case>_trial<k>.failed/`` and ``<case>_trial<k>.failed.yaml`` (``analyze`` skips it in a
folder of bags, saying so).

    ros2 run spot_gripper_ros experiment --controller l1 --arm bent --trials 5 --out bags/
"""

import argparse
from pathlib import Path
import signal
import sys
import tempfile
import threading
import time

from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from rosgraph_msgs.msg import Clock
import yaml

from spot_gripper import cli
from spot_gripper.config import config_path, load_yaml, node_parameters
from spot_gripper_ros.bringup import Bringup, bringup_nodes
from spot_gripper_ros.messages import to_seconds
from spot_gripper_ros.suite_description import ARMS, CLOCK_TOPIC, CONTROLLERS, MANEUVERS
from spot_gripper_ros.testing import Probe


class TrialInterruptedError(Exception):
    """Ctrl-C or SIGTERM stopped the trial (every node was stopped, the bag closed)."""


def run_trial(controller: str, arm: str, maneuver: str, bag: Path, seed: int, robot: bool,
              duration_s: float | None, timeout_s: float, plant: str = '',
              stop: threading.Event | None = None) -> float:
    """Run one trial into ``bag``; return its wall time.

    Raises RuntimeError on a failure (a node died; the recording ended before the maneuver,
    which is then stopped with the rest: a trial that is not recorded does not go on) and
    :class:`TrialInterruptedError` once ``stop`` is set; every process is stopped either way.
    """
    nodes = bringup_nodes(controller, arm, maneuver, use_mock_hardware=not robot,
                          time_mode='real' if robot else 'lockstep', seed=seed,
                          duration_s=duration_s, record=str(bag), activate=robot, plant=plant)
    total_s = duration_s if duration_s is not None else maneuver_duration_s()
    case = bag.name.rsplit('_trial', 1)[0]
    for node in nodes:
        if node.executable == 'recorder':
            node.parameters['case'] = case
    _save_parameters(bag.with_suffix('.yaml'), case, seed, nodes)
    started = time.monotonic()
    clock = None if robot else SimulatedClock()
    with tempfile.TemporaryDirectory(prefix='spot_gripper_trial_') as logs:
        bringup = Bringup(nodes, log_dir=logs).start()
        try:
            while not bringup.maneuver_done():
                wall_s = time.monotonic() - started
                if wall_s > timeout_s:
                    raise RuntimeError(f'the trial did not finish within {timeout_s:.0f} s')
                print('\r  ' + progress_line(bag.name, clock.seconds if clock else None,
                                              wall_s, total_s), end='', flush=True)
                if stop is not None and stop.wait(0.5):
                    raise TrialInterruptedError()
                if stop is None:
                    time.sleep(0.5)
        finally:
            statuses = bringup.stop()
            if clock is not None:
                clock.close()
    if statuses.get('recorder') not in (0, None):
        raise RuntimeError(f'the recorder exited with {statuses["recorder"]}')
    return time.monotonic() - started


def mark_failed(bag: Path) -> Path | None:
    """Rename a failed trial's bag and parameter file to ``<bag>.failed``; return the bag's.

    Nothing is deleted: a name already taken by an earlier failure gets a number
    (``.failed-2``, ...). Returns None when the trial left no bag.
    """
    parameters = bag.with_suffix('.yaml')
    for k in range(1, 1000):
        name = bag.name + ('.failed' if k == 1 else f'.failed-{k}')
        target = bag.with_name(name)
        if not target.exists() and not target.with_name(name + '.yaml').exists():
            break
    else:
        return None
    if parameters.exists():
        parameters.rename(target.with_name(target.name + '.yaml'))
    if not bag.exists():
        return None
    bag.rename(target)
    return target


def _save_parameters(path: Path, case: str, seed: int, nodes) -> None:
    document = {'case': case, 'seed': seed, 'nodes': {
        node.executable: {
            'parameters': node.parameters,
            'params_files': {str(f): load_yaml(f)
                             for f in node.params_files}}
        for node in nodes}}
    path.write_text(yaml.safe_dump(document, sort_keys=False))


def maneuver_duration_s() -> float:
    """Return the maneuver length of ``config/maneuver.yaml``, s."""
    path = config_path('maneuver.yaml')
    return float(node_parameters(load_yaml(path), 'maneuver', str(path))['duration_s'])


class SimulatedClock:
    """The latest ``/clock`` of the mock, heard in a private context."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._probe = Probe('experiment_progress')
        qos = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.BEST_EFFORT)
        self._probe.node.create_subscription(Clock, CLOCK_TOPIC, self._on_clock, qos)

    def _on_clock(self, msg: Clock) -> None:
        self.seconds = to_seconds(msg.clock)

    def close(self) -> None:
        """Stop listening."""
        self._probe.close()


def progress_line(label: str, simulated_s: float | None, wall_s: float, total_s: float) -> str:
    """Return how far a trial is: simulated (or, on the robot, real) time done of the total."""
    done_s = wall_s if simulated_s is None else simulated_s
    kind = 'real' if simulated_s is None else 'simulated'
    percent = 100.0 * min(done_s / total_s, 1.0) if total_s > 0 else 0.0
    line = f'{label}: {kind} {done_s:6.1f} of {total_s:.0f} s ({percent:3.0f} %)'
    return line if simulated_s is None else f'{line}, {wall_s:5.0f} s real'


def build_parser() -> argparse.ArgumentParser:
    """Return the command line of ``experiment``."""
    parser = argparse.ArgumentParser(prog='experiment', description=__doc__.splitlines()[0])
    parser.add_argument('--controller', choices=CONTROLLERS, default='pid',
                        help='joint control law: config/controllers/<law>.yaml')
    parser.add_argument('--arm', choices=ARMS, default='straight',
                        help='arm configuration of the simulated robot (mock only)')
    parser.add_argument('--maneuver', choices=MANEUVERS, default='hold',
                        help="the paper's Table 2 reference")
    parser.add_argument('--trials', type=int, default=5, help='number of trials (5)')
    parser.add_argument('--seed', type=int, default=0,
                        help='seed of the first mock trial; trial k uses seed + k - 1')
    parser.add_argument('--duration', type=float, default=None,
                        help="maneuver length, s (default the maneuver file's, 500)")
    parser.add_argument('--robot', action='store_true',
                        help='run on the robot (bridge + actuator bank) in real time; the '
                        'bank is activated (torque on) for each trial')
    parser.add_argument('--plant', default='', metavar='FILE',
                        help='plant file of the simulated robot, e.g. one `spot-gripper '
                        'identify --plant-out` wrote (mock only; default config/plant.yaml)')
    parser.add_argument('--out', default='bags', help='directory for the bags (bags/)')
    parser.add_argument('--timeout', type=float, default=3600.0,
                        help='wall seconds a trial may take (3600)')
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the trials, then analyse them; return the exit status."""
    parser = build_parser()
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if args.trials < 1:
        parser.error('--trials must be >= 1')
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    case = f'{args.controller}_{args.arm}_{args.maneuver}'
    if args.plant and args.robot:
        parser.error('--plant is the simulated robot\'s: not with --robot')
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):  # Ctrl-C: stop the trial's nodes cleanly
        signal.signal(signum, lambda *_: stop.set())
    bags = []
    for k in range(args.trials):
        bag = out / f'{case}_trial{k + 1}'
        if bag.exists():
            print(f'experiment: {bag} exists; choose another --out', file=sys.stderr)
            return 1
        print(f'trial {k + 1} of {args.trials}: {case}', flush=True)
        try:
            wall_s = run_trial(args.controller, args.arm, args.maneuver, bag, args.seed + k,
                               args.robot, args.duration, args.timeout, args.plant, stop)
        except (RuntimeError, ValueError) as error:
            kept = mark_failed(bag)
            print(f'\nexperiment: trial {k + 1} failed: {error}; every node was stopped'
                  + (f'; what it recorded is kept as {kept}' if kept else ''), file=sys.stderr)
            return 1
        except TrialInterruptedError:
            kept = mark_failed(bag)
            print('\nexperiment: interrupted; every node was stopped and the bag closed'
                  + (f', kept as {kept}' if kept else ''), file=sys.stderr)
            return 130
        print(f'\r  {bag.name}: recorded in {wall_s:.0f} s{" " * 10}', flush=True)
        bags.append(str(bag))
    # lockstep bags: a message's receipt and its stamp are the same simulated instant, so
    # the latency figures would mean nothing
    latency = [] if args.robot else ['--no-latency']
    return cli.main(['analyze', *bags, '--out', str(out / f'{case}_report'), *latency])


if __name__ == '__main__':
    sys.exit(main())
