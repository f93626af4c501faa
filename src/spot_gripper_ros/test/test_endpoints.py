"""A node's endpoints come from the description: its QoS, and nothing it does not list."""

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from spot_gripper_ros import endpoints, interface
from spot_gripper_ros.testing import Probe


def test_the_profile_is_the_descriptions_keep_last_depth():
    profile = endpoints.qos_profile(interface.LOOP_READER)
    assert (profile.history, profile.depth, profile.reliability, profile.durability) == (
        HistoryPolicy.KEEP_LAST, 30, ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE)
    assert endpoints.qos_profile(interface.RELIABLE_10).reliability == ReliabilityPolicy.RELIABLE


def test_a_parameter_sets_only_the_fields_the_description_gives_it():
    markers = interface.endpoint('phasespace_bridge', 'publishes', 'phasespace/markers').qos
    profile = endpoints.qos_profile(markers, reliability='best_effort', depth=3)
    assert (profile.reliability, profile.depth) == (ReliabilityPolicy.BEST_EFFORT, 3)
    with pytest.raises(ValueError, match='no depth parameter'):
        endpoints.qos_profile(interface.RELIABLE_10, depth=3)


def test_a_node_cannot_make_an_endpoint_the_description_lacks_or_of_another_type():
    with Probe('endpoints_probe') as probe:
        node = probe.node
        with pytest.raises(KeyError, match="joint_estimator publishes no topic 'gripper/x'"):
            endpoints.publisher(node, 'joint_estimator', 'gripper/x', JointState)
        with pytest.raises(TypeError, match='sensor_msgs/msg/JointState in spot_gripper_ros'):
            endpoints.publisher(node, 'joint_estimator', 'joint_states', PointCloud2)
        with pytest.raises(TypeError, match='std_srvs/srv/SetBool'):
            endpoints.service(node, 'joint_controller', '~/enable', Trigger, lambda q, r: r)
        with pytest.raises(KeyError, match='serves no service'):
            endpoints.service(node, 'maneuver', '~/enable', SetBool, lambda q, r: r)
        made = endpoints.publisher(node, 'joint_controller', '~/{joint}/state',
                                   Float64MultiArray, joint='left_distal')
        assert made.topic_name.endswith('/endpoints_probe/left_distal/state')
