"""Header stamps as plain numbers: the home of the stamp arithmetic (standard library only).

Every ``header.stamp`` of the suite is the PhaseSpace capture time of the frame the message
derives from (``docs/architecture.md``, "Stamps"), so nodes match messages by their stamps:
the mock's lockstep waits for the command stamped exactly t_k. Exact matching needs integer
nanoseconds, not float seconds. The functions take anything with ``sec`` and ``nanosec``
attributes (``builtin_interfaces/Time``, the rosbags library's ``Time``), so the core reads
stamps without importing ROS; :mod:`spot_gripper_ros.messages` builds the ROS messages.
"""

from typing import Protocol

NANOSECONDS_PER_SECOND = 1_000_000_000


class Stamp(Protocol):
    """What a stamp offers: whole seconds and the nanoseconds past them."""

    sec: int
    nanosec: int


def stamp_nanoseconds(stamp: Stamp) -> int:
    """Return a stamp as integer nanoseconds (exact, for matching stamps)."""
    return stamp.sec * NANOSECONDS_PER_SECOND + stamp.nanosec
