"""The MCAP record format, as far as the bag writer and the recovery of a cut file need it.

An MCAP file is the magic, then records: an opcode byte, the body's length (uint64, little
endian) and the body. In a body, integers are little endian, a string is its byte length
(uint32) and UTF-8 bytes, and a map is its byte length (uint32) and key/value string pairs
(https://mcap.dev/spec). A chunk's body holds further records, compressed or not.
"""

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

MAGIC = b'\x89MCAP0\r\n'

# Opcodes of the records used here.
HEADER = 0x01
SCHEMA = 0x03
CHANNEL = 0x04
MESSAGE = 0x05
CHUNK = 0x06
METADATA = 0x0C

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


def parse_message(body: memoryview) -> tuple[int, int, bytes]:
    """Return ``(channel id, log time ns, data)`` of a Message record."""
    fields = _Fields(body)
    channel_id = fields.integer(2)
    fields.take(4)  # sequence
    log_time = fields.integer(8)
    fields.take(8)  # publish time
    return channel_id, log_time, fields.rest()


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
