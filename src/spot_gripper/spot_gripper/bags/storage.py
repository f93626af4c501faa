"""What reading and writing bags share: the type store, the metadata's form, the errors.

Bags are rosbag2 bags as Jazzy writes them (metadata version 9, the Jazzy message types and
their RIHS01 hashes); :mod:`.writer` writes them, :mod:`.reading` reads them (and any other
writer's), :mod:`.recovery` rebuilds one whose writer was killed.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
import os
from typing import Any

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys import Stores, get_typestore
import yaml

from spot_gripper.stamps import nanoseconds, to_seconds

#: Storage plugins a bag can be written with (``ros2 bag record -s ...``).
STORAGES: tuple[str, ...] = ('mcap', 'sqlite3')

#: The ROS 2 Jazzy message types (definitions and RIHS01 hashes as Jazzy has them).
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

#: The rosbag2 metadata version written (Jazzy's).
METADATA_VERSION = 9

#: The ROS distribution a bag names when ``ROS_DISTRO`` is not set: the one its types are.
DEFAULT_ROS_DISTRO = 'jazzy'

#: Name of the MCAP metadata record, and the key in it, that hold the bag's metadata.
MCAP_METADATA_NAME = 'rosbag2'
MCAP_METADATA_KEY = 'serialized_metadata'

#: The largest ``metadata.yaml`` read (a bag of a thousand topics holds about 2 MB).
MAX_METADATA_BYTES = 16 << 20

#: An infinite QoS duration as rosbag2 Jazzy writes it: RMW_DURATION_INFINITE (int64 max ns)
#: as seconds and nanoseconds (Foxy's rmw wrote 2147483647 / 4294967295; readers take both).
INFINITE_QOS_TIME = QosTime(9223372036, 854775807)

#: What a publisher of the project's nodes offers on its JointState topics (rclpy's default
#: profile: reliable, volatile, keep last 10) as the graph reports it to a recorder, and so as
#: ``ros2 bag record`` writes it: history and depth are not discovered (unknown, 0).
NODE_PUBLISHER_QOS = Qos(
    history=QosHistory.UNKNOWN, depth=0, reliability=QosReliability.RELIABLE,
    durability=QosDurability.VOLATILE, deadline=INFINITE_QOS_TIME, lifespan=INFINITE_QOS_TIME,
    liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=INFINITE_QOS_TIME,
    avoid_ros_namespace_conventions=False)


class BagError(RuntimeError):
    """A bag cannot be opened, written, or lacks what was asked of it."""


@dataclass(frozen=True)
class BagMessage:
    """One decoded message of a bag.

    Attributes
    ----------
    topic
        Fully qualified topic name as recorded (e.g. ``/joint_states``).
    msgtype
        Message type, e.g. ``sensor_msgs/msg/JointState``.
    receive_time
        The bag's log time of the message, s (when the recorder received it).
    message
        The decoded message (a ``rosbags`` message object, fields as in ROS).

    """

    topic: str
    msgtype: str
    receive_time: float
    message: Any


def stamp_seconds(message: Any) -> float:
    """Return ``message.header.stamp`` as float seconds (NaN when it has no header)."""
    header = getattr(message, 'header', None)
    if header is None:
        return math.nan
    return to_seconds(header.stamp)


def seconds_to_ns(seconds: float) -> int:
    """Return float seconds (>= 0) as integer nanoseconds, the bag's time unit."""
    time_ns = nanoseconds(seconds)
    if time_ns < 0:
        raise ValueError(f'a bag time cannot be negative: {seconds!r} s')
    return time_ns


def bag_ros_distro() -> str:
    """Return the ROS distribution a new bag names: ``$ROS_DISTRO``, else ``jazzy``."""
    return os.environ.get('ROS_DISTRO', '').strip() or DEFAULT_ROS_DISTRO


def qos_text(qos: Sequence[Qos]) -> str:
    """Return offered QoS profiles as rosbag2 stores them in a storage file (a YAML list)."""
    return yaml.safe_dump(dump_qos_v9(list(qos)), sort_keys=False).strip()


def metadata_text(metadata: Mapping[str, Any]) -> str:
    """Return bag metadata (the body of ``rosbag2_bagfile_information``) as YAML."""
    return yaml.safe_dump(dict(metadata), sort_keys=False, default_flow_style=False)


def one_line(error: Exception) -> str:
    """Return an error's message on one line (a YAML or reader error may span several)."""
    return ' '.join(str(error).split())
