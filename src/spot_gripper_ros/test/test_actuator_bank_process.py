"""The actuator_bank as its own process, against the MX-28 bus emulator on a pseudo-terminal.

What only a real process shows: a bank frozen by SIGSTOP while its commander goes on (the
servos' Bus Watchdog stops them, or, on the legacy firmware without one, they hold the last
goal), then SIGCONT; and lifecycle requests from another process (a Probe) for transitions
the bank's state does not have.
"""

import signal
import time

from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
import pytest
from sensor_msgs.msg import JointState

from spot_gripper.config import config_path
from spot_gripper.dynamixel.bank import CATCH_UP_STEP_S
from spot_gripper.dynamixel.control_table import RAD_PER_TICK
from spot_gripper.dynamixel.emulator import Mx28BusEmulator, peak_speed
from spot_gripper_ros.messages import joint_state
from spot_gripper_ros.processes import NodeProcess, ros_arguments
from spot_gripper_ros.testing import Probe, wait_for

SETTINGS = {
    'latency_timer_ms': 16.0,  # the SDK's own timeouts: replies from a pty thread jitter
    'diagnostics_period': 0.2,
    'reconnect_period': 0.1,
    'preflight.markers': False,  # the bank alone on a bench: no markers, no controller
}


def bank_process(bus: Mx28BusEmulator, log_dir, **parameters) -> NodeProcess:
    """Start the bank on the robot's file, on ``bus``, with ``parameters`` over it."""
    arguments = ros_arguments(params_files=[config_path('actuator_bank.yaml')],
                              parameters={**SETTINGS, 'port': bus.path, **parameters})
    return NodeProcess('actuator_bank', arguments, log_dir=log_dir).start()


def torques(bus: Mx28BusEmulator) -> list[bool]:
    return [bus.servo(i).torque_enabled for i in bus.ids]


class Ramp:
    """A commander of left_proximal: a ramp at ``rate`` rad/s, published at most at 50 Hz.

    :meth:`step` publishes when 20 ms have passed (call it from a wait's condition);
    :meth:`stop_ramping` keeps publishing the last value.
    """

    def __init__(self, publisher, rate_rad_s: float) -> None:
        self.publisher = publisher
        self.rate = rate_rad_s
        self.start = time.monotonic()
        self.value = 0.0
        self.ramping = True
        self._sent = -1.0

    def step(self) -> float:
        now = time.monotonic()
        if self.ramping:
            self.value = self.rate * (now - self.start)
        if now - self._sent >= 0.02:
            self.publisher.publish(joint_state(['left_proximal'], [self.value]))
            self._sent = now
        return self.value

    def stop_ramping(self) -> None:
        self.ramping = False


@pytest.mark.parametrize('protocol', [2.0, 1.0], ids=['bus-watchdog-trips', 'no-bus-watchdog'])
def test_after_a_freeze_the_goal_starts_where_the_servo_is_and_catches_up_at_the_rate(
        tmp_path, protocol):
    """SIGSTOP while the commander ramps at 0.6 rad/s, SIGCONT once it is 0.5 rad ahead."""
    rate = 1.0  # catch_up_rate, joint-equivalent rad/s (ratio 1 in the robot's file)
    with Mx28BusEmulator(protocol=protocol) as bus:
        bank = bank_process(bus, tmp_path, autostart=True, protocol_version=protocol,
                            bus_watchdog=0.1 if protocol == 2.0 else 0.0, catch_up_rate=rate)
        servo = bus.servo(1)
        try:
            with Probe() as probe:
                diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
                wait_for(lambda: all(torques(bus)) or not bank.running, 20.0, 'torque on')
                assert bank.running, bank.output()
                ramp = Ramp(probe.publisher('actuator_bank/command', JointState,
                                            wait_subscribers=1), 0.6)
                to_rad = RAD_PER_TICK  # ticks -> joint-equivalent rad, ratio 1
                # following: behind the ramp by at most 0.1 rad (the command's way, 0.17 s)
                wait_for(lambda: ramp.step() > 0.2 and
                         abs((servo.goal_position - 2048) * to_rad - ramp.value) < 0.1,
                         10.0, 'the goal following the ramp')
                trace = servo.trace_motion()
                stalls = int(bus_values(diagnostics).get('cycle_stalls', 0))
                bank.send_signal(signal.SIGSTOP)
                wait_for(lambda: ramp.step() - (servo.present_position - 2048) * to_rad > 0.5
                         and (protocol == 1.0 or servo.watchdog_tripped), 10.0,
                         'the ramp 0.5 rad ahead of the frozen bank')
                ramp.stop_ramping()  # from here on every move is the bank's catch-up
                stopped = servo.present_position
                resumed = time.monotonic()
                bank.send_signal(signal.SIGCONT)
                target = 2048 + ramp.value / to_rad
                wait_for(lambda: ramp.step() and abs(servo.goal_position - target) <= 1.0,
                         10.0, 'the goal caught up with the commands')
                wait_for(lambda: int(bus_values(diagnostics).get('cycle_stalls', 0)) > stalls,
                         5.0, 'the stall counted on /diagnostics')
        finally:
            bank.send_signal(signal.SIGCONT)
            assert bank.stop() == 0, bank.output()
    goals = [(t, goal) for t, _, goal in list(trace) if t >= resumed]
    # the cone of the catch-up: from where the servo stopped, at most the rate (one step late)
    for t, goal in goals:
        allowed = rate * (t - resumed + CATCH_UP_STEP_S) / to_rad + 2.0
        assert abs(goal - stopped) <= allowed, (
            f'goal {goal} at {t - resumed:.3f} s after SIGCONT, {abs(goal - stopped):.0f} '
            f'ticks from where the servo stopped ({allowed:.0f} allowed)')
    print(f'after SIGCONT: servo peak {peak_speed(trace, resumed) * to_rad:.2f} rad/s '
          f'(catch_up_rate {rate} rad/s), the goal caught up after '
          f'{goals[-1][0] - resumed:.2f} s')
    output = bank.output()
    if protocol == 2.0:  # a trip is counted as a trip, not a recovery
        assert 'bus watchdog cleared (trip 1)' in output and 'recovered' not in output, output


def bus_values(diagnostics: list) -> dict[str, str]:
    """Return the values of the latest bank status on /diagnostics ({} before the first)."""
    for array in reversed(list(diagnostics)):
        for status in array.status:
            if status.name == 'actuator_bank: bus':
                return {kv.key: kv.value for kv in status.values}
    return {}


def change(probe: Probe, transition_id: int = 0, label: str = '') -> bool:
    client = probe.node.create_client(ChangeState, '/actuator_bank/change_state')
    request = ChangeState.Request()
    request.transition = Transition(id=transition_id, label=label)
    return probe.call(client, request).success


def lifecycle_state(probe: Probe) -> int:
    client = probe.node.create_client(GetState, '/actuator_bank/get_state')
    return probe.call(client, GetState.Request()).current_state.id


def test_a_transition_the_state_does_not_have_is_refused_and_the_bank_stays_up(tmp_path):
    t = Transition
    invalid = {  # state -> transition ids it does not have
        State.PRIMARY_STATE_UNCONFIGURED: [t.TRANSITION_ACTIVATE, t.TRANSITION_DEACTIVATE,
                                           t.TRANSITION_CLEANUP],
        State.PRIMARY_STATE_INACTIVE: [t.TRANSITION_CONFIGURE, t.TRANSITION_DEACTIVATE],
        State.PRIMARY_STATE_ACTIVE: [t.TRANSITION_ACTIVATE, t.TRANSITION_CONFIGURE,
                                     t.TRANSITION_CLEANUP],
    }
    with Mx28BusEmulator() as bus:
        bank = bank_process(bus, tmp_path)
        try:
            with Probe() as probe:
                for state, reach, torque in [
                        (State.PRIMARY_STATE_UNCONFIGURED, None, False),
                        (State.PRIMARY_STATE_INACTIVE, t.TRANSITION_CONFIGURE, False),
                        (State.PRIMARY_STATE_ACTIVE, t.TRANSITION_ACTIVATE, True)]:
                    if reach is not None:
                        assert change(probe, reach), bank.output()
                    for transition in invalid[state]:
                        assert not change(probe, transition), (state, transition)
                        assert lifecycle_state(probe) == state, (state, transition)
                        assert bank.running, bank.output()
                        assert torques(bus) == [torque] * 4, (state, transition)
                assert not change(probe, label='activate')  # by label, as before
                assert change(probe, t.TRANSITION_DEACTIVATE)
                assert torques(bus) == [False] * 4
        finally:
            assert bank.stop() == 0, bank.output()
    assert 'Traceback' not in bank.output()
    assert "transition 3 refused: not one of the state 'unconfigured'" in bank.output()
