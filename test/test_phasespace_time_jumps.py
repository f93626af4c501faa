"""A capture time that jumps, end to end: the real bridge and estimator fed UDP on loopback.

One lying datagram (capture time 0, as any local sender can send while ``allowed_sender`` is
empty) must not stop ``joint_states``, and a sender whose clock steps 5 s back must be
followed once the new clock persists, with every stamp within a frame of its receive time.
"""

import math
import os
import socket
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from sensor_msgs.msg import JointState, PointCloud2

from spot_gripper.config import config_path
from spot_gripper.kinematics import marker_frame
from spot_gripper.phasespace.datagram import MarkerFrame, encode
from spot_gripper.phasespace.emulator import StreamEmulator
from spot_gripper_ros.messages import to_seconds
from spot_gripper_ros.processes import NodeProcess, ros_arguments
from spot_gripper_ros.testing import Probe, wait_for

TIMEOUT = 60.0
RATE_HZ = 240.0
FRAME_S = 1.0 / RATE_HZ
BASE = (2.0, 1.5, -0.7)
BENT = {'shoulder': math.pi / 2, 'elbow': math.pi / 2, 'wrist': math.pi / 2,
        'left_proximal': 0.5, 'left_distal': 0.3, 'right_proximal': 0.4, 'right_distal': 0.2}
BEFORE, AFTER = 300, 800


def free_udp_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def markers(frame_number, time_s):
    ids, cond, xyz_m = marker_frame(BENT, BASE)
    return ids, cond, xyz_m * 1e3


class Received:
    """Messages of one topic with this machine's time of receipt (s)."""

    def __init__(self, probe, topic, msg_type):
        self._lock = threading.Lock()
        self.items = []
        probe.node.create_subscription(msg_type, topic, self._keep, 1000)

    def _keep(self, msg):
        with self._lock:
            self.items.append((to_seconds(msg.header.stamp), time.time()))

    def since(self, start):
        with self._lock:
            return self.items[start:]

    def __len__(self):
        with self._lock:
            return len(self.items)


def bridge_status(diagnostics):
    for array in reversed(list(diagnostics)):
        for status in array.status:
            if status.name.startswith('phasespace_bridge'):
                return {kv.key: kv.value for kv in status.values}
    return None


@pytest.fixture
def suite(tmp_path):
    port = free_udp_port()
    env = dict(os.environ)
    bridge = NodeProcess('phasespace_bridge', ros_arguments(
        params_files=[config_path('phasespace_bridge.yaml')],
        parameters={'udp.port': port, 'diagnostics.period_s': 0.25,
                    'udp.receive_buffer_bytes': 2 ** 21}), env=env, log_dir=tmp_path)
    estimator = NodeProcess('joint_estimator', ros_arguments(
        params_files=[config_path('geometry.yaml'), config_path('joint_estimator.yaml')],
        parameters={'diagnostics.period_s': 0.25}), env=env, log_dir=tmp_path)
    emulator = StreamEmulator([('127.0.0.1', port)], markers, rate_hz=RATE_HZ)
    with bridge, estimator, Probe('time_jump_probe') as probe:
        states = Received(probe, 'joint_states', JointState)
        clouds = Received(probe, 'phasespace/markers', PointCloud2)
        diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
        probe.wait_publishers('joint_states', timeout=TIMEOUT)
        probe.wait_publishers('phasespace/markers', timeout=TIMEOUT)
        emulator.start()
        try:
            wait_for(lambda: len(states) >= BEFORE, TIMEOUT, f'{BEFORE} joint states')
            yield emulator, states, clouds, diagnostics
        finally:
            emulator.close()
        assert bridge.running, bridge.output()
        assert estimator.running, estimator.output()
    assert bridge.returncode == 0, bridge.output()
    assert estimator.returncode == 0, estimator.output()


def check_stamps(items, what):
    """Every stamp >= 0, at most a frame after its receipt, and increasing; return the worst."""
    stamps = [stamp for stamp, _ in items]
    assert min(stamps) >= 0.0, what
    ahead = max(stamp - received for stamp, received in items)
    assert ahead <= FRAME_S, f'{what}: a stamp {ahead:.3f} s after its receipt'
    increasing = all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
    assert increasing, f'{what}: stamps not increasing'
    return max(abs(stamp - received) for stamp, received in items)


def test_one_lying_datagram_and_a_5_s_step_back_do_not_stop_joint_states(suite):
    emulator, states, clouds, diagnostics = suite
    # one datagram with capture time 0, numbered as the next frame of the stream
    start, clouds_start = len(states), len(clouds)
    lie_time = time.time()
    next_frame = emulator.first_frame + emulator.stats.frames
    ids, cond, xyz_mm = markers(next_frame, 0.0)
    emulator.send_datagram(encode(MarkerFrame.build(next_frame, 0, ids, cond, xyz_mm)))
    wait_for(lambda: len(states) >= start + AFTER, TIMEOUT,
             f'{AFTER} joint states after one lying datagram')
    after_lie = states.since(start)
    worst_lie = check_stamps(after_lie, 'joint states after the lie')
    check_stamps(clouds.since(clouds_start), 'marker clouds after the lie')
    lie_gap = max(b[1] - a[1] for a, b in zip(after_lie, after_lie[1:], strict=False))
    wait_for(lambda: (bridge_status(diagnostics) or {}).get('clock_outliers', '0') != '0',
             TIMEOUT, 'the bridge to count the lying datagram')

    # the sender's clock steps 5 s back, for good
    emulator.stop()
    emulator.first_frame += emulator.stats.frames
    emulator.clock_offset_s -= 5.0
    start, clouds_start = len(states), len(clouds)
    step_time = time.time()
    emulator.start()
    wait_for(lambda: len(states) >= start + AFTER, TIMEOUT,
             f'{AFTER} joint states after the sender stepped 5 s back')
    after_step = states.since(start)
    worst_step = check_stamps(after_step, 'joint states after the step')
    check_stamps(clouds.since(clouds_start), 'marker clouds after the step')
    first_new = next(stamp for stamp, _ in after_step if stamp >= step_time)
    status = wait_for(lambda: (s := bridge_status(diagnostics)) and s.get('clock_resets') != '0'
                      and s, TIMEOUT, 'the bridge to adopt the new clock')
    print(f'\njoint_states: {BEFORE} before; {len(after_lie)} in '
          f'{after_lie[-1][1] - lie_time:.2f} s after one lying datagram (longest gap '
          f'{lie_gap * 1e3:.1f} ms); {len(after_step)} in {after_step[-1][1] - step_time:.2f} s '
          f'after a 5 s step back; largest |stamp - receipt| {worst_lie * 1e3:.1f} ms after '
          f'the lie, {worst_step * 1e3:.1f} ms after the step; new clock after about '
          f'{(first_new - step_time) * RATE_HZ:.0f} frames; bridge: '
          f"{status['clock_outliers']} capture-time outliers, {status['clock_resets']} clock "
          f"resets, {status['frames_stale']} stale")
