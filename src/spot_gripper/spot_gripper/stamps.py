"""Header stamps as plain numbers: the home of the stamp arithmetic (standard library only).

Every ``header.stamp`` of the suite is the PhaseSpace capture time of the frame the message
derives from (``docs/architecture.md``, "Stamps"), so nodes match messages by their stamps:
the mock's lockstep waits for the command stamped exactly t_k. Exact matching needs integer
nanoseconds, not float seconds. The functions take anything with ``sec`` and ``nanosec``
attributes (``builtin_interfaces/Time``, the rosbags library's ``Time``, :class:`StampFields`),
so the core reads and builds stamps without importing ROS; ``spot_gripper_ros.messages``
wraps :func:`stamp_fields` into the ROS message (``to_stamp``).
"""

from typing import NamedTuple, Protocol

NANOSECONDS_PER_SECOND = 1_000_000_000

#: Stamps are earlier than this (s): ``builtin_interfaces/Time.sec`` is an int32 (2038).
STAMP_LIMIT_S = 2.0 ** 31


class Stamp(Protocol):
    """What a stamp offers: whole seconds and the nanoseconds past them (read only here)."""

    @property
    def sec(self) -> int:
        """Whole seconds."""

    @property
    def nanosec(self) -> int:
        """Nanoseconds past ``sec``, < 1e9."""


class StampFields(NamedTuple):
    """The two fields of a stamp as plain integers: ``sec`` and ``nanosec`` (< 1e9)."""

    sec: int
    nanosec: int


def is_time(stamp: Stamp) -> bool:
    """Return whether a stamp from the network is a time: ``sec >= 0``, ``nanosec < 1e9``.

    ``sec`` is an int32 on the wire, so a negative one is a broken or foreign publisher's,
    never a capture or simulated time of the suite; nodes drop and count such stamps.
    """
    return stamp.sec >= 0 and 0 <= stamp.nanosec < NANOSECONDS_PER_SECOND


def stamp_nanoseconds(stamp: Stamp) -> int:
    """Return a stamp as integer nanoseconds (exact, for matching stamps)."""
    return stamp.sec * NANOSECONDS_PER_SECOND + stamp.nanosec


def to_seconds(stamp: Stamp) -> float:
    """Return a stamp as float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def nanoseconds(seconds: float) -> int:
    """Return float seconds as integer nanoseconds, rounded to the nearest."""
    return int(round(seconds * 1e9))


def from_nanoseconds(time_ns: int) -> float:
    """Return integer nanoseconds (a stamp's, a bag's log time) as float seconds."""
    return time_ns * 1e-9


def stamp_fields(seconds: float) -> tuple[int, int]:
    """Return float seconds in [0, :data:`STAMP_LIMIT_S`) as a stamp's ``(sec, nanosec)``.

    Raises ``ValueError`` for anything else (NaN included) rather than let the int32 seconds
    wrap into a negative or early stamp on the wire.
    """
    if not 0.0 <= seconds < STAMP_LIMIT_S:
        raise ValueError(f'a stamp must be a time in [0, {STAMP_LIMIT_S:.0f}) s, '
                         f'got {seconds!r}')
    return divmod(nanoseconds(seconds), NANOSECONDS_PER_SECOND)  # a plain tuple: per message
