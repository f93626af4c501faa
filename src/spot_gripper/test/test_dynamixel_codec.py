"""The protocol codecs: state blocks decoded by the control tables' names, no bus needed."""

import math

import pytest

from spot_gripper.dynamixel import control_table as ct
from spot_gripper.dynamixel.bank_config import BankConfig
from spot_gripper.dynamixel.codec import Protocol1Codec, Protocol2Codec, codec_for
from spot_gripper.dynamixel.models import MX28_PROTOCOL1, MX28_PROTOCOL2

JOINTS = ('left_proximal', 'left_distal', 'right_proximal', 'right_distal')


def config(protocol: float) -> BankConfig:
    params = {'port': '/dev/null', 'protocol_version': protocol, 'joints': list(JOINTS)}
    for servo_id, joint in enumerate(JOINTS, start=1):
        params[joint] = {'id': servo_id}
    return BankConfig.from_parameters(params)


def block_at(table: dict, start: int, length: int, values: dict[str, int]) -> bytes:
    """Lay register values out as the servo's memory from ``start`` (unsigned, little-endian)."""
    memory = bytearray(length)
    for name, value in values.items():
        register = table[name]
        raw = ct.to_unsigned(value, register.size)
        offset = register.address - start
        memory[offset:offset + register.size] = raw.to_bytes(register.size, 'little')
    return bytes(memory)


def test_each_protocol_gets_its_codec_and_state_block():
    two, one = codec_for(config(2.0)), codec_for(config(1.0))
    assert isinstance(two, Protocol2Codec) and isinstance(one, Protocol1Codec)
    # 2.0: one sync read of Indirect Data, register 70 first
    assert (two.block_address, two.block_length) == (ct.INDIRECT_DATA_START, 16)
    assert two.indirect_map[0] == MX28_PROTOCOL2.table['hardware_error_status'].address
    # 1.0: Torque Enable (24) .. Present Temperature (43)
    assert (one.block_address, one.block_length) == (24, 20)


def test_protocol1_block_is_read_by_register_names():
    codec = codec_for(config(1.0))
    block = block_at(MX28_PROTOCOL1.table, 24, 20, {
        'torque_enable': 1, 'torque_limit': 1023, 'present_position': 3000,
        'present_speed': ct.to_direction_bit(-100), 'present_load': ct.to_direction_bit(250),
        'present_voltage': 121, 'present_temperature': 41})
    overload, instruction = 1 << ct.OVERLOAD_BIT, 1 << 6
    measured = codec.decode(block, overload | instruction)
    assert measured.position_ticks == 3000.0
    assert measured.velocity_rad_s == pytest.approx(-100 * 0.114 * 2 * math.pi / 60)
    assert measured.load_fraction == pytest.approx(0.25)
    assert measured.voltage_v == pytest.approx(12.1)
    assert measured.temperature_c == 41.0
    assert measured.torque_enabled and not measured.bus_watchdog_tripped
    assert measured.hardware_error == overload  # the instruction bit describes the packet
    assert codec.refused(overload | instruction) and not codec.refused(overload)


def test_protocol1_torque_limit_zero_is_torque_off():
    codec = codec_for(config(1.0))
    block = block_at(MX28_PROTOCOL1.table, 24, 20, {'torque_enable': 1, 'torque_limit': 0})
    assert not codec.decode(block, 0).torque_enabled


def test_protocol2_block_is_signed_and_carries_register_70_and_the_bus_watchdog():
    codec = codec_for(config(2.0))
    memory = block_at(MX28_PROTOCOL2.table, 0, 256, {
        'hardware_error_status': 1 << ct.OVERLOAD_BIT, 'torque_enable': 1,
        'bus_watchdog': ct.BUS_WATCHDOG_TRIPPED, 'present_load': -300,
        'present_velocity': -50, 'present_position': -5000, 'present_input_voltage': 118,
        'present_temperature': 45})
    block = bytes(memory[address] for address in codec.indirect_map)  # what the servo maps
    measured = codec.decode(block, ct.ALERT_BIT)
    assert measured.hardware_error == 1 << ct.OVERLOAD_BIT
    assert measured.bus_watchdog_tripped and measured.torque_enabled
    assert measured.position_ticks == -5000.0
    assert measured.velocity_rad_s == pytest.approx(-50 * 0.229 * 2 * math.pi / 60)
    assert measured.load_fraction == pytest.approx(-0.3)
    assert measured.voltage_v == pytest.approx(11.8)
    assert measured.temperature_c == 45.0
    assert not codec.refused(ct.ALERT_BIT)  # the alert bit alone is not a refusal
    assert codec.refused(ct.ALERT_BIT | 4)
