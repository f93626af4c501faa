"""Bring up the gripper suite: ``ros2 launch spot_gripper_ros gripper.launch.py controller:=l1``.

Arguments: ``controller`` (none|pid|indirect|l1), ``arm`` (straight|bent|moving, mock only),
``maneuver`` (hold|sine), ``use_mock_hardware`` (true|false), ``time_mode``
(real|sim|lockstep), ``real_time_factor``, ``seed``, ``record`` (bag path, empty = none).
The node list comes from :func:`spot_gripper_ros.bringup.bringup_nodes`, the same description
the project's own launcher (``ros2 run spot_gripper_ros bringup``) uses.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from spot_gripper_ros.bringup import bringup_nodes

ARGUMENTS = {
    'controller': 'pid',
    'arm': 'straight',
    'maneuver': 'hold',
    'use_mock_hardware': 'true',
    'time_mode': 'real',
    'real_time_factor': '1.0',
    'seed': '0',
    'record': '',
}


def _nodes(context):
    value = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    specs = bringup_nodes(
        controller=value['controller'], arm=value['arm'], maneuver=value['maneuver'],
        use_mock_hardware=value['use_mock_hardware'].lower() == 'true',
        time_mode=value['time_mode'], real_time_factor=float(value['real_time_factor']),
        seed=int(value['seed']), record=value['record'])
    return [Node(package='spot_gripper_ros', executable=spec.executable, output='screen',
                 parameters=[str(p) for p in spec.params_files] + [spec.parameters])
            for spec in specs]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default) for name, default
         in ARGUMENTS.items()] + [OpaqueFunction(function=_nodes)])
