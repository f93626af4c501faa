"""The phasespace_bridge node in-process: marker datagrams on loopback in, PointCloud2 out."""

import importlib
import math
from pathlib import Path
import socket
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import PointCloud2

from spot_gripper.config import ConfigError, config_path, flatten, load_yaml, node_parameters
from spot_gripper.phasespace.datagram import MarkerFrame, encode
from spot_gripper_ros.marker_messages import marker_arrays
from spot_gripper_ros.messages import to_seconds
from spot_gripper_ros.phasespace_bridge import PhaseSpaceBridge
from spot_gripper_ros.testing import Probe, wait_for

TIMEOUT = 15.0
RATE = 240.0
STANDIN = Path(__file__).resolve().parents[2] / 'spot_gripper' / 'test' / 'owl_standin'


def parameters(**changes):
    """Return the shipped parameter file, on a free loopback port, with ``changes``."""
    values = flatten(node_parameters(load_yaml(config_path('phasespace_bridge.yaml')),
                                     'phasespace_bridge'))
    values.update({'udp.port': 0, 'diagnostics.period_s': 0.2})
    values.update({k.replace('__', '.'): v for k, v in changes.items()})
    return [Parameter(name, value=value) for name, value in values.items()]


class Rig:
    """The bridge and a probe sharing one private context and executor; a UDP sender."""

    def __init__(self, overrides, sender_address='127.0.0.1'):
        self.probe = Probe('bridge_test_probe')
        try:
            self.node = self.probe.host(PhaseSpaceBridge, parameter_overrides=overrides)
        except BaseException:
            self.probe.close()
            raise
        self.clouds = self.probe.subscribe('phasespace/markers', PointCloud2)
        self.diagnostics = self.probe.subscribe('/diagnostics', DiagnosticArray)
        wait_for(lambda: self.node.count_subscribers('phasespace/markers') >= 1, TIMEOUT,
                 'the probe to subscribe to the bridge')
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.socket.bind((sender_address, 0))

    @property
    def address(self):
        return self.node.source.address

    def send(self, data):
        self.socket.sendto(data, self.address)

    def send_frame(self, number, cond, xyz_mm, time_us=None, ids=None):
        time_us = round(number * 1e6 / RATE) if time_us is None else time_us
        ids = list(range(len(cond))) if ids is None else ids
        self.send(encode(MarkerFrame.build(number, time_us, ids, cond, xyz_mm)))

    def wait_clouds(self, count):
        wait_for(lambda: len(self.clouds) >= count, TIMEOUT, f'{count} marker clouds')
        return list(self.clouds)

    def status(self, predicate=lambda values: True):
        """Wait for a diagnostics status whose values satisfy ``predicate``; return them."""
        def find():
            for array in reversed(list(self.diagnostics)):
                for status in array.status:
                    if status.name.startswith('phasespace_bridge'):
                        values = {kv.key: kv.value for kv in status.values}
                        if predicate(values):
                            return values, status
            return None
        return wait_for(find, TIMEOUT, 'a matching diagnostics status')

    def close(self):
        self.socket.close()
        self.probe.close()


@pytest.fixture
def rig():
    r = Rig(parameters(axes='x,-z,y'))
    yield r
    r.close()


def test_a_frame_becomes_one_cloud_in_metres_on_the_bridge_axes_with_nan_for_lost(rig):
    xyz_mm = [[1000.0, 50.0, -2000.0], [0.0, 0.0, 0.0], [1.0, 2.0, 3.0]]
    rig.send_frame(1, [3.0, -1.0, 0.0], xyz_mm, ids=[7, 8, 9])
    cloud = rig.wait_clouds(1)[0]
    assert cloud.header.frame_id == 'phasespace'
    ids, cond, xyz = marker_arrays(cloud)
    assert ids.tolist() == [7, 8, 9]
    np.testing.assert_allclose(xyz[0], [1.0, 2.0, 0.05], rtol=1e-6)  # x, -z, y in m
    assert np.isnan(xyz[1]).all() and np.isnan(xyz[2]).all()         # cond -1 and 0
    raw = np.frombuffer(bytes(cloud.data), dtype=np.float32).reshape(-1, 5)
    assert np.isnan(raw[1, :3]).all()  # NaN on the wire, not just after unpacking


def test_every_frame_sent_one_at_a_time_is_one_message(rig):
    for number in range(10):
        rig.send_frame(number, [1.0], [[number, 0.0, 0.0]])
        rig.wait_clouds(number + 1)
    xs = [marker_arrays(c)[2][0, 0] for c in rig.clouds]
    np.testing.assert_allclose(xs, np.arange(10) * 1e-3, atol=1e-9)
    assert rig.node.core.stats.skipped == 0 and rig.node.core.stats.published == 10


def test_stamps_are_capture_times_on_the_ros_clock_not_arrival_times(rig):
    # A 1 kHz server three days ahead of this machine. Each frame is sent only after the
    # previous cloud came back, so arrivals are several milliseconds apart while the capture
    # times are 1 ms apart: stamps must follow the captures.
    server_ahead_s = 86_400.0 * 3
    start = time.time() + server_ahead_s - 0.5  # captured half a second before sending
    captures = []
    for number in range(12):
        capture_us = round((start + number * 1e-3) * 1e6)
        captures.append(capture_us * 1e-6)
        rig.send_frame(number, [1.0], [[0.0, 0.0, 0.0]], time_us=capture_us)
        rig.wait_clouds(number + 1)
    stamps = np.array([to_seconds(c.header.stamp) for c in rig.clouds])
    np.testing.assert_allclose(np.diff(stamps), np.diff(captures), atol=2e-6)
    # on this machine's clock, three days removed (a constant delay, here the half second,
    # cannot be told apart from a clock offset, so it is part of the estimate)
    assert stamps[0] == pytest.approx(start - server_ahead_s + 0.5, abs=0.25)
    offset = float(rig.status(lambda v: v['clock_offset_s'] != '')[0]['clock_offset_s'])
    assert offset == pytest.approx(-server_ahead_s + 0.5, abs=0.25)


def test_malformed_datagrams_are_counted_by_reason_and_never_stop_the_bridge(rig):
    good = encode(MarkerFrame.build(1, 0, [1], [1.0], [[0, 0, 0]]))
    for data in [b'', b'SPMK', b'NOPE' + good[4:], good[:4] + b'\x09\x00' + good[6:],
                 good + b'x', good[:6] + b'\xff\xff' + good[8:]]:
        rig.send(data)
    rig.send(good)
    rig.wait_clouds(1)
    values, status = rig.status(lambda v: v['malformed_datagrams'] == '6')
    assert values['malformed_truncated'] == '2'
    assert values['malformed_bad_magic'] == '1'
    assert values['malformed_bad_version'] == '1'
    assert values['malformed_size_mismatch'] == '1'
    assert values['malformed_too_many_markers'] == '1'
    assert values['frames_published'] == '1'


def test_diagnostics_report_rate_drops_untracked_and_latency(rig):
    for count, number in enumerate([0, 1, 2, 5, 6]):  # 3 and 4 lost
        rig.send_frame(number, [1.0, -1.0, -1.0], np.zeros((3, 3)))
        rig.wait_clouds(count + 1)
    values, status = rig.status(lambda v: v['frames_published'] == '5')
    assert values['frames_dropped'] == '2'
    assert values['untracked_markers'] == '2' and values['markers'] == '3'
    assert values['last_frame'] == '6'
    assert status.hardware_id == f'udp://127.0.0.1:{rig.address[1]}'
    _, status = rig.status(lambda v: v['frame_rate_hz'] == '0.00')
    assert 'no frames' in status.message


def test_one_datagram_numbered_ahead_is_dropped_and_the_real_frames_still_published(rig):
    for number in range(10):
        rig.send_frame(number, [1.0], [[number, 0.0, 0.0]])
        rig.wait_clouds(number + 1)
    # numbered 100 ahead, captured as the next frame (any local sender can send it)
    rig.send_frame(110, [1.0], [[999.0, 0.0, 0.0]], time_us=round(10 * 1e6 / RATE))
    for number in range(10, 20):
        rig.send_frame(number, [1.0], [[number, 0.0, 0.0]])
        rig.wait_clouds(number + 1)
    xs = [marker_arrays(c)[2][0, 0] for c in rig.clouds]
    np.testing.assert_allclose(xs, np.arange(20) * 1e-3, atol=1e-9)
    values, _ = rig.status(lambda v: v['frame_number_outliers'] == '1'
                           and v['frames_published'] == '20')
    assert values['frames_stale'] == '0' and values['frames_dropped'] == '0'

    def warned():
        return [status for array in list(rig.diagnostics) for status in array.status
                if status.level == DiagnosticStatus.WARN and 'jumped' in status.message]

    wait_for(warned, TIMEOUT, 'a WARN on /diagnostics about the jumped frame')


def test_only_the_allowed_sender_is_heard():
    rig = Rig(parameters(udp__allowed_sender='127.0.0.2'), sender_address='127.0.0.1')
    friend = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    friend.bind(('127.0.0.2', 0))
    try:
        rig.send_frame(1, [1.0], [[0.0, 0.0, 0.0]])  # from 127.0.0.1: refused
        rig.status(lambda v: v['rejected_senders'] == '1')
        friend.sendto(encode(MarkerFrame.build(2, 0, [5], [1.0], [[0, 0, 0]])), rig.address)
        clouds = rig.wait_clouds(1)
        assert marker_arrays(clouds[0])[0].tolist() == [5]
        assert len(rig.clouds) == 1
    finally:
        friend.close()
        rig.close()


def test_axes_can_change_at_run_time_but_only_to_a_rotation(rig):
    result = rig.node.set_parameters([Parameter('axes', value='x,z,y')])[0]
    assert not result.successful and 'mirror' in result.reason
    assert rig.node.set_parameters([Parameter('axes', value='y,-x,z')])[0].successful
    rig.send_frame(1, [1.0], [[1000.0, 2000.0, 3000.0]])
    np.testing.assert_allclose(marker_arrays(rig.wait_clouds(1)[0])[2][0], [2.0, -1.0, 3.0])


@pytest.mark.parametrize('changes, message', [
    ({'axes': 'x,z,y'}, 'axes'),
    ({'source': 'serial'}, 'source'),
    ({'udp__bind_address': 'everywhere'}, 'udp.bind_address'),
    ({'frame_id': ''}, 'frame_id'),
    ({'source': 'owl'}, 'owl.server'),
    ({'qos__reliability': 'sometimes'}, 'qos.reliability'),
])
def test_bad_parameters_fail_at_start_up_naming_the_key(changes, message):
    with pytest.raises(ConfigError, match=message):
        Rig(parameters(**changes))


@pytest.mark.parametrize('changes, message', [
    ({'udp__port': 70000}, "'udp.port' = 70000 is out of range: must be <= 65535"),
    ({'udp__max_markers': 0}, "'udp.max_markers' = 0 is out of range: must be >= 1"),
    ({'clock__window_s': 0.05}, "'clock.window_s' = 0.05 is out of range: must be >= 0.1"),
    ({'clock__window_s': math.nan}, "'clock.window_s' must be finite, got nan"),
    ({'owl__streaming': 4}, "'owl.streaming' = 4 is out of range: must be <= 3"),
])
def test_an_out_of_range_value_fails_at_start_up_naming_the_key_and_range(changes, message):
    with pytest.raises(ConfigError, match=message):
        Rig(parameters(**changes))


def test_a_typo_in_the_parameter_file_fails_at_start_up_naming_it():
    with pytest.raises(ConfigError, match='udp.prot'):
        Rig([*parameters(), Parameter('udp.prot', value=1234)])
    with pytest.raises(ConfigError, match="'udp.port' must be an integer"):
        Rig(parameters(udp__port='31535'))


def test_whole_numbers_are_accepted_for_float_parameters():
    rig = Rig(parameters(clock__window_s=3))
    try:
        assert rig.node.get_parameter('clock.window_s').value == 3.0
        result = rig.node.set_parameters([Parameter('clock.window_s', value=7)])[0]
        assert result.successful, result.reason
        assert rig.node.get_parameter('clock.window_s').value == 7.0
        assert rig.node.core.clock.window_s == 7.0
    finally:
        rig.close()


def test_a_run_time_change_out_of_range_or_of_a_fixed_key_is_refused_naming_the_key(rig):
    for name, bad in (('clock.window_s', 0.0), ('clock.window_s', 601.0),
                      ('clock.window_s', math.inf)):
        result = rig.node.set_parameters([Parameter(name, value=bad)])[0]
        assert not result.successful, bad
        assert name in result.reason
    assert rig.node.core.clock.window_s == 5.0
    assert rig.node.get_parameter('clock.window_s').value == 5.0
    result = rig.node.set_parameters([Parameter('qos.depth', value=5)])[0]
    assert not result.successful
    assert rig.node.get_parameter('qos.depth').value == 10


def test_without_the_owl_module_start_up_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, 'owl', None)
    with pytest.raises(ConfigError, match='owl.py'):
        Rig(parameters(source='owl', owl__server='mocap'))


def test_owl_source_publishes_frames_from_the_owl_module(monkeypatch):
    monkeypatch.syspath_prepend(str(STANDIN))
    monkeypatch.delitem(sys.modules, 'owl', raising=False)
    owl = importlib.import_module('owl')
    owl.reset()
    # a paced stream, so frames are still coming when the probe has subscribed
    owl.SCENARIO.update(frames=list(range(10, 3000)), pace_s=0.01)
    rig = Rig(parameters(source='owl', owl__server='mocap', owl__frequency=100.0))
    try:
        ids, cond, xyz = marker_arrays(rig.wait_clouds(1)[0])
        assert ids.tolist() == [0, 1, 2, 3]
        assert xyz[1, 0] * 10 % 1 == pytest.approx(0.01, abs=1e-3)  # 100 n + 1 mm, in m
        np.testing.assert_allclose(xyz[1, 1:], [0.201, 0.301], rtol=1e-6)
        assert np.isnan(xyz[2]).all() and not math.isnan(xyz[3][0])
        _, status = rig.status()
        assert status.hardware_id == 'owl://mocap'
    finally:
        rig.close()
        sys.modules.pop('owl', None)


def test_a_lost_owl_connection_is_an_error_on_diagnostics_and_is_retried(monkeypatch):
    monkeypatch.syspath_prepend(str(STANDIN))
    monkeypatch.delitem(sys.modules, 'owl', raising=False)
    owl = importlib.import_module('owl')
    owl.reset()
    owl.SCENARIO.update(frames=[1, 2, 3], close_after=3)
    rig = Rig(parameters(source='owl', owl__server='mocap'))
    try:
        values, status = rig.status(lambda v: v['source_errors'] != '0')
        assert status.level == DiagnosticStatus.ERROR
        assert 'retrying' in status.message and 'closed' in status.message
        wait_for(lambda: len(owl.CONTEXTS) >= 2, TIMEOUT, 'the bridge to reconnect')
    finally:
        rig.close()
        sys.modules.pop('owl', None)
