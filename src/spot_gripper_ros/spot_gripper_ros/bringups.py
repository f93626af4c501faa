"""The three bring-ups as node lists: which executables run, on which files and parameters.

Standard library, :mod:`spot_gripper.topics`, :mod:`spot_gripper.joints` and the suite's own
standard-library modules only: the launch files call these in the Pi's system Python, and the
project's launcher (:mod:`spot_gripper_ros.bringup`) and ``experiment`` start the same lists.

- **robot** (:func:`robot_nodes`): PhaseSpace bridge, joint estimator, joint controller and the
  actuator bank as a lifecycle node, configured at start (port opened, servos checked, torque
  off) and activated (torque on) only when asked, once. No maneuver runs: with no reference
  the controller's commands name no joint, so nothing moves until an experiment is started.
- **experiment** (:func:`maneuver_node`, :func:`recorder_node`): the maneuver and the
  recording of its topics; the recording ends when the maneuver does, and a recording that
  ends first fails the experiment (:func:`spot_gripper_ros.launch_events.recording_ended`).
- **mock** (:func:`mock_nodes`, :func:`suite_nodes`): the whole suite on the simulated robot
  (its plant file ``plant``), with its maneuver or none
  (:data:`spot_gripper_ros.launch_arguments.NO_MANEUVER`).
"""

from dataclasses import dataclass, field
import os
from pathlib import Path
import socket
import tempfile
from typing import Any

from spot_gripper.topics import ARMS, CONTROLLERS, MANEUVERS, TIME_MODES
from spot_gripper_ros.interface import ENCLAVE_ROOT, NODES
from spot_gripper_ros.launch_arguments import (
    MOCK_MANEUVERS,
    MOCK_MODES,
    NO_MANEUVER,
    check_choice,
    parse_port,
)


@dataclass
class NodeSpec:
    """One node of a bring-up: executable, parameter files and parameters over them."""

    executable: str
    params_files: list[Path] = field(default_factory=list)
    parameters: dict[str, Any] = field(default_factory=dict)

    def launch_parameters(self) -> list:
        """Return ``parameters=`` of a ``launch_ros`` node: the files, then the overrides."""
        return [str(path) for path in self.params_files] + (
            [dict(self.parameters)] if self.parameters else [])

    @property
    def enclave(self) -> str:
        """Return the node's SROS2 enclave (used only where ROS security is enabled)."""
        return f'{ENCLAVE_ROOT}/{self.executable}'

    @property
    def lifecycle(self) -> bool:
        """Return whether the node is a lifecycle node (the actuator bank)."""
        return NODES[self.executable].lifecycle if self.executable in NODES else False


def robot_nodes(config_dir: Path, controller: str = 'pid', servo_port: str = '',
                phasespace_port: str = '') -> list[NodeSpec]:
    """Return the robot bring-up: bridge, actuator bank (not self-starting), estimator, controller.

    The bank's ``autostart`` is false here whatever its file says: the bring-up configures it
    and activates it only when told (``activate:=true`` or ``ros2 lifecycle set``).
    ``servo_port`` and ``phasespace_port`` (text, as launch arguments are; empty: the files'
    values) override the bank's ``port`` and the bridge's ``udp.port``. Raises ValueError
    naming a bad choice or port.
    """
    check_choice('controller', controller, CONTROLLERS)
    config_dir = Path(config_dir)
    bridge: dict[str, Any] = {}
    if phasespace_port:
        bridge['udp.port'] = parse_port('phasespace_port', phasespace_port)
    bank: dict[str, Any] = {'autostart': False}
    if servo_port:
        bank['port'] = servo_port
    return [
        NodeSpec('phasespace_bridge', [config_dir / 'phasespace_bridge.yaml'], bridge),
        NodeSpec('actuator_bank', [config_dir / 'actuator_bank.yaml'], bank),
        *_loop_nodes(config_dir, controller, {}),
    ]


def devices_endpoints(link: str = '', udp_port: int = 0) -> tuple[str, int]:
    """Return the emulated bus's link path and the marker stream's UDP port of a devices run.

    Empty and 0 pick this run's own, so that two runs on one host never share them: a path in
    the temporary directory named by this process and a random suffix (the emulator refuses a
    path that exists), and a UDP port that is free on the loopback now.
    """
    if not link:
        link = os.path.join(tempfile.gettempdir(),
                            f'spot_gripper_mx28_{os.getpid()}_{os.urandom(3).hex()}')
    if not udp_port:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind(('127.0.0.1', 0))
            udp_port = probe.getsockname()[1]
    return str(link), int(udp_port)


def mock_nodes(config_dir: Path, controller: str = 'pid', arm: str = 'straight',
               time_mode: str = 'real', real_time_factor: float = 1.0, seed: int = 0,
               mock_mode: str = 'topics', devices_link: str = '', devices_udp_port: int = 0,
               plant: str = '') -> list[NodeSpec]:
    """Return the simulated robot and the loop on it (no maneuver: see :func:`suite_nodes`).

    ``topics``: the mock stands in for the bridge and the actuator bank. ``devices``: the
    mock drives an emulated MX-28 bus (at ``devices_link``) and PhaseSpace stream (to
    ``devices_udp_port``; both this run's own when not given, :func:`devices_endpoints`), and
    the real ``phasespace_bridge`` and ``actuator_bank`` run against them (real time only; the
    bank starts itself there: the servos are emulated). ``plant``: the simulated robot's plant
    file (empty: ``config_dir/plant.yaml``), e.g. an identified one, to rehearse on.
    """
    check_choice('controller', controller, CONTROLLERS)
    check_choice('arm', arm, ARMS)
    check_choice('time_mode', time_mode, TIME_MODES)
    check_choice('mock_mode', mock_mode, MOCK_MODES)
    config_dir = Path(config_dir)
    devices = mock_mode == 'devices'
    if devices and time_mode != 'real':
        raise ValueError('the devices mock runs in real time only (time_mode real)')
    plant_file = os.path.abspath(plant) if plant else str(config_dir / 'plant.yaml')
    if not os.path.isfile(plant_file):
        raise ValueError(f'plant: no plant file {plant_file}')
    mock = {'plant_file': plant_file, 'arm': arm, 'time_mode': time_mode,
            'real_time_factor': float(real_time_factor), 'seed': int(seed)}
    nodes = []
    if devices:
        devices_link, devices_udp_port = devices_endpoints(devices_link, devices_udp_port)
        mock.update({'mode': 'devices', 'devices.serial_link': str(devices_link),
                     'devices.udp_port': int(devices_udp_port)})
        nodes.append(NodeSpec('mock_hardware', [], mock))
        nodes.append(NodeSpec('phasespace_bridge', [config_dir / 'phasespace_bridge.yaml'], {
            'source': 'udp', 'udp.port': int(devices_udp_port),
            'udp.bind_address': '127.0.0.1'}))
        # a pseudo-terminal served by a Python thread answers slower than a servo: give the
        # SDK the longer timeouts of an FTDI adapter at the default latency timer (the servos'
        # bus watchdog stays on: a trip on a busy host is counted and costs no recovery)
        nodes.append(NodeSpec('actuator_bank', [config_dir / 'actuator_bank.yaml'], {
            'autostart': True, 'port': str(devices_link), 'latency_timer_ms': 16.0}))
    else:
        nodes.append(NodeSpec('mock_hardware', [], mock))
    common = {'use_sim_time': True} if time_mode != 'real' else {}
    return nodes + _loop_nodes(config_dir, controller, common)


def _loop_nodes(config_dir: Path, controller: str, common: dict[str, Any]) -> list[NodeSpec]:
    return [
        NodeSpec('joint_estimator', [config_dir / 'geometry.yaml',
                                     config_dir / 'joint_estimator.yaml'], dict(common)),
        NodeSpec('joint_controller', [config_dir / 'controllers' / f'{controller}.yaml'],
                 dict(common)),
    ]


def maneuver_node(config_dir: Path, maneuver: str = 'hold', duration_s: float | None = None,
                  use_sim_time: bool = False) -> NodeSpec:
    """Return the maneuver node of an experiment."""
    check_choice('maneuver', maneuver, MANEUVERS)
    parameters: dict[str, Any] = {'use_sim_time': True} if use_sim_time else {}
    parameters['kind'] = maneuver
    if duration_s is not None:
        parameters['duration_s'] = float(duration_s)
    return NodeSpec('maneuver', [Path(config_dir) / 'maneuver.yaml'], parameters)


def recorder_node(config_dir: Path, output: str, case: str = '',
                  use_sim_time: bool = False) -> NodeSpec:
    """Return the project's recorder of the experiment topics (``config/recorder.yaml``)."""
    parameters: dict[str, Any] = {'use_sim_time': True} if use_sim_time else {}
    parameters['output'] = str(output)
    if case:
        parameters['case'] = case
    return NodeSpec('recorder', [Path(config_dir) / 'recorder.yaml'], parameters)


def suite_nodes(config_dir: Path, controller: str = 'pid', arm: str = 'straight',
                maneuver: str = 'hold', use_mock_hardware: bool = True,
                time_mode: str = 'real', real_time_factor: float = 1.0, seed: int = 0,
                duration_s: float | None = None, record: str = '', mock_mode: str = 'topics',
                devices_link: str = '', devices_udp_port: int = 0,
                activate: bool = False, case: str = '', plant: str = '') -> list[NodeSpec]:
    """Return a whole suite: the robot (or the mock), the loop and the maneuver.

    On the robot the maneuver runs only recorded (``record`` is required) and the actuator
    bank starts itself only with ``activate``; ``time_mode``, ``plant`` and the other mock
    arguments apply to the mock alone, where ``maneuver`` may be :data:`NO_MANEUVER` (the
    suite without one). Raises ValueError naming a bad choice.
    """
    check_choice('maneuver', maneuver, MOCK_MANEUVERS if use_mock_hardware else MANEUVERS)
    if use_mock_hardware:
        nodes = mock_nodes(config_dir, controller, arm, time_mode, real_time_factor, seed,
                           mock_mode, devices_link, devices_udp_port, plant)
        sim_time = time_mode != 'real'
    else:
        if not record:
            raise ValueError('on the robot the maneuver runs only recorded: give a bag to '
                             'record to (or bring the robot up without a maneuver)')
        nodes = robot_nodes(config_dir, controller)
        if activate:
            next(n for n in nodes if n.executable == 'actuator_bank').parameters[
                'autostart'] = True
        sim_time = False
    if maneuver != NO_MANEUVER:
        nodes.append(maneuver_node(config_dir, maneuver, duration_s, sim_time))
    if record:
        nodes.append(recorder_node(config_dir, record, case, sim_time))
    return nodes


