"""The actuator bank driver (over dynamixel-sdk) against the MX-28 bus emulator."""

import math
import time

import pytest

from spot_gripper.dynamixel.bank import (
    CATCH_UP_STEP_S,
    GIVEN_UP,
    OK,
    ActuatorBank,
    BankConfig,
    BusError,
    CommandResult,
    PortLost,
    ServoError,
)
from spot_gripper.dynamixel.control_table import INDIRECT_ADDRESS_START, RAD_PER_TICK
from spot_gripper.dynamixel.emulated_firmware import Reject
from spot_gripper.dynamixel.emulator import Mx28BusEmulator

JOINTS = ('left_proximal', 'left_distal', 'right_proximal', 'right_distal')


def parameters(port: str, protocol: float = 2.0, **overrides) -> dict:
    params = {'port': port, 'protocol_version': protocol, 'latency_timer_ms': 16.0,
              'joints': list(JOINTS)}
    for servo_id, joint in enumerate(JOINTS, start=1):
        params[joint] = {'id': servo_id, 'ratio': 2.0, 'zero': 2048, 'min': -0.5, 'max': 1.0}
    for key, value in overrides.items():
        if isinstance(value, dict):
            params[key] = {**params.get(key, {}), **value}
        else:
            params[key] = value
    return params


def flush(bank: ActuatorBank) -> None:
    """One round trip: the emulator has handled everything sent before it."""
    bank.read_state(time.monotonic())


def command(bank: ActuatorBank, positions: dict, steps: int = 1000) -> CommandResult:
    """Command ``positions`` as a 50 Hz stream, on injected time, until every goal meets them.

    After a stop the goals catch up at the bank's catch-up rate; the time is an argument, so
    the stream takes no real time. Servos not driven (given up, recovering) and non-finite
    positions take no goal, so they are not waited for.
    """
    now = time.monotonic()
    for _ in range(steps):
        result = bank.command(positions, now)
        if not any(s.catching_up for s in bank.servos if s.state == OK
                   and math.isfinite(positions.get(s.joint, math.nan))):
            return result
        now += CATCH_UP_STEP_S
    raise AssertionError(f'the goals did not catch up with {positions} in {steps} commands')


def until(bank: ActuatorBank, predicate, timeout: float = 5.0, what: str = 'condition'):
    """Cycle the bank (read_state) until ``predicate()`` holds; bounded."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        bank.read_state(time.monotonic())
        if predicate():
            return
    raise TimeoutError(f'timed out waiting for {what}')


@pytest.fixture(params=[2.0, 1.0], ids=['protocol2', 'protocol1'])
def protocol(request):
    return request.param


@pytest.fixture
def rig(protocol):
    """Yield an emulated bus and a configured bank with torque on."""
    bus = Mx28BusEmulator(ids=[1, 2, 3, 4], protocol=protocol)
    bus.start()
    bank = ActuatorBank(BankConfig.from_parameters(parameters(bus.path, protocol)))
    bank.open()
    bank.configure()
    bank.enable_torque(True, time.monotonic())
    yield bus, bank
    bank.close()
    bus.stop()
    assert bus.thread_error is None


def make_bank(bus, **overrides) -> ActuatorBank:
    bank = ActuatorBank(BankConfig.from_parameters(parameters(bus.path, bus.protocol,
                                                              **overrides)))
    bank.open()
    return bank


def test_configure_checks_the_servos_and_applies_the_settings(protocol):
    with Mx28BusEmulator(protocol=protocol) as bus:
        bank = make_bank(bus)
        lines = bank.configure()
        assert len(lines) == 4 and f'model {29 if protocol == 1.0 else 30}' in lines[0]
        servo = bus.servo(2)
        assert servo.register('return_delay_time') == 0
        low = round(2048 - 2 * 0.5 / RAD_PER_TICK)
        high = round(2048 + 2 * 1.0 / RAD_PER_TICK)
        if protocol == 2.0:
            assert (servo.register('min_position_limit'),
                    servo.register('max_position_limit')) == (low, high)
            assert servo.register('indirect_address_1') == 70  # hardware error status
        else:
            assert (servo.register('cw_angle_limit'),
                    servo.register('ccw_angle_limit')) == (low, high)
        assert not servo.torque_enabled
        bank.drain_events()
        bank.configure()  # EEPROM is written only where it differs
        assert not [e for e in bank.drain_events() if 'set to' in e.message]
        bank.close()


def test_configure_names_missing_and_wrong_servos():
    with Mx28BusEmulator(ids=[1, 2, 3]) as bus:
        bus.servo(2).set_register('model_number', 311)
        bank = make_bank(bus)
        with pytest.raises(ServoError) as failure:
            bank.configure()
        assert 'right_distal (id 4) does not answer' in str(failure.value)
        assert 'left_distal (id 2): model number 311, expected 30' in str(failure.value)
        bank.close()
    with Mx28BusEmulator(protocol=1.0) as legacy:  # legacy firmware, driver set for 2.0
        bank = ActuatorBank(BankConfig.from_parameters(parameters(legacy.path, 2.0)))
        bank.open()
        with pytest.raises(ServoError, match='does not answer'):
            bank.configure()
        bank.close()


def test_eeprom_is_written_with_torque_off_only():
    with Mx28BusEmulator() as bus:
        bus.servo(1).set_register('torque_enable', 1)
        bank = make_bank(bus)
        bank.configure()
        events = [e.message for e in bank.drain_events()]
        assert 'left_proximal (id 1): torque off to write its settings' in events
        assert bus.servo(1).register('return_delay_time') == 0
        assert bus.servo(1).register('operating_mode') == 3
        bank.close()


def test_torque_on_seeds_the_goal_at_the_present_position(protocol):
    with Mx28BusEmulator(protocol=protocol) as bus:
        bus.servo(2).set_present_position(2500)
        bank = make_bank(bus)
        bank.configure()
        bank.enable_torque(True, time.monotonic())
        assert bus.servo(2).goal_position == 2500
        assert all(bus.servo(i).torque_enabled for i in bus.ids)
        assert bank.enable_torque(False) == []
        assert not any(bus.servo(i).torque_enabled for i in bus.ids)
        bank.close()


def test_a_command_is_one_sync_write_with_clamped_goals(rig):
    bus, bank = rig
    positions = {'left_proximal': 0.25, 'left_distal': 3.0, 'right_proximal': math.nan,
                 'elbow': 0.1}
    command(bank, positions)  # caught up with since the activation
    flush(bank)
    before = bus.received_packets
    result = bank.command(positions, time.monotonic())
    assert result.written == 4
    assert result.saturated == ('left_distal',)
    assert result.invalid == ('right_proximal',)
    assert result.unknown == ('elbow',)
    flush(bank)
    reads = 1 if bus.protocol == 2.0 else 4  # 1.0 has no sync read
    assert bus.received_packets - before == 1 + reads, [e.message for e in bank.drain_events()]
    goals = bus.goal_positions()
    assert goals[1] == 2048 + round(2 * 0.25 / RAD_PER_TICK)
    assert goals[2] == 2048 + round(2 * 1.0 / RAD_PER_TICK)  # clamped to max
    assert goals[3] == 2048  # NaN never becomes a goal
    assert bank.servos[1].saturated_commands >= 1


def test_state_in_joint_units(rig):
    bus, bank = rig
    bus.servo(1).external_motion = True
    bus.servo(1).set_present_position(2048 + 1000)
    bus.servo(3).set_external_load(0.4)
    state = bank.read_state(time.monotonic())
    assert state.names == JOINTS
    assert state.positions[0] == pytest.approx(1000 * RAD_PER_TICK / 2.0, abs=1e-9)
    assert state.efforts[2] == pytest.approx(0.4, abs=0.002)
    assert state.velocities[1] == pytest.approx(0.0)
    servo = bank.servos[0]
    assert servo.voltage_v == pytest.approx(12.0, abs=0.1)
    assert servo.temperature_c == pytest.approx(30.0, abs=1.0)


def test_a_silent_servo_reads_nan_and_counts_timeouts(rig):
    bus, bank = rig
    bus.inject_fault(3, 'no_reply')
    state = bank.read_state(time.monotonic())
    assert math.isnan(state.positions[2])
    assert all(math.isfinite(p) for i, p in enumerate(state.positions) if i != 2)
    assert bank.servos[2].timeouts >= 1
    bus.clear_fault(3)
    state = bank.read_state(time.monotonic())
    assert all(math.isfinite(p) for p in state.positions)


def test_corrupted_replies_are_counted(rig):
    bus, bank = rig
    bus.inject_fault(2, 'corrupt_reply', count=1)
    state = bank.read_state(time.monotonic())
    assert math.isnan(state.positions[1])
    assert bank.servos[1].crc_errors == 1
    assert math.isfinite(bank.read_state(time.monotonic()).positions[1])


def test_an_overload_is_recovered(rig):
    bus, bank = rig
    command(bank, {'left_distal': 0.3})
    bus.inject_fault(2, 'overload')
    servo = bank.servos[1]
    until(bank, lambda: servo.recoveries == 1, what='recovery')
    assert servo.faults == 1 and servo.state == OK and 'overload' in servo.last_fault
    assert bus.servo(2).torque_enabled
    assert bus.servo(2).hardware_error == 0
    assert bus.servo(2).reboots == (1 if bus.protocol == 2.0 else 0)
    # re-seeded where it stopped, and commands reach it again
    assert abs(bus.servo(2).goal_position - bus.servo(2).present_position) < 2
    command(bank, {'left_distal': 0.0})
    flush(bank)
    assert bus.goal_positions()[2] == 2048


def test_a_persistent_fault_uses_up_the_attempts_and_leaves_torque_off(rig):
    bus, bank = rig
    bus.inject_fault(4, 'overheating')
    servo = bank.servos[3]
    until(bank, lambda: servo.state == GIVEN_UP, what='failed state')
    assert servo.faults == 4  # three recoveries, then left safe
    if bus.protocol == 2.0:
        assert bus.servo(4).reboots == 3
    assert not bus.servo(4).torque_enabled
    assert any('left with torque off' in e.message for e in bank.drain_events())
    assert all(bus.servo(i).torque_enabled for i in (1, 2, 3))
    before = bus.servo(4).goal_position
    command(bank, {'right_distal': 0.5})  # a failed servo gets no goals
    flush(bank)
    assert bus.goal_positions()[4] == before


def test_the_torque_off_policy_does_not_recover():
    with Mx28BusEmulator() as bus:
        bank = make_bank(bus, recovery={'action': 'torque_off'})
        bank.configure()
        bank.enable_torque(True, time.monotonic())
        bus.inject_fault(1, 'overload')
        until(bank, lambda: bank.servos[0].state == GIVEN_UP, what='failed state')
        assert bus.servo(1).reboots == 0 and not bus.servo(1).torque_enabled
        bank.enable_torque(True, time.monotonic())  # activation re-arms (reboot first)
        until(bank, lambda: bank.servos[0].state == OK and bus.servo(1).torque_enabled,
              what='re-armed')
        bank.close()


def test_a_tripped_bus_watchdog_is_cleared():
    with Mx28BusEmulator() as bus:
        bank = make_bank(bus, bus_watchdog=0.1)
        bank.configure()
        bank.enable_torque(True, time.monotonic())
        assert bus.servo(1).register('bus_watchdog') == 5
        bus.inject_fault(1, 'bus_watchdog')
        until(bank, lambda: bank.servos[0].bus_watchdog_trips == 1
              and bus.servo(1).register('bus_watchdog') == 5, what='the trip cleared')
        assert bank.servos[0].recoveries == 0  # a trip is not a recovery
        events = [e.message for e in bank.drain_events()]
        assert any('bus watchdog cleared (trip 1)' in e for e in events), events
        assert not any('recovered' in e for e in events), events
        command(bank, {'left_proximal': 0.2})
        flush(bank)
        assert bus.goal_positions()[1] == 2048 + round(2 * 0.2 / RAD_PER_TICK)
        bank.close()


def test_lost_torque_is_restored(rig):
    bus, bank = rig
    bus.servo(1).set_register('torque_enable', 0)  # e.g. a brown-out reset
    until(bank, lambda: bank.servos[0].recoveries == 1, what='recovery')
    assert bus.servo(1).torque_enabled


def test_a_vanished_port_raises_port_lost_and_reconnects(tmp_path):
    bus = Mx28BusEmulator(link=tmp_path / 'ttyMX28')
    bus.start()
    try:
        bank = make_bank(bus)
        bank.configure()
        bank.enable_torque(True, time.monotonic())
        bus.disconnect()
        with pytest.raises(PortLost):
            for _ in range(3):
                bank.read_state(time.monotonic())
        assert not bank.connected
        with pytest.raises(BusError):
            bank.reconnect(active=True)
        bus.reconnect()
        bank.reconnect(active=True)
        assert bank.connected and bank.reconnects == 1
        assert all(bus.servo(i).torque_enabled for i in bus.ids)
        assert all(math.isfinite(p) for p in bank.read_state(time.monotonic()).positions)
        bank.close()
        assert not any(bus.servo(i).torque_enabled for i in bus.ids)
    finally:
        bus.stop()


def test_goals_never_carry_an_unstuffed_header():
    with Mx28BusEmulator() as bus:
        angle = -131073 * RAD_PER_TICK
        bank = make_bank(bus, operating_mode='extended_position', **{
            'left_proximal': {'ratio': 1.0, 'zero': 0, 'min': -250.0, 'max': 250.0}})
        bank.configure()
        bus.servo(1).set_present_position(-131073 + 20)  # the goal catches up from here
        bank.enable_torque(True, time.monotonic())
        command(bank, {'left_proximal': angle})
        flush(bank)
        assert bus.goal_positions()[1] == -131072
        assert bus.bad_packets == 0
        bank.close()


def test_indirect_map_survives_reconfigure_and_is_restored_after_reboot():
    with Mx28BusEmulator() as bus:
        bank = make_bank(bus)
        bank.configure()
        bus.servo(3).reboot(time.monotonic())  # RAM back to defaults, as a power cycle
        bus.servo(3).boot_time_s = 0.0
        assert bus.servo(3).register('indirect_address_1') == INDIRECT_ADDRESS_START + 56
        bank.configure()
        assert bus.servo(3).register('indirect_address_1') == 70
        bank.close()


def test_hold_sets_the_goals_to_the_measured_positions(rig):
    bus, bank = rig
    command(bank, {'left_proximal': 0.9})
    flush(bank)
    bus.servo(1).set_present_position(2300)  # on its way when the commands stop
    bus.servo(1).external_motion = True
    bank.read_state(time.monotonic())
    assert bank.hold() == 4
    flush(bank)
    assert bus.goal_positions()[1] == 2300
    assert bus.goal_positions()[2] == 2048


def test_a_reversed_winding_flips_position_velocity_and_effort():
    with Mx28BusEmulator() as bus:
        bank = make_bank(bus, right_distal={'ratio': -2.0})
        bank.configure()
        bank.enable_torque(True, time.monotonic())
        command(bank, {'right_distal': 0.5})
        flush(bank)
        assert bus.goal_positions()[4] == 2048 - round(2 * 0.5 / RAD_PER_TICK)
        bus.servo(4).set_external_load(0.3)
        moving = until_state(bank, lambda s: s.velocities[3] > 0.0)
        assert 0.0 < moving.positions[3] < 0.5  # closing, in the joint's sense
        # at the goal and no longer moving: the load is then the external load alone
        still = until_state(bank, lambda s: abs(s.positions[3] - 0.5) < 0.002
                            and s.velocities[3] == 0.0)
        assert still.efforts[3] == pytest.approx(-0.3, abs=0.01)
        bank.close()


def until_state(bank: ActuatorBank, predicate, timeout: float = 5.0):
    """Read states until one satisfies ``predicate``; bounded."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        state = bank.read_state(time.monotonic())
        if predicate(state):
            return state
    raise TimeoutError('no state satisfied the condition')


def give_up_on(bus, bank, servo_id: int = 1) -> None:
    """Overload ``servo_id`` until the policy has used its three recoveries and gives up."""
    servo = bank.servos[bank.config.joints.index(
        next(j for j in bank.config.joints if j.servo_id == servo_id))]
    for recovery in range(1, 4):
        bus.inject_fault(servo_id, 'overload')
        until(bank, lambda r=recovery: servo.recoveries == r, what=f'recovery {recovery}')
    bus.inject_fault(servo_id, 'overload')
    until(bank, lambda: servo.state == GIVEN_UP, what='given up')
    assert not bus.servo(servo_id).torque_enabled


def test_a_given_up_servo_stays_torque_off_when_the_port_returns(tmp_path):
    bus = Mx28BusEmulator(link=tmp_path / 'ttyMX28')
    bus.start()
    try:
        bank = make_bank(bus)
        bank.configure()
        bank.enable_torque(True, time.monotonic())
        give_up_on(bus, bank, 1)
        bus.disconnect()
        with pytest.raises(PortLost):
            for _ in range(3):
                bank.read_state(time.monotonic())
        bus.reconnect()
        bank.reconnect(active=True)
        for _ in range(20):  # supervision keeps running after the port is back
            bank.read_state(time.monotonic())
        assert not bus.servo(1).torque_enabled
        assert bank.servos[0].state == GIVEN_UP
        assert bus.servo(1).reboots == 3  # no fresh budget: no fourth reboot
        assert all(bus.servo(i).torque_enabled for i in (2, 3, 4))
        bank.close()
    finally:
        bus.stop()


def test_a_given_up_servo_stays_torque_off_when_torque_resumes(rig):
    bus, bank = rig
    give_up_on(bus, bank, 1)
    bank.enable_torque(False)          # the command watchdog's torque off ...
    bank.resume_torque()  # ... and the next command
    for _ in range(20):
        bank.read_state(time.monotonic())
    assert not bus.servo(1).torque_enabled and bank.servos[0].state == GIVEN_UP
    assert all(bus.servo(i).torque_enabled for i in (2, 3, 4))


def test_only_an_operator_reset_re_energises_a_given_up_servo(rig):
    bus, bank = rig
    give_up_on(bus, bank, 1)
    reboots = bus.servo(1).reboots
    with pytest.raises(ServoError, match='not given up'):
        bank.reset_servo('left_distal', time.monotonic())
    bank.reset_servo('left_proximal', time.monotonic())
    until(bank, lambda: bank.servos[0].state == OK and bus.servo(1).torque_enabled,
          what='re-armed by the operator')
    assert bank.servos[0].attempts <= 1  # the budget starts again
    if bus.protocol == 2.0:
        assert bus.servo(1).reboots == reboots + 1
    assert abs(bus.servo(1).goal_position - bus.servo(1).present_position) < 2


def test_a_given_up_servo_found_with_torque_on_is_turned_off_again(rig):
    bus, bank = rig
    give_up_on(bus, bank, 1)
    bus.servo(1).latched = 0  # cooled down, and someone else on the bus turns it on
    if bus.protocol == 2.0:
        bus.servo(1).set_register('hardware_error_status', 0)
    else:
        bus.servo(1).set_register('torque_limit', 1023)
    bus.servo(1).set_register('torque_enable', 1)
    assert bus.servo(1).torque_enabled
    until(bank, lambda: not bus.servo(1).torque_enabled, what='torque off again')
    assert bank.servos[0].state == GIVEN_UP


def test_bus_watchdog_trips_from_a_silent_driver_never_give_a_servo_up():
    """A stalled driver trips every Bus Watchdog: that is the bus, not a servo fault."""
    with Mx28BusEmulator() as bus:
        bank = make_bank(bus, bus_watchdog=0.1)
        bank.configure()
        bank.enable_torque(True, time.monotonic())
        servo = bank.servos[0]
        for trip in range(1, 6):  # more trips than the recovery budget
            bus.inject_fault(1, 'bus_watchdog')
            until(bank, lambda t=trip: servo.bus_watchdog_trips == t
                  and bus.servo(1).register('bus_watchdog') == 5, what=f'trip {trip} cleared')
        assert servo.state == OK and servo.attempts == 0 and servo.recoveries == 0
        assert bus.servo(1).torque_enabled and bus.servo(1).reboots == 0
        command(bank, {'left_proximal': 0.2})
        flush(bank)
        assert bus.goal_positions()[1] == 2048 + round(2 * 0.2 / RAD_PER_TICK)
        bank.close()



@pytest.mark.parametrize('register', ['firmware_version', 'present_position'])
def test_a_refused_read_is_a_servo_error_naming_the_register(protocol, register):
    """A servo that refuses a READ answers an error status without data: a ServoError.

    ``present_position`` is 4 bytes in Protocol 2.0: the SDK's 4-byte read indexes data the
    status packet does not have.
    """
    with Mx28BusEmulator(protocol=protocol) as bus:
        bank = make_bank(bus)
        servo = bus.servo(1)
        read = servo.read
        refused = servo.table[register].address

        def refuse(address: int, count: int) -> bytes:
            if address == refused:
                raise Reject('access')
            return read(address, count)

        servo.read = refuse
        with pytest.raises(ServoError, match=rf'left_proximal \(id 1\): reading {register} '
                                             rf'failed'):
            bank.configure()
            bank.enable_torque(True, time.monotonic())
        bank.close()


# --- what is wanted follows the lifecycle -----------------------------------------------------

@pytest.mark.parametrize('case', ['deactivated', 'activation failed'])
def test_a_bank_that_is_not_active_turns_torque_off_when_the_port_returns(tmp_path, case):
    """The port goes before a deactivate (or an activation) reaches the servos."""
    bus = Mx28BusEmulator(link=tmp_path / 'ttyMX28')
    bus.start()
    try:
        bank = make_bank(bus)
        bank.configure()
        if case == 'deactivated':
            bank.enable_torque(True, time.monotonic())
        else:  # the servos were left energised by someone else
            for servo_id in bus.ids:
                bus.servo(servo_id).set_register('torque_enable', 1)
        bus.disconnect()
        with pytest.raises(PortLost):
            for _ in range(3):
                bank.read_state(time.monotonic())
        with pytest.raises(PortLost):  # the deactivate or the activation cannot reach them
            bank.enable_torque(case != 'deactivated', time.monotonic())
        assert not bank.torque_wanted
        assert all(bus.servo(i).torque_enabled for i in bus.ids)  # still on, out of reach
        bus.reconnect()
        bank.reconnect(active=False)
        assert not any(bus.servo(i).torque_enabled for i in bus.ids)
        events = [e.message for e in bank.drain_events()]
        assert any('torque found on with none wanted; torque off' in e for e in events)
        bank.command({'left_proximal': 0.3}, time.monotonic())  # commands move nothing
        for _ in range(10):
            bank.read_state(time.monotonic())
        assert not any(bus.servo(i).torque_enabled for i in bus.ids)
        bank.close()
    finally:
        bus.stop()


def test_configure_leaves_every_servo_with_torque_off(protocol):
    with Mx28BusEmulator(protocol=protocol) as bus:
        bus.servo(3).set_register('torque_enable', 1)  # e.g. left on by a killed driver
        bank = make_bank(bus)
        bank.configure()
        assert not any(bus.servo(i).torque_enabled for i in bus.ids)
        bank.close()


# --- the bank never jumps ---------------------------------------------------------------------

def goal_rad(bus, servo_id: int = 1) -> float:
    """Return servo ``servo_id``'s goal as a joint-equivalent angle (the tests' ratio 2)."""
    return (bus.goal_positions()[servo_id] - 2048) * RAD_PER_TICK / 2.0


def test_after_activation_a_far_command_is_caught_up_with_at_the_catch_up_rate(rig):
    bus, bank = rig
    rate = bank.config.catch_up_rate_rad_s
    now = time.monotonic()
    held = bus.goal_positions()
    bank.command({}, now)  # a command with no names moves nothing
    flush(bank)
    assert bus.goal_positions() == held
    goals = []
    for _ in range(30):  # 0.6 s of commands at 50 Hz, all of them 0.9 rad away
        bank.command({'left_proximal': 0.9}, now)
        flush(bank)
        goals.append(goal_rad(bus))
        now += CATCH_UP_STEP_S
    steps = [b - a for a, b in zip([0.0] + goals, goals, strict=False)]
    assert max(steps) <= rate * CATCH_UP_STEP_S + RAD_PER_TICK
    assert goals[-1] == pytest.approx(30 * rate * CATCH_UP_STEP_S, abs=2 * RAD_PER_TICK)
    assert bank.servos[0].catching_up
    command(bank, {'left_proximal': 0.9})  # caught up: then commands pass as they are
    assert not bank.servos[0].catching_up
    bank.command({'left_proximal': 0.5}, time.monotonic())
    flush(bank)
    assert goal_rad(bus) == pytest.approx(0.5, abs=RAD_PER_TICK)


def test_commands_at_a_lower_rate_catch_up_at_the_catch_up_rate_still(rig):
    # a commander at 20 Hz (a slower marker rate, a loaded host): each command moves the goal
    # the rate times the time since the one before, so the catch-up keeps its speed
    bus, bank = rig
    rate = bank.config.catch_up_rate_rad_s
    now = time.monotonic()
    goals = []
    for _ in range(10):
        bank.command({'left_proximal': 0.9}, now)
        flush(bank)
        goals.append(goal_rad(bus))
        now += 0.05
    steps = [b - a for a, b in zip(goals, goals[1:], strict=False)]
    assert goals[0] == pytest.approx(rate * CATCH_UP_STEP_S, abs=RAD_PER_TICK)
    assert max(steps) <= rate * 0.05 + RAD_PER_TICK
    assert goals[-1] == pytest.approx(rate * (CATCH_UP_STEP_S + 9 * 0.05), abs=2 * RAD_PER_TICK)


def test_a_pause_in_the_commands_is_a_stop_caught_up_from_the_goal_in_force(rig):
    bus, bank = rig
    command(bank, {'left_proximal': 0.2})
    now = time.monotonic() + 10.0  # commands come back after a pause (a stalled process)
    bank.command({'left_proximal': 0.8}, now)
    flush(bank)
    assert goal_rad(bus) == pytest.approx(0.2 + bank.config.catch_up_rate_rad_s
                                          * CATCH_UP_STEP_S, abs=RAD_PER_TICK)


def test_after_a_hold_the_goal_catches_up_from_the_present_position(rig):
    bus, bank = rig
    command(bank, {'left_proximal': 0.0})
    bus.servo(1).external_motion = True
    bus.servo(1).set_present_position(2048 + 200)  # pushed away while the commands stopped
    bank.read_state(time.monotonic())
    bank.hold()
    bank.command({'left_proximal': -0.4}, time.monotonic())
    flush(bank)
    step = bank.config.catch_up_rate_rad_s * CATCH_UP_STEP_S
    assert goal_rad(bus) == pytest.approx(200 * RAD_PER_TICK / 2.0 - step, abs=RAD_PER_TICK)


# --- a reset refuses while the fault lasts ----------------------------------------------------

def overheat_until_given_up(bus, bank) -> None:
    """Overheat servo 1 (it stays hot) until the bank gives up on it."""
    bus.inject_fault(1, 'overheating')
    until(bank, lambda: bank.servos[0].state == GIVEN_UP, what='given up')
    assert not bus.servo(1).torque_enabled


@pytest.mark.parametrize('torque_wanted', [True, False], ids=['active', 'inactive'])
def test_a_reset_of_a_servo_still_too_hot_is_refused_saying_what_to_wait_for(rig,
                                                                           torque_wanted):
    bus, bank = rig
    overheat_until_given_up(bus, bank)
    if not torque_wanted:
        bank.enable_torque(False)
    reboots = bus.servo(1).reboots
    with pytest.raises(ServoError, match=r'still faulted: temperature 9\d degC at or over its '
                                         r'limit of 80 degC: wait until it has cooled below '
                                         r'80 degC; not reset'):
        bank.reset_servo('left_proximal', time.monotonic())
    for _ in range(10):
        bank.read_state(time.monotonic())
    assert bank.servos[0].state == GIVEN_UP and not bus.servo(1).torque_enabled
    assert bus.servo(1).reboots == reboots  # nothing rebooted it
    assert 'cooled below 80 degC' in bank.servos[0].last_fault  # what the diagnostics say
    bus.clear_fault(1, 'overheating')  # cooled down
    bank.reset_servo('left_proximal', time.monotonic())
    if torque_wanted:
        until(bank, lambda: bank.servos[0].state == OK and bus.servo(1).torque_enabled,
              what='re-armed')
    else:
        assert bank.servos[0].state == OK and not bus.servo(1).torque_enabled


def test_a_reset_on_a_bad_supply_is_refused(rig):
    bus, bank = rig
    overheat_until_given_up(bus, bank)
    bus.clear_fault(1, 'overheating')
    bus.inject_fault(1, 'input_voltage')
    with pytest.raises(ServoError, match=r'input voltage \d+\.\d V outside its limits .* wait '
                                         r'until the supply is back within them'):
        bank.reset_servo('left_proximal', time.monotonic())
    assert bank.servos[0].state == GIVEN_UP and not bus.servo(1).torque_enabled


def test_a_reset_as_the_port_goes_re_arms_nothing(tmp_path, protocol):
    bus = Mx28BusEmulator(protocol=protocol, link=tmp_path / 'ttyMX28')
    bus.start()
    try:
        bank = make_bank(bus)
        bank.configure()
        bank.enable_torque(True, time.monotonic())
        overheat_until_given_up(bus, bank)
        bus.clear_fault(1, 'overheating')  # a reset would succeed now, but the port goes
        bus.disconnect()
        with pytest.raises(PortLost):
            bank.reset_servo('left_proximal', time.monotonic())
        assert bank.servos[0].state == GIVEN_UP
        bus.reconnect()
        bank.reconnect(active=True)
        for _ in range(20):
            bank.read_state(time.monotonic())
        assert bank.servos[0].state == GIVEN_UP and not bus.servo(1).torque_enabled
        assert all(bus.servo(i).torque_enabled for i in (2, 3, 4))
        bank.close()
    finally:
        bus.stop()


def test_an_activation_leaves_a_servo_still_too_hot_given_up(rig):
    bus, bank = rig
    overheat_until_given_up(bus, bank)
    bank.enable_torque(False)
    reboots = bus.servo(1).reboots
    assert bank.enable_torque(True, time.monotonic()) == ['left_proximal (id 1)']
    for _ in range(10):
        bank.read_state(time.monotonic())
    assert bank.servos[0].state == GIVEN_UP and not bus.servo(1).torque_enabled
    assert bus.servo(1).reboots == reboots
    assert all(bus.servo(i).torque_enabled for i in (2, 3, 4))
