"""Reading and writing rosbag2 bags (MCAP and sqlite3) without a ROS install.

Bags are read with ``rosbags`` and written by :mod:`~spot_gripper.bags.writer`, with the
ROS 2 Jazzy type store, so a bag written here is what ``ros2 bag play`` on Jazzy reads
(metadata version 9), and a bag made by ``ros2 bag record`` (either storage) reads here the
same. Four parts:

- :mod:`~spot_gripper.bags.writer`: :class:`BagWriter`, message by message, with the
  metadata as rosbag2 Jazzy writes it, on disk from the start, and a bag that reads back
  even when the disk fills (the MCAP file itself: :mod:`~spot_gripper.bags.mcap_writer`);
- :mod:`~spot_gripper.bags.reading`: :class:`BagReader` (:func:`iter_messages` yields
  :class:`BagMessage`: topic, type, receive time, decoded message);
- :mod:`~spot_gripper.bags.runs`: the project's JointState topics as numpy arrays
  (:func:`read_joint_states`, :func:`read_stamps`) and one joint's experiment run
  (:func:`read_joint_run`, :func:`write_joint_run`);
- :mod:`~spot_gripper.bags.recovery`: :func:`recover_bag` rebuilds a bag whose recorder was
  killed, metadata included.

Decoding copes with other writers' bytes: a message whose CDR ends in an empty float64 array
(e.g. a ``JointState`` with an empty ``effort``, as rclpy serialises it) carries up to 7
trailing padding bytes that rosbags' strict decoder rejects; such a message is decoded again
without them and counted in :attr:`BagReader.repaired`. A message that still does not decode
is counted in :attr:`BagReader.dropped` and skipped, never guessed.
"""

from spot_gripper.bags.reading import (
    BagReader,
    BagSource,
    iter_messages,
    opened_bag,
)
from spot_gripper.bags.recovery import recover_bag
from spot_gripper.bags.runs import (
    JointRun,
    JointSeries,
    joint_state_message,
    read_joint_run,
    read_joint_states,
    read_joint_topics,
    read_stamp_topics,
    read_stamps,
    write_joint_run,
)
from spot_gripper.bags.storage import (
    STORAGES,
    BagError,
    BagMessage,
)
from spot_gripper.bags.writer import BagWriter

__all__ = [
    'STORAGES', 'BagError', 'BagMessage', 'BagReader', 'BagSource', 'BagWriter', 'JointRun',
    'JointSeries', 'iter_messages', 'joint_state_message', 'opened_bag', 'read_joint_run',
    'read_joint_states', 'read_joint_topics', 'read_stamp_topics', 'read_stamps',
    'recover_bag', 'write_joint_run',
]
