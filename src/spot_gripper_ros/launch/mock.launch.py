"""The suite on the mock: ``ros2 launch spot_gripper_ros mock.launch.py controller:=l1``.

The mock hardware in place of the bridge and the actuator bank (or, with
``mock_mode:=devices``, the real bridge and bank on emulated devices), the estimator, the
controller and the maneuver, recorded when ``record:=<bag>`` is given. When the maneuver ends
the launch shuts down; with ``maneuver:=none`` the suite runs until Ctrl-C, for a maneuver
started beside it (``experiment.launch.py ... use_sim_time:=...``). ``plant:=FILE`` runs the
simulated robot on that plant file (an identified one, to rehearse on). A recording that ends
before the maneuver fails the launch (exit 1). Arguments: ``--show-args``.

Imports only ``launch``, ``launch_ros`` and the standard library (the Pi's system Python runs
this file); the node list is :func:`spot_gripper_ros.suite_description.suite_nodes`, the one
``bringup mock`` starts.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from spot_gripper_ros import suite_description as suite


def _actions(context):
    value = {a.name: LaunchConfiguration(a.name).perform(context)
             for a in suite.MOCK_ARGUMENTS}
    config_dir = value['config_dir'] or os.path.join(
        FindPackageShare('spot_gripper').perform(context), 'config')
    specs = suite.suite_nodes(
        config_dir, value['controller'], value['arm'], value['maneuver'],
        use_mock_hardware=True, time_mode=value['time_mode'],
        real_time_factor=suite.parse_float('real_time_factor', value['real_time_factor']),
        seed=int(suite.parse_float('seed', value['seed'])),
        duration_s=suite.parse_float('duration', value['duration']) if value['duration']
        else None, record=value['record'], mock_mode=value['mock_mode'], plant=value['plant'])
    actions = [Node(package=suite.PACKAGE, executable=spec.executable, output='screen',
                    parameters=spec.launch_parameters(),
                    ros_arguments=['--enclave', spec.enclave]) for spec in specs]
    on_exit = {'maneuver': _maneuver_ended, 'recorder': suite.recording_ended}
    handlers = [RegisterEventHandler(OnProcessExit(target_action=action,
                                                   on_exit=on_exit[spec.executable]))
                for action, spec in zip(actions, specs, strict=True) if spec.executable in on_exit]
    return actions + handlers


def _maneuver_ended(event, context):
    """Shut the launch down when the maneuver exits (a failed maneuver fails the launch)."""
    return [EmitEvent(event=Shutdown(reason=suite.maneuver_ended(event, context)))]


def generate_launch_description():
    """Return the suite on the mock."""
    return LaunchDescription(
        [DeclareLaunchArgument(a.name, default_value=a.default, description=a.description,
                               **({'choices': list(a.choices)} if a.choices else {}))
         for a in suite.MOCK_ARGUMENTS] + [OpaqueFunction(function=_actions)])
