"""MX-28 with the legacy firmware: Protocol 1.0 only, model number 29.

From the ROBOTIS e-Manual page "MX-28" (Protocol 1.0 control table): no Operating Mode
register (the CW/CCW Angle Limits choose the mode: both 0 wheel, both 4095 multi-turn, else
joint), no Bus Watchdog, no indirect addresses, no hardware-error register (errors arrive in
the status packet), Present Load in 0.1 % with the direction in bit 10, speed in 0.114 rpm.
Baud Rate (4): bps = 2 000 000 / (value + 1), the listed values 1 1M, 3 500k, 4 400k,
7 250k, 9 200k, 16 115200, 34 57600 (factory), 103 19200, 207 9600, and 250 2.25M, 251 2.5M,
252 3M.
"""

from spot_gripper.dynamixel.control_table import PROTOCOL_1, Effort, ServoModel, reg, table

MX28_PROTOCOL1 = ServoModel(
    name='MX-28', model_number=29, protocol=PROTOCOL_1, table_size=74,
    velocity_rpm_per_unit=0.114,
    effort=Effort('present_load', 'load', 0.001, 1000),
    operating_modes={},
    position_limits=('cw_angle_limit', 'ccw_angle_limit'),
    voltage_register='present_voltage',
    baud_rates={1: 1_000_000, 3: 500_000, 4: 400_000, 7: 250_000, 9: 200_000, 16: 115_200,
                34: 57_600, 103: 19_200, 207: 9_600, 250: 2_250_000, 251: 2_500_000,
                252: 3_000_000},
    source='e-Manual MX-28 (Protocol 1.0) control table',
    table=table([
        reg('model_number', 0, 2, False, True, 29),
        reg('firmware_version', 2, 1, False, True, 36),
        reg('id', 3, 1, True, True, 1),
        reg('baud_rate', 4, 1, True, True, 34),
        reg('return_delay_time', 5, 1, True, True, 250),
        reg('cw_angle_limit', 6, 2, True, True, 0),
        reg('ccw_angle_limit', 8, 2, True, True, 4095),
        reg('temperature_limit', 11, 1, True, True, 80),
        reg('min_voltage_limit', 12, 1, True, True, 60),
        reg('max_voltage_limit', 13, 1, True, True, 160),
        reg('max_torque', 14, 2, True, True, 1023),
        reg('status_return_level', 16, 1, True, True, 2),
        reg('alarm_led', 17, 1, True, True, 0x24),
        reg('shutdown', 18, 1, True, True, 0x24),
        reg('multi_turn_offset', 20, 2, True, True, 0),
        reg('resolution_divider', 22, 1, True, True, 1),
        reg('torque_enable', 24, 1, True, False, 0),
        reg('led', 25, 1, True, False, 0),
        reg('d_gain', 26, 1, True, False, 0),
        reg('i_gain', 27, 1, True, False, 0),
        reg('p_gain', 28, 1, True, False, 32),
        reg('goal_position', 30, 2, True, False, None),
        reg('moving_speed', 32, 2, True, False, 0),
        reg('torque_limit', 34, 2, True, False, 1023),
        reg('present_position', 36, 2, False, False, None),
        reg('present_speed', 38, 2, False, False, None),
        reg('present_load', 40, 2, False, False, None),
        reg('present_voltage', 42, 1, False, False, None),
        reg('present_temperature', 43, 1, False, False, None),
        reg('registered', 44, 1, False, False, 0),
        reg('moving', 46, 1, False, False, None),
        reg('lock', 47, 1, True, False, 0),
        reg('punch', 48, 2, True, False, 0),
        reg('goal_acceleration', 73, 1, True, False, 0),
    ]))
