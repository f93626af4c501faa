"""The bring-ups' arguments (launch ``name:=value``, the launcher's ``--name``) and their parsing.

Standard library and :mod:`spot_gripper.topics` only (the launch files run in the Pi's system
Python). Each launch file declares its tuple (:data:`ROBOT_ARGUMENTS`,
:data:`EXPERIMENT_ARGUMENTS`, :data:`MOCK_ARGUMENTS`), ``bringup`` builds its options from the
same tuples, and the README's argument tables are generated from them
(:mod:`spot_gripper_ros.generated`).
"""

from dataclasses import dataclass

from spot_gripper.topics import ARMS, CONTROLLERS, MANEUVERS, TIME_MODES

MOCK_MODES = ('topics', 'devices')
#: the mock bring-up's maneuver choice for "no maneuver": the suite runs until Ctrl-C, and a
#: maneuver is started beside it, recorded (``experiment.launch.py``, ``bringup experiment``)
NO_MANEUVER = 'none'
MOCK_MANEUVERS = (*MANEUVERS, NO_MANEUVER)
BOOLEANS = ('true', 'false')
RECORDERS = ('auto', 'rosbag2', 'project')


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

#: launch file -> the arguments it declares (``ros2 launch spot_gripper_ros FILE --show-args``)
LAUNCH_FILES = {'robot.launch.py': ROBOT_ARGUMENTS,
                'experiment.launch.py': EXPERIMENT_ARGUMENTS,
                'mock.launch.py': MOCK_ARGUMENTS}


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


