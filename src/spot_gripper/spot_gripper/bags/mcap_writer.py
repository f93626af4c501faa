"""The MCAP storage file of a bag, as rosbag2_storage_mcap writes it, readable after every write.

The file is the magic, a Header (profile ``ros2``), then the data section: Schema and Channel
records as topics are added, Metadata records (``rosbag2``, the bag's metadata as known), and
the messages in uncompressed Chunks, each followed by its Message Index records. Closing adds
the last Metadata record, Data End and the summary section: every Schema, Channel, Chunk Index
and Metadata Index (so each Metadata record written is indexed, the one written at open
included, as rosbag2 Jazzy's reader looks them up), the Statistics, the Summary Offsets and the
Footer, whose CRC is the summary's. Message records carry ``log_time`` and ``publish_time``,
``sequence`` 0, as rosbag2 writes them.

Until then, the file always ends in a provisional end (Data End, a Footer that names no
summary, the magic) written after each append and overwritten by the next one. So the file is a
complete MCAP file without a summary at every moment a write has succeeded (a reader scans it).
When a write fails (a full disk: ``ENOSPC``; a file size limit: ``EFBIG``), :meth:`McapStorage
.salvage` puts the provisional end back where the last whole record ended, over bytes the file
already holds, so it needs no free space; then the file holds everything up to the last chunk
written whole. :attr:`McapStorage.committed` counts what that is.
"""

from collections.abc import Mapping
import contextlib
from dataclasses import dataclass, field
import os
from pathlib import Path
from typing import BinaryIO
import zlib

from spot_gripper.bags import mcap

#: Records of one chunk before it is written (rosbag2_storage_mcap's default is 768 KiB).
CHUNK_BYTES = 768 * 1024
#: What ends the file between writes: Data End, a Footer naming no summary, the magic.
PROVISIONAL_END = (mcap.data_end_record() + mcap.footer_body(0, 0) + (0).to_bytes(4, 'little')
                   + mcap.MAGIC)


@dataclass
class Committed:
    """What a storage file holds for sure: messages per channel and their log-time range."""

    counts: dict[int, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None

    def add(self, counts: Mapping[int, int], start_ns: int, end_ns: int) -> None:
        """Count messages now on disk (per channel, log times from ``start_ns`` to ``end_ns``)."""
        for channel, count in counts.items():
            self.counts[channel] = self.counts.get(channel, 0) + count
        self.start_ns = start_ns if self.start_ns is None else min(self.start_ns, start_ns)
        self.end_ns = end_ns if self.end_ns is None else max(self.end_ns, end_ns)


@dataclass
class _Chunk:
    """The chunk being filled: its records, each channel's index entries, the time range."""

    records: bytearray = field(default_factory=bytearray)
    index: dict[int, list[tuple[int, int]]] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0


class McapStorage:
    """Write the MCAP file of a bag (see the module): schemas, channels, metadata, messages.

    Raises :class:`OSError` from the file as it comes (a full disk, a size limit, a missing
    folder); after one, only :meth:`salvage` is useful.
    """

    def __init__(self, path: Path, library: str) -> None:
        self.path = path
        self._file: BinaryIO = path.open('xb')
        self._end = 0  # where the provisional end starts: the end of the last whole record
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._metadata: list[tuple[int, int, str]] = []  # (offset, length, name)
        self._chunk = _Chunk()
        self.committed = Committed()
        try:
            self._append(mcap.MAGIC + mcap.header_record('ros2', library))
        except OSError:
            self.release()
            raise

    def _append(self, records: bytes) -> int:
        """Write ``records`` where the provisional end starts, then the end; return the offset."""
        offset = self._end
        self._file.seek(offset)
        self._file.write(records + PROVISIONAL_END)
        self._file.flush()
        self._end = offset + len(records)
        return offset

    def add_schema(self, schema_id: int, name: str, definition: str) -> None:
        """Write the Schema of a message type (``ros2msg`` definition text)."""
        record = mcap.schema_record(schema_id, name, 'ros2msg', definition.encode('utf-8'))
        self._append(record)
        self._schemas.append(record)

    def add_channel(self, channel_id: int, schema_id: int, topic: str,
                    metadata: Mapping[str, str]) -> None:
        """Write the Channel of a topic (``cdr``) with its metadata map."""
        record = mcap.channel_record(channel_id, schema_id, topic, 'cdr', metadata)
        self._append(record)
        self._channels.append(record)

    def write_metadata(self, name: str, pairs: Mapping[str, str]) -> None:
        """Write a Metadata record now (it is indexed in the summary)."""
        record = mcap.metadata_record(name, pairs)
        self._metadata.append((self._append(record), len(record), name))

    def write(self, channel_id: int, log_time_ns: int, publish_time_ns: int,
              data: bytes | memoryview) -> None:
        """Add one message to the chunk being filled; write the chunk once it is full."""
        chunk = self._chunk
        if not chunk.records:
            chunk.start_ns = chunk.end_ns = log_time_ns
        chunk.start_ns = min(chunk.start_ns, log_time_ns)
        chunk.end_ns = max(chunk.end_ns, log_time_ns)
        chunk.index.setdefault(channel_id, []).append((log_time_ns, len(chunk.records)))
        chunk.records += mcap.message_record(channel_id, log_time_ns, publish_time_ns, data)
        if len(chunk.records) >= CHUNK_BYTES:
            self.flush()

    def flush(self) -> None:
        """Write the chunk being filled (if it holds messages) and its message indexes."""
        chunk, self._chunk = self._chunk, _Chunk()
        if not chunk.records:
            return
        records = bytes(chunk.records)
        chunk_bytes = mcap.chunk_record(chunk.start_ns, chunk.end_ns, records,
                                        zlib.crc32(records))
        index_offsets: dict[int, int] = {}
        indexes = b''
        for channel_id in sorted(chunk.index):
            index_offsets[channel_id] = self._end + len(chunk_bytes) + len(indexes)
            indexes += mcap.message_index_record(channel_id, chunk.index[channel_id])
        offset = self._append(chunk_bytes + indexes)
        self._chunk_indexes.append(mcap.chunk_index_record(
            chunk.start_ns, chunk.end_ns, offset, len(chunk_bytes), index_offsets, len(indexes),
            len(records)))
        self.committed.add({c: len(entries) for c, entries in chunk.index.items()},
                           chunk.start_ns, chunk.end_ns)

    def close(self, name: str, pairs: Mapping[str, str]) -> None:
        """Write the last Metadata record, Data End, the summary and the Footer; close the file.

        Raises :class:`OSError` when they do not fit; :meth:`salvage` then leaves the file
        whole without a summary.
        """
        self.flush()
        self.write_metadata(name, pairs)
        data_end = mcap.data_end_record()
        summary_start = self._end + len(data_end)
        summary = b''
        groups: list[tuple[int, int, int]] = []  # (opcode, start, length)
        metadata_indexes = [mcap.metadata_index_record(*entry) for entry in self._metadata]
        counts = self.committed.counts
        statistics = mcap.statistics_record(
            sum(counts.values()), len(self._schemas), len(self._channels), len(self._metadata),
            len(self._chunk_indexes), self.committed.start_ns or 0, self.committed.end_ns or 0,
            dict(sorted(counts.items())))
        for opcode, records in ((mcap.SCHEMA, self._schemas), (mcap.CHANNEL, self._channels),
                                (mcap.CHUNK_INDEX, self._chunk_indexes),
                                (mcap.METADATA_INDEX, metadata_indexes),
                                (mcap.STATISTICS, [statistics])):
            if records:
                groups.append((opcode, summary_start + len(summary), sum(map(len, records))))
                summary += b''.join(records)
        offsets = b''.join(mcap.summary_offset_record(*group) for group in groups)
        footer = mcap.footer_body(summary_start, summary_start + len(summary))
        crc = zlib.crc32(summary + offsets + footer)
        self._file.seek(self._end)
        self._file.write(data_end + summary + offsets + footer + crc.to_bytes(4, 'little')
                         + mcap.MAGIC)
        self._file.truncate()
        self._file.close()

    def salvage(self) -> None:
        """After a failed write: end the file after its last whole record; keep it open.

        The provisional end goes back over bytes the file holds already (it was there before
        the failed write began), so this needs no free space. The chunk being filled is
        dropped; a later append (the summary of :meth:`close`) may still fit.
        """
        self.release()  # its buffer may still hold part of the failed write
        descriptor = os.open(self.path, os.O_WRONLY)
        try:
            os.pwrite(descriptor, PROVISIONAL_END, self._end)
            os.ftruncate(descriptor, self._end + len(PROVISIONAL_END))
        finally:
            os.close(descriptor)
        self._chunk = _Chunk()
        self._file = self.path.open('r+b')

    def release(self) -> None:
        """Close the file without writing anything more."""
        with contextlib.suppress(OSError):
            self._file.close()
