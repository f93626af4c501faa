"""The CDR layout the suite reads and writes by hand: offsets, alignment, packed integers.

A serialized message (as ``raw=True`` subscriptions take it and the templates of
:mod:`spot_gripper_ros.messages` and :mod:`spot_gripper_ros.marker_messages` write it) starts
with the 4-byte encapsulation header (``00 01``: little-endian CDR), and alignment counts
from its end (:data:`CDR_ORIGIN`). A ``std_msgs/Header`` comes first: int32 sec, uint32
nanosec, the frame_id as a uint32 length (with the NUL) and its bytes.
"""

import struct

#: The encapsulation header's first two bytes for little-endian CDR.
CDR_LITTLE_ENDIAN = b'\x00\x01'
#: Where the message starts, after the encapsulation header; alignment counts from here.
CDR_ORIGIN = 4
#: A header's stamp (sec, nanosec) and the length of its frame_id.
STAMP_AND_NAME_LENGTH = struct.Struct('<iII')
#: Two uint32 (e.g. a cloud's height and width).
TWO_UINT32 = struct.Struct('<II')
#: One uint32 (a length or a count).
UINT32 = struct.Struct('<I')


def aligned(position: int) -> int:
    """Return ``position`` moved up to the next 4-byte boundary of the CDR stream."""
    return position + (-(position - CDR_ORIGIN)) % 4


def aligned8(position: int) -> int:
    """Return ``position`` moved up to the next 8-byte boundary of the CDR stream."""
    return position + (-(position - CDR_ORIGIN)) % 8
