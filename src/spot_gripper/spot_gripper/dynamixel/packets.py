"""Dynamixel packet framing: Protocol 2.0 (CRC-16, byte stuffing) and Protocol 1.0 (checksum).

The driver talks through dynamixel-sdk; this module is the independent implementation the bus
emulator uses to parse instruction packets and build status packets, and that the tests use
to check the SDK's bytes.

Protocol 2.0: ``FF FF FD 00 | ID | LEN_L LEN_H | INST | params | CRC_L CRC_H`` with LEN =
stuffed params + 3. CRC-16: polynomial 0x8005, initial value 0, no reflection, over everything
from the header to the last (stuffed) parameter. Stuffing: every ``FF FF FD`` inside INST and
params gets an extra ``FD``.

Protocol 1.0: ``FF FF | ID | LEN | INST | params | CHK`` with LEN = params + 2 and
CHK = ~(ID + LEN + INST + sum(params)) & 0xFF.
"""

from collections.abc import Iterator
from dataclasses import dataclass

HEADER2 = b'\xff\xff\xfd\x00'
HEADER1 = b'\xff\xff'
STATUS_INSTRUCTION = 0x55

PING = 0x01
READ = 0x02
WRITE = 0x03
REG_WRITE = 0x04
ACTION = 0x05
FACTORY_RESET = 0x06
REBOOT = 0x08
CLEAR = 0x10
SYNC_READ = 0x82
SYNC_WRITE = 0x83
FAST_SYNC_READ = 0x8A
BULK_READ = 0x92
BULK_WRITE = 0x93

_MAX_LENGTH2 = 1024  # longest packet the emulator accepts (the SDK's limit is 1024 too)


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
        table.append(crc)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray) -> int:
    """Return the Protocol 2.0 CRC-16 (poly 0x8005, init 0, not reflected) of ``data``."""
    crc = 0
    for byte in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert an ``FD`` after every ``FF FF FD`` in ``body`` (instruction and parameters)."""
    out = bytearray()
    for byte in body:
        out.append(byte)
        if byte == 0xFD and out[-3:-1] == b'\xff\xff' and len(out) >= 3:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Remove the ``FD`` stuffed after each ``FF FF FD`` (inverse of :func:`stuff`)."""
    out = bytearray()
    index = 0
    while index < len(body):
        byte = body[index]
        out.append(byte)
        if byte == 0xFD and len(out) >= 3 and out[-3:-1] == b'\xff\xff' \
                and index + 1 < len(body) and body[index + 1] == 0xFD:
            index += 1  # skip the stuffed byte
        index += 1
    return bytes(out)


def packet2(servo_id: int, instruction: int, params: bytes = b'') -> bytes:
    """Build a Protocol 2.0 packet (instruction or status) with stuffing and CRC."""
    body = stuff(bytes([instruction]) + bytes(params))
    length = len(body) + 2
    frame = HEADER2 + bytes([servo_id, length & 0xFF, length >> 8]) + body
    crc = crc16(frame)
    return frame + bytes([crc & 0xFF, crc >> 8])


def status2(servo_id: int, error: int, params: bytes = b'') -> bytes:
    """Build a Protocol 2.0 status packet: instruction 0x55, error byte, parameters."""
    return packet2(servo_id, STATUS_INSTRUCTION, bytes([error]) + bytes(params))


def checksum1(data: bytes) -> int:
    """Return the Protocol 1.0 checksum of ``ID LEN INST params``."""
    return ~sum(data) & 0xFF


def packet1(servo_id: int, instruction: int, params: bytes = b'') -> bytes:
    """Build a Protocol 1.0 packet; for a status packet ``instruction`` is the error byte."""
    core = bytes([servo_id, len(params) + 2, instruction]) + bytes(params)
    return HEADER1 + core + bytes([checksum1(core)])


@dataclass(frozen=True)
class Packet:
    """A received packet.

    ``instruction`` is the instruction (or, for a 1.0 status packet, the error byte);
    ``params`` are unstuffed; ``valid`` is False when the CRC or checksum did not match.
    """

    servo_id: int
    instruction: int
    params: bytes
    valid: bool = True


class PacketReader:
    """Split a byte stream into packets of one protocol (2.0 or 1.0).

    Feed bytes with :meth:`feed`; iterate :meth:`packets` for the complete ones. Bytes that do
    not start a header are skipped; a packet with a bad CRC or checksum comes out with
    ``valid=False`` so the caller can answer with a CRC/checksum error.
    """

    def __init__(self, protocol: float) -> None:
        self.protocol = float(protocol)
        self._buffer = bytearray()
        self.skipped_bytes = 0

    def feed(self, data: bytes) -> None:
        """Append received bytes."""
        self._buffer.extend(data)

    def packets(self) -> Iterator[Packet]:
        """Yield every complete packet in the buffer, consuming it."""
        while True:
            packet = self._next2() if self.protocol == 2.0 else self._next1()
            if packet is None:
                return
            yield packet

    def _skip_to(self, header: bytes) -> bool:
        start = self._buffer.find(header)
        if start < 0:
            keep = len(header) - 1
            dropped = max(0, len(self._buffer) - keep)
            self.skipped_bytes += dropped
            del self._buffer[:dropped]
            return False
        self.skipped_bytes += start
        del self._buffer[:start]
        return True

    def _next2(self) -> Packet | None:
        while self._skip_to(HEADER2):
            if len(self._buffer) < 7:
                return None
            length = self._buffer[5] | (self._buffer[6] << 8)
            if length < 3 or length > _MAX_LENGTH2:
                self.skipped_bytes += 1
                del self._buffer[:1]
                continue
            total = 7 + length
            if len(self._buffer) < total:
                return None
            frame = bytes(self._buffer[:total])
            del self._buffer[:total]
            received_crc = frame[-2] | (frame[-1] << 8)
            body = unstuff(frame[7:-2])
            return Packet(frame[4], body[0], body[1:], crc16(frame[:-2]) == received_crc)
        return None

    def _next1(self) -> Packet | None:
        while self._skip_to(HEADER1):
            # FF FF FF ...: the first FF is noise before the real header
            if len(self._buffer) >= 3 and self._buffer[2] == 0xFF:
                self.skipped_bytes += 1
                del self._buffer[:1]
                continue
            if len(self._buffer) < 4:
                return None
            length = self._buffer[3]
            if length < 2:
                self.skipped_bytes += 1
                del self._buffer[:1]
                continue
            total = 4 + length
            if len(self._buffer) < total:
                return None
            frame = bytes(self._buffer[:total])
            del self._buffer[:total]
            valid = checksum1(frame[2:-1]) == frame[-1]
            return Packet(frame[2], frame[4], frame[5:-1], valid)
        return None
