"""The suite described once: its nodes, their topics, and the bring-ups' arguments and node lists.

The standard library, :mod:`spot_gripper.topics` and :mod:`spot_gripper.joints` only (both standard
library only themselves): the launch files under ``launch/`` import this module in the Python that
``ros2 launch`` runs (the Pi's system Python: no numpy, scipy or yaml), and the project's own
launcher (:mod:`spot_gripper_ros.bringup`), the node ``--help`` summaries, the README's topic table
and the SROS2 policy (:mod:`spot_gripper_ros.sros2_policy`) all read the same description.

Three bring-ups, one per launch file:

- **robot** (``robot.launch.py``): PhaseSpace bridge, joint estimator, joint controller and the
  actuator bank as a lifecycle node, configured at start (port opened, servos checked, torque
  off) and activated (torque on) only when asked, once. No maneuver runs: with no reference
  the controller's commands name no joint, so nothing moves until an experiment is started.
- **experiment** (``experiment.launch.py``): the maneuver and the recording of its topics;
  the recording ends when the maneuver does, and a recording that ends first fails the
  experiment (:func:`recording_ended`).
- **mock** (``mock.launch.py``): the whole suite on the simulated robot (its plant file
  ``plant``), with its maneuver or none (:data:`NO_MANEUVER`).

It re-exports the topic graph's vocabulary, :mod:`spot_gripper.topics` (names ``*_TOPIC``,
types ``*_TYPE``, ``RECORDED_TOPICS``, the enumerations), and defines the launch arguments'
own choices (``MOCK_MODES``...): nodes, launchers and defaults import these names.
"""

from dataclasses import dataclass, field
import importlib.util
import os
from pathlib import Path
import shutil
import socket
import tempfile
from typing import Any

from spot_gripper.joints import GRIPPER_JOINTS
from spot_gripper.topics import (  # noqa: F401 (the vocabulary, re-exported)
    ARMS,
    BASE_POSE_TOPIC,
    CLOCK_TOPIC,
    CLOCK_TYPE,
    COMMAND_TOPIC,
    CONTROLLERS,
    DIAGNOSTICS_TOPIC,
    DIAGNOSTICS_TYPE,
    ENABLE_SERVICE,
    ENABLE_TYPE,
    JOINT_STATE_TYPE,
    JOINT_STATES_TOPIC,
    LOOP_QUEUE_DEPTH,
    MANEUVERS,
    MARKERS_TOPIC,
    MARKERS_TYPE,
    POSE_TYPE,
    REARM_SERVICE,
    REARM_TYPE,
    RECORDED_TOPICS,
    REFERENCE_TOPIC,
    SERVO_RESET_SERVICE,
    SERVO_RESET_TYPE,
    SERVO_STATE_TOPIC,
    TIME_MODES,
    TOPIC_TYPES,
)

# --- the bring-ups' own choices and names ---------------------------------------------------

MOCK_MODES = ('topics', 'devices')
#: the mock bring-up's maneuver choice for "no maneuver": the suite runs until Ctrl-C, and a
#: maneuver is started beside it, recorded (``experiment.launch.py``, ``bringup experiment``)
NO_MANEUVER = 'none'
MOCK_MANEUVERS = (*MANEUVERS, NO_MANEUVER)
BOOLEANS = ('true', 'false')
RECORDERS = ('auto', 'rosbag2', 'project')
PACKAGE = 'spot_gripper_ros'
ENCLAVE_ROOT = '/spot_gripper'

# --- the nodes' interfaces, as the code creates them ---------------------------------------

SENSOR_DATA = 'best effort, keep last 5, volatile'
#: the loop's readers (``spot_gripper_ros.loop_qos``): a stall of about 100 ms drops no frame
LOOP_READER = f'best effort, keep last {LOOP_QUEUE_DEPTH}, volatile'
RELIABLE_10 = 'reliable, keep last 10, volatile'


@dataclass(frozen=True)
class Topic:
    """One topic a node publishes or subscribes: name as the node gives it, type, QoS.

    ``when`` says when the node has it: ``always``, ``sim time`` (the node runs on
    ``/clock``), ``lockstep`` / ``topics mock`` (mock hardware modes) or ``debug``.
    """

    name: str
    type: str
    qos: str
    when: str = 'always'


@dataclass(frozen=True)
class NodeInterface:
    """What one executable offers the graph: topics, services, parameter files."""

    summary: str
    publishes: tuple[Topic, ...] = ()
    subscribes: tuple[Topic, ...] = ()
    services: tuple[tuple[str, str], ...] = ()
    clients: tuple[tuple[str, str], ...] = ()
    parameter_files: tuple[str, ...] = ()
    lifecycle: bool = False


_DIAGNOSTICS = Topic(DIAGNOSTICS_TOPIC, DIAGNOSTICS_TYPE, RELIABLE_10)
# rclpy's time source with use_sim_time (the maneuver adds its own, keep last 10)
_CLOCK_IN = Topic(CLOCK_TOPIC, CLOCK_TYPE, 'best effort, keep last 1, volatile', 'sim time')

#: executable -> its interface. Topic names without a leading ``/`` resolve in the node's
#: namespace; ``~/`` in the node's own.
NODES: dict[str, NodeInterface] = {
    'phasespace_bridge': NodeInterface(
        'PhaseSpace markers (UDP datagrams or OWL) -> phasespace/markers',
        publishes=(Topic(MARKERS_TOPIC, MARKERS_TYPE,
                         'reliable (qos.reliability), keep last 10 (qos.depth), volatile'),
                   _DIAGNOSTICS),
        parameter_files=('phasespace_bridge.yaml',)),
    'joint_estimator': NodeInterface(
        'markers -> joint angles and velocities, and the base pose (paper Eqs. 54-64)',
        publishes=(Topic(JOINT_STATES_TOPIC, JOINT_STATE_TYPE, RELIABLE_10),
                   Topic(BASE_POSE_TOPIC, POSE_TYPE, RELIABLE_10),
                   _DIAGNOSTICS),
        subscribes=(Topic(MARKERS_TOPIC, MARKERS_TYPE, LOOP_READER), _CLOCK_IN),
        parameter_files=('geometry.yaml', 'joint_estimator.yaml')),
    'joint_controller': NodeInterface(
        'one loop per joint (none / pid / indirect / l1) -> actuator_bank/command',
        publishes=(Topic(COMMAND_TOPIC, JOINT_STATE_TYPE, RELIABLE_10), _DIAGNOSTICS,
                   Topic('~/<joint>/state', 'std_msgs/msg/Float64MultiArray', RELIABLE_10,
                         'debug')),
        subscribes=(Topic(JOINT_STATES_TOPIC, JOINT_STATE_TYPE, LOOP_READER),
                    Topic(REFERENCE_TOPIC, JOINT_STATE_TYPE, SENSOR_DATA),
                    # the position each servo holds: where a joint's first command starts
                    Topic(SERVO_STATE_TOPIC, JOINT_STATE_TYPE, SENSOR_DATA), _CLOCK_IN),
        services=(('~/enable', ENABLE_TYPE),
                  *((REARM_SERVICE.format(joint=joint), REARM_TYPE) for joint in GRIPPER_JOINTS)),
        parameter_files=('controllers/<controller>.yaml',)),
    'actuator_bank': NodeInterface(
        'lifecycle node: commands -> MX-28 goal positions; servo state and diagnostics',
        publishes=(Topic(SERVO_STATE_TOPIC, JOINT_STATE_TYPE, RELIABLE_10), _DIAGNOSTICS),
        subscribes=(Topic(COMMAND_TOPIC, JOINT_STATE_TYPE, SENSOR_DATA),),
        services=tuple((SERVO_RESET_SERVICE.format(joint=joint), SERVO_RESET_TYPE)
                       for joint in GRIPPER_JOINTS),
        parameter_files=('actuator_bank.yaml',), lifecycle=True),
    'mock_hardware': NodeInterface(
        'the simulated robot in place of the bridge and the actuator bank',
        publishes=(Topic(MARKERS_TOPIC, MARKERS_TYPE, SENSOR_DATA),
                   Topic(SERVO_STATE_TOPIC, JOINT_STATE_TYPE, RELIABLE_10), _DIAGNOSTICS,
                   Topic(CLOCK_TOPIC, CLOCK_TYPE, RELIABLE_10, 'sim time')),
        subscribes=(Topic(COMMAND_TOPIC, JOINT_STATE_TYPE, LOOP_READER, 'topics mock'),
                    Topic(REFERENCE_TOPIC, JOINT_STATE_TYPE, SENSOR_DATA, 'lockstep'))),
    'maneuver': NodeInterface(
        "the paper's Table 2 reference on gripper/reference; controller ON at start_s",
        publishes=(Topic(REFERENCE_TOPIC, JOINT_STATE_TYPE, RELIABLE_10),),
        subscribes=(_CLOCK_IN,),
        clients=((ENABLE_SERVICE, ENABLE_TYPE),),
        parameter_files=('maneuver.yaml',)),
    'recorder': NodeInterface(
        'the experiment topics into a rosbag2 bag where ros2 bag is not installed',
        publishes=(_DIAGNOSTICS,),
        parameter_files=('recorder.yaml',)),
}

#: ``config/recorder.yaml``'s ``storage``, for ``ros2 bag record -s``.
RECORDER_STORAGE = 'mcap'


# --- the bring-ups' arguments ----------------------------------------------------------------

@dataclass(frozen=True)
class Argument:
    """One bring-up argument: launch ``name:=value`` and the launcher's ``--name``."""

    name: str
    default: str
    description: str
    choices: tuple[str, ...] | None = None


_CONTROLLER = Argument('controller', 'pid', 'joint control law: config/controllers/<law>.yaml',
                       CONTROLLERS)
_CONFIG_DIR = Argument('config_dir', '', 'directory of the parameter files (empty: the '
                       'shipped ones: share/spot_gripper/config under ros2 launch; bringup '
                       "takes $SPOT_GRIPPER_CONFIG, else the checkout's config/, else those)")
_MANEUVER = Argument('maneuver', 'hold', "the paper's Table 2 reference", MANEUVERS)
_DURATION = Argument('duration', '', "maneuver length in s (empty: maneuver.yaml's, 500)")

ROBOT_ARGUMENTS = (
    _CONTROLLER,
    Argument('activate', 'false', 'activate the actuator bank (torque on) once configured, '
             'once (a later deactivate stays); false leaves it inactive, torque off, until '
             '`ros2 lifecycle set /actuator_bank activate`', BOOLEANS),
    Argument('servo_port', '', "serial port of the servos' adapter, e.g. /dev/ttyDXL (empty: "
             "actuator_bank.yaml's port)"),
    Argument('phasespace_port', '', 'UDP port of the PhaseSpace marker datagrams (empty: '
             "phasespace_bridge.yaml's udp.port)"),
    _CONFIG_DIR,
)
EXPERIMENT_ARGUMENTS = (
    _MANEUVER,
    _DURATION,
    Argument('output', '', 'bag directory to create (required; it must not exist)'),
    Argument('case', '', 'label stored in the bag metadata (custom_data.case); analyze groups '
             'trials by it'),
    Argument('recorder', 'auto', 'rosbag2: `ros2 bag record`; project: the recorder node; '
             'auto: rosbag2 where it is installed', RECORDERS),
    Argument('use_sim_time', 'false', 'run the maneuver and the recording on /clock (a mock '
             'in sim or lockstep time)', BOOLEANS),
    _CONFIG_DIR,
)
MOCK_ARGUMENTS = (
    _CONTROLLER,
    Argument('arm', 'straight', 'arm configuration of the simulated robot', ARMS),
    Argument('maneuver', 'hold', "the paper's Table 2 reference; none: no maneuver, the suite "
             'runs until Ctrl-C (start one, recorded, beside it: experiment.launch.py)',
             MOCK_MANEUVERS),
    Argument('time_mode', 'real', 'real; sim: /clock at real_time_factor; lockstep: as fast '
             'as the nodes answer, deterministic under seed', TIME_MODES),
    Argument('real_time_factor', '1.0', 'speed-up of simulated time in sim mode'),
    Argument('seed', '0', 'noise seed of the simulated robot'),
    _DURATION,
    Argument('record', '', 'record the experiment topics to this bag directory (empty: none)'),
    Argument('mock_mode', 'topics', 'topics: the mock stands in for the bridge and the bank; '
             'devices: the real bridge and bank on emulated devices (real time only)',
             MOCK_MODES),
    Argument('plant', '', 'plant file of the simulated robot, e.g. one `spot-gripper identify '
             "--plant-out` wrote (empty: config_dir's plant.yaml)"),
    _CONFIG_DIR,
)


def parse_bool(name: str, text: str) -> bool:
    """Return ``text`` (``true`` or ``false``, exactly) as a bool; raise ValueError otherwise.

    ``1``, ``yes`` or ``on`` are refused rather than guessed: a misread boolean once selected
    the real hardware.
    """
    if text not in BOOLEANS:
        raise ValueError(f'{name} must be true or false, got {text!r}')
    return text == 'true'


def check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    """Raise ValueError naming ``name`` when ``value`` is not one of ``choices``."""
    if value not in choices:
        raise ValueError(f'{name} must be one of {", ".join(choices)}; got {value!r}')


def parse_port(name: str, text: str) -> int:
    """Return ``text`` as a UDP port in 1..65535; raise ValueError naming ``name`` otherwise."""
    if text.isdigit() and 1 <= int(text) <= 65535:
        return int(text)
    raise ValueError(f'{name} must be a port number in 1..65535, got {text!r}')


def parse_float(name: str, text: str) -> float:
    """Return ``text`` as a float; raise ValueError naming ``name`` otherwise."""
    try:
        return float(text)
    except ValueError:
        raise ValueError(f'{name} must be a number, got {text!r}') from None


# --- node lists --------------------------------------------------------------------------------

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


# --- how a launch ends ------------------------------------------------------------------------

class LaunchFailedError(RuntimeError):
    """A launch's process ended in a way that fails the launch (raised in its event handler).

    ``ros2 launch`` logs an exception of an event handler as one error line, shuts every
    process down and exits 1.
    """


def recording_ended(event: Any, context: Any) -> None:
    """Fail the launch when its recording ends on its own (the launch files' OnProcessExit).

    At the launch's shutdown (the maneuver done, Ctrl-C: ``context.is_shutdown``) the recording
    was stopped and closed its bag: nothing to do. Before it the recording died (it could not
    open or keep writing its bag, ``ros2 bag`` is missing): raises :class:`LaunchFailedError`
    saying so, and the launch stops the maneuver (the controller holds its last reference) and
    exits 1, since a trial that is not recorded is a trial lost.
    """
    if not context.is_shutdown:
        raise LaunchFailedError(f'the recording ({event.process_name}) exited with '
                                f'{event.returncode} before the maneuver was done: the trial '
                                'is not recorded; stopping the maneuver')


def maneuver_ended(event: Any, context: Any) -> str:
    """Return why a launch shuts down when its maneuver exits (the launch files' OnProcessExit).

    A maneuver that exits 0 is complete; one that exits otherwise (it refused to run beside
    another source of the reference, or failed) raises :class:`LaunchFailedError`, so the
    launch exits 1. At the launch's own shutdown (Ctrl-C) the reason is that.
    """
    if context.is_shutdown:
        return 'shutdown requested'
    if event.returncode != 0:
        raise LaunchFailedError(f'the maneuver ({event.process_name}) exited with '
                                f'{event.returncode} (its error is above): stopping')
    return 'the maneuver is complete'


# --- recording with rosbag2 --------------------------------------------------------------------

def rosbag2_installed() -> bool:
    """Return whether ``ros2 bag`` (ros2cli with the rosbag2 verb) is installed here."""
    return shutil.which('ros2') is not None and importlib.util.find_spec('ros2bag') is not None


def ros2_bag_record(output: str, case: str = '', use_sim_time: bool = False) -> list[str]:
    """Return the ``ros2 bag record`` command of the experiment topics (recorder.yaml's)."""
    command = ['ros2', 'bag', 'record', '--output', str(output), '--storage', RECORDER_STORAGE]
    if use_sim_time:
        command.append('--use-sim-time')
    if case:
        command += ['--custom-data', f'case={case}']
    return command + ['--topics', *RECORDED_TOPICS]
