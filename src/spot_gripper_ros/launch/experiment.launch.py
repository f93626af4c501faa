"""One recorded maneuver: ``ros2 launch spot_gripper_ros experiment.launch.py output:=bags/x``.

The maneuver (``config/maneuver.yaml``) and the recording of the experiment topics
(``config/recorder.yaml``): ``ros2 bag record`` where rosbag2 is installed, the project's
``recorder`` elsewhere (``recorder:=`` chooses). When the maneuver ends the launch shuts down:
the recording is stopped with SIGINT and closes its bag. When the recording ends first (it
cannot open or keep writing its bag, ``ros2 bag`` is missing) the launch stops the maneuver
(the controller holds its last reference) and exits 1 saying why; so does a maneuver that
exits non-zero (it refuses to run while another node publishes the reference). Run it beside
``robot.launch.py`` (activated) or ``mock.launch.py maneuver:=none``. Arguments:
``--show-args``.

Imports only ``launch``, ``launch_ros`` and the standard library (the Pi's system Python runs
this file); the nodes come from :mod:`spot_gripper_ros.suite_description`.
"""

import os

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    ExecuteProcess,
    OpaqueFunction,
    RegisterEventHandler,
)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from spot_gripper_ros import suite_description as suite


def _actions(context):
    value = {a.name: LaunchConfiguration(a.name).perform(context)
             for a in suite.EXPERIMENT_ARGUMENTS}
    if not value['output']:
        raise ValueError('experiment.launch.py: give output:=<bag directory to create>')
    if os.path.exists(value['output']):
        raise ValueError(f'experiment.launch.py: {value["output"]} exists; choose another '
                         'output')
    config_dir = value['config_dir'] or os.path.join(
        FindPackageShare('spot_gripper').perform(context), 'config')
    sim_time = suite.parse_bool('use_sim_time', value['use_sim_time'])
    duration = suite.parse_float('duration', value['duration']) if value['duration'] else None
    spec = suite.maneuver_node(config_dir, value['maneuver'], duration, sim_time)
    maneuver = Node(package=suite.PACKAGE, executable=spec.executable, output='screen',
                    parameters=spec.launch_parameters(),
                    ros_arguments=['--enclave', spec.enclave])
    rosbag2 = value['recorder'] == 'rosbag2' or (value['recorder'] == 'auto'
                                                 and suite.rosbag2_installed())
    if rosbag2:
        recording = ExecuteProcess(
            cmd=suite.ros2_bag_record(value['output'], value['case'], sim_time),
            output='screen', sigterm_timeout='15')
    else:
        spec = suite.recorder_node(config_dir, value['output'], value['case'], sim_time)
        recording = Node(package=suite.PACKAGE, executable=spec.executable, output='screen',
                         parameters=spec.launch_parameters(),
                         ros_arguments=['--enclave', spec.enclave])
    return [recording, maneuver,
            RegisterEventHandler(OnProcessExit(target_action=maneuver, on_exit=_maneuver_ended)),
            RegisterEventHandler(OnProcessExit(target_action=recording,
                                               on_exit=suite.recording_ended))]


def _maneuver_ended(event, context):
    """Shut the launch down when the maneuver exits (a failed maneuver fails the launch)."""
    return [EmitEvent(event=Shutdown(reason=suite.maneuver_ended(event, context)))]


def generate_launch_description():
    """Return the experiment: maneuver and recording."""
    return LaunchDescription(
        [DeclareLaunchArgument(a.name, default_value=a.default, description=a.description,
                               **({'choices': list(a.choices)} if a.choices else {}))
         for a in suite.EXPERIMENT_ARGUMENTS] + [OpaqueFunction(function=_actions)])
