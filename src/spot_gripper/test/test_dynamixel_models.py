"""The servo models: tables keyed by model number, each consistent, the XM430's registers."""

import pytest

from spot_gripper.config import ConfigError
from spot_gripper.dynamixel import models
from spot_gripper.dynamixel.bank_config import BankConfig, usable_baud_rates
from spot_gripper.joints import GRIPPER_JOINTS


@pytest.mark.parametrize('model', models.MODELS, ids=lambda m: f'{m.name}-{m.model_number}')
def test_each_table_is_consistent(model):
    """No two registers share a byte, all fit the memory, the named registers exist."""
    used: dict[int, str] = {}
    for register in model.table.values():
        assert register.size in (1, 2, 4)
        assert 0 <= register.address and register.address + register.size <= model.table_size
        for byte in range(register.address, register.address + register.size):
            assert byte not in used, f'{register.name} overlaps {used[byte]}'
            used[byte] = register.name
    assert model.table['model_number'].default == model.model_number
    for name in (*model.position_limits, model.voltage_register, model.effort.register,
                 'goal_position', 'present_position', 'torque_enable', 'baud_rate',
                 'status_return_level', 'temperature_limit', 'shutdown'):
        assert name in model.table, name
    assert set(model.operating_modes.values()) <= {0, 1, 3, 4, 5, 16}
    assert model.baud_register(57_600) is not None  # every model's factory rate
    assert models.by_number(model.model_number) is model


def test_the_xm430_w350_is_the_e_manual_layout():
    """Model 1020 on Protocol 2.0: current instead of load, Bus Watchdog, current modes."""
    xm = models.by_number(1020)
    assert xm is models.XM430_W350 and xm.protocol == 2.0
    table = xm.table
    for name, address, size in (('operating_mode', 11, 1), ('current_limit', 38, 2),
                                ('bus_watchdog', 98, 1), ('goal_current', 102, 2),
                                ('goal_position', 116, 4), ('present_current', 126, 2),
                                ('present_position', 132, 4), ('present_temperature', 146, 1)):
        assert (table[name].address, table[name].size) == (address, size), name
    assert table['present_current'].signed and 'present_load' not in table
    assert xm.effort.quantity == 'current' and xm.effort.unit == pytest.approx(0.00269)
    assert xm.has_bus_watchdog and xm.has_indirect
    assert xm.operating_modes['current_based_position'] == 5 and 'current' in xm.operating_modes
    # what the MX-28 tables say they lack
    legacy = models.by_number(29)
    assert not legacy.has_bus_watchdog and not legacy.operating_modes
    assert 'current' not in models.by_number(30).operating_modes


def test_a_model_is_found_by_name_and_protocol():
    assert models.find('MX-28', 2.0).model_number == 30
    assert models.find('MX-28', 1.0).model_number == 29
    with pytest.raises(ValueError, match='no XM430-W350 servo speaks Protocol 1.0'):
        models.find('XM430-W350', 1.0)
    with pytest.raises(ValueError, match='no servo model 311'):
        models.resolve(2.0, 311)


def test_the_configuration_reads_what_the_model_can_do():
    """servo_model picks the table; what that model lacks is refused naming the key."""
    params = {'port': '/dev/null', 'servo_model': 'XM430-W350', 'bus_watchdog': 0.1,
              **{joint: {'id': i} for i, joint in enumerate(GRIPPER_JOINTS, start=1)}}
    config = BankConfig.from_parameters(params)
    assert config.model is models.XM430_W350
    with pytest.raises(ConfigError, match="'servo_model': no XM430-W350 servo speaks Protocol"):
        BankConfig.from_parameters({**params, 'protocol_version': 1.0, 'bus_watchdog': 0.0})
    # the XM430's factory Velocity Limit (200 x 0.229 rpm) is lower than the MX-28's
    with pytest.raises(ConfigError, match="'profile_velocity' must be at most the XM430-W350"):
        BankConfig.from_parameters({**params, 'profile_velocity': 5.0})
    BankConfig.from_parameters({**params, 'servo_model': 'MX-28', 'profile_velocity': 5.0})
    assert 4_000_000 in usable_baud_rates(models.XM430_W350)
    assert 4_500_000 not in usable_baud_rates(models.XM430_W350)  # the SDK cannot open it
