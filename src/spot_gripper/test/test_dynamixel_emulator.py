"""The MX-28 bus emulator checked with dynamixel-sdk's own calls, for both protocols.

The emulator runs on a pseudo-terminal; the SDK opens its slave side as it would open
/dev/ttyUSB0. Motion and thermal models run on an injected clock, so they are deterministic.
"""

import json
import math
import signal
import subprocess
import sys
import termios
import threading

import dynamixel_sdk as sdk
import pytest
import serial

from spot_gripper.dynamixel.control_table import to_signed
from spot_gripper.dynamixel.emulator import EmulatorError, Mx28BusEmulator
from spot_gripper.dynamixel.port import BusPort

LATENCY_MS = 16.0  # the SDK's own reply timeouts (34 ms)


class FakeClock:
    """A settable clock for the emulator's models."""

    def __init__(self) -> None:
        self.now = 100.0
        self._lock = threading.Lock()

    def __call__(self) -> float:
        with self._lock:
            return self.now

    def advance(self, seconds: float) -> None:
        with self._lock:
            self.now += seconds


@pytest.fixture
def clock():
    return FakeClock()


def open_bus(protocol: float, clock=None, ids=(1, 2, 3, 4), **kwargs):
    bus = Mx28BusEmulator(ids=ids, protocol=protocol,
                          **({'clock': clock} if clock else {}), **kwargs)
    path = bus.start()
    port = BusPort(path, latency_timer_ms=LATENCY_MS)
    assert port.setBaudRate(1_000_000)
    return bus, port, sdk.PacketHandler(protocol)


@pytest.fixture
def bus2(clock):
    bus, port, handler = open_bus(2.0, clock)
    yield bus, port, handler
    port.close()
    bus.stop()
    assert bus.thread_error is None


@pytest.fixture
def bus1(clock):
    bus, port, handler = open_bus(1.0, clock)
    yield bus, port, handler
    port.close()
    bus.stop()
    assert bus.thread_error is None


# --- Protocol 2.0 ----------------------------------------------------------------------

def test_ping_reports_model_30_and_a_missing_id_times_out(bus2):
    _, port, ph = bus2
    assert ph.ping(port, 3) == (30, sdk.COMM_SUCCESS, 0)
    model, result, _ = ph.ping(port, 9)
    assert result == sdk.COMM_RX_TIMEOUT
    found, result = ph.broadcastPing(port)
    assert result == sdk.COMM_SUCCESS
    assert sorted(found) == [1, 2, 3, 4] and found[1][0] == 30


def test_read_write_and_the_eeprom_lock(bus2):
    bus, port, ph = bus2
    assert ph.read4ByteTxRx(port, 1, 132) == (2048, sdk.COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 1, 9)[0] == 250  # factory return delay
    assert ph.write1ByteTxRx(port, 1, 9, 0) == (sdk.COMM_SUCCESS, 0)
    assert bus.servo(1).register('return_delay_time') == 0
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, 0)
    result, error = ph.write1ByteTxRx(port, 1, 11, 4)  # operating mode, EEPROM
    assert result == sdk.COMM_SUCCESS and error == 7  # access error: torque is on
    assert bus.servo(1).register('operating_mode') == 3
    assert ph.write2ByteTxRx(port, 1, 132, 5)[1] == 7  # read-only register
    assert ph.write4ByteTxRx(port, 1, 116, 5000)[1] == 6  # beyond Max Position Limit


def test_goal_becomes_present_position_at_a_believable_rate(bus2, clock):
    bus, port, ph = bus2
    ph.write1ByteTxRx(port, 2, 64, 1)
    ph.write4ByteTxRx(port, 2, 116, 3048)
    clock.advance(0.1)
    moved = ph.read4ByteTxRx(port, 2, 132)[0] - 2048
    speed = to_signed(ph.read4ByteTxRx(port, 2, 128)[0], 4) * 0.229  # rpm
    # velocity limit 230 x 0.229 rpm = 52.7 rpm = 360 ticks per 0.1 s: still on its way
    assert 300 < moved < 400
    assert speed == pytest.approx(52.7, abs=0.5)
    clock.advance(1.0)
    assert ph.read4ByteTxRx(port, 2, 132)[0] == 3048
    assert ph.read4ByteTxRx(port, 2, 128)[0] == 0
    # a profile velocity slows it down
    ph.write4ByteTxRx(port, 2, 112, 50)  # 11.45 rpm
    ph.write4ByteTxRx(port, 2, 116, 2048)
    clock.advance(0.1)
    assert 3048 - ph.read4ByteTxRx(port, 2, 132)[0] == pytest.approx(78, abs=2)


def test_without_torque_the_shaft_does_not_follow(bus2, clock):
    _, port, ph = bus2
    ph.write4ByteTxRx(port, 1, 116, 3000)
    clock.advance(1.0)
    assert ph.read4ByteTxRx(port, 1, 132)[0] == 2048


def test_group_sync_read_and_write(bus2, clock):
    bus, port, ph = bus2
    writer = sdk.GroupSyncWrite(port, ph, 116, 4)
    for servo_id in (1, 2, 3, 4):
        writer.addParam(servo_id, list((1000 + servo_id).to_bytes(4, 'little')))
    assert writer.txPacket() == sdk.COMM_SUCCESS
    reader = sdk.GroupSyncRead(port, ph, 116, 4)
    for servo_id in (1, 2, 3, 4):
        reader.addParam(servo_id)
    assert reader.txRxPacket() == sdk.COMM_SUCCESS
    assert [reader.getData(i, 116, 4) for i in (1, 2, 3, 4)] == [1001, 1002, 1003, 1004]
    assert bus.goal_positions() == {1: 1001, 2: 1002, 3: 1003, 4: 1004}
    # the state block 126..146 in one sync read, signed values
    bus.servo(3).set_register('present_load', -250)
    state = sdk.GroupSyncRead(port, ph, 126, 21)
    for servo_id in (1, 2, 3, 4):
        state.addParam(servo_id)
    assert state.txRxPacket() == sdk.COMM_SUCCESS
    assert to_signed(state.getData(3, 126, 2), 2) == -250
    assert state.getData(1, 144, 2) == 120  # 12.0 V
    assert state.getData(1, 146, 1) == 30   # degC


def test_indirect_addresses_map_register_70_into_a_sync_read(bus2):
    bus, port, ph = bus2
    for slot, address in enumerate((70, 132, 133, 134, 135)):
        assert ph.write2ByteTxRx(port, 2, 168 + 2 * slot, address) == (sdk.COMM_SUCCESS, 0)
    bus.inject_fault(2, 'overload')
    reader = sdk.GroupSyncRead(port, ph, 224, 5)
    reader.addParam(2)
    assert reader.txRxPacket() == sdk.COMM_SUCCESS
    assert reader.getData(2, 224, 1) == 0x20  # overload bit
    assert reader.getData(2, 225, 4) == 2048


def test_reboot_clears_a_hardware_error_and_resets_ram(bus2, clock):
    bus, port, ph = bus2
    ph.write1ByteTxRx(port, 1, 64, 1)
    ph.write4ByteTxRx(port, 1, 112, 77)
    bus.inject_fault(1, 'overload')
    _, result, error = ph.read1ByteTxRx(port, 1, 70)
    assert error & 0x80  # the alert bit
    assert ph.read1ByteTxRx(port, 1, 70)[0] == 0x20
    assert ph.read1ByteTxRx(port, 1, 64)[0] == 0  # shutdown: torque off
    assert ph.write1ByteTxRx(port, 1, 64, 1)[1] & 0x7F == 1  # only REBOOT restores torque
    assert ph.reboot(port, 1) == (sdk.COMM_SUCCESS, 0x80)
    assert ph.ping(port, 1)[1] == sdk.COMM_RX_TIMEOUT  # booting
    clock.advance(0.05)
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS
    assert bus.servo(1).reboots == 1
    assert bus.servo(1).hardware_error == 0
    assert bus.servo(1).register('profile_velocity') == 0  # RAM back to defaults
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, 0)


def test_byte_stuffing_in_a_reply(bus2):
    bus, port, ph = bus2
    bus.servo(4).set_register('homing_offset', to_signed(0x00FDFFFF, 4))
    assert ph.read4ByteTxRx(port, 4, 20) == (0x00FDFFFF, sdk.COMM_SUCCESS, 0)


def test_no_reply_and_corrupted_reply_faults(bus2):
    bus, port, ph = bus2
    bus.inject_fault(2, 'no_reply', count=1)
    assert ph.ping(port, 2)[1] == sdk.COMM_RX_TIMEOUT
    assert ph.ping(port, 2)[1] == sdk.COMM_SUCCESS
    bus.inject_fault(2, 'corrupt_reply', count=1)
    assert ph.read4ByteTxRx(port, 2, 132)[1] == sdk.COMM_RX_CORRUPT
    assert ph.read4ByteTxRx(port, 2, 132)[1] == sdk.COMM_SUCCESS


def test_a_corrupted_instruction_gets_a_crc_error(bus2):
    bus, port, _ = bus2
    packet = bytearray.fromhex('FFFFFD00 010300 01 194E')
    packet[-1] ^= 0xFF
    port.ser.write(bytes(packet))
    port.setPacketTimeout(11)
    reply, result = sdk.PacketHandler(2.0).rxPacket(port, False)
    assert result == sdk.COMM_SUCCESS and reply[8] == 3  # CRC error
    assert bus.bad_packets == 1


def test_bus_watchdog_stops_the_motor_and_locks_the_goal(bus2, clock):
    bus, port, ph = bus2
    ph.write1ByteTxRx(port, 1, 98, 5)  # 100 ms
    ph.write1ByteTxRx(port, 1, 64, 1)
    ph.write4ByteTxRx(port, 1, 116, 3500)
    clock.advance(0.05)
    ph.ping(port, 1)  # any instruction feeds the watchdog
    clock.advance(0.08)
    assert to_signed(ph.read1ByteTxRx(port, 1, 98)[0], 1) == 5
    clock.advance(0.2)  # silence: trip
    bus.servo(1).advance()
    where = ph.read4ByteTxRx(port, 1, 132)[0]
    assert to_signed(ph.read1ByteTxRx(port, 1, 98)[0], 1) == -1
    assert ph.read4ByteTxRx(port, 1, 116)[0] == where  # goal = where it stopped
    assert ph.read1ByteTxRx(port, 1, 98)[0] == 0xFF  # -1 on the wire
    assert ph.write4ByteTxRx(port, 1, 116, 3500)[1] == 4  # goal read-only: data range error
    assert ph.write4ByteTxRx(port, 1, 104, 10)[1] == 4  # every goal register
    assert bus.servo(1).watchdog_trips == 1
    clock.advance(0.5)
    assert ph.read4ByteTxRx(port, 1, 132)[0] == where
    ph.write1ByteTxRx(port, 1, 98, 5)  # only 0 clears a trip
    assert to_signed(ph.read1ByteTxRx(port, 1, 98)[0], 1) == -1
    assert ph.write4ByteTxRx(port, 1, 116, 3500)[1] == 4
    assert ph.write1ByteTxRx(port, 1, 98, 0) == (sdk.COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, 116, 3500) == (sdk.COMM_SUCCESS, 0)
    bus.inject_fault(2, 'bus_watchdog')
    assert to_signed(ph.read1ByteTxRx(port, 2, 98)[0], 1) == -1


def test_bus_watchdog_watches_only_with_torque_on_and_takes_1_to_127(bus2, clock):
    bus, port, ph = bus2
    assert ph.write1ByteTxRx(port, 1, 98, 128)[1] == 4  # 1..127 x 20 ms
    assert ph.write1ByteTxRx(port, 1, 98, 1) == (sdk.COMM_SUCCESS, 0)  # 20 ms
    clock.advance(1.0)  # torque off: not watched
    bus.servo(1).advance()
    assert to_signed(ph.read1ByteTxRx(port, 1, 98)[0], 1) == 1
    ph.write1ByteTxRx(port, 1, 64, 1)
    clock.advance(0.019)
    bus.servo(1).advance()
    assert to_signed(ph.read1ByteTxRx(port, 1, 98)[0], 1) == 1
    last_instruction = clock.now
    clock.advance(0.021)  # 21 ms since the last instruction
    bus.servo(1).advance()
    assert bus.servo(1).watchdog_trips == 1
    assert bus.servo(1).watchdog_tripped_at == pytest.approx(last_instruction + 0.020)
    assert bus.servo(1).torque_enabled  # stopped, not limp


def test_sustained_load_overloads_and_heats(bus2, clock):
    bus, port, ph = bus2
    ph.write1ByteTxRx(port, 3, 64, 1)
    bus.servo(3).set_external_load(0.7)
    clock.advance(30.0)
    assert to_signed(ph.read2ByteTxRx(port, 3, 126)[0], 2) == 700
    temperature = ph.read1ByteTxRx(port, 3, 146)[0]
    assert 30 + 5 < temperature < 30 + 40 * 0.49
    assert ph.read2ByteTxRx(port, 3, 144)[0] < 120  # the supply sags under load
    assert ph.read1ByteTxRx(port, 3, 70)[0] == 0
    bus.servo(3).set_external_load(1.0)
    clock.advance(0.5)
    assert ph.read1ByteTxRx(port, 3, 70)[0] == 0  # not yet
    clock.advance(0.6)
    assert ph.read1ByteTxRx(port, 3, 70)[0] == 0x20
    assert ph.read1ByteTxRx(port, 3, 64)[0] == 0


def test_overheating_persists_through_a_reboot(bus2, clock):
    bus, port, ph = bus2
    bus.inject_fault(4, 'overheating')
    assert ph.read1ByteTxRx(port, 4, 70)[0] == 0x04
    assert ph.read1ByteTxRx(port, 4, 146)[0] > 80
    ph.reboot(port, 4)
    clock.advance(0.1)
    assert ph.read1ByteTxRx(port, 4, 70)[0] == 0x04  # still too hot


def test_operating_mode_change_resets_the_profile(bus2):
    bus, port, ph = bus2
    ph.write4ByteTxRx(port, 1, 112, 40)
    assert ph.write1ByteTxRx(port, 1, 11, 4) == (sdk.COMM_SUCCESS, 0)
    assert bus.servo(1).register('profile_velocity') == 0
    assert ph.write1ByteTxRx(port, 1, 11, 2)[1] == 4  # not a mode of the MX-28(2.0)
    assert ph.write4ByteTxRx(port, 1, 116, to_signed(-5000, 4) & 0xFFFFFFFF) == \
        (sdk.COMM_SUCCESS, 0)  # extended position mode takes negative goals


# --- Protocol 1.0 ----------------------------------------------------------------------

def test_protocol1_ping_read_write(bus1, clock):
    bus, port, ph = bus1
    assert ph.ping(port, 2) == (29, sdk.COMM_SUCCESS, 0)
    assert ph.ping(port, 7)[1] == sdk.COMM_RX_TIMEOUT
    assert ph.read2ByteTxRx(port, 2, 36) == (2048, sdk.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 2, 24, 1) == (sdk.COMM_SUCCESS, 0)
    assert ph.write2ByteTxRx(port, 2, 30, 2548) == (sdk.COMM_SUCCESS, 0)
    clock.advance(1.0)
    assert ph.read2ByteTxRx(port, 2, 36)[0] == 2548
    assert ph.write2ByteTxRx(port, 2, 30, 5000)[1] == 1 << 3  # range error


def test_protocol1_sync_write_and_no_sync_read(bus1):
    bus, port, ph = bus1
    writer = sdk.GroupSyncWrite(port, ph, 30, 2)
    for servo_id in (1, 2, 3, 4):
        writer.addParam(servo_id, list((1500 + servo_id).to_bytes(2, 'little')))
    assert writer.txPacket() == sdk.COMM_SUCCESS
    assert ph.read2ByteTxRx(port, 4, 30)[0] == 1504
    assert bus.goal_positions() == {1: 1501, 2: 1502, 3: 1503, 4: 1504}
    reader = sdk.GroupSyncRead(port, ph, 36, 2)
    assert reader.txRxPacket() == sdk.COMM_NOT_AVAILABLE


def test_protocol1_alarm_in_the_error_byte_and_torque_limit_recovery(bus1, clock):
    bus, port, ph = bus1
    ph.write1ByteTxRx(port, 1, 24, 1)
    bus.inject_fault(1, 'overload')
    value, result, error = ph.read2ByteTxRx(port, 1, 34)
    assert error & 1 << 5 and value == 0  # overload; Torque Limit dropped to 0
    assert ph.reboot(port, 1)[0] == sdk.COMM_NOT_AVAILABLE  # no REBOOT in 1.0
    assert ph.write2ByteTxRx(port, 1, 34, 1023) == (sdk.COMM_SUCCESS, 0)
    ph.write1ByteTxRx(port, 1, 24, 1)
    assert bus.servo(1).torque_enabled


def test_protocol1_speed_and_load_direction_bits(bus1, clock):
    bus, port, ph = bus1
    ph.write1ByteTxRx(port, 3, 24, 1)
    ph.write2ByteTxRx(port, 3, 30, 1000)  # clockwise = negative
    bus.servo(3).set_external_load(-0.3)
    clock.advance(0.05)
    speed = ph.read2ByteTxRx(port, 3, 38)[0]
    load = ph.read2ByteTxRx(port, 3, 40)[0]
    assert speed & 0x400 and (speed & 0x3FF) > 100
    assert load & 0x400 and (load & 0x3FF) > 300


def test_protocol1_corrupted_reply(bus1):
    bus, port, ph = bus1
    bus.inject_fault(3, 'corrupt_reply', count=1)
    assert ph.read2ByteTxRx(port, 3, 36)[1] == sdk.COMM_RX_CORRUPT
    assert ph.read2ByteTxRx(port, 3, 36)[1] == sdk.COMM_SUCCESS


# --- lifetime --------------------------------------------------------------------------

def test_disconnect_makes_the_port_fail_and_reconnect_keeps_state(tmp_path, clock):
    bus, port, ph = open_bus(2.0, clock, link=tmp_path / 'ttyMX28')
    try:
        assert port.getPortName() == str(tmp_path / 'ttyMX28')
        ph.write1ByteTxRx(port, 1, 64, 1)
        bus.disconnect()
        assert not (tmp_path / 'ttyMX28').exists()
        with pytest.raises(Exception) as failure:
            for _ in range(3):
                ph.ping(port, 1)
        assert isinstance(failure.value, (OSError, serial.SerialException, termios.error))
        port.close()
        bus.reconnect()
        port = BusPort(str(tmp_path / 'ttyMX28'), latency_timer_ms=LATENCY_MS)
        assert port.setBaudRate(1_000_000)
        assert ph.read1ByteTxRx(port, 1, 64)[0] == 1  # the servos kept power
    finally:
        port.close()
        bus.stop()


def test_bad_ids_and_unknown_faults_are_refused():
    with pytest.raises(EmulatorError):
        Mx28BusEmulator(ids=[1, 1])
    bus = Mx28BusEmulator(ids=[1])
    with pytest.raises(EmulatorError, match='no servo 5'):
        bus.servo(5)
    with pytest.raises(EmulatorError, match='unknown fault'):
        bus.inject_fault(1, 'gremlins')
    assert math.isclose(bus.servo(1).present_position, 2048.0)


def test_the_mx28_emulate_command_serves_a_bus():
    command = [sys.executable, '-m', 'spot_gripper.cli', 'mx28-emulate', '--json',
               '--ids', '5', '6', '--protocol', '1.0']
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    try:
        announced = json.loads(process.stdout.readline())
        assert announced['ids'] == [5, 6] and announced['protocol'] == 1.0
        port = BusPort(announced['path'], latency_timer_ms=LATENCY_MS)
        assert port.setBaudRate(1_000_000)
        handler = sdk.PacketHandler(1.0)
        assert handler.ping(port, 6) == (29, sdk.COMM_SUCCESS, 0)
        assert handler.ping(port, 1)[1] == sdk.COMM_RX_TIMEOUT
        port.close()
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=10) == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_the_link_never_replaces_what_it_did_not_make(tmp_path):
    regular = tmp_path / 'ttyUSB0'
    regular.write_text('calibration data\n')
    with pytest.raises(EmulatorError, match='is not a link this emulator made'):
        Mx28BusEmulator(link=regular).start()
    assert regular.read_text() == 'calibration data\n' and not regular.is_symlink()
    foreign = tmp_path / 'ttyMX28'
    foreign.symlink_to('/dev/null')  # someone else's (or a stale) link
    with pytest.raises(EmulatorError, match='is not a link this emulator made'):
        Mx28BusEmulator(link=foreign).start()
    assert foreign.is_symlink() and str(foreign.readlink()) == '/dev/null'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['ttyMX28', 'ttyUSB0']


def test_stop_removes_only_its_own_link_still_pointing_at_its_terminal(tmp_path):
    link = tmp_path / 'ttyMX28'
    bus = Mx28BusEmulator(link=link)
    bus.start()
    assert link.is_symlink()
    bus.stop()
    assert not link.exists() and not link.is_symlink()
    bus.start()
    link.unlink()
    link.write_text('put here while the emulator ran\n')  # replaced under it
    bus.stop()
    assert link.read_text() == 'put here while the emulator ran\n'
    link.unlink()
    bus.start()
    link.unlink()
    link.symlink_to('/dev/null')
    bus.stop()
    assert link.is_symlink() and str(link.readlink()) == '/dev/null'


def test_the_mx28_emulate_command_refuses_a_link_over_a_file(tmp_path):
    regular = tmp_path / 'ttyUSB0'
    regular.write_text('keep me\n')
    command = [sys.executable, '-m', 'spot_gripper.cli', 'mx28-emulate', '--link',
               str(regular), '--duration', '5']
    result = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(regular) in lines[0] and 'Traceback' not in result.stderr
    assert regular.read_text() == 'keep me\n'
