"""The servo audit: a pure function over what was read, and the bank's configure refusing."""

import dataclasses

import pytest

from spot_gripper.dynamixel import audit
from spot_gripper.dynamixel.bank import ActuatorBank, BankConfig, ServoError
from spot_gripper.dynamixel.emulator import Mx28BusEmulator
from spot_gripper.dynamixel.models import MX28_PROTOCOL1, MX28_PROTOCOL2, XM430_W350

JOINTS = ('left_proximal', 'left_distal', 'right_proximal', 'right_distal')


def config(port: str = '/dev/null', protocol: float = 2.0, **overrides) -> BankConfig:
    params = {'port': port, 'protocol_version': protocol, 'latency_timer_ms': 16.0,
              'joints': list(JOINTS), **overrides}
    for servo_id, joint in enumerate(JOINTS, start=1):
        params[joint] = {'id': servo_id, 'ratio': 1.0, 'zero': 2048, 'min': -1.0, 'max': 1.0}
    return BankConfig.from_parameters(params)


def factory(model) -> dict:
    """Return the registers of a servo fresh from the factory (cool, at 12 V)."""
    values = {name: register.default or 0 for name, register in model.table.items()}
    values.update(present_temperature=30, torque_enable=0)
    values[model.voltage_register] = 120
    return values


def expectation(cfg: BankConfig, joint: int = 0) -> audit.Expectation:
    return audit.expectation_for(cfg, cfg.joints[joint], shutdown_mask=0x34)


def settled(cfg: BankConfig, model, **changes) -> dict:
    """Return the registers as the bank's configure leaves them, with ``changes``."""
    values = factory(model)
    low, high = cfg.joints[0].transmission.tick_range()
    values.update(dict(zip(model.position_limits, (low, high), strict=True)))
    values.update(return_delay_time=0, shutdown=0x34,
                  baud_rate=model.baud_register(cfg.baud_rate), **changes)
    return values


def by_register(checks) -> dict:
    return {check.register: check for check in checks}


def test_a_servo_as_the_bank_leaves_it_passes():
    cfg = config()
    checks = audit.audit(settled(cfg, MX28_PROTOCOL2), expectation(cfg))
    assert audit.findings(checks) == []
    assert {'operating_mode', 'drive_mode', 'homing_offset', 'min_position_limit',
            'status_return_level', 'temperature_limit', 'bus_watchdog',
            'present_temperature'} <= set(by_register(checks))


@pytest.mark.parametrize('change, register, words', [
    ({'operating_mode': 1}, 'operating_mode', 'velocity mode'),
    ({'min_position_limit': 0, 'max_position_limit': 4095}, 'min_position_limit', 'wide open'),
    ({'max_position_limit': 2500}, 'max_position_limit', "does not contain the joint's range"),
    ({'drive_mode': 1}, 'drive_mode', 'reverses the direction'),
    ({'homing_offset': 200}, 'homing_offset', 'zero in the file is off'),
    ({'secondary_id': 2}, 'secondary_id', "another joint's"),
    ({'status_return_level': 1}, 'status_return_level', 'unconfirmed'),
    ({'pwm_limit': 0}, 'pwm_limit', 'no torque'),
    ({'present_temperature': 80}, 'present_temperature', 'hot'),
    ({'present_input_voltage': 80}, 'present_input_voltage', 'outside the voltage limits'),
    ({'hardware_error_status': 4}, 'hardware_error_status', 'overheating'),
])
def test_each_unsafe_setting_is_named_with_its_value(change, register, words):
    cfg = config()
    checks = by_register(audit.audit(settled(cfg, MX28_PROTOCOL2, **change),
                                     expectation(cfg)))
    assert checks[register].severity == audit.UNSAFE
    assert words in checks[register].reason
    assert checks[register].value == change[register]
    assert f'{register} = {change[register]}, expected' in checks[register].text


def test_warnings_do_not_refuse():
    cfg = config()
    checks = audit.audit(settled(cfg, MX28_PROTOCOL2, temperature_limit=90, pwm_limit=500,
                                 present_temperature=86, secondary_id=9), expectation(cfg))
    found = by_register(audit.findings(checks))
    assert {name: c.severity for name, c in found.items()} == {
        'temperature_limit': 'warn', 'pwm_limit': 'warn', 'present_temperature': 'warn',
        'secondary_id': 'warn'}
    assert found['temperature_limit'].fix == 80 and found['pwm_limit'].fix == 885
    assert audit.unsafe(checks) == []


def test_fixes_are_eeprom_values_only():
    cfg = config()
    checks = by_register(audit.audit(
        settled(cfg, MX28_PROTOCOL2, operating_mode=16, min_position_limit=0,
                max_position_limit=4095, status_return_level=0), expectation(cfg)))
    low, high = cfg.joints[0].transmission.tick_range()
    assert checks['operating_mode'].fix == 3
    assert (checks['min_position_limit'].fix, checks['max_position_limit'].fix) == (low, high)
    assert checks['status_return_level'].fix is None  # RAM on 2.0: the bank's to write
    assert 'RAM' in checks['status_return_level'].reason


def test_the_legacy_table_is_audited_by_its_own_registers():
    cfg = config(protocol=1.0)
    good = settled(cfg, MX28_PROTOCOL1, status_return_level=2)
    assert audit.findings(audit.audit(good, expectation(cfg))) == []
    wheel = by_register(audit.audit({**good, 'cw_angle_limit': 0, 'ccw_angle_limit': 0},
                                    expectation(cfg)))
    assert 'wheel mode' in wheel['cw_angle_limit'].reason
    shifted = by_register(audit.audit({**good, 'multi_turn_offset': 200}, expectation(cfg)))
    assert shifted['multi_turn_offset'].severity == audit.UNSAFE
    assert 'operating_mode' not in by_register(audit.audit(good, expectation(cfg)))


def test_another_model_is_not_audited_further():
    cfg = config()
    checks = audit.audit(settled(cfg, XM430_W350), expectation(cfg))
    assert [c.register for c in checks] == ['model_number']
    assert 'not a MX-28 (model 30' in checks[0].reason and checks[0].fix is None


def test_a_bus_watchdog_the_model_lacks_is_unsafe():
    cfg = dataclasses.replace(config(protocol=1.0), bus_watchdog_s=0.1)
    checks = by_register(audit.audit(settled(cfg, MX28_PROTOCOL1), expectation(cfg)))
    assert checks['bus_watchdog'].severity == audit.UNSAFE


# --- the bank's configure --------------------------------------------------------------

@pytest.mark.parametrize('register, value, words', [
    ('drive_mode', 1, 'reverses the direction'),
    ('homing_offset', 200, 'zero in the file is off by this many ticks'),
    ('secondary_id', 1, "another joint's"),
])
def test_configure_refuses_an_unsafe_servo_with_torque_off(register, value, words):
    """The register and its value are named; every servo is left torque off."""
    with Mx28BusEmulator(ids=[1, 2, 3, 4]) as bus:
        bus.servo(3).set_register(register, value)
        bus.servo(1).set_register('torque_enable', 1)
        bank = ActuatorBank(config(bus.path))
        bank.open()
        with pytest.raises(ServoError) as raised:
            bank.configure()
        message = str(raised.value)
        assert f'right_proximal (id 3): {register} = {value}, expected' in message
        assert words in message and 'servo-audit --fix' in message
        assert not any(bus.servo(i).torque_enabled for i in bus.ids)
        assert not bank.torque_wanted
        assert [c.register for c in bank.audit_findings['right_proximal']] == [register]
        assert bank.audit_findings['left_proximal'] == []
        errors = [e.message for e in bank.drain_events() if e.level == 'error']
        assert any(f'{register} = {value}' in e for e in errors)
        bank.close()


def test_configure_writes_what_the_bank_owns_and_keeps_warnings():
    """A servo in velocity mode with wide-open limits is set right by the bank itself."""
    with Mx28BusEmulator(ids=[1, 2, 3, 4]) as bus:
        bus.servo(2).set_register('operating_mode', 1)
        bus.servo(4).set_register('temperature_limit', 90)
        bank = ActuatorBank(config(bus.path))
        bank.open()
        bank.configure()
        assert bus.servo(2).register('operating_mode') == 3
        assert bus.servo(2).register('max_position_limit') < 4095
        found = bank.audit_findings['right_distal']
        assert [(c.register, c.severity) for c in found] == [('temperature_limit', 'warn')]
        bank.close()
