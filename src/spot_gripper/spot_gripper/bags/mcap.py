"""The MCAP record format, as far as the bag writer and the recovery of a cut file need it.

An MCAP file is the magic, then records: an opcode byte, the body's length (uint64, little
endian) and the body. In a body, integers are little endian, a string is its byte length
(uint32) and UTF-8 bytes, and a map is its byte length (uint32) and key/value pairs
(https://mcap.dev/spec). A chunk's body holds further records, compressed or not. The
``*_record`` functions encode the records the bag writer (:mod:`.mcap_writer`) writes; the
``parse_*`` functions read the ones the recovery needs.
"""

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass

MAGIC = b'\x89MCAP0\r\n'

# Opcodes of the records used here.
HEADER = 0x01
FOOTER = 0x02
SCHEMA = 0x03
CHANNEL = 0x04
MESSAGE = 0x05
CHUNK = 0x06
MESSAGE_INDEX = 0x07
CHUNK_INDEX = 0x08
STATISTICS = 0x0B
METADATA = 0x0C
METADATA_INDEX = 0x0D
SUMMARY_OFFSET = 0x0E
DATA_END = 0x0F

_LENGTH = 8  # bytes of a record's body length


class McapFormatError(ValueError):
    """A record's body is shorter than its fields or a string is not UTF-8."""


def encode_string(text: str) -> bytes:
    """Return ``text`` as an MCAP string (length, UTF-8 bytes)."""
    data = text.encode('utf-8')
    return len(data).to_bytes(4, 'little') + data


def encode_pairs(pairs: Mapping[str, str]) -> bytes:
    """Return the key/value strings of an MCAP map, without the map's own length."""
    return b''.join(encode_string(key) + encode_string(value) for key, value in pairs.items())


def encode_record(opcode: int, body: bytes) -> bytes:
    """Return one record: opcode, body length, body."""
    return bytes([opcode]) + len(body).to_bytes(_LENGTH, 'little') + body


def metadata_record(name: str, pairs: Mapping[str, str]) -> bytes:
    """Return a Metadata record: a name and a map."""
    body = encode_pairs(pairs)
    return encode_record(METADATA, encode_string(name) + len(body).to_bytes(4, 'little') + body)


def _u16(value: int) -> bytes:
    return value.to_bytes(2, 'little')


def _u32(value: int) -> bytes:
    return value.to_bytes(4, 'little')


def _u64(value: int) -> bytes:
    return value.to_bytes(8, 'little')


def header_record(profile: str, library: str) -> bytes:
    """Return the Header record: the profile (``ros2`` for rosbag2) and the writing library."""
    return encode_record(HEADER, encode_string(profile) + encode_string(library))


def schema_record(schema_id: int, name: str, encoding: str, data: bytes) -> bytes:
    """Return a Schema record: a message type and its definition."""
    return encode_record(SCHEMA, _u16(schema_id) + encode_string(name) + encode_string(encoding)
                         + _u32(len(data)) + data)


def channel_record(channel_id: int, schema_id: int, topic: str, message_encoding: str,
                   metadata: Mapping[str, str]) -> bytes:
    """Return a Channel record: a topic, its schema and its metadata map."""
    pairs = encode_pairs(metadata)
    return encode_record(CHANNEL, _u16(channel_id) + _u16(schema_id) + encode_string(topic)
                         + encode_string(message_encoding) + _u32(len(pairs)) + pairs)


def message_record(channel_id: int, log_time_ns: int, publish_time_ns: int,
                   data: bytes | memoryview) -> bytes:
    """Return a Message record (sequence 0, as rosbag2 writes it)."""
    return encode_record(MESSAGE, _u16(channel_id) + _u32(0) + _u64(log_time_ns)
                         + _u64(publish_time_ns) + bytes(data))


def chunk_record(start_ns: int, end_ns: int, records: bytes, crc: int) -> bytes:
    """Return an uncompressed Chunk record of ``records`` (their CRC-32 ``crc``)."""
    return encode_record(CHUNK, _u64(start_ns) + _u64(end_ns) + _u64(len(records)) + _u32(crc)
                         + encode_string('') + _u64(len(records)) + records)


def message_index_record(channel_id: int, entries: Iterable[tuple[int, int]]) -> bytes:
    """Return a Message Index record: ``(log time ns, offset in the chunk)`` of one channel."""
    body = b''.join(_u64(time_ns) + _u64(offset) for time_ns, offset in entries)
    return encode_record(MESSAGE_INDEX, _u16(channel_id) + _u32(len(body)) + body)


def chunk_index_record(start_ns: int, end_ns: int, chunk_offset: int, chunk_length: int,
                       index_offsets: Mapping[int, int], index_length: int,
                       records_size: int) -> bytes:
    """Return the Chunk Index record of an uncompressed chunk written at ``chunk_offset``."""
    offsets = b''.join(_u16(channel) + _u64(offset) for channel, offset in index_offsets.items())
    return encode_record(CHUNK_INDEX, _u64(start_ns) + _u64(end_ns) + _u64(chunk_offset)
                         + _u64(chunk_length) + _u32(len(offsets)) + offsets
                         + _u64(index_length) + encode_string('') + _u64(records_size)
                         + _u64(records_size))


def metadata_index_record(offset: int, length: int, name: str) -> bytes:
    """Return the Metadata Index record of a Metadata record at ``offset``."""
    return encode_record(METADATA_INDEX, _u64(offset) + _u64(length) + encode_string(name))


def statistics_record(message_count: int, schema_count: int, channel_count: int,
                      metadata_count: int, chunk_count: int, start_ns: int, end_ns: int,
                      channel_counts: Mapping[int, int]) -> bytes:
    """Return the Statistics record (no attachments)."""
    counts = b''.join(_u16(channel) + _u64(count) for channel, count in channel_counts.items())
    return encode_record(STATISTICS, _u64(message_count) + _u16(schema_count)
                         + _u32(channel_count) + _u32(0) + _u32(metadata_count)
                         + _u32(chunk_count) + _u64(start_ns) + _u64(end_ns)
                         + _u32(len(counts)) + counts)


def summary_offset_record(opcode: int, start: int, length: int) -> bytes:
    """Return the Summary Offset record of the group of ``opcode`` records in the summary."""
    return encode_record(SUMMARY_OFFSET, bytes([opcode]) + _u64(start) + _u64(length))


def data_end_record() -> bytes:
    """Return the Data End record (no data section CRC)."""
    return encode_record(DATA_END, _u32(0))


def footer_body(summary_start: int, summary_offset_start: int) -> bytes:
    """Return the Footer record up to its CRC field (the summary CRC covers these bytes)."""
    return bytes([FOOTER]) + _u64(8 + 8 + 4) + _u64(summary_start) + _u64(summary_offset_start)


def iter_records(view: memoryview) -> Iterator[tuple[int, memoryview]]:
    """Yield ``(opcode, body)`` of the whole records of ``view``; stop at one cut short."""
    offset = 0
    while offset + 1 + _LENGTH <= len(view):
        length = int.from_bytes(view[offset + 1:offset + 1 + _LENGTH], 'little')
        start = offset + 1 + _LENGTH
        if start + length > len(view):
            return  # the record the writer was writing when it stopped
        yield view[offset], view[start:start + length]
        offset = start + length


class _Fields:
    """Reads the fields of one record body in order."""

    def __init__(self, body: memoryview) -> None:
        self.body = body
        self.offset = 0

    def take(self, size: int) -> memoryview:
        end = self.offset + size
        if end > len(self.body):
            raise McapFormatError(f'a record of {len(self.body)} bytes is too short for its '
                                  'fields')
        field, self.offset = self.body[self.offset:end], end
        return field

    def integer(self, size: int) -> int:
        return int.from_bytes(self.take(size), 'little')

    def string(self) -> str:
        try:
            return bytes(self.take(self.integer(4))).decode('utf-8')
        except UnicodeDecodeError as error:
            raise McapFormatError(f'a string is not UTF-8: {error}') from error

    def pairs(self) -> dict[str, str]:
        inner = _Fields(self.take(self.integer(4)))
        result = {}
        while inner.offset < len(inner.body):
            key = inner.string()
            result[key] = inner.string()
        return result

    def rest(self) -> bytes:
        return bytes(self.body[self.offset:])


def header_profile(body: memoryview) -> str:
    """Return the profile of a Header record (``ros2`` for a rosbag2 file)."""
    return _Fields(body).string()


@dataclass(frozen=True)
class SchemaRecord:
    """A Schema record: the message type and its definition."""

    schema_id: int
    name: str


def parse_schema(body: memoryview) -> SchemaRecord:
    """Return the id and name of a Schema record."""
    fields = _Fields(body)
    return SchemaRecord(fields.integer(2), fields.string())


@dataclass(frozen=True)
class ChannelRecord:
    """A Channel record: a topic, its schema and its metadata map."""

    channel_id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


def parse_channel(body: memoryview) -> ChannelRecord:
    """Return the fields of a Channel record."""
    fields = _Fields(body)
    return ChannelRecord(fields.integer(2), fields.integer(2), fields.string(), fields.string(),
                   fields.pairs())


def parse_message(body: memoryview) -> tuple[int, int, int, bytes]:
    """Return ``(channel id, log time ns, publish time ns, data)`` of a Message record."""
    fields = _Fields(body)
    channel_id = fields.integer(2)
    fields.take(4)  # sequence
    log_time = fields.integer(8)
    publish_time = fields.integer(8)
    return channel_id, log_time, publish_time, fields.rest()


def parse_chunk(body: memoryview) -> tuple[str, memoryview]:
    """Return ``(compression, records)`` of a Chunk record (records still compressed)."""
    fields = _Fields(body)
    fields.take(8 + 8 + 8 + 4)  # start time, end time, uncompressed size, crc
    compression = fields.string()
    return compression, fields.take(fields.integer(8))


def parse_metadata(body: memoryview) -> tuple[str, dict[str, str]]:
    """Return ``(name, map)`` of a Metadata record."""
    fields = _Fields(body)
    return fields.string(), fields.pairs()
