"""Transmission conversions, the command watchdog with injected time, parameter validation."""

import math

from hypothesis import given
from hypothesis import strategies as st
import pytest

from spot_gripper.config import ConfigError, config_path, flatten, load_yaml, node_parameters
from spot_gripper.dynamixel.bank import BankConfig, wire_safe_goal
from spot_gripper.dynamixel.bank_config import BANK_SCHEMA, validate_bank
from spot_gripper.dynamixel.control_table import RAD_PER_TICK
from spot_gripper.dynamixel.models import MX28_PROTOCOL1, MX28_PROTOCOL2, XM430_W350
from spot_gripper.dynamixel.transmission import Transmission
from spot_gripper.dynamixel.watchdog import CommandWatchdog
from spot_gripper.joints import GRIPPER_JOINTS

NODE_KEYS = ('update_rate', 'state_rate', 'diagnostics_period', 'autostart', 'reconnect_period')


def test_ticks_from_ratio_and_zero():
    t = Transmission(ratio=2.0, zero=1000, min_rad=-1.0, max_rad=1.0)
    assert t.to_ticks(0.0) == 1000
    assert t.to_ticks(0.5) == pytest.approx(1000 + 1.0 / RAD_PER_TICK)  # 1 servo rad
    assert t.to_joint(1000 + 2048) == pytest.approx(math.pi / 2)  # half a turn / 2
    assert t.velocity_to_joint(3.0) == pytest.approx(1.5)


def test_a_negative_ratio_winds_the_other_way():
    t = Transmission(ratio=-1.0, zero=2048, min_rad=-1.0, max_rad=1.0)
    assert t.to_ticks(0.1) < 2048
    low, high = t.tick_range()
    assert low == round(2048 - 1.0 / RAD_PER_TICK) and high == round(2048 + 1.0 / RAD_PER_TICK)


@given(st.floats(-0.99, 0.99), st.sampled_from([0.5, 1.0, -1.0, 3.0]),
       st.integers(1500, 2500))
def test_conversion_round_trips(angle, ratio, zero):
    t = Transmission(ratio=ratio, zero=zero, min_rad=-1.0, max_rad=1.0,
                     tick_limits=(-100_000, 100_000))
    assert t.to_joint(t.to_ticks(angle)) == pytest.approx(angle, abs=1e-9)
    ticks, saturated = t.command_ticks(angle)
    assert not saturated
    assert abs(t.to_joint(ticks) - angle) <= RAD_PER_TICK / abs(ratio) / 2 + 1e-12


def test_commands_are_clamped_to_the_joint_and_servo_limits():
    t = Transmission(ratio=1.0, zero=2048, min_rad=-0.5, max_rad=0.5)
    assert t.command_ticks(2.0) == (round(2048 + 0.5 / RAD_PER_TICK), True)
    assert t.command_ticks(-2.0) == (round(2048 - 0.5 / RAD_PER_TICK), True)
    wide = Transmission(ratio=1.0, zero=4000, min_rad=-0.5, max_rad=0.5)
    assert wide.command_ticks(0.5) == (4095, True)  # servo range clamps too
    with pytest.raises(ValueError):
        t.command_ticks(math.nan)


def test_bad_transmissions_are_refused():
    with pytest.raises(ValueError, match='ratio'):
        Transmission(ratio=0.0, zero=2048, min_rad=-1.0, max_rad=1.0)
    with pytest.raises(ValueError, match='below'):
        Transmission(ratio=1.0, zero=2048, min_rad=1.0, max_rad=1.0)


def test_units():
    assert MX28_PROTOCOL2.velocity_to_rad_s(100) == pytest.approx(100 * 0.229 * 2 * math.pi / 60)
    assert MX28_PROTOCOL1.velocity_to_rad_s(100) == pytest.approx(100 * 0.114 * 2 * math.pi / 60)
    assert MX28_PROTOCOL2.rad_s_to_velocity(MX28_PROTOCOL2.velocity_to_rad_s(230)) == 230
    assert MX28_PROTOCOL2.effort.fraction(-500) == -0.5
    # the XM430 measures current: 2.69 mA units, 1193 (its Current Limit) is the full effort
    assert XM430_W350.effort.register == 'present_current'
    assert XM430_W350.effort.fraction(-1193) == -1.0
    assert XM430_W350.effort.unit * 1193 == pytest.approx(3.209, abs=1e-3)


def test_wire_safe_goal_avoids_the_header_pattern():
    assert wire_safe_goal(-131073, 4) == -131072
    assert wire_safe_goal(2048, 4) == 2048


# --- the command watchdog ---------------------------------------------------------------

def test_watchdog_fires_once_per_silence():
    dog = CommandWatchdog(0.5)
    assert not dog.poll(100.0)  # not armed before the first command
    dog.feed(100.0)
    assert not dog.poll(100.4)
    assert dog.poll(100.51)
    assert dog.expired
    assert not dog.poll(101.0)  # once
    assert dog.feed(101.2)  # commands resume
    assert not dog.expired
    assert not dog.poll(101.6)
    assert dog.poll(101.8)
    assert dog.expiries == 2


def test_watchdog_reset_and_disable():
    dog = CommandWatchdog(0.2)
    dog.feed(0.0)
    dog.reset()
    assert not dog.poll(10.0)
    off = CommandWatchdog(0.0)
    off.feed(0.0)
    assert not off.poll(1e6)
    with pytest.raises(ValueError):
        CommandWatchdog(-1.0)


# --- parameters -------------------------------------------------------------------------

def robot_file() -> dict:
    return node_parameters(load_yaml(config_path('actuator_bank.yaml')), 'actuator_bank')


def test_the_robot_file_is_valid():
    config = BankConfig.from_parameters(robot_file(), ignore=NODE_KEYS)
    assert [j.name for j in config.joints] == list(GRIPPER_JOINTS)
    assert [j.servo_id for j in config.joints] == [1, 2, 3, 4]
    assert config.protocol_version == 2.0 and config.baud_rate == 1_000_000


@pytest.mark.parametrize(('change', 'key'), [
    ({'left_distal': {'id': 1}}, 'left_distal.id'),
    ({'left_distal': {'ratio': 0.0}}, 'left_distal'),
    ({'left_distal': {'min': 3.0}}, 'left_distal'),
    ({'right_distal': {'max': 4.0}}, 'right_distal.max'),
    ({'baud_rate': 4_500_000}, 'baud_rate'),
    ({'protocol_version': 3.0}, 'protocol_version'),
    ({'bus_watchdog': 5.0}, 'bus_watchdog'),
    ({'watchdog_action': 'panic'}, 'watchdog_action'),
    ({'return_delay_us': 3}, 'return_delay_us'),
    ({'recovery': {'action': 'pray'}}, 'recovery.action'),
    ({'left_proximal': {'gain': 1.0}}, 'left_proximal.gain'),
    ({'port': 5}, 'port'),
])
def test_bad_parameters_name_the_key(change, key):
    params = robot_file()
    for name, value in change.items():
        if isinstance(value, dict):
            params[name] = {**params[name], **value}
        else:
            params[name] = value
    with pytest.raises(ConfigError, match=key.replace('.', r'\.')):
        BankConfig.from_parameters(params, ignore=NODE_KEYS)


def test_missing_keys_are_named():
    params = robot_file()
    del params['port']
    with pytest.raises(ConfigError, match="'port'"):
        BankConfig.from_parameters(params, ignore=NODE_KEYS)
    params = robot_file()
    del params['right_proximal']
    with pytest.raises(ConfigError, match='right_proximal.id'):
        BankConfig.from_parameters(params, ignore=NODE_KEYS)


def test_protocol1_restrictions():
    params = {**robot_file(), 'protocol_version': 1.0, 'bus_watchdog': 0.0}
    assert BankConfig.from_parameters(params, ignore=NODE_KEYS).protocol_version == 1.0
    with pytest.raises(ConfigError, match='bus_watchdog'):
        BankConfig.from_parameters({**params, 'bus_watchdog': 0.1}, ignore=NODE_KEYS)
    with pytest.raises(ConfigError, match='operating_mode'):
        BankConfig.from_parameters({**params, 'operating_mode': 'extended_position'},
                                   ignore=NODE_KEYS)


def test_the_robot_file_writes_every_parameter_of_the_schema():
    written = set(flatten(robot_file()))
    expected = set(BANK_SCHEMA.expanded(GRIPPER_JOINTS))
    assert written == expected, (sorted(expected - written), sorted(written - expected))


def test_the_defaults_live_in_the_schema():
    params = {'port': '/dev/null', **{f'{j}.id': i for i, j in enumerate(GRIPPER_JOINTS, 1)}}
    config = BankConfig.from_parameters(params)
    assert config.command_timeout_s == BANK_SCHEMA.specs['command_timeout'].default
    assert config.baud_rate == BANK_SCHEMA.specs['baud_rate'].default
    assert config.joints[0].transmission.max_rad == BANK_SCHEMA.per_joint['max'].default


def test_whole_numbers_are_accepted_for_float_keys():
    config = BankConfig.from_parameters({**robot_file(), 'command_timeout': 2,
                                         'protocol_version': 2})
    assert config.command_timeout_s == 2.0 and isinstance(config.command_timeout_s, float)
    assert config.protocol_version == 2.0


@pytest.mark.parametrize(('change', 'key'), [
    ({'bus_watchdog': 0.04, 'update_rate': 50.0}, 'bus_watchdog'),  # < 3 cycles
    ({'return_delay_us': 510}, 'return_delay_us'),
    ({'port': ''}, 'port'),
    ({'state_rate': -1.0}, 'state_rate'),
    ({'update_rate': 0.5}, 'update_rate'),
    ({'joints': ['left_proximal', 'left_proximal']}, 'joints'),
    ({'joints': ['thumb']}, 'joints'),
    ({'recovery': {'reset_after': 0.0}}, 'recovery.reset_after'),
    ({'left_proximal': {'id': 253}}, 'left_proximal.id'),
    ({'left_proximal': {'min': 1.0, 'max': 1.0}}, 'left_proximal.min'),
    # numbers the bank cannot live with, refused before anything uses them
    ({'command_timeout': 1e308}, 'command_timeout'),
    ({'command_timeout': 0.0}, 'command_timeout'),  # the command watchdog is always on
    ({'catch_up_rate': 0.0}, 'catch_up_rate'),  # the catch-up after a stop too
    ({'catch_up_rate': 1e308}, 'catch_up_rate'),
    ({'profile_velocity': 1e308}, 'profile_velocity'),
    ({'profile_acceleration': 1e308}, 'profile_acceleration'),
    ({'latency_timer_ms': 1e308}, 'latency_timer_ms'),
    ({'recovery': {'boot_timeout': 1e308}}, 'recovery.boot_timeout'),
    ({'recovery': {'reset_after': 1e308}}, 'recovery.reset_after'),
    ({'recovery': {'max_attempts': 10**9}}, 'recovery.max_attempts'),
    ({'left_proximal': {'ratio': 1e-308}}, 'left_proximal.ratio'),
    ({'left_proximal': {'ratio': -50.0}}, 'left_proximal.ratio'),
])
def test_rules_between_keys_and_ranges_name_the_key(change, key):
    params = robot_file()
    for name, value in change.items():
        params[name] = {**params[name], **value} if isinstance(value, dict) else value
    with pytest.raises(ConfigError, match=key.replace('.', r'\.')):
        BankConfig.from_parameters(params, where='actuator_bank.yaml')


def test_the_rules_check_values_a_run_time_set_would_leave():
    values = BANK_SCHEMA.check(flatten(robot_file()))
    validate_bank(values)
    legacy = {**values, 'protocol_version': 1.0}
    with pytest.raises(ConfigError, match=r"'bus_watchdog' the MX-28 \(model 29, Protocol 1.0\) "
                       'has no bus watchdog'):
        validate_bank(legacy)
    with pytest.raises(ConfigError, match=r"'baud_rate' = 2000000 is not usable with the MX-28 "
                       r'\(model 29'):
        validate_bank({**legacy, 'bus_watchdog': 0.0, 'baud_rate': 2_000_000})
