"""The real bank (dynamixel-sdk on the emulator's pseudo-terminal) on an XM430-W350 bus."""

import math
import time

import pytest

from spot_gripper.dynamixel.bank import ActuatorBank, BankConfig, ServoError
from spot_gripper.dynamixel.emulator import Mx28BusEmulator

JOINTS = ('left_proximal', 'left_distal', 'right_proximal', 'right_distal')


def config(port: str, **overrides) -> BankConfig:
    params = {'port': port, 'servo_model': 'XM430-W350', 'latency_timer_ms': 16.0,
              'bus_watchdog': 0.1, 'joints': list(JOINTS), **overrides}
    for servo_id, joint in enumerate(JOINTS, start=1):
        params[joint] = {'id': servo_id, 'ratio': 1.0, 'zero': 2048, 'min': -1.0, 'max': 1.0}
    return BankConfig.from_parameters(params)


def wait_for(predicate, bank: ActuatorBank, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        bank.read_state(time.monotonic())
        if predicate():
            return
    raise TimeoutError('condition not met')


def test_the_bank_drives_an_xm430_bus():
    """Configure, activate, command, read state (current as effort), torque off."""
    with Mx28BusEmulator(ids=[1, 2, 3, 4], model=1020) as bus:
        bank = ActuatorBank(config(bus.path))
        bank.open()
        lines = bank.configure()
        assert all('XM430-W350 model 1020' in line for line in lines)
        assert bank.audit_findings == {joint: [] for joint in JOINTS}
        servo = bus.servo(1)
        assert servo.register('operating_mode') == 3
        assert (servo.register('min_position_limit'), servo.register('max_position_limit')) \
            == bank.servos[0].require_transmission().tick_range()
        assert not servo.torque_enabled
        assert bank.enable_torque(True, time.monotonic()) == []
        assert all(bus.servo(i).torque_enabled for i in bus.ids)
        assert servo.register('bus_watchdog') == 5  # 0.1 s armed with torque
        target = {joint: 0.3 for joint in JOINTS}
        now = time.monotonic()
        for _ in range(200):  # a 50 Hz stream on injected time, until the goals caught up
            bank.command(target, now)
            now += 0.02
        bank.read_state(time.monotonic())  # a round trip: the emulator has the goals sent
        goal = bank.servos[0].require_transmission().to_ticks(0.3)
        assert servo.goal_position == round(goal)
        wait_for(lambda: abs(bank.read_state(time.monotonic()).positions[0] - 0.3) < 0.01,
                 bank)
        servo.set_external_load(0.5)  # the plant pulls: the XM430 reports it as current
        state = bank.read_state(time.monotonic())
        assert servo.register('present_current') == pytest.approx(0.5 * 1193, abs=60)
        assert state.efforts[0] == pytest.approx(0.5, abs=0.05)
        assert all(math.isfinite(p) for p in state.positions)
        assert bank.enable_torque(False) == []
        assert not any(bus.servo(i).torque_enabled for i in bus.ids)
        bank.close()


def test_an_mx28_bus_is_refused_when_xm430s_are_configured():
    with Mx28BusEmulator(ids=[1, 2, 3, 4], protocol=2.0) as bus:
        bank = ActuatorBank(config(bus.path))
        bank.open()
        with pytest.raises(ServoError, match=r'model number 30, expected 1020 \(XM430-W350'):
            bank.configure()
        bank.close()


def test_a_mixed_bus_names_the_odd_servo():
    with Mx28BusEmulator(ids=[1, 2, 3, 4], model=1020, models={3: 30}) as bus:
        bank = ActuatorBank(config(bus.path))
        bank.open()
        with pytest.raises(ServoError) as raised:
            bank.configure()
        assert 'right_proximal (id 3): model number 30' in str(raised.value)
        assert 'id 1' not in str(raised.value)
        bank.close()
