"""The closed loop across a frozen actuator bank: what the controller and the joint do.

The devices mock (emulated MX-28 bus and PhaseSpace stream) under the real bridge, estimator,
PID controller and actuator bank; the maneuver steps the reference at ``--start`` s. With
``--freeze S`` the bank is stopped (SIGSTOP) for S seconds from ``--start - S/2`` (across the
step), as a stalled process or a stuck USB read would stop it; the servos' Bus Watchdog
stops them. Printed, for the run with and without the freeze: the lowest command the
controller sent (rad), the joint's extreme after the step (deg) and the servos' peak speed
(rad/s, from actuator_bank/state) after the bank resumes::

    python bench/freeze_recovery.py              # undisturbed, then frozen 4 s across 20 s
    python bench/freeze_recovery.py --start 8 --freeze 4

Figures, not a test: each run takes about ``start + 15`` s of wall time.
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

from spot_gripper_ros.bringup import Bringup, bringup_nodes
from spot_gripper_ros.testing import Probe, isolated_domain, wait_for

JOINT = 'left_proximal'
QOS = QoSProfile(depth=5000, reliability=QoSReliabilityPolicy.BEST_EFFORT)


def free_udp_port() -> int:
    """Return a UDP port free on loopback now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def value(msg: JointState, field: str = 'position') -> float:
    """Return the left proximal joint's ``field`` in ``msg`` (NaN when it is not named)."""
    names = list(msg.name)
    return getattr(msg, field)[names.index(JOINT)] if JOINT in names else math.nan


def run(start_s: float, freeze_s: float, after_s: float, log_dir: Path) -> dict[str, float]:
    """Run the suite once; return the figures of the run."""
    nodes = bringup_nodes('pid', 'straight', 'hold', use_mock_hardware=True, time_mode='real',
                          mock_mode='devices', devices_link=str(log_dir / 'mx28'),
                          devices_udp_port=free_udp_port())
    names = [n.executable for n in nodes]
    nodes[names.index('maneuver')].parameters.update(
        {'start_s': float(start_s), 'duration_s': float(start_s + after_s + 5.0)})
    with Probe('freeze_bench') as probe:
        references = probe.subscribe('gripper/reference', JointState, QOS)
        measured = probe.subscribe('joint_states', JointState, QOS)
        commands = probe.subscribe('actuator_bank/command', JointState, QOS)
        servo = probe.subscribe('actuator_bank/state', JointState, QOS)
        bringup = Bringup(nodes, log_dir=log_dir).start()
        bank = bringup.processes[names.index('actuator_bank')].process
        try:
            wait_for(lambda: references, 60.0, 'the first reference')
            t0 = time.monotonic()
            if freeze_s > 0.0:
                wait_for(lambda: time.monotonic() - t0 >= start_s - freeze_s / 2.0,
                         start_s + 30.0, 'the freeze')
                bank.send_signal(signal.SIGSTOP)
                time.sleep(freeze_s)  # the freeze itself: a bench, not a test
                bank.send_signal(signal.SIGCONT)
            wait_for(lambda: time.monotonic() - t0 >= start_s + after_s, start_s + 60.0,
                     'the end of the run')
        finally:
            bank.send_signal(signal.SIGCONT)
            bringup.stop()
        step_at = next((i for i, m in enumerate(references)
                        if value(m) < math.radians(-10.0)), None)
        step_stamp = (references[step_at].header.stamp.sec
                      + references[step_at].header.stamp.nanosec * 1e-9) if step_at else 0.0

        def stamp(msg: JointState) -> float:
            return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        after = [value(m) for m in measured if stamp(m) >= step_stamp]
        sent = [value(m) for m in commands if math.isfinite(value(m))]
        states = [(stamp(m), value(m)) for m in servo]
        speeds = [abs(b[1] - a[1]) / (b[0] - a[0])
                  for a, b in zip(states, states[1:], strict=False)
                  if b[0] > a[0] and math.isfinite(a[1]) and math.isfinite(b[1])
                  and b[0] >= step_stamp]
    return {'lowest_command_rad': min(sent) if sent else math.nan,
            'joint_extreme_deg': math.degrees(min(after)) if after else math.nan,
            'servo_peak_speed_rad_s': max(speeds) if speeds else math.nan}


def main() -> None:
    """Run the suite undisturbed and with the bank frozen; print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--start', type=float, default=20.0, help='the step, s (default 20)')
    parser.add_argument('--freeze', type=float, default=4.0, help='bank frozen, s (default 4)')
    parser.add_argument('--after', type=float, default=12.0,
                        help='seconds recorded after the step (default 12)')
    args = parser.parse_args()
    os.environ.update(isolated_domain())
    with tempfile.TemporaryDirectory(prefix='freeze_bench_') as folder:
        for freeze in (0.0, args.freeze):
            figures = run(args.start, freeze, args.after, Path(folder) / f'run_{freeze:g}')
            label = 'undisturbed' if freeze == 0.0 else f'bank frozen {freeze:g} s'
            print(f'{label:>20}: lowest command {figures["lowest_command_rad"]:+.3f} rad, '
                  f'joint extreme {figures["joint_extreme_deg"]:+.1f} deg, servo peak speed '
                  f'{figures["servo_peak_speed_rad_s"]:.2f} rad/s')
    print(f'load average (1 min): {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
    main()
