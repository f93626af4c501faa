"""Bring-up: which nodes run, with which parameter files, for a controller/arm/maneuver choice.

:func:`bringup_nodes` is the single description of the suite; ``launch/gripper.launch.py``
turns it into ``launch_ros`` actions where ROS 2 launch is installed (the Pi), and
``ros2 run spot_gripper_ros bringup`` (this module's :func:`main`) starts the same processes
where it is not, and stops them all cleanly on Ctrl-C.

With ``use_mock_hardware`` the ``mock_hardware`` node stands in for the PhaseSpace bridge and
the actuator bank (topics mode); without it the real ``phasespace_bridge`` and
``actuator_bank`` run with their parameter files.
"""

import argparse
from dataclasses import dataclass, field
import os
from pathlib import Path
import signal
import sys
import tempfile
import threading
from typing import Any

from spot_gripper.config import config_path
from spot_gripper.controllers import CONTROLLER_TYPES
from spot_gripper_ros.processes import NodeProcess, ros_arguments

ARMS = ('straight', 'bent', 'moving')
MANEUVERS = ('hold', 'sine')
TIME_MODES = ('real', 'sim', 'lockstep')
MOCK_MODES = ('topics', 'devices')


@dataclass
class NodeSpec:
    """One node of the suite: executable, parameter files and extra parameters."""

    executable: str
    params_files: list[Path] = field(default_factory=list)
    parameters: dict[str, Any] = field(default_factory=dict)

    def arguments(self) -> list[str]:
        """Return the ``--ros-args`` that start this node."""
        return ros_arguments(parameters=self.parameters, params_files=self.params_files)


def bringup_nodes(controller: str = 'pid', arm: str = 'straight', maneuver: str = 'hold',
                  use_mock_hardware: bool = True, time_mode: str = 'real',
                  real_time_factor: float = 1.0, seed: int = 0,
                  duration_s: float | None = None, record: str = '',
                  mock_mode: str = 'topics', devices_link: str = '/tmp/spot_gripper_mx28',
                  devices_udp_port: int = 31535) -> list[NodeSpec]:
    """Return the nodes of the suite for one experiment case.

    Parameters
    ----------
    controller
        ``none``, ``pid``, ``indirect`` or ``l1``: selects ``config/controllers/<c>.yaml``.
    arm
        Arm configuration of the mock hardware (ignored on the robot).
    maneuver
        Table 2 reference: ``hold`` or ``sine``.
    use_mock_hardware
        The simulated robot instead of the PhaseSpace bridge and the actuator bank.
    time_mode
        Mock hardware clock: ``real``, ``sim`` (``/clock`` at ``real_time_factor``) or
        ``lockstep`` (as fast as the nodes answer; deterministic under ``seed``).
    real_time_factor
        Speed-up of simulated time in ``sim`` mode.
    seed
        Noise seed of the mock hardware.
    duration_s
        Maneuver length (default: the maneuver file's, the paper's 500 s).
    record
        When set, a ``recorder`` writes the experiment topics to this bag path.
    mock_mode
        ``topics``: the mock stands in for the bridge and the actuator bank. ``devices``: the
        mock drives an emulated MX-28 bus (at ``devices_link``) and PhaseSpace stream (to
        ``devices_udp_port``), and the real ``phasespace_bridge`` and ``actuator_bank`` run
        against them (real time only).
    devices_link, devices_udp_port
        Where the emulated devices are, in devices mode.

    """
    _check_choice('controller', controller, CONTROLLER_TYPES)
    _check_choice('arm', arm, ARMS)
    _check_choice('maneuver', maneuver, MANEUVERS)
    _check_choice('time_mode', time_mode, TIME_MODES)
    _check_choice('mock_mode', mock_mode, MOCK_MODES)
    devices = use_mock_hardware and mock_mode == 'devices'
    if devices and time_mode != 'real':
        raise ValueError('the devices mock runs in real time only (time_mode real)')
    sim_time = use_mock_hardware and time_mode != 'real'
    common = {'use_sim_time': True} if sim_time else {}
    maneuver_parameters = {**common, 'kind': maneuver}
    if duration_s is not None:
        maneuver_parameters['duration_s'] = float(duration_s)
    nodes = []
    if use_mock_hardware:
        mock = {'plant_file': str(config_path('plant.yaml')), 'arm': arm, 'time_mode': time_mode,
                'real_time_factor': float(real_time_factor), 'seed': int(seed)}
        if devices:
            mock.update({'mode': 'devices', 'devices.serial_link': str(devices_link),
                         'devices.udp_port': int(devices_udp_port)})
        nodes.append(NodeSpec('mock_hardware', [], mock))
    if not use_mock_hardware or devices:
        bridge, bank = {}, {'autostart': True}
        if devices:
            bridge = {'source': 'udp', 'udp.port': int(devices_udp_port),
                      'udp.bind_address': '127.0.0.1'}
            # a pseudo-terminal served by a Python thread answers slower than a servo: give the
            # SDK the longer timeouts of an FTDI adapter at the default latency timer, and do
            # not let a busy simulation host trip the servos' bus watchdog
            bank.update({'port': str(devices_link), 'latency_timer_ms': 16.0,
                         'bus_watchdog': 0.0})
        nodes.append(NodeSpec('phasespace_bridge', [config_path('phasespace_bridge.yaml')],
                              bridge))
        nodes.append(NodeSpec('actuator_bank', [config_path('actuator_bank.yaml')], bank))
    nodes += [
        NodeSpec('joint_estimator', [config_path('geometry.yaml'),
                                     config_path('joint_estimator.yaml')], dict(common)),
        NodeSpec('joint_controller', [config_path(f'controllers/{controller}.yaml')],
                 dict(common)),
        NodeSpec('maneuver', [config_path('maneuver.yaml')], maneuver_parameters),
    ]
    if record:
        nodes.append(NodeSpec('recorder', [], {**common, 'output': str(record)}))
    return nodes


def _check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f'{name} must be one of {choices}, got {value!r}')


class Bringup:
    """The suite running as one process per node; stop() ends them in reverse order."""

    def __init__(self, nodes: list[NodeSpec], env: dict[str, str] | None = None,
                 log_dir: str | os.PathLike | None = None) -> None:
        self.log_dir = Path(log_dir or tempfile.mkdtemp(prefix='spot_gripper_bringup_'))
        self.processes = [NodeProcess(spec.executable, spec.arguments(), env=env,
                                      log_dir=self.log_dir) for spec in nodes]

    def start(self) -> 'Bringup':
        """Start every node; return self."""
        for process in self.processes:
            process.start()
        return self

    def exited(self) -> list[NodeProcess]:
        """Return the nodes that have exited."""
        return [p for p in self.processes if p.returncode is not None]

    def maneuver_done(self) -> bool:
        """Return True once the maneuver has completed (exited with 0).

        Raises ``RuntimeError`` naming any other exit (a node died), with its last output.
        """
        done = False
        for process in self.exited():
            if process.name == 'maneuver' and process.returncode == 0:
                done = True
            else:
                raise RuntimeError(f'{process.name} exited with {process.returncode}; log '
                                   f'{process.log_path}:\n{process.output()[-2000:]}')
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
    """Add the bring-up choices (the launch file's arguments) to ``parser``."""
    parser.add_argument('--controller', choices=CONTROLLER_TYPES, default='pid')
    parser.add_argument('--arm', choices=ARMS, default='straight')
    parser.add_argument('--maneuver', choices=MANEUVERS, default='hold')
    parser.add_argument('--use-mock-hardware', choices=('true', 'false'), default='true')
    parser.add_argument('--time-mode', choices=TIME_MODES, default='real')
    parser.add_argument('--real-time-factor', type=float, default=1.0)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--duration', type=float, default=None, help='maneuver length, s')
    parser.add_argument('--record', default='', help='record the experiment to this bag')
    parser.add_argument('--mock-mode', choices=MOCK_MODES, default='topics',
                        help='devices: real bridge and actuator bank on emulated devices')


def main(argv: list[str] | None = None) -> int:
    """Start the suite as separate processes; Ctrl-C (or SIGTERM) stops them all."""
    parser = argparse.ArgumentParser(prog='bringup', description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args(_strip_ros_args(sys.argv[1:] if argv is None else argv))
    nodes = bringup_nodes(args.controller, args.arm, args.maneuver,
                          args.use_mock_hardware == 'true', args.time_mode,
                          args.real_time_factor, args.seed, args.duration, args.record,
                          args.mock_mode)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    bringup = Bringup(nodes).start()
    print(f'bringup: {len(nodes)} nodes running, logs in {bringup.log_dir}; Ctrl-C stops',
          flush=True)
    status = 0
    while not stop.wait(0.2):
        try:
            if bringup.maneuver_done():
                print('bringup: the maneuver is complete; stopping the others', flush=True)
                break
        except RuntimeError as error:
            print(f'bringup: {error}\nbringup: stopping the others', file=sys.stderr)
            status = 1
            break
    for name, code in bringup.stop().items():
        print(f'bringup: {name} exited with {code}', flush=True)
    return status


def _strip_ros_args(argv: list[str]) -> list[str]:
    return argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv


if __name__ == '__main__':
    sys.exit(main())
