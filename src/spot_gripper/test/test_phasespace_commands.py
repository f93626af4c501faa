"""The phasespace-emulate, -forward and -view subcommands, end to end on loopback."""

import importlib
import json
from pathlib import Path
import sys
import threading

import numpy as np
import pytest

from spot_gripper.cli import main
from spot_gripper.phasespace.datagram import MarkerFrame
from spot_gripper.phasespace.sender import DatagramSender
from spot_gripper.phasespace.sources import UdpMarkerSource
from spot_gripper.phasespace.transform import AxisMap
from spot_gripper.phasespace.view import format_frame

STANDIN = Path(__file__).resolve().parent / 'owl_standin'


@pytest.fixture
def listener():
    source = UdpMarkerSource(0, '127.0.0.1')
    source.open()
    yield source
    source.close()


def collect(source, count, tries=100):
    received = []
    for _ in range(tries):
        received += source.read(0.05).frames
        if len(received) >= count:
            break
    return received


def test_emulate_sends_the_gripper_leds_in_the_asked_pose(listener, capsys):
    port = listener.address[1]
    assert main(['phasespace-emulate', '--to', f'127.0.0.1:{port}', '--frames', '20',
                 '--rate', '1000', '--json']) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary['sent'] == 20 and summary['dropped'] == 0
    received = collect(listener, 20)
    assert len(received) == 20
    frame = received[-1].frame
    from spot_gripper.geometry import default_geometry
    assert sorted(frame.ids.tolist()) == sorted(default_geometry().marker_ids)
    assert np.all(frame.cond > 0)
    assert np.allclose(frame.xyz_mm[:, 2], 100.0)  # --height-m 0.1 in millimetres


def test_emulate_on_y_up_server_axes_round_trips_through_the_bridge_axes(listener, capsys):
    port = listener.address[1]
    common = ['--to', f'127.0.0.1:{port}', '--frames', '1', '--markers', 'synthetic']
    assert main(['phasespace-emulate', *common]) == 0
    assert main(['phasespace-emulate', *common, '--server-axes', 'x,-z,y',
                 '--first-frame', '1']) == 0
    table, y_up = (r.frame for r in collect(listener, 2))
    np.testing.assert_allclose(AxisMap.parse('x,-z,y').apply(y_up.xyz_mm), table.xyz_mm,
                               atol=1e-3)
    assert np.allclose(y_up.xyz_mm[:, 1], 100.0)  # height is the server's y


def test_emulate_rejects_bad_arguments(capsys):
    with pytest.raises(SystemExit) as exit_status:   # argparse's, for a bad option
        main(['phasespace-emulate', '--frames', '1', '--drop', '2'])
    assert exit_status.value.code == 2
    assert 'argument --drop: must be >= 0 and <= 1' in capsys.readouterr().err


def test_forward_reads_owl_and_sends_datagrams(listener, monkeypatch, capsys):
    monkeypatch.syspath_prepend(str(STANDIN))
    monkeypatch.delitem(sys.modules, 'owl', raising=False)
    owl = importlib.import_module('owl')
    owl.reset()
    owl.SCENARIO['frames'] = list(range(50, 62))
    port = listener.address[1]
    assert main(['phasespace-forward', '--server', 'mocap', '--to', f'127.0.0.1:{port}',
                 '--frames', '12', '--json']) == 0
    assert json.loads(capsys.readouterr().out)['frames_forwarded'] == 12
    received = collect(listener, 12)
    assert [r.frame.frame for r in received] == list(range(50, 62))
    first = received[0].frame
    assert first.cond[2] <= 0
    np.testing.assert_allclose(first.xyz_mm[0], [5000.0, 200.0, 300.0])
    sys.modules.pop('owl', None)


def test_forward_without_owl_says_what_to_install(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, 'owl', None)
    assert main(['phasespace-forward', '--server', 'x', '--to', '127.0.0.1:9']) == 1
    assert 'owl.py' in capsys.readouterr().err


def test_format_frame_is_a_readable_table():
    frame = MarkerFrame.build(17, 2_500_000, [3, 4], [2.0, -1.0], [[1.5, 2.25, 3], [0, 0, 0]])
    text = format_frame(frame)
    lines = text.splitlines()
    assert lines[0].startswith('frame 17  time 2.500000 s  markers 2  untracked 1')
    assert lines[2].split() == ['3', '2', '1.50', '2.25', '3.00']
    assert lines[3].split()[:3] == ['4', '-1', 'untracked']


def test_view_prints_frames_arriving_on_a_port(capsys):
    probe = UdpMarkerSource(0, '127.0.0.1')
    probe.open()
    port = probe.address[1]
    probe.close()  # a free port for the viewer
    result = {}

    def view():
        result['status'] = main(['phasespace-view', '--port', str(port), '--frames', '3',
                                 '--interval', '0', '--timeout', '5', '--json'])

    thread = threading.Thread(target=view)
    thread.start()
    with DatagramSender([('127.0.0.1', port)]) as sender:
        for n in range(200):  # until the viewer has bound and seen three frames
            sender.send(MarkerFrame.build(n, n, [1], [1.0], [[n, 0, 0]]))
            sender.send_datagram(b'junk')
            thread.join(0.01)
            if not thread.is_alive():
                break
    thread.join(5)
    assert result['status'] == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out['frames']) == 3
    assert out['malformed'].get('truncated', 0) >= 2
    first = out['frames'][0]
    assert first['markers'][0]['xyz_mm'] == [float(first['frame']), 0.0, 0.0]
