"""How fast the servos move: undisturbed closed loops, and after the bank has been frozen.

Three measurements, each against the real ``actuator_bank`` process and dynamixel-sdk:

1. ``closed-loop``: the devices mock (``mock_mode: devices``: the mock's plant behind an
   emulated MX-28 bus and PhaseSpace stream, the real bridge and bank) with the shipped PID
   and the tuned presets, hold maneuver with the controller switched on at ``--start`` s;
   prints each law's peak command and servo speeds (joint-equivalent rad/s: the commands by
   their capture stamps, the servo from the bank's own ``actuator_bank/state`` over 60 ms),
   the joint's lowest angle and RMS error after the switch-on, and how often the bank saw its
   own cycle stall (each a stop it caught up from at ``catch_up_rate``).
2. ``freeze``: the bank alone on an emulated bus (the robot's file, Bus Watchdog 0.1 s), a
   commander ramping ``left_proximal`` at 0.6 rad/s from where the servo holds; the bank is
   frozen with SIGSTOP for 3 s, then SIGCONT. Prints how far the first goal after SIGCONT is
   from where the servo stopped, and the servo's peak speed after it (from the emulated
   servo's motion trace, ``EmulatedServo.trace_motion``).
3. ``closed-loop-freeze``: the devices mock with the shipped PID, the bank frozen for 4 s
   across the controller's switch-on; prints the servo's peak speed after SIGCONT and the
   joint's lowest angle (the overshoot; the controller's integration against a stopped servo
   is the controller's part).

    python bench/bank_slew.py [--part closed-loop freeze closed-loop-freeze] [--start S]
                              [--catch-up-rate RATE ...]

The load average is printed with each part: a loaded machine delays frames and commands.
"""

import argparse
import math
import os
from pathlib import Path
import signal
import socket
import tempfile
import time

from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState

from spot_gripper.config import config_path
from spot_gripper.dynamixel.control_table import RAD_PER_TICK
from spot_gripper.dynamixel.emulator import Mx28BusEmulator, peak_speed
from spot_gripper_ros.bringup import Bringup, bringup_nodes
from spot_gripper_ros.messages import joint_state, to_seconds
from spot_gripper_ros.processes import NodeProcess, ros_arguments
from spot_gripper_ros.testing import Probe, wait_for

QOS = QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.BEST_EFFORT)
JOINT = 'left_proximal'
PRESETS = {
    'pid (shipped)': 'controllers/pid.yaml',
    'pid (tuned)': 'controllers/tuned/pid.yaml',
    'indirect (tuned)': 'controllers/tuned/indirect.yaml',
    'l1 (tuned)': 'controllers/tuned/l1.yaml',
}


def load() -> str:
    """Return the load averages, for the figures' context."""
    return ' '.join(f'{v:.2f}' for v in os.getloadavg())


def free_udp_port() -> int:
    """Return a UDP port nothing listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def joint_series(messages: list, joint: str = JOINT) -> list[tuple[float, float]]:
    """Return ``(stamp s, position)`` of ``joint`` in ``messages``, finite ones, by stamp."""
    series = []
    for msg in messages:
        names = list(msg.name)
        if joint in names and math.isfinite(msg.position[names.index(joint)]):
            series.append((to_seconds(msg.header.stamp), msg.position[names.index(joint)]))
    return sorted(series)


def speeds(series: list[tuple[float, float]], window_s: float = 0.0) -> list[tuple[float, float]]:
    """Return ``(stamp, speed)`` over at least ``window_s`` (0: consecutive samples)."""
    result, j = [], 0
    for i, (t0, p0) in enumerate(series):
        j = max(j, i + 1)
        while j < len(series) and series[j][0] - t0 < window_s:
            j += 1
        if j < len(series) and series[j][0] > t0:
            result.append((t0, abs(series[j][1] - p0) / (series[j][0] - t0)))
    return result


def peak_and_p99(values: list[float]) -> tuple[float, float]:
    """Return the largest value and the 99th percentile (NaN for none)."""
    ordered = sorted(values)
    if not ordered:
        return math.nan, math.nan
    return ordered[-1], ordered[int(0.99 * (len(ordered) - 1))]


def devices_suite(controller_file: str, start_s: float, duration_s: float, log_dir: Path,
                  catch_up_rate: float | None = None) -> Bringup:
    """Return the devices mock with ``controller_file`` and a hold maneuver, not started.

    ``catch_up_rate`` overrides the bank's (None: the robot's file).
    """
    nodes = bringup_nodes('pid', 'straight', 'hold', use_mock_hardware=True, time_mode='real',
                          mock_mode='devices', devices_link=str(log_dir / 'mx28'),
                          devices_udp_port=free_udp_port())
    for node in nodes:
        if node.executable == 'joint_controller':
            node.params_files = [config_path(controller_file)]
        if node.executable == 'maneuver':
            node.parameters.update({'start_s': start_s, 'duration_s': duration_s})
        if node.executable == 'actuator_bank' and catch_up_rate is not None:
            node.parameters['catch_up_rate'] = catch_up_rate
    return Bringup(nodes, log_dir=log_dir)


def closed_loop(start_s: float, rates: list[float | None]) -> None:
    """Part 1: the speeds of undisturbed closed loops, and how the joint follows.

    Each law runs once per bank ``catch_up_rate`` of ``rates`` (None: the robot's file), one
    after the other, so that the machine's load moves them alike.
    """
    print(f'closed loop on the devices mock, hold maneuver, controller on at {start_s:g} s '
          f'(load average before {load()})')
    print('command: actuator_bank/command between consecutive commands (capture stamps); '
          'servo: actuator_bank/state over 60 ms; joint: joint_states after the switch-on')
    print(f'{"law":18} {"catch-up":>8} {"command peak":>12} {"p99":>6} {"servo peak":>10} '
          f'{"p99":>6} {"joint lowest":>12} {"RMS error":>9} {"bank stalls":>11}')
    for (name, path), rate in ((preset, rate) for preset in PRESETS.items() for rate in rates):
        with tempfile.TemporaryDirectory() as folder, Probe() as probe:
            states = probe.subscribe('actuator_bank/state', JointState, QOS)
            commands = probe.subscribe('actuator_bank/command', JointState, QOS)
            joints = probe.subscribe('joint_states', JointState, QOS)
            references = probe.subscribe('gripper/reference', JointState, QOS)
            suite = devices_suite(path, start_s, start_s + 12.0, Path(folder), rate).start()
            try:
                wait_for(suite.maneuver_done, start_s + 120.0, 'the maneuver to end')
            finally:
                suite.stop()
            bank = next(p for p in suite.processes if p.name == 'actuator_bank')
            stalls = bank.output().count('the cycle stalled')
        command = peak_and_p99([v for _, v in speeds(joint_series(commands))])
        servo = peak_and_p99([v for _, v in speeds(joint_series(states), 0.06)])
        reference = joint_series(references)
        switch_on = reference[0][0] + start_s if reference else math.inf
        after = [(t, p) for t, p in joint_series(joints) if t >= switch_on]
        errors = [p - _at(reference, t) for t, p in after]
        lowest = math.degrees(min((p for _, p in after), default=math.nan))
        rms = math.degrees(math.sqrt(sum(e * e for e in errors) / len(errors))) \
            if errors else math.nan
        shown = 'file' if rate is None else f'{rate:g}'
        print(f'{name:18} {shown:>8} {command[0]:8.3f} r/s {command[1]:6.3f} {servo[0]:6.3f} '
              f'r/s {servo[1]:6.3f} {lowest:8.1f} deg {rms:5.2f} deg {stalls:11d}')
    print(f'load average after {load()}')


def _at(series: list[tuple[float, float]], stamp: float) -> float:
    """Return the last value of ``series`` at or before ``stamp``."""
    value = series[0][1]
    for t, v in series:
        if t > stamp:
            break
        value = v
    return value


def freeze(frozen_s: float = 3.0, ramp_rad_s: float = 0.6) -> None:
    """Part 2: the bank frozen while a commander ramps."""
    print(f'\nbank frozen {frozen_s:g} s (SIGSTOP) while a commander ramps at {ramp_rad_s} '
          f'rad/s (load average before {load()})')
    with tempfile.TemporaryDirectory() as folder, \
            Mx28BusEmulator(ids=[1, 2, 3, 4], protocol=2.0) as bus:
        arguments = ros_arguments(params_files=[config_path('actuator_bank.yaml')], parameters={
            'port': bus.path, 'autostart': True, 'latency_timer_ms': 16.0})
        bank = NodeProcess('actuator_bank', arguments, log_dir=folder).start()
        try:
            with Probe() as probe:
                wait_for(lambda: all(bus.servo(i).torque_enabled for i in bus.ids), 30.0,
                         'torque on')
                commands = probe.publisher('actuator_bank/command', JointState,
                                           wait_subscribers=1)
                trace = bus.servo(1).trace_motion()
                start = time.monotonic()
                stopped_at = resumed_at = math.nan
                while time.monotonic() - start < frozen_s + 4.0:
                    elapsed = time.monotonic() - start
                    commands.publish(joint_state([JOINT], [ramp_rad_s * elapsed]))
                    if math.isnan(stopped_at) and elapsed > 1.0:
                        bank.send_signal(signal.SIGSTOP)
                        stopped_at = time.monotonic()
                    elif math.isnan(resumed_at) and time.monotonic() - stopped_at > frozen_s:
                        bank.send_signal(signal.SIGCONT)
                        resumed_at = time.monotonic()
                    time.sleep(0.02)  # the commander's 50 Hz
        finally:
            bank.send_signal(signal.SIGCONT)
            bank.stop()
    steps = list(trace)
    before = [s for s in steps if s[0] < resumed_at]
    held, last_goal = before[-1][1], before[-1][2]
    first = next((s for s in steps if s[0] >= resumed_at and s[2] != last_goal), None)
    ramp_peak = peak_speed([s for s in before if s[0] < stopped_at], stopped_at - 0.5)
    print(f'servo before the freeze: peak {ramp_peak * RAD_PER_TICK:.3f} rad/s')
    if first is None:
        print('no new goal after SIGCONT')
    else:
        print(f'first goal after SIGCONT: {abs(first[2] - held) * RAD_PER_TICK:.3f} rad from '
              f'where the servo stopped, {first[0] - resumed_at:.3f} s after SIGCONT')
    print(f'servo after SIGCONT: peak {peak_speed(steps, resumed_at) * RAD_PER_TICK:.3f} rad/s')
    print(f'load average after {load()}')


def closed_loop_freeze(start_s: float, frozen_s: float = 4.0) -> None:
    """Part 3: the devices mock with the bank frozen across the controller's switch-on."""
    print(f'\ndevices mock, shipped PID, bank frozen {frozen_s:g} s across the switch-on at '
          f'{start_s:g} s (load average before {load()})')
    with tempfile.TemporaryDirectory() as folder, Probe() as probe:
        states = probe.subscribe('actuator_bank/state', JointState, QOS)
        joints = probe.subscribe('joint_states', JointState, QOS)
        references = probe.subscribe('gripper/reference', JointState, QOS)
        suite = devices_suite(PRESETS['pid (shipped)'], start_s, start_s + 12.0,
                              Path(folder)).start()
        bank = next(p for p in suite.processes if p.name == 'actuator_bank')
        try:
            wait_for(lambda: len(states) > 20 and references, 60.0, 'servo states')
            # references are stamped with the time they are for: the first is the start
            switch_on = to_seconds(references[0].header.stamp) + start_s
            wait_for(lambda: time.time() > switch_on - 1.0, start_s + 60.0,
                     'one second before the switch-on')
            bank.send_signal(signal.SIGSTOP)
            time.sleep(frozen_s)  # the freeze itself: a duration, not a wait for a condition
            bank.send_signal(signal.SIGCONT)
            resumed = time.time()
            wait_for(suite.maneuver_done, start_s + 120.0, 'the maneuver to end')
        finally:
            bank.send_signal(signal.SIGCONT)
            suite.stop()
    after = [v for t, v in speeds(joint_series(states), 0.06) if t >= resumed]
    angles = [msg.position[list(msg.name).index(JOINT)] for msg in joints
              if JOINT in list(msg.name)]
    print(f'servo after SIGCONT: peak {max(after, default=math.nan):.3f} rad/s; joint lowest '
          f'{math.degrees(min(angles, default=math.nan)):.1f} deg')
    print(f'load average after {load()}')


def main() -> None:
    """Run the parts asked for."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--part', nargs='+', default=['closed-loop', 'freeze',
                                                      'closed-loop-freeze'],
                        choices=['closed-loop', 'freeze', 'closed-loop-freeze'])
    parser.add_argument('--start', type=float, default=6.0,
                        help='when the maneuver switches the controller on, s')
    parser.add_argument('--catch-up-rate', type=float, nargs='+', default=[None],
                        help='closed-loop: the bank catch_up_rate values to run each law with '
                             '(default: the robot file\'s)')
    args = parser.parse_args()
    if 'closed-loop' in args.part:
        closed_loop(args.start, args.catch_up_rate)
    if 'freeze' in args.part:
        freeze()
    if 'closed-loop-freeze' in args.part:
        closed_loop_freeze(args.start)


if __name__ == '__main__':
    main()
