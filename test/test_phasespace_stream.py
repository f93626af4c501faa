"""The bridge and the emulator as separate processes, talking over loopback UDP."""

import os
import shutil
import socket
import subprocess
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from sensor_msgs.msg import PointCloud2

from spot_gripper.config import config_path
from spot_gripper_ros.marker_messages import marker_arrays
from spot_gripper_ros.messages import to_seconds
from spot_gripper_ros.processes import NodeProcess, ros_arguments
from spot_gripper_ros.testing import Probe, wait_for

TIMEOUT = 20.0


def free_udp_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def bridge_process(port, **parameters):
    return NodeProcess('phasespace_bridge', ros_arguments(
        params_files=[config_path('phasespace_bridge.yaml')],
        # a roomy socket buffer so a loaded test machine cannot overflow it and lose frames
        parameters={'udp.port': port, 'diagnostics.period_s': 0.25,
                    'udp.receive_buffer_bytes': 2 ** 21, **parameters}),
        env=dict(os.environ))


def emulate(port, *arguments, timeout=60):
    exe = shutil.which('spot-gripper')
    assert exe, 'spot-gripper is not on PATH'
    return subprocess.run([exe, 'phasespace-emulate', '--to', f'127.0.0.1:{port}', *arguments],
                          capture_output=True, text=True, timeout=timeout, check=True)


def latest_status(diagnostics, predicate):
    for array in reversed(list(diagnostics)):
        for status in array.status:
            if status.name.startswith('phasespace_bridge'):
                values = {kv.key: kv.value for kv in status.values}
                if predicate(values):
                    return values
    return None


@pytest.fixture
def stream():
    port = free_udp_port()
    bridge = bridge_process(port, axes='x,-z,y').start()
    probe = Probe('stream_test_probe')
    try:
        clouds = probe.subscribe('phasespace/markers', PointCloud2, 1000)
        diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
        probe.wait_publishers('phasespace/markers', timeout=TIMEOUT)
        wait_for(lambda: latest_status(diagnostics, lambda v: True), TIMEOUT,
                 'the bridge to report on /diagnostics')
        yield port, bridge, clouds, diagnostics
    finally:
        probe.close()
        status = bridge.stop()
        assert status == 0, bridge.output()


def test_an_emulated_stream_arrives_with_its_drops_occlusions_and_clock(stream):
    port, bridge, clouds, diagnostics = stream
    sent = emulate(port, '--frames', '240', '--rate', '240', '--drop-every', '10',
                   '--occlusion', '0.02', '--occlusion-frames', '5', '--noise-mm', '0.05',
                   '--clock-offset', '5000', '--server-axes', 'x,-z,y', '--json')
    assert '"sent": 216' in sent.stdout  # 240 frames, every 10th dropped
    values = wait_for(lambda: latest_status(
        diagnostics, lambda v: int(v['frames_received']) >= 216), TIMEOUT,
        'the bridge to receive every frame sent')
    published, skipped = int(values['frames_published']), int(values['frames_skipped'])
    assert published + skipped == 216
    assert int(values['frames_dropped']) == 23  # 10, 20, ..., 230 (0 was never seen)
    assert values['malformed_datagrams'] == '0'
    assert float(values['clock_offset_s']) == pytest.approx(-5000.0, abs=0.5)
    # a starved subscriber may miss some (the writer keeps only its last qos.depth frames)
    wait_for(lambda: len(clouds) >= min(published, 100), TIMEOUT, 'the published clouds')
    ids, cond, xyz = marker_arrays(clouds[-1])
    assert len(ids) == 11
    lost = ~(cond > 0)
    assert np.isnan(xyz[lost]).all() and np.isfinite(xyz[~lost]).all()
    # the LEDs are back on the table axes at their height: z = 0.1 m (sent as Y-up)
    np.testing.assert_allclose(xyz[~lost, 2], 0.1, atol=1e-3)
    occluded = sum(int(np.count_nonzero(~(marker_arrays(c)[1] > 0))) for c in clouds)
    assert occluded > 0
    # stamps are this machine's time of capture, the emulated server's 5000 s removed
    stamps = np.array([to_seconds(c.header.stamp) for c in clouds])
    assert np.all(np.diff(stamps) > 0)
    assert abs(stamps[-1] - time.time()) < 10.0


def test_bad_parameters_stop_the_bridge_at_start_up_with_the_reason():
    bridge = bridge_process(free_udp_port(), axes='x,y').start()
    status = bridge.wait(TIMEOUT)
    assert status == 1, bridge.output()
    assert 'axes' in bridge.output() and 'three axes' in bridge.output()


@pytest.mark.parametrize(('name', 'text', 'allowed'), [
    ('udp.port', '70000', 'out of range: must be <= 65535'),
    ('udp.max_markers', '0', 'out of range: must be >= 1'),
    ('clock.window_s', '0.05', 'out of range: must be >= 0.1'),
    ('clock.window_s', '.nan', 'must be finite'),
    ('clock.reset_threshold_s', '.inf', 'must be finite'),
])
def test_an_out_of_range_start_up_value_is_one_line_naming_the_range(name, text, allowed):
    arguments = ros_arguments(params_files=[config_path('phasespace_bridge.yaml')])
    if name != 'udp.port':
        arguments += ['-p', f'udp.port:={free_udp_port()}']
    bridge = NodeProcess('phasespace_bridge', [*arguments, '-p', f'{name}:={text}'],
                         env=dict(os.environ)).start()
    status = bridge.wait(TIMEOUT)
    output = bridge.output()
    assert status == 1, output
    assert 'Traceback' not in output, output
    [line] = [text for text in output.splitlines() if 'cannot start' in text]
    assert f"'{name}'" in line and allowed in line, line
