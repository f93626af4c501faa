"""``spot-gripper servo-audit`` against the emulated bus: each wrong setting named; --fix."""

import json

import pytest

from spot_gripper.cli import main
from spot_gripper.dynamixel.bank import ActuatorBank, BankConfig
from spot_gripper.dynamixel.emulator import Mx28BusEmulator
from spot_gripper.dynamixel.port import BusPort

JOINTS = ('left_proximal', 'left_distal', 'right_proximal', 'right_distal')


@pytest.fixture
def params(tmp_path):
    """Return a bank file as the robot's, with the emulator's latency timer."""
    path = tmp_path / 'bank.yaml'
    lines = ['/**:', '  ros__parameters:', '    port: /dev/ttyUSB0', '    baud_rate: 1000000',
             '    latency_timer_ms: 16.0', '    bus_watchdog: 0.1', f'    joints: {list(JOINTS)}']
    lines += [f'    {joint}: {{id: {i}, ratio: 1.0, zero: 2048, min: -1.0, max: 1.0}}'
              for i, joint in enumerate(JOINTS, start=1)]
    path.write_text('\n'.join(lines) + '\n')
    return str(path)


def audit(capsys, *args: str) -> tuple[int, dict]:
    status = main(['servo-audit', *args, '--json'])
    out, _ = capsys.readouterr()
    return status, json.loads(out)


def checks_of(report: dict, servo_id: int) -> dict:
    servo = next(s for s in report['servos'] if s['id'] == servo_id)
    return {c['register']: c for c in servo['checks']}


def unsafe_of(report: dict) -> dict:
    return {s['id']: sorted(c['register'] for c in s['checks'] if c['severity'] == 'unsafe')
            for s in report['servos']}


def wrong_bus() -> Mx28BusEmulator:
    """Return a bus set up wrong: 1 in velocity mode, 2 hot, 3 reversed and 200 ticks off.

    All four keep the factory's wide-open angle limits.
    """
    bus = Mx28BusEmulator(ids=[1, 2, 3, 4], baud_rate=1_000_000)
    bus.servo(1).set_register('operating_mode', 1)
    bus.servo(3).set_register('drive_mode', 1)
    bus.servo(3).set_register('homing_offset', 200)
    bus.start()
    bus.inject_fault(2, 'overheating')
    return bus


def test_each_wrong_setting_is_named_with_register_value_and_expected(capsys, params):
    with wrong_bus() as bus:
        status, report = audit(capsys, '--port', bus.path, '--params', params)
    assert status == 1 and not report['ok']
    limits = ['max_position_limit', 'min_position_limit']
    assert unsafe_of(report) == {
        1: sorted(['operating_mode', *limits]),
        2: sorted(['present_temperature', 'hardware_error_status', *limits]),
        3: sorted(['drive_mode', 'homing_offset', *limits]),
        4: limits}
    mode = checks_of(report, 1)['operating_mode']
    assert (mode['value'], mode['expected']) == (1, '3 (position)')
    assert 'velocity mode' in mode['reason']
    assert 'wide open' in checks_of(report, 4)['min_position_limit']['reason']
    assert checks_of(report, 2)['present_temperature']['value'] >= 80
    assert checks_of(report, 3)['homing_offset']['value'] == 200
    assert bus.servo(1).register('operating_mode') == 1  # read-only: nothing was written


def test_the_table_names_them_too(capsys, params):
    with wrong_bus() as bus:
        status = main(['servo-audit', '--port', bus.path, '--params', params])
    out, _ = capsys.readouterr()
    assert status == 1
    assert 'right_proximal (id 3):' in out
    assert 'unsafe drive_mode                    1  expected 0: bit 0 reverses' in out
    assert 'unsafe present_temperature' in out and 'hot' in out
    assert '--fix writes the expected EEPROM values' in out.splitlines()[-1]


def test_fix_writes_the_eeprom_with_torque_off_and_the_bank_then_configures(capsys, params):
    with Mx28BusEmulator(ids=[1, 2, 3, 4], baud_rate=1_000_000) as bus:
        bus.servo(1).set_register('operating_mode', 1)
        bus.servo(3).set_register('drive_mode', 1)
        bus.servo(3).set_register('homing_offset', 200)
        bus.servo(4).set_register('torque_enable', 1)
        status, report = audit(capsys, '--port', bus.path, '--params', params, '--fix', '--yes')
        assert status == 0, unsafe_of(report)
        fixed = {s['id']: s['fixed'] for s in report['servos']}
        assert 'operating_mode = 3' in fixed[1]
        assert {'drive_mode = 0', 'homing_offset = 0'} <= set(fixed[3])
        assert bus.servo(3).register('drive_mode') == 0
        assert bus.servo(3).register('homing_offset') == 0
        assert not bus.servo(4).torque_enabled
        low, high = (bus.servo(2).register('min_position_limit'),
                     bus.servo(2).register('max_position_limit'))
        config = BankConfig.from_file(params, port=bus.path)
        assert (low, high) == config.joints[1].transmission.tick_range()
        bank = ActuatorBank(config)  # the bank now configures without a finding
        bank.open()
        bank.configure()
        assert all(not found for found in bank.audit_findings.values())
        bank.close()


def test_fix_leaves_a_hot_servo_unsafe_and_a_wrong_model_alone(capsys, params):
    with Mx28BusEmulator(ids=[1, 2, 3, 4], baud_rate=1_000_000, models={4: 1020}) as bus:
        bus.start()
        bus.inject_fault(2, 'overheating')
        bus.servo(4).set_register('drive_mode', 1)
        status, report = audit(capsys, '--port', bus.path, '--params', params, '--fix', '--yes')
        assert status == 1
        assert unsafe_of(report)[2] == ['hardware_error_status', 'present_temperature']
        assert unsafe_of(report)[4] == ['model_number']
        assert [s['fixed'] for s in report['servos'] if s['id'] == 4] == [[]]
        assert bus.servo(4).register('drive_mode') == 1  # never written: not an MX-28


def test_fix_asks_and_refuses_without_a_terminal(capsys, params, monkeypatch):
    with wrong_bus() as bus:
        status = main(['servo-audit', '--port', bus.path, '--params', params, '--fix'])
        _, err = capsys.readouterr()
        assert status == 1
        assert err.count('\n') == 1 and 'run it at a terminal, or add --yes' in err
        assert bus.servo(1).register('operating_mode') == 1


def test_a_missing_servo_and_a_busy_port(capsys, params):
    with Mx28BusEmulator(ids=[1, 2, 3], baud_rate=1_000_000) as bus:
        status, report = audit(capsys, '--port', bus.path, '--params', params)
        assert status == 1
        missing = next(s for s in report['servos'] if s['id'] == 4)
        assert not missing['answered'] and 'does not answer' in missing['problem']
        holder = BusPort(bus.path)
        assert holder.setBaudRate(1_000_000)
        try:
            status = main(['servo-audit', '--port', bus.path, '--params', params])
        finally:
            holder.close()
        out, err = capsys.readouterr()
        assert status == 2 and out == '' and 'busy' in err and err.count('\n') == 1
