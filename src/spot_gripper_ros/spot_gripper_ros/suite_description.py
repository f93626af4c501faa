"""The suite as the launch files see it: one import for the vocabulary, interface and bring-ups.

The launch files under ``launch/`` run in the Pi's system Python (no numpy, scipy or yaml) and
import only this module of the project (``test/test_launch_files.py`` guards it). It holds no
code of its own: each concern lives in its module, all standard library, and is re-exported
here under the names the launch files, the launcher and the tests use:

- :mod:`spot_gripper.topics`: the topic graph's vocabulary (names ``*_TOPIC``, types
  ``*_TYPE``, ``RECORDED_TOPICS``, the enumerations);
- :mod:`spot_gripper_ros.interface`: every node's endpoints, QoS and services (``NODES``);
- :mod:`spot_gripper_ros.launch_arguments`: the bring-ups' arguments and their parsing;
- :mod:`spot_gripper_ros.bringups`: the robot, experiment and mock node lists;
- :mod:`spot_gripper_ros.launch_events`: how a launch ends (the maneuver, the recording);
- :mod:`spot_gripper_ros.rosbag2_command`: the ``ros2 bag record`` command.
"""

# ruff: noqa: F401 (re-exports)
from spot_gripper.topics import (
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
from spot_gripper_ros.bringups import (
    NodeSpec,
    devices_endpoints,
    maneuver_node,
    mock_nodes,
    recorder_node,
    robot_nodes,
    suite_nodes,
)
from spot_gripper_ros.interface import ENCLAVE_ROOT, NODES, PACKAGE, NodeInterface, Topic
from spot_gripper_ros.launch_arguments import (
    BOOLEANS,
    EXPERIMENT_ARGUMENTS,
    LAUNCH_FILES,
    MOCK_ARGUMENTS,
    MOCK_MANEUVERS,
    MOCK_MODES,
    NO_MANEUVER,
    RECORDERS,
    ROBOT_ARGUMENTS,
    Argument,
    check_choice,
    parse_bool,
    parse_float,
    parse_port,
)
from spot_gripper_ros.launch_events import LaunchFailedError, maneuver_ended, recording_ended
from spot_gripper_ros.rosbag2_command import (
    RECORDER_STORAGE,
    ros2_bag_record,
    rosbag2_installed,
)
