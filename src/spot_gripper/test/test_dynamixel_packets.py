"""Protocol framing: the CRC check values of the e-Manual, stuffing, and agreement with the SDK."""

import dynamixel_sdk as sdk
from hypothesis import given
from hypothesis import strategies as st
import pytest

from spot_gripper.dynamixel import packets as pk
from spot_gripper.dynamixel.control_table import (
    from_direction_bit,
    to_direction_bit,
    to_signed,
    to_unsigned,
)


class CapturePort:
    """The part of a PortHandler the SDK's txPacket uses; keeps what would go on the wire."""

    def __init__(self) -> None:
        self.is_using = False
        self.sent = b''

    def clearPort(self) -> None:  # noqa: N802 - SDK interface
        pass

    def writePort(self, packet) -> int:  # noqa: N802 - SDK interface
        self.sent = bytes(packet)
        return len(packet)


def sdk_bytes(protocol: float, servo_id: int, instruction: int, params: bytes) -> bytes:
    """Return the bytes dynamixel-sdk puts on the wire for an instruction packet."""
    handler = sdk.PacketHandler(protocol)
    port = CapturePort()
    if protocol == 2.0:
        packet = [0] * (10 + len(params))
        packet[4] = servo_id
        packet[5] = (len(params) + 3) & 0xFF
        packet[6] = (len(params) + 3) >> 8
        packet[7] = instruction
        packet[8:8 + len(params)] = list(params)
    else:
        packet = [0] * (6 + len(params))
        packet[2] = servo_id
        packet[3] = len(params) + 2
        packet[4] = instruction
        packet[5:5 + len(params)] = list(params)
    assert handler.txPacket(port, packet) == sdk.COMM_SUCCESS
    return port.sent


def test_crc_check_values_from_the_manual():
    ping = bytes.fromhex('FFFFFD00 010300 01')
    assert pk.crc16(ping).to_bytes(2, 'little') == bytes.fromhex('194E')
    read = bytes.fromhex('FFFFFD00 010700 02 8400 0400')
    assert pk.crc16(read).to_bytes(2, 'little') == bytes.fromhex('1D15')
    assert pk.packet2(1, pk.PING) == ping + bytes.fromhex('194E')
    assert pk.packet2(1, pk.READ, bytes.fromhex('84000400')) == read + bytes.fromhex('1D15')


def test_the_sdk_builds_the_same_bytes():
    assert sdk_bytes(2.0, 1, pk.PING, b'') == pk.packet2(1, pk.PING)
    params = bytes.fromhex('7400 00080000')  # goal position 2048
    assert sdk_bytes(2.0, 3, pk.WRITE, params) == pk.packet2(3, pk.WRITE, params)
    assert sdk_bytes(1.0, 2, pk.WRITE, bytes([30, 0x10, 0x08])) == \
        pk.packet1(2, pk.WRITE, bytes([30, 0x10, 0x08]))


def test_stuffing_inserts_fd_after_each_header_pattern():
    assert pk.stuff(bytes.fromhex('03 FFFFFD 01')) == bytes.fromhex('03 FFFFFDFD 01')
    assert pk.stuff(bytes.fromhex('FFFFFDFFFFFD')) == bytes.fromhex('FFFFFDFD FFFFFDFD')
    assert pk.stuff(bytes.fromhex('FFFD FF')) == bytes.fromhex('FFFD FF')
    stuffed = pk.packet2(1, pk.WRITE, bytes.fromhex('7400 FFFFFD00'))
    assert stuffed[5] == 3 + 7  # LEN counts the stuffed byte


@given(st.binary(max_size=64))
def test_stuffing_round_trips(body):
    assert pk.unstuff(pk.stuff(body)) == body
    stuffed = pk.stuff(body)
    # no header pattern survives stuffing unescaped
    for i in range(len(stuffed) - 3):
        if stuffed[i:i + 3] == b'\xff\xff\xfd':
            assert stuffed[i + 3] == 0xFD


@given(st.integers(0, 252), st.binary(max_size=40))
def test_reader_recovers_packets_from_a_noisy_split_stream(servo_id, params):
    packet = pk.packet2(servo_id, pk.WRITE, params)
    reader = pk.PacketReader(2.0)
    stream = b'\x00\xff\x12' + packet + packet
    for i in range(0, len(stream), 5):
        reader.feed(stream[i:i + 5])
    found = list(reader.packets())
    assert [(p.servo_id, p.instruction, p.params, p.valid) for p in found] == \
        [(servo_id, pk.WRITE, params, True)] * 2


def test_reader_flags_a_bad_crc_and_a_bad_checksum():
    reader = pk.PacketReader(2.0)
    bad = bytearray(pk.packet2(1, pk.PING))
    bad[-1] ^= 0xFF
    reader.feed(bytes(bad))
    assert [p.valid for p in reader.packets()] == [False]
    reader1 = pk.PacketReader(1.0)
    bad1 = bytearray(pk.packet1(1, pk.PING))
    bad1[-1] ^= 0x01
    reader1.feed(bytes(bad1) + pk.packet1(2, pk.PING))
    assert [(p.servo_id, p.valid) for p in reader1.packets()] == [(1, False), (2, True)]


def test_protocol1_checksum():
    # e-Manual example: PING to ID 1 is FF FF 01 02 01 FB
    assert pk.packet1(1, pk.PING) == bytes.fromhex('FFFF 01 02 01 FB')


@pytest.mark.parametrize(('raw', 'size', 'value'), [
    (0xFFFF_FFFF, 4, -1), (0x8000_0000, 4, -2**31), (1000, 4, 1000), (0xFC18, 2, -1000),
    (0x7F, 1, 127), (0xFF, 1, -1)])
def test_sign_extension(raw, size, value):
    assert to_signed(raw, size) == value
    assert to_unsigned(value, size) == raw


def test_protocol1_direction_bit():
    assert from_direction_bit(0x400 | 100) == -100
    assert from_direction_bit(100) == 100
    assert to_direction_bit(-100) == 0x400 | 100
    assert from_direction_bit(to_direction_bit(-1023)) == -1023
