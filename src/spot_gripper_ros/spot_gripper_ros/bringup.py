"""Bring-up: the suite as separate processes, as the launch files start it.

The node lists come from :mod:`spot_gripper_ros.suite_description` (standard library only),
which the launch files (``robot``, ``experiment`` and ``mock.launch.py``) use too; this module
adds the parameter-file directory of :mod:`spot_gripper.config` and, in :func:`main`, starts
the processes where ``ros2 launch`` is not installed and stops them all cleanly on Ctrl-C:

    bringup mock --controller l1 --arm bent --time-mode sim --real-time-factor 5
    bringup robot --controller pid [--activate true]
    bringup experiment --maneuver hold --output bags/pid_1

``robot`` configures the actuator bank (port opened, servos checked, torque off) and activates
it only with ``--activate true`` (or a later ``ros2 lifecycle set /actuator_bank activate``);
it runs no maneuver, so nothing moves until an experiment is started. ``experiment`` runs the
maneuver and records it (``ros2 bag record`` where rosbag2 is installed, the project's recorder
elsewhere), and ends when the maneuver does. Without a subcommand the options are those of
``mock`` (the suite on the simulated robot, with its maneuver).
"""

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
import os
from pathlib import Path
import signal
import sys
import tempfile
import threading

from spot_gripper.config import config_dir
from spot_gripper_ros import suite_description as suite
from spot_gripper_ros.lifecycle import LifecycleError, change_state
from spot_gripper_ros.processes import NodeProcess, ros_arguments

__all__ = ['Bringup', 'NodeSpec', 'add_arguments', 'bringup_nodes', 'main']

#: the processes that record a bring-up (the project's recorder, ``ros2 bag record``)
RECORDINGS = ('recorder', 'ros2_bag_record')


def _last_line(output: str) -> str:
    """Return the last line a process printed (its error, when it failed), or 'no output'."""
    lines = [line.strip() for line in output.splitlines() if line.strip()]
    return lines[-1] if lines else 'no output'


@dataclass
class NodeSpec(suite.NodeSpec):
    """One node of the suite: executable, parameter files and extra parameters."""

    def arguments(self) -> list[str]:
        """Return the ``--ros-args`` that start this node."""
        return ros_arguments(parameters=self.parameters, params_files=self.params_files)


def _specs(nodes: Sequence[suite.NodeSpec]) -> list[NodeSpec]:
    return [NodeSpec(n.executable, list(n.params_files), dict(n.parameters)) for n in nodes]


def bringup_nodes(controller: str = 'pid', arm: str = 'straight', maneuver: str = 'hold',
                  use_mock_hardware: bool = True, time_mode: str = 'real',
                  real_time_factor: float = 1.0, seed: int = 0,
                  duration_s: float | None = None, record: str = '',
                  mock_mode: str = 'topics', devices_link: str = '',
                  devices_udp_port: int = 0, activate: bool = False,
                  plant: str = '') -> list[NodeSpec]:
    """Return the nodes of the suite for one experiment case, maneuver included.

    :func:`spot_gripper_ros.suite_description.suite_nodes` with the workspace's parameter
    files: on the mock (``use_mock_hardware``) the simulated robot (its plant file ``plant``,
    else ``config/plant.yaml``), the loop and the maneuver (none with ``maneuver='none'``;
    recorded when ``record`` names a bag); on the robot the robot bring-up plus the maneuver,
    which runs only recorded (a ValueError without ``record``), with the actuator bank
    starting itself only when ``activate`` is true.
    """
    return _specs(suite.suite_nodes(
        config_dir(), controller, arm, maneuver, use_mock_hardware, time_mode,
        real_time_factor, seed, duration_s, record, mock_mode, devices_link, devices_udp_port,
        activate, plant=plant))


class Bringup:
    """The suite running as one process per node; stop() ends them in reverse order."""

    def __init__(self, nodes: list[NodeSpec], env: dict[str, str] | None = None,
                 log_dir: str | os.PathLike | None = None,
                 commands: Sequence[tuple[str, Sequence[str]]] = ()) -> None:
        self.log_dir = Path(log_dir or tempfile.mkdtemp(prefix='spot_gripper_bringup_'))
        self.processes = [NodeProcess(spec.executable, spec.arguments(), env=env,
                                      log_dir=self.log_dir) for spec in nodes]
        # other programs of the bring-up (``ros2 bag record``): (name, command line)
        self.processes += [NodeProcess(name, env=env, log_dir=self.log_dir, command=command)
                           for name, command in commands]

    def start(self) -> 'Bringup':
        """Start every node; return self.

        Raises ``RuntimeError`` naming a program that cannot be started (``ros2`` not
        installed), after stopping those already started.
        """
        for process in self.processes:
            try:
                process.start()
            except OSError as error:
                self.stop()
                raise RuntimeError(f'cannot start {process.name} ({process.command[0]}): '
                                   f'{error.strerror}') from None
        return self

    def exited(self) -> list[NodeProcess]:
        """Return the nodes that have exited."""
        return [p for p in self.processes if p.returncode is not None]

    def maneuver_done(self) -> bool:
        """Return True once the maneuver has completed (exited with 0).

        Raises ``RuntimeError`` naming any other exit in one line: a recording that ended
        first (the trial is not recorded), a maneuver that failed (it refused a second source
        of the reference), a node that died; with the last line the process printed and its
        log.
        """
        done = False
        for process in self.exited():
            if process.name == 'maneuver' and process.returncode == 0:
                done = True
                continue
            if process.name in RECORDINGS:
                what = (f'the recording ({process.name}) exited with {process.returncode} '
                        'before the maneuver was done: the trial is not recorded')
            else:
                what = f'{process.name} exited with {process.returncode}'
            raise RuntimeError(f'{what} ({_last_line(process.output())}; log '
                               f'{process.log_path})')
        return done

    def stop(self, timeout: float = 10.0) -> dict[str, int | None]:
        """Stop every node (SIGINT first, hardware owners last); return their exit statuses."""
        statuses = {}
        for process in reversed(self.processes):
            statuses[process.name] = process.stop(timeout)
        return statuses

    def __enter__(self) -> 'Bringup':
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.stop()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the whole suite's choices (mock.launch.py's arguments) to ``parser``.

    Also ``--use-mock-hardware``: ``false`` puts the suite on the robot, where the maneuver
    runs only with ``--record``.
    """
    help_text = {a.name: a.description for a in suite.MOCK_ARGUMENTS}
    parser.add_argument('--controller', choices=suite.CONTROLLERS, default='pid',
                        help=help_text['controller'])
    parser.add_argument('--arm', choices=suite.ARMS, default='straight', help=help_text['arm'])
    parser.add_argument('--maneuver', choices=suite.MOCK_MANEUVERS, default='hold',
                        help=help_text['maneuver'])
    parser.add_argument('--use-mock-hardware', choices=suite.BOOLEANS, default='true',
                        help='true: the simulated robot; false: the robot (bridge and '
                        'actuator bank), where the maneuver runs only with --record')
    parser.add_argument('--time-mode', choices=suite.TIME_MODES, default='real',
                        help=help_text['time_mode'])
    parser.add_argument('--real-time-factor', type=float, default=1.0,
                        help=help_text['real_time_factor'])
    parser.add_argument('--seed', type=int, default=0, help=help_text['seed'])
    parser.add_argument('--duration', type=float, default=None, help=help_text['duration'])
    parser.add_argument('--record', default='', help=help_text['record'])
    parser.add_argument('--mock-mode', choices=suite.MOCK_MODES, default='topics',
                        help=help_text['mock_mode'])
    parser.add_argument('--plant', default='', metavar='FILE', help=help_text['plant'])


def _add_launch_arguments(parser: argparse.ArgumentParser,
                          arguments: Sequence[suite.Argument]) -> None:
    for argument in arguments:
        parser.add_argument('--' + argument.name.replace('_', '-'), default=argument.default,
                            choices=argument.choices, help=argument.description,
                            dest=argument.name)


def _robot(args: argparse.Namespace) -> tuple[list[NodeSpec], list]:
    directory = Path(args.config_dir) if args.config_dir else config_dir()
    return _specs(suite.robot_nodes(directory, args.controller, args.servo_port,
                                    args.phasespace_port)), []


def _experiment(args: argparse.Namespace) -> tuple[list[NodeSpec], list]:
    if not args.output:
        raise ValueError('give --output, the bag directory to create')
    if Path(args.output).exists():
        raise ValueError(f'{args.output} exists; choose another --output')
    directory = Path(args.config_dir) if args.config_dir else config_dir()
    sim_time = suite.parse_bool('use_sim_time', args.use_sim_time)
    duration = suite.parse_float('duration', args.duration) if args.duration else None
    nodes = [suite.maneuver_node(directory, args.maneuver, duration, sim_time)]
    rosbag2 = args.recorder == 'rosbag2' or (args.recorder == 'auto'
                                             and suite.rosbag2_installed())
    if rosbag2:
        return _specs(nodes), [('ros2_bag_record', suite.ros2_bag_record(
            args.output, args.case, sim_time))]
    nodes.append(suite.recorder_node(directory, args.output, args.case, sim_time))
    return _specs(nodes), []


def _mock(args: argparse.Namespace) -> tuple[list[NodeSpec], list]:
    nodes = bringup_nodes(args.controller, args.arm, args.maneuver,
                          args.use_mock_hardware == 'true', args.time_mode,
                          args.real_time_factor, args.seed, args.duration, args.record,
                          args.mock_mode, plant=args.plant)
    return nodes, []


def build_parser() -> argparse.ArgumentParser:
    """Return the launcher's command line: the subcommands and their options."""
    parser = argparse.ArgumentParser(
        prog='bringup', description=__doc__.split('\n\n')[0].replace('\n', ' '),
        epilog='Without a subcommand: mock. `bringup SUBCOMMAND --help` lists its options.')
    commands = parser.add_subparsers(dest='launch', metavar='{robot,experiment,mock}')
    robot = commands.add_parser(
        'robot', help='robot.launch.py: bridge, estimator, controller, actuator bank '
        '(configured; activated only with --activate true); no maneuver')
    _add_launch_arguments(robot, suite.ROBOT_ARGUMENTS)
    experiment = commands.add_parser(
        'experiment', help='experiment.launch.py: the maneuver, recorded; ends with it')
    _add_launch_arguments(experiment, suite.EXPERIMENT_ARGUMENTS)
    mock = commands.add_parser('mock', help='mock.launch.py: the suite on the simulated robot')
    add_arguments(mock)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Start a bring-up as separate processes; Ctrl-C (or SIGTERM) stops them all."""
    argv = _strip_ros_args(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in ('robot', 'experiment', 'mock', '-h', '--help'):
        argv = ['mock', *argv]
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        nodes, commands = {'robot': _robot, 'experiment': _experiment,
                           'mock': _mock}[args.launch](args)
    except ValueError as error:
        parser.error(str(error))
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    try:
        bringup = Bringup(nodes, commands=commands).start()
    except RuntimeError as error:
        print(f'bringup: {error}', file=sys.stderr, flush=True)
        return 1
    print(f'bringup: {len(bringup.processes)} processes running, logs in {bringup.log_dir}; '
          'Ctrl-C stops', flush=True)
    status = 0
    if args.launch == 'robot':
        status = _start_actuator_bank(suite.parse_bool('activate', args.activate), stop)
    while status == 0 and not stop.wait(0.2):
        try:
            if bringup.maneuver_done():
                print('bringup: the maneuver is complete; stopping the others', flush=True)
                break
        except RuntimeError as error:
            print(f'bringup: {error}; stopping the others', file=sys.stderr, flush=True)
            status = 1
            break
    for name, code in bringup.stop().items():
        print(f'bringup: {name} exited with {code}', flush=True)
    return status


def _start_actuator_bank(activate: bool, stop: threading.Event, timeout_s: float = 30.0) -> int:
    """Configure the actuator bank, and activate it when asked; return 0 or 1 (failed)."""
    transitions = ['configure', 'activate'] if activate else ['configure']
    try:
        for transition in transitions:
            change_state('actuator_bank', transition, timeout_s, stop)
            print(f'bringup: actuator_bank {transition}d', flush=True)
    except LifecycleError as error:
        print(f'bringup: {error}', file=sys.stderr, flush=True)
        return 1
    if not activate:
        print('bringup: the actuator bank is inactive (torque off); activate it with '
              '`ros2 lifecycle set /actuator_bank activate`', flush=True)
    return 0


def _strip_ros_args(argv: list[str]) -> list[str]:
    return argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv


if __name__ == '__main__':
    sys.exit(main())
