"""The marker datagram: one PhaseSpace frame in one UDP datagram.

Little-endian layout (``docs/architecture.md``, "Wire format")::

    offset size  field
    0      4     magic    b"SPMK"
    4      2     version  uint16 = 1
    6      2     count    uint16 N (markers in this frame)
    8      8     frame    uint64, the PhaseSpace frame number
    16     8     time_us  int64, capture time in microseconds (server clock)
    24     20*N  N records: id uint32, cond float32, x, y, z float32 (mm, server axes)

:func:`decode` raises a :class:`DatagramError` subclass for anything else; each subclass has a
short ``reason`` that the bridge uses as its diagnostics counter name.
"""

from dataclasses import dataclass
import struct

import numpy as np
from numpy.typing import ArrayLike

MAGIC = b'SPMK'
VERSION = 1
HEADER = struct.Struct('<4sHHQq')
HEADER_SIZE = HEADER.size  # 24
RECORD_DTYPE = np.dtype([('id', '<u4'), ('cond', '<f4'), ('xyz', '<f4', (3,))])
RECORD_SIZE = RECORD_DTYPE.itemsize  # 20
MAX_UDP_PAYLOAD = 65507
#: The most markers a single IPv4 UDP datagram can carry.
MAX_MARKERS_PER_DATAGRAM = (MAX_UDP_PAYLOAD - HEADER_SIZE) // RECORD_SIZE
#: The default limit on markers per frame accepted by :func:`decode`.
DEFAULT_MAX_MARKERS = 512


class DatagramError(ValueError):
    """A datagram that is not a valid marker datagram."""

    reason = 'malformed'


class TruncatedDatagramError(DatagramError):
    """Shorter than the 24-byte header."""

    reason = 'truncated'


class BadMagicError(DatagramError):
    """The first four bytes are not ``b"SPMK"``."""

    reason = 'bad_magic'


class BadVersionError(DatagramError):
    """A version this decoder does not know."""

    reason = 'bad_version'


class TooManyMarkersError(DatagramError):
    """A marker count above the configured maximum."""

    reason = 'too_many_markers'


class SizeMismatchError(DatagramError):
    """The size is not 24 + 20 * count."""

    reason = 'size_mismatch'


#: Every reason :func:`decode` can report, for diagnostics that list all counters.
ERROR_REASONS: tuple[str, ...] = tuple(
    cls.reason for cls in (TruncatedDatagramError, BadMagicError, BadVersionError,
                           TooManyMarkersError, SizeMismatchError))


@dataclass(frozen=True)
class MarkerFrame:
    """One PhaseSpace frame as the server reports it.

    Attributes
    ----------
    frame
        The server's frame number (increases by one per frame).
    time_us
        Capture time on the server's clock, microseconds.
    ids
        Marker ids, ``uint32`` array of shape (N,).
    cond
        Marker condition, ``float32`` (N,); cond <= 0 means untracked.
    xyz_mm
        Positions in millimetres on the server's axes, ``float32`` (N, 3).

    """

    frame: int
    time_us: int
    ids: np.ndarray
    cond: np.ndarray
    xyz_mm: np.ndarray

    @classmethod
    def build(cls, frame: int, time_us: int, ids: ArrayLike, cond: ArrayLike,
              xyz_mm: ArrayLike) -> 'MarkerFrame':
        """Return a frame with the arrays converted to their wire types and shapes checked."""
        ids = np.asarray(ids, dtype=np.uint32).reshape(-1)
        cond = np.asarray(cond, dtype=np.float32).reshape(-1)
        xyz = np.asarray(xyz_mm, dtype=np.float32).reshape(-1, 3)
        if not (len(ids) == len(cond) == len(xyz)):
            raise ValueError(f'marker frame: {len(ids)} ids, {len(cond)} cond, {len(xyz)} points')
        return cls(int(frame), int(time_us), ids, cond, xyz)

    @property
    def count(self) -> int:
        """Return the number of markers."""
        return len(self.ids)

    @property
    def time_s(self) -> float:
        """Return the capture time in seconds (server clock)."""
        return self.time_us * 1e-6

    @property
    def tracked(self) -> np.ndarray:
        """Return a boolean mask of the tracked markers (cond > 0)."""
        return self.cond > 0


def encode(frame: MarkerFrame) -> bytes:
    """Return the datagram for ``frame``.

    Raises ``ValueError`` when a field does not fit the wire format (more markers than a
    datagram holds, a negative frame number, a time outside int64).
    """
    if frame.count > MAX_MARKERS_PER_DATAGRAM:
        raise ValueError(f'{frame.count} markers do not fit one datagram '
                         f'(at most {MAX_MARKERS_PER_DATAGRAM})')
    if not 0 <= frame.frame < 2**64:
        raise ValueError(f'frame number {frame.frame} outside uint64')
    if not -2**63 <= frame.time_us < 2**63:
        raise ValueError(f'time_us {frame.time_us} outside int64')
    records = np.empty(frame.count, dtype=RECORD_DTYPE)
    records['id'] = frame.ids
    records['cond'] = frame.cond
    records['xyz'] = np.asarray(frame.xyz_mm, dtype=np.float32).reshape(-1, 3)
    header = HEADER.pack(MAGIC, VERSION, frame.count, frame.frame, frame.time_us)
    return header + records.tobytes()


def decode(data: bytes | bytearray | memoryview,
           max_markers: int = DEFAULT_MAX_MARKERS) -> MarkerFrame:
    """Return the frame in datagram ``data``; raise a :class:`DatagramError` if it is not one.

    Parameters
    ----------
    data
        The datagram's bytes.
    max_markers
        The largest marker count accepted; a count above it raises :class:`TooManyMarkersError`
        (before the size is checked, so an absurd count is named as such).

    """
    view = memoryview(data).cast('B')
    if len(view) < HEADER_SIZE:
        raise TruncatedDatagramError(
            f'{len(view)} bytes, shorter than the {HEADER_SIZE}-byte header')
    magic, version, count, frame, time_us = HEADER.unpack_from(view)
    if magic != MAGIC:
        raise BadMagicError(f'magic {bytes(magic)!r}, expected {MAGIC!r}')
    if version != VERSION:
        raise BadVersionError(f'version {version}, this decoder reads version {VERSION}')
    if count > max_markers:
        raise TooManyMarkersError(f'{count} markers, more than the maximum {max_markers}')
    expected = HEADER_SIZE + RECORD_SIZE * count
    if len(view) != expected:
        raise SizeMismatchError(f'{len(view)} bytes for {count} markers, expected {expected}')
    records = np.frombuffer(view, dtype=RECORD_DTYPE, count=count, offset=HEADER_SIZE)
    return MarkerFrame(frame, time_us, records['id'].copy(), records['cond'].copy(),
                       records['xyz'].copy())
