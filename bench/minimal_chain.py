"""The floor to compare the suite with: three plain rclpy processes doing the suite's hops.

- ``source``: a ``PointCloud2`` of ``--points`` markers (the mock's frame size, 20 bytes a
  point) on ``phasespace/markers`` at ``--rate`` Hz, stamped with the capture time;
- ``joints``: each marker frame -> a 4-joint ``JointState`` on ``joint_states`` (same stamp);
- ``command``: each ``joint_states`` -> a 4-joint ``JointState`` on ``actuator_bank/command``
  (same stamp).

Same topics and QoS (``qos_profile_sensor_data``) as the suite, so ``bench/suite.py`` measures
the chain with the same probe. ``--executor`` is one of :mod:`spot_gripper_ros.executors`'
kinds; ``--raw`` makes the relays take serialized messages and publish serialized messages
(reading the stamp, and for the markers the point count, straight from the CDR bytes), as a
node that only forwards can. Run by ``bench/suite.py``; by hand:

    python bench/minimal_chain.py source --rate 240 --executor events
"""

import argparse
import struct
import sys

from builtin_interfaces.msg import Time
import rclpy
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState, PointCloud2, PointField

from spot_gripper_ros.executors import EXECUTOR_KINDS, make_executor, spin_until_shutdown

ROLES = ('source', 'joints', 'command')
JOINTS = ['left_proximal', 'left_distal', 'right_proximal', 'right_distal']
CDR_HEADER = 4          # encapsulation: 2 bytes kind, 2 bytes options
STAMP = struct.Struct('<iI')   # builtin_interfaces/Time at the start of std_msgs/Header


def joint_state(stamp) -> JointState:
    """Return a 4-joint ``JointState`` with ``stamp``."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(JOINTS)
    msg.position = [0.1, 0.2, 0.3, 0.4]
    msg.velocity = [0.0] * 4
    msg.effort = [0.0] * 4
    return msg


class Source(Node):
    """Marker frames of a fixed size at a fixed rate."""

    def __init__(self, rate_hz: float, points: int) -> None:
        super().__init__('chain_source')
        self.msg = PointCloud2()
        self.msg.header.frame_id = 'phasespace'
        self.msg.height, self.msg.width = 1, points
        self.msg.fields = [PointField(name=n, offset=4 * i, count=1,
                                      datatype=PointField.UINT32 if n == 'id'
                                      else PointField.FLOAT32)
                           for i, n in enumerate(('x', 'y', 'z', 'id', 'cond'))]
        self.msg.point_step, self.msg.row_step = 20, 20 * points
        self.msg.data = bytes(20 * points)
        self.publisher = self.create_publisher(PointCloud2, 'phasespace/markers',
                                               qos_profile_sensor_data)
        self.create_timer(1.0 / rate_hz, self.on_timer)

    def on_timer(self) -> None:
        """Publish one frame stamped now."""
        self.msg.header.stamp = self.get_clock().now().to_msg()
        self.publisher.publish(self.msg)


class Relay(Node):
    """One hop: ``inbound`` messages -> a 4-joint ``JointState`` on ``outbound``, same stamp."""

    def __init__(self, name: str, inbound: str, inbound_type: type, outbound: str,
                 raw: bool) -> None:
        super().__init__(name)
        self.publisher = self.create_publisher(JointState, outbound, qos_profile_sensor_data)
        self.template = serialize_message(joint_state(Time()))
        self.create_subscription(inbound_type, inbound,
                                 self.on_raw if raw else self.on_message,
                                 qos_profile_sensor_data, raw=raw)

    def on_message(self, msg) -> None:
        """Answer a deserialized message."""
        if isinstance(msg, PointCloud2):
            _ = len(msg.data) // msg.point_step
        self.publisher.publish(joint_state(msg.header.stamp))

    def on_raw(self, data: bytes) -> None:
        """Answer a serialized message: its stamp copied into a serialized answer."""
        stamp = data[CDR_HEADER:CDR_HEADER + STAMP.size]
        self.publisher.publish(self.template[:CDR_HEADER] + stamp
                               + self.template[CDR_HEADER + STAMP.size:])


def build(role: str, rate_hz: float, points: int, raw: bool) -> Node:
    """Return the node of ``role``."""
    if role == 'source':
        return Source(rate_hz, points)
    if role == 'joints':
        return Relay('chain_joints', 'phasespace/markers', PointCloud2, 'joint_states', raw)
    return Relay('chain_command', 'joint_states', JointState, 'actuator_bank/command', raw)


def main() -> int:
    """Run one process of the chain until Ctrl-C or SIGTERM."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('role', choices=ROLES)
    parser.add_argument('--rate', type=float, default=240.0, help='source frame rate, Hz')
    parser.add_argument('--points', type=int, default=11, help='markers per frame')
    parser.add_argument('--executor', choices=EXECUTOR_KINDS, default=None)
    parser.add_argument('--raw', action='store_true', help='relays take and publish bytes')
    args = parser.parse_args()
    rclpy.init()
    node = build(args.role, args.rate, args.points, args.raw)
    executor = make_executor(args.executor)
    executor.add_node(node)
    print(f'{args.role} ready', flush=True)
    spin_until_shutdown(executor)
    executor.shutdown(timeout_sec=5.0)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
