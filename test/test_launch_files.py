"""The launch files load under the Pi's ROS: only launch, launch_ros and the standard library.

Each launch file is loaded in a Python of its own (a subprocess) whose import system refuses, for
the launch files, the description module they use and the core's vocabulary and joint names it
reads, every module that is not the standard library, ``launch``, ``launch_ros``, a message
package, ``spot_gripper_ros.suite_description``, ``spot_gripper.topics`` or ``spot_gripper.joints``
(with the packages holding them): a launch file importing numpy, scipy, yaml or the rest of the
core fails here as it would fail under ``ros2 launch`` on ros-base. Where the real ``launch`` /
``launch_ros`` are not installed (here: they are not on PyPI), minimal stand-ins written below
record what the launch file builds; the test then asserts the node lists, their parameters and
every argument's description and choices.
"""

import importlib.util
import json
import os
from pathlib import Path
import subprocess
import sys
import textwrap

import pytest

from spot_gripper.config import config_dir, load_yaml, node_parameters
from spot_gripper.controllers import CONTROLLER_TYPES
from spot_gripper_ros import suite_description as suite

WORKSPACE = Path(__file__).resolve().parents[1]
LAUNCH_DIR = WORKSPACE / 'src' / 'spot_gripper_ros' / 'launch'
LAUNCH_FILES = ('robot.launch.py', 'experiment.launch.py', 'mock.launch.py')

STANDINS = {
    'launch/__init__.py': '''
        class LaunchDescription:
            def __init__(self, entities):
                self.entities = list(entities)

        class LaunchContext:
            def __init__(self):
                self.launch_configurations = {}
        ''',
    'launch/_recorded.py': '''
        class Recorded:
            def __init__(self, *args, **kwargs):
                self.args, self.kwargs = args, kwargs
        ''',
    'launch/actions.py': '''
        from launch._recorded import Recorded

        class DeclareLaunchArgument(Recorded):
            def __init__(self, name, **kwargs):
                super().__init__(name, **kwargs)
                self.name = name
                self.default_value = kwargs.get('default_value')
                self.description = kwargs.get('description', '')
                self.choices = kwargs.get('choices')

        class OpaqueFunction(Recorded):
            pass

        class EmitEvent(Recorded):
            pass

        class RegisterEventHandler(Recorded):
            pass

        class ExecuteProcess(Recorded):
            pass
        ''',
    'launch/substitutions.py': '''
        class LaunchConfiguration:
            def __init__(self, name):
                self.name = name

            def perform(self, context):
                return context.launch_configurations[self.name]
        ''',
    'launch/events.py': '''
        from launch._recorded import Recorded

        class Shutdown(Recorded):
            pass

        def matches_action(action):
            return ('matches', action)
        ''',
    'launch/event_handlers.py': '''
        from launch._recorded import Recorded

        class OnProcessExit(Recorded):
            pass
        ''',
    'launch_ros/__init__.py': '',
    'launch_ros/actions.py': '''
        from launch._recorded import Recorded

        class Node(Recorded):
            pass

        class LifecycleNode(Node):
            pass
        ''',
    'launch_ros/event_handlers.py': '''
        from launch._recorded import Recorded

        class OnStateTransition(Recorded):
            pass
        ''',
    'launch_ros/events/__init__.py': '',
    'launch_ros/events/lifecycle.py': '''
        from launch._recorded import Recorded

        class ChangeState(Recorded):
            pass
        ''',
    'launch_ros/substitutions.py': '''
        import os

        class FindPackageShare:
            def __init__(self, package):
                self.package = package

            def perform(self, context):
                for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
                    share = os.path.join(prefix, 'share', self.package)
                    if prefix and os.path.isdir(share):
                        return share
                raise LookupError(f'package {self.package!r} not found')
        ''',
}

# Loads one launch file with the guarded import system; prints a JSON summary of what it built.
LOADER = r'''
import importlib.abc, importlib.machinery, importlib.util, json, os, sys

launch_file, arguments = sys.argv[1], json.loads(sys.argv[2])
# what the launch files may import of the project; their imports are checked too
PROJECT = ('spot_gripper_ros', 'spot_gripper_ros.suite_description',
           'spot_gripper_ros.interface', 'spot_gripper_ros.launch_arguments',
           'spot_gripper_ros.bringups', 'spot_gripper_ros.launch_events',
           'spot_gripper_ros.rosbag2_command', 'spot_gripper',
           'spot_gripper.topics', 'spot_gripper.joints')


def origin(name):
    """Return the file of module ``name``, found without importing anything."""
    package, _, module = name.partition('.')
    spec = importlib.machinery.PathFinder.find_spec(package)
    if module:
        spec = importlib.machinery.PathFinder.find_spec(name, spec.submodule_search_locations)
    return os.path.realpath(spec.origin)


guarded = {os.path.realpath(launch_file)} | {origin(name) for name in PROJECT}
ALLOWED = {'launch', 'launch_ros', 'builtin_interfaces', 'rcl_interfaces'}


def allowed(name):
    top = name.split('.')[0]
    return (top in sys.stdlib_module_names or top in ALLOWED or top.endswith('_msgs')
            or name in PROJECT)


class Guard(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        frame = sys._getframe(1)
        while frame is not None and frame.f_code.co_filename.startswith('<frozen'):
            frame = frame.f_back
        importer = os.path.realpath(frame.f_code.co_filename) if frame else ''
        if importer in guarded and not allowed(name):
            raise ImportError(f'{os.path.basename(importer)} imports {name}, which the '
                              "Pi's ros2 launch cannot import")
        return None


sys.meta_path.insert(0, Guard())
module_spec = importlib.util.spec_from_file_location('launch_file', launch_file)
module = importlib.util.module_from_spec(module_spec)
module_spec.loader.exec_module(module)
description = module.generate_launch_description()

from launch import LaunchContext
from launch.actions import DeclareLaunchArgument, OpaqueFunction

context = LaunchContext()
summary = {'arguments': [], 'nodes': [], 'processes': [], 'events': [], 'handlers': []}


class ExitedEvent:
    """What launch's ProcessExited gives an OnProcessExit handler (the fields read)."""

    def __init__(self, returncode):
        self.returncode, self.process_name = returncode, 'process-1'


class Context:
    def __init__(self, is_shutdown):
        self.is_shutdown = is_shutdown


def exercise(function):
    """Return what an OnProcessExit callable does on each kind of exit."""
    outcomes = {}
    for label, returncode, shutting_down in (('exit 0', 0, False), ('exit 1', 1, False),
                                             ('at shutdown', -2, True)):
        try:
            outcomes[label] = describe(function(ExitedEvent(returncode),
                                                Context(shutting_down)))
        except Exception as error:
            outcomes[label] = f'raised {type(error).__name__}: {error}'
    return outcomes


def describe(value):
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    if isinstance(value, (list, tuple)):
        return [describe(v) for v in value]
    if isinstance(value, dict):
        return {k: describe(v) for k, v in value.items()}
    if type(value).__name__ in ('Node', 'LifecycleNode'):
        return f'<node {value.kwargs["executable"]}>'
    kwargs = getattr(value, 'kwargs', {})
    return {'type': type(value).__name__, **{k: describe(v) for k, v in kwargs.items()}}


def run(entities):
    for entity in entities:
        if isinstance(entity, DeclareLaunchArgument):
            summary['arguments'].append({
                'name': entity.name, 'default': entity.default_value,
                'description': entity.description,
                'choices': list(entity.choices) if entity.choices is not None else None})
            value = arguments.get(entity.name, entity.default_value)
            if entity.choices is not None and value not in entity.choices:
                raise SystemExit(f'argument {entity.name}: {value!r} is not one of '
                                 f'{entity.choices}')
            context.launch_configurations[entity.name] = value
        elif isinstance(entity, OpaqueFunction):
            run(entity.kwargs['function'](context) or [])
        elif type(entity).__name__ in ('Node', 'LifecycleNode'):
            summary['nodes'].append({'lifecycle': type(entity).__name__ == 'LifecycleNode',
                                     **describe(entity.kwargs)})
        elif type(entity).__name__ == 'ExecuteProcess':
            summary['processes'].append(describe(entity.kwargs))
        elif type(entity).__name__ == 'EmitEvent':
            summary['events'].append(describe(entity.kwargs['event']))
        elif type(entity).__name__ == 'RegisterEventHandler':
            handler = describe(entity.args[0])
            if callable(entity.args[0].kwargs.get('on_exit')):
                handler['on_exit'] = exercise(entity.args[0].kwargs['on_exit'])
            summary['handlers'].append(handler)
        else:
            raise SystemExit(f'unexpected launch entity {entity!r}')


run(description.entities)
print(json.dumps(summary))
'''


def real_launch_installed() -> bool:
    """Return whether the real launch and launch_ros are importable (the Pi's ROS)."""
    spec = importlib.util.find_spec('launch_ros')
    return spec is not None and spec.origin is not None


@pytest.fixture(scope='module')
def standins(tmp_path_factory) -> Path | None:
    if real_launch_installed():
        pytest.skip('the real launch is installed: check with `ros2 launch --show-args`')
    root = tmp_path_factory.mktemp('launch_standins')
    for relative, text in STANDINS.items():
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))
    return root


def load(standins: Path, launch_file: Path, **arguments: str) -> dict:
    """Load ``launch_file`` with ``arguments`` in a fresh Python; return what it built."""
    result = run_loader(standins, launch_file, arguments)
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads(result.stdout)


def run_loader(standins: Path, launch_file: Path, arguments: dict) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(standins), *os.environ.get('PYTHONPATH', '').split(os.pathsep)]))
    return subprocess.run([sys.executable, '-c', LOADER, str(launch_file), json.dumps(arguments)],
                          capture_output=True, text=True, env=env, timeout=120)


def executables(summary: dict) -> list[str]:
    return [node['executable'] for node in summary['nodes']]


def parameters_of(summary: dict, executable: str) -> tuple[list[str], dict]:
    """Return the parameter files and the override dict of ``executable``."""
    node = next(n for n in summary['nodes'] if n['executable'] == executable)
    files = [p for p in node['parameters'] if isinstance(p, str)]
    overrides = {}
    for p in node['parameters']:
        if isinstance(p, dict):
            overrides.update(p)
    return files, overrides


def installed_config() -> Path:
    for prefix in os.environ['AMENT_PREFIX_PATH'].split(os.pathsep):
        candidate = Path(prefix) / 'share' / 'spot_gripper' / 'config'
        if candidate.is_dir():
            return candidate
    pytest.fail('share/spot_gripper/config is not installed: run tools/setup.sh')


def test_robot_launch_brings_up_the_robot_with_the_bank_configured_not_activated(standins):
    summary = load(standins, LAUNCH_DIR / 'robot.launch.py', controller='l1')
    assert executables(summary) == ['phasespace_bridge', 'actuator_bank', 'joint_estimator',
                                    'joint_controller']
    assert 'maneuver' not in executables(summary)  # nothing moves until an experiment
    bank = next(n for n in summary['nodes'] if n['executable'] == 'actuator_bank')
    assert bank['lifecycle'] and bank['name'] == 'actuator_bank'
    files, overrides = parameters_of(summary, 'actuator_bank')
    assert files == [str(installed_config() / 'actuator_bank.yaml')]
    assert overrides == {'autostart': False}
    files, _ = parameters_of(summary, 'joint_controller')
    assert files == [str(installed_config() / 'controllers' / 'l1.yaml')]
    # configure at start; no activation is registered unless asked
    assert [e['transition_id'] for e in summary['events']] == [1]  # TRANSITION_CONFIGURE
    assert summary['handlers'] == []


# The transition events a lifecycle node publishes (lifecycle_msgs/TransitionEvent: the
# transition's label, the start and goal states' labels), as launch_ros hands them to an
# OnStateTransition, for: configure, activate, deactivate, cleanup, configure, deactivate.
_CONFIGURE = [('configure', 'unconfigured', 'configuring'),
              ('transition_success', 'configuring', 'inactive')]
_ACTIVATE = [('activate', 'inactive', 'activating'),
             ('transition_success', 'activating', 'active')]
_DEACTIVATE = [('deactivate', 'active', 'deactivating'),
               ('transition_success', 'deactivating', 'inactive')]
_CLEANUP = [('cleanup', 'inactive', 'cleaningup'),
            ('transition_success', 'cleaningup', 'unconfigured')]
LIFECYCLE_EVENTS = [*_CONFIGURE, *_ACTIVATE, *_DEACTIVATE, *_CLEANUP, *_CONFIGURE, *_ACTIVATE,
                    *_DEACTIVATE]


def handled_events(handler: dict, events=LIFECYCLE_EVENTS) -> list[int]:
    """Return the indices of ``events`` that ``handler`` (an OnStateTransition) acts on.

    launch_ros's matching: each of ``transition``, ``start_state`` and ``goal_state`` that the
    handler gives must equal the event's; ``handle_once`` unregisters it after the first.
    """
    fired = []
    for index, (transition, start, goal) in enumerate(events):
        given = {'transition': transition, 'start_state': start, 'goal_state': goal}
        if all(handler.get(key) in (None, value) for key, value in given.items()):
            fired.append(index)
            if handler.get('handle_once'):
                break
    return fired


def test_robot_launch_activates_only_when_asked_and_only_with_true(standins):
    summary = load(standins, LAUNCH_DIR / 'robot.launch.py', activate='true')
    (handler,) = summary['handlers']
    assert handler['type'] == 'OnStateTransition'
    assert handler['target_lifecycle_node'] == '<node actuator_bank>'
    assert handler['entities'][0]['event']['transition_id'] == 3  # TRANSITION_ACTIVATE
    # the activation follows the launch's own configure, once: a deactivate (deactivating ->
    # inactive), or a cleanup and a configure by hand, is never undone
    assert handled_events(handler) == [1]
    for word in ('1', 'yes', 'on', 'True'):
        result = run_loader(standins, LAUNCH_DIR / 'robot.launch.py', {'activate': word})
        assert result.returncode != 0, f'activate:={word} was accepted'
        assert 'activate' in result.stderr + result.stdout


def test_robot_launch_points_the_bank_and_the_bridge_at_the_ports_given(standins):
    summary = load(standins, LAUNCH_DIR / 'robot.launch.py', servo_port='/dev/ttyDXL',
                   phasespace_port='31540')
    files, bank = parameters_of(summary, 'actuator_bank')
    assert files == [str(installed_config() / 'actuator_bank.yaml')]  # the rest from the file
    assert bank == {'autostart': False, 'port': '/dev/ttyDXL'}
    assert parameters_of(summary, 'phasespace_bridge')[1] == {'udp.port': 31540}
    for bad in ('0', '70000', 'abc', '-1'):
        result = run_loader(standins, LAUNCH_DIR / 'robot.launch.py', {'phasespace_port': bad})
        assert result.returncode != 0 and 'phasespace_port' in result.stderr, bad


def test_mock_launch_runs_the_suite_on_the_mock(standins):
    summary = load(standins, LAUNCH_DIR / 'mock.launch.py', controller='indirect', arm='bent',
                   time_mode='lockstep', seed='3', record='/tmp/never_written_bag')
    assert executables(summary) == ['mock_hardware', 'joint_estimator', 'joint_controller',
                                    'maneuver', 'recorder']
    assert not any(n['lifecycle'] for n in summary['nodes'])
    _, mock = parameters_of(summary, 'mock_hardware')
    assert mock['arm'] == 'bent' and mock['time_mode'] == 'lockstep' and mock['seed'] == 3
    for executable in ('joint_estimator', 'joint_controller', 'maneuver', 'recorder'):
        assert parameters_of(summary, executable)[1]['use_sim_time'] is True, executable
    assert_ends_with_the_maneuver_unless_the_recording_fails(summary)
    devices = load(standins, LAUNCH_DIR / 'mock.launch.py', mock_mode='devices')
    assert executables(devices)[:3] == ['mock_hardware', 'phasespace_bridge', 'actuator_bank']


def assert_ends_with_the_maneuver_unless_the_recording_fails(summary: dict) -> None:
    """Assert the maneuver's exit shuts the launch down and the recording's own exit fails it.

    ``ros2 launch`` exits 1 when an event handler raises, after logging its message and
    shutting every process down (the maneuver included): so a recording that dies, or a
    maneuver that fails, ends the launch with the reason and a non-zero exit.
    """
    (maneuver,) = [h['on_exit'] for h in summary['handlers']
                   if h['target_action'] == '<node maneuver>']
    (done,) = maneuver['exit 0']
    assert done['event'] == {'type': 'Shutdown', 'reason': 'the maneuver is complete'}
    assert maneuver['exit 1'].startswith('raised LaunchFailedError: the maneuver')
    (recording,) = [h['on_exit'] for h in summary['handlers']
                    if h['target_action'] != '<node maneuver>']
    for exit in ('exit 0', 'exit 1'):  # the recording ended on its own: not recorded
        assert recording[exit].startswith('raised LaunchFailedError: the recording'), recording
        assert 'not recorded' in recording[exit] and 'stopping the maneuver' in recording[exit]
    assert recording['at shutdown'] is None  # stopped by the launch: it closed its bag


def test_mock_launch_without_a_maneuver_runs_until_stopped_on_the_plant_given(standins,
                                                                              tmp_path):
    plant = tmp_path / 'identified.yaml'
    plant.write_text((config_dir() / 'plant.yaml').read_text())
    summary = load(standins, LAUNCH_DIR / 'mock.launch.py', maneuver='none', plant=str(plant))
    assert executables(summary) == ['mock_hardware', 'joint_estimator', 'joint_controller']
    assert summary['handlers'] == []  # nothing ends it but Ctrl-C
    assert parameters_of(summary, 'mock_hardware')[1]['plant_file'] == str(plant)
    recorded = load(standins, LAUNCH_DIR / 'mock.launch.py', maneuver='none',
                    record=str(tmp_path / 'bag'))
    (handler,) = recorded['handlers']
    assert handler['target_action'] == '<node recorder>'
    assert handler['on_exit']['exit 1'].startswith('raised LaunchFailedError: the recording')
    result = run_loader(standins, LAUNCH_DIR / 'mock.launch.py',
                        {'plant': str(tmp_path / 'missing.yaml')})
    assert result.returncode != 0 and 'missing.yaml' in result.stderr


def test_experiment_launch_records_the_maneuver_and_ends_with_it(standins, tmp_path):
    bag = tmp_path / 'bag'
    project = load(standins, LAUNCH_DIR / 'experiment.launch.py', output=str(bag),
                   recorder='project', case='pid_straight', maneuver='sine')
    assert executables(project) == ['recorder', 'maneuver']
    files, recorder = parameters_of(project, 'recorder')
    assert files == [str(installed_config() / 'recorder.yaml')]
    assert recorder == {'output': str(bag), 'case': 'pid_straight'}
    assert parameters_of(project, 'maneuver')[1] == {'kind': 'sine'}
    assert_ends_with_the_maneuver_unless_the_recording_fails(project)
    rosbag2 = load(standins, LAUNCH_DIR / 'experiment.launch.py', output=str(bag),
                   recorder='rosbag2', case='pid_straight')
    assert executables(rosbag2) == ['maneuver']
    assert_ends_with_the_maneuver_unless_the_recording_fails(rosbag2)
    (process,) = rosbag2['processes']
    command = process['cmd']
    assert command[:3] == ['ros2', 'bag', 'record']
    assert command[command.index('--output') + 1] == str(bag)
    assert command[command.index('--topics') + 1:] == recorder_file_topics()
    assert command[command.index('--storage') + 1] == recorder_file()['storage']
    assert 'case=pid_straight' in command


def test_experiment_launch_refuses_to_start_without_a_new_bag(standins, tmp_path):
    result = run_loader(standins, LAUNCH_DIR / 'experiment.launch.py', {})
    assert result.returncode != 0 and 'output:=' in result.stderr
    result = run_loader(standins, LAUNCH_DIR / 'experiment.launch.py',
                        {'output': str(tmp_path)})
    assert result.returncode != 0 and 'exists' in result.stderr


@pytest.mark.parametrize('launch_file', LAUNCH_FILES)
def test_every_argument_has_a_description_and_choices_where_it_is_a_choice(standins,
                                                                          launch_file):
    summary = load(standins, LAUNCH_DIR / launch_file, output='/tmp/never_written_bag')
    assert summary['arguments']
    for argument in summary['arguments']:
        assert len(argument['description']) > 20, argument
        if argument['name'] in ('controller', 'arm', 'maneuver', 'time_mode', 'mock_mode',
                                'recorder') or argument['default'] in ('true', 'false'):
            assert argument['choices'], f'{launch_file}: {argument["name"]} has no choices'
            assert argument['default'] in argument['choices']
        if argument['default'] in ('true', 'false'):
            assert sorted(argument['choices']) == ['false', 'true'], argument


@pytest.mark.parametrize('module', ['numpy', 'scipy', 'yaml', 'spot_gripper.config',
                                    'spot_gripper.stamps', 'spot_gripper_ros.bringup'])
def test_a_launch_file_importing_anything_else_fails_to_load(standins, tmp_path, module):
    bad = tmp_path / 'bad.launch.py'
    bad.write_text((LAUNCH_DIR / 'robot.launch.py').read_text().replace(
        'import os\n', f'import os\nimport {module}  # noqa\n', 1))
    result = run_loader(standins, bad, {})
    assert result.returncode != 0
    assert f'imports {module.split(".")[0]}' in result.stderr


def test_the_description_matches_the_core_and_the_recorder_file():
    assert suite.CONTROLLERS == tuple(CONTROLLER_TYPES)
    assert list(suite.RECORDED_TOPICS) == recorder_file_topics()
    assert suite.RECORDER_STORAGE == recorder_file()['storage']
    for interface in suite.NODES.values():
        for name in interface.parameter_files:
            if '<' not in name:
                assert (config_dir() / name).is_file(), name


def recorder_file() -> dict:
    path = config_dir() / 'recorder.yaml'
    return node_parameters(load_yaml(path), 'recorder', str(path))


def recorder_file_topics() -> list[str]:
    return list(recorder_file()['topics'])


def test_two_devices_runs_on_one_host_get_their_own_link_and_port():
    runs = [suite.suite_nodes(config_dir(), mock_mode='devices') for _ in range(2)]
    endpoints = []
    for nodes in runs:
        by_name = {n.executable: n.parameters for n in nodes}
        link = by_name['mock_hardware']['devices.serial_link']
        port = by_name['mock_hardware']['devices.udp_port']
        # the bank opens the mock's link, the bridge listens where the mock sends
        assert by_name['actuator_bank']['port'] == link
        assert by_name['phasespace_bridge']['udp.port'] == port
        assert not os.path.exists(link)  # the emulator refuses a path that exists
        endpoints.append((link, port))
    assert endpoints[0][0] != endpoints[1][0] and endpoints[0][1] != endpoints[1][1], endpoints
