"""The robot: ``ros2 launch spot_gripper_ros robot.launch.py controller:=pid [activate:=true]``.

PhaseSpace bridge, joint estimator, joint controller and the actuator bank, a lifecycle node
that is configured at start (port opened, every servo checked, torque off) and activated
(torque on, each servo holding its present position) only with ``activate:=true`` or a later
``ros2 lifecycle set /actuator_bank activate``. No maneuver runs here, so with no reference the
controller's commands name no joint and nothing moves: start one, recorded, with
``experiment.launch.py``. Arguments: ``ros2 launch spot_gripper_ros robot.launch.py --show-args``.

Imports only ``launch``, ``launch_ros``, the message packages and the standard library (the
Pi's system Python runs this file); the node list is
:func:`spot_gripper_ros.suite_description.robot_nodes`.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from launch_ros.substitutions import FindPackageShare
from lifecycle_msgs.msg import Transition

from spot_gripper_ros import suite_description as suite


def _actions(context):
    value = {a.name: LaunchConfiguration(a.name).perform(context)
             for a in suite.ROBOT_ARGUMENTS}
    config_dir = value['config_dir'] or os.path.join(
        FindPackageShare('spot_gripper').perform(context), 'config')
    actions = []
    for spec in suite.robot_nodes(config_dir, value['controller'], value['servo_port'],
                                  value['phasespace_port']):
        if not spec.lifecycle:
            actions.append(Node(package=suite.PACKAGE, executable=spec.executable,
                                output='screen', parameters=spec.launch_parameters(),
                                ros_arguments=['--enclave', spec.enclave]))
            continue
        bank = LifecycleNode(package=suite.PACKAGE, executable=spec.executable,
                             name=spec.executable, namespace='', output='screen',
                             parameters=spec.launch_parameters(),
                             ros_arguments=['--enclave', spec.enclave])
        actions.append(bank)
        if suite.parse_bool('activate', value['activate']):
            # Only the end of the configure this launch asks for (configuring -> inactive),
            # once: a deactivate (deactivating -> inactive) or a later cleanup and configure
            # must stay what the operator asked for.
            actions.append(RegisterEventHandler(OnStateTransition(
                target_lifecycle_node=bank, start_state='configuring', goal_state='inactive',
                handle_once=True,
                entities=[EmitEvent(event=ChangeState(
                    lifecycle_node_matcher=matches_action(bank),
                    transition_id=Transition.TRANSITION_ACTIVATE))])))
        actions.append(EmitEvent(event=ChangeState(
            lifecycle_node_matcher=matches_action(bank),
            transition_id=Transition.TRANSITION_CONFIGURE)))
    return actions


def generate_launch_description():
    """Return the robot bring-up."""
    return LaunchDescription(
        [DeclareLaunchArgument(a.name, default_value=a.default, description=a.description,
                               **({'choices': list(a.choices)} if a.choices else {}))
         for a in suite.ROBOT_ARGUMENTS] + [OpaqueFunction(function=_actions)])
