"""XM430-W350 (Protocol 2.0, model number 1020): the likely upgrade of the MX-28.

Written from the ROBOTIS e-Manual's XM430-W350 control table as its layout is known here (not
checked against a servo): the X-series table the MX-28(2.0) shares, with a current sensor in
place of the load estimate - Current Limit (38, 2 bytes, factory and largest value 1193) and
Goal Current (102) and Present Current (126, 2 bytes signed, 2.69 mA per unit) - the current
and current-based position modes (0 and 5) beside velocity (1), position (3), extended
position (4) and PWM (16), Startup Configuration (60) and Backup Ready (147) of the newer
firmware, Velocity Limit 200 x 0.229 rpm and Position P Gain 800 at the factory. Only
Indirect Address / Data 1..28 (168 / 224) are described, the table's first 256 bytes. The
Bus Watchdog (98), Hardware Error Status (70), baud rates and units are the MX-28(2.0)'s.
"""

from spot_gripper.dynamixel.control_table import (
    PROTOCOL_2,
    Effort,
    ServoModel,
    indirect_registers,
    reg,
    table,
)

CURRENT_UNIT_A = 0.00269
CURRENT_LIMIT_UNITS = 1193  # factory value and largest of Current Limit, about 3.2 A

XM430_W350 = ServoModel(
    name='XM430-W350', model_number=1020, protocol=PROTOCOL_2, table_size=256,
    velocity_rpm_per_unit=0.229,
    effort=Effort('present_current', 'current', CURRENT_UNIT_A, CURRENT_LIMIT_UNITS),
    operating_modes={'current': 0, 'velocity': 1, 'position': 3, 'extended_position': 4,
                     'current_based_position': 5, 'pwm': 16},
    position_limits=('min_position_limit', 'max_position_limit'),
    voltage_register='present_input_voltage',
    baud_rates={0: 9600, 1: 57_600, 2: 115_200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000,
                6: 4_000_000, 7: 4_500_000},
    source='e-Manual XM430-W350 control table (layout as known; check a real servo)',
    table=table([
        reg('model_number', 0, 2, False, True, 1020),
        reg('model_information', 2, 4, False, True, 0),
        reg('firmware_version', 6, 1, False, True, 46),
        reg('id', 7, 1, True, True, 1),
        reg('baud_rate', 8, 1, True, True, 1),
        reg('return_delay_time', 9, 1, True, True, 250),
        reg('drive_mode', 10, 1, True, True, 0),
        reg('operating_mode', 11, 1, True, True, 3),
        reg('secondary_id', 12, 1, True, True, 255),
        reg('protocol_type', 13, 1, True, True, 2),
        reg('homing_offset', 20, 4, True, True, 0, signed=True),
        reg('moving_threshold', 24, 4, True, True, 10),
        reg('temperature_limit', 31, 1, True, True, 80),
        reg('max_voltage_limit', 32, 2, True, True, 160),
        reg('min_voltage_limit', 34, 2, True, True, 95),
        reg('pwm_limit', 36, 2, True, True, 885),
        reg('current_limit', 38, 2, True, True, CURRENT_LIMIT_UNITS),
        reg('velocity_limit', 44, 4, True, True, 200),
        reg('max_position_limit', 48, 4, True, True, 4095),
        reg('min_position_limit', 52, 4, True, True, 0),
        reg('startup_configuration', 60, 1, True, True, 0),
        reg('shutdown', 63, 1, True, True, 0x34),
        reg('torque_enable', 64, 1, True, False, 0),
        reg('led', 65, 1, True, False, 0),
        reg('status_return_level', 68, 1, True, False, 2),
        reg('registered_instruction', 69, 1, False, False, 0),
        reg('hardware_error_status', 70, 1, False, False, 0),
        reg('velocity_i_gain', 76, 2, True, False, 1920),
        reg('velocity_p_gain', 78, 2, True, False, 100),
        reg('position_d_gain', 80, 2, True, False, 0),
        reg('position_i_gain', 82, 2, True, False, 0),
        reg('position_p_gain', 84, 2, True, False, 800),
        reg('feedforward_2nd_gain', 88, 2, True, False, 0),
        reg('feedforward_1st_gain', 90, 2, True, False, 0),
        reg('bus_watchdog', 98, 1, True, False, 0, signed=True),
        reg('goal_pwm', 100, 2, True, False, 885, signed=True),
        reg('goal_current', 102, 2, True, False, CURRENT_LIMIT_UNITS, signed=True),
        reg('goal_velocity', 104, 4, True, False, 0, signed=True),
        reg('profile_acceleration', 108, 4, True, False, 0),
        reg('profile_velocity', 112, 4, True, False, 0),
        reg('goal_position', 116, 4, True, False, None, signed=True),
        reg('realtime_tick', 120, 2, False, False, None),
        reg('moving', 122, 1, False, False, None),
        reg('moving_status', 123, 1, False, False, None),
        reg('present_pwm', 124, 2, False, False, None, signed=True),
        reg('present_current', 126, 2, False, False, None, signed=True),
        reg('present_velocity', 128, 4, False, False, None, signed=True),
        reg('present_position', 132, 4, False, False, None, signed=True),
        reg('velocity_trajectory', 136, 4, False, False, None, signed=True),
        reg('position_trajectory', 140, 4, False, False, None, signed=True),
        reg('present_input_voltage', 144, 2, False, False, None),
        reg('present_temperature', 146, 1, False, False, None),
        reg('backup_ready', 147, 1, False, False, 0),
        *indirect_registers(),
    ]))
