"""Marker sources: the UDP source on loopback and the OWL source against a stand-in module."""

from collections import Counter
import importlib
from pathlib import Path
import socket
import struct
import sys
import threading

import numpy as np
import pytest

from spot_gripper.phasespace.datagram import MarkerFrame, encode
from spot_gripper.phasespace.sources import (
    OwlMarkerSource,
    OwlNotInstalledError,
    SourceError,
    SourceReader,
    UdpMarkerSource,
)

STANDIN = Path(__file__).resolve().parent / 'owl_standin'


def wait_batch(source, want_frames=0, want_total=0, timeout_s=5.0):
    """Read until the source has produced the wanted counts; return the merged counts."""
    frames, malformed, rejected = [], Counter(), 0
    for _ in range(int(timeout_s / 0.05)):
        batch = source.read(0.05)
        frames += batch.frames
        malformed.update(batch.malformed)
        rejected += batch.rejected_senders
        if len(frames) >= want_frames and \
                len(frames) + sum(malformed.values()) + rejected >= want_total:
            break
    return frames, malformed, rejected


@pytest.fixture
def udp():
    source = UdpMarkerSource(0, '127.0.0.1', clock=lambda: 42.0)
    source.open()
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield source, sender
    sender.close()
    source.close()


def test_udp_source_decodes_datagrams_with_their_arrival_time(udp):
    source, sender = udp
    frames = [MarkerFrame.build(n, 1000 * n, [1, 2], [1.0, -1.0], np.ones((2, 3)) * n)
              for n in range(5)]
    for f in frames:
        sender.sendto(encode(f), source.address)
    received, malformed, _ = wait_batch(source, want_frames=5)
    assert [r.frame.frame for r in received] == [0, 1, 2, 3, 4]
    assert all(r.arrival_s == 42.0 for r in received)
    assert not malformed
    np.testing.assert_array_equal(received[3].frame.xyz_mm, frames[3].xyz_mm)


def test_udp_source_counts_malformed_datagrams_by_reason_and_keeps_going(udp):
    source, sender = udp
    good = encode(MarkerFrame.build(1, 0, [1], [1.0], [[0, 0, 0]]))
    rng = np.random.default_rng(5)
    sent = Counter()
    frames, malformed = [], Counter()
    for i in range(600):
        kind = i % 4
        if kind == 0:
            data, reason = rng.bytes(int(rng.integers(0, 24))), 'truncated'
        elif kind == 1:
            data, reason = b'XXXX' + good[4:], 'bad_magic'
        elif kind == 2:
            data, reason = good[:6] + struct.pack('<H', 60000) + good[8:], 'too_many_markers'
        else:
            data, reason = good, None
        sent[reason] += 1
        sender.sendto(data, source.address)
        if i % 50 == 49:  # read in chunks: a loopback socket buffer holds a few hundred
            got, bad, _ = wait_batch(source, want_total=50)
            frames += got
            malformed += bad
    assert len(frames) == sent[None]
    assert malformed == Counter({k: v for k, v in sent.items() if k})


def test_only_the_allowed_sender_is_heard():
    source = UdpMarkerSource(0, '127.0.0.1', allowed_sender='127.0.0.2')
    source.open()
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    friend = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    friend.bind(('127.0.0.2', 0))
    data = encode(MarkerFrame.build(7, 0, [1], [1.0], [[0, 0, 0]]))
    try:
        stranger.sendto(data, source.address)
        friend.sendto(data, source.address)
        frames, _, rejected = wait_batch(source, want_total=2)
        assert rejected == 1
        assert [f.frame.frame for f in frames] == [7]
    finally:
        stranger.close()
        friend.close()
        source.close()


def test_a_busy_port_or_a_bad_address_is_a_clear_error(udp):
    source, _ = udp
    with pytest.raises(SourceError, match=f'cannot listen on udp://127.0.0.1:{source.address[1]}'):
        UdpMarkerSource(source.address[1]).open()
    with pytest.raises(ValueError, match='udp.bind_address'):
        UdpMarkerSource(0, 'localhost:80')
    with pytest.raises(ValueError, match='udp.allowed_sender'):
        UdpMarkerSource(0, allowed_sender='ground-station')


def test_the_reader_thread_hands_over_batches_and_stops(udp):
    source, sender = udp
    got = []
    arrived = threading.Event()

    def keep(batch):
        got.extend(batch.frames)
        if len(got) >= 3:
            arrived.set()

    reader = SourceReader(source, keep, poll_timeout_s=0.02).start()
    for n in range(3):
        sender.sendto(encode(MarkerFrame.build(n, 0, [], [], np.zeros((0, 3)))),
                      source.address)
    assert arrived.wait(5.0)
    reader.stop()
    assert not reader.running


# --- OWL ------------------------------------------------------------------------------------

@pytest.fixture
def owl(monkeypatch):
    monkeypatch.syspath_prepend(str(STANDIN))
    monkeypatch.delitem(sys.modules, 'owl', raising=False)
    module = importlib.import_module('owl')
    module.reset()
    yield module
    sys.modules.pop('owl', None)


def test_without_the_owl_module_opening_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, 'owl', None)  # import owl fails even where it exists
    source = OwlMarkerSource('phasespace-server')
    with pytest.raises(OwlNotInstalledError) as raised:
        source.open()
    message = str(raised.value)
    assert "'owl'" in message and 'owl.py' in message and 'PYTHONPATH' in message
    assert 'phasespace-forward' in message


def test_owl_session_follows_the_documented_sequence(owl):
    source = OwlMarkerSource('10.0.0.5:1', frequency_hz=480.0, slave=True,
                             options='profile=all120', timeout_s=2.0, clock=lambda: 7.0)
    source.open()
    context = owl.CONTEXTS[-1]
    assert context.calls[0] == ('open', '10.0.0.5:1', 'timeout=2000000')
    options = context.calls[1][1].split()
    assert context.calls[1][0] == 'initialize'
    for expected in ('event.markers=1', 'slave=1', 'profile=all120'):
        assert expected in options
    assert not any(o.startswith('frequency=') for o in options)  # the session owner's rate
    assert context.calls[2] == ('streaming', 1)
    source.close()
    assert context.calls[-2:] == [('done',), ('close',)]


def test_owl_session_owner_sets_the_frequency(owl):
    source = OwlMarkerSource('server', frequency_hz=480.0)
    source.open()
    assert 'frequency=480' in owl.CONTEXTS[-1].calls[1][1].split()
    source.close()


def test_owl_frames_become_marker_frames_and_one_read_drains_the_queue(owl):
    owl.SCENARIO['frames'] = [100, 101, 103]
    source = OwlMarkerSource('server', frequency_hz=240.0, clock=lambda: 7.0)
    source.open()
    batch = source.read(0.5)
    assert [r.frame.frame for r in batch.frames] == [100, 101, 103]
    first = batch.frames[0].frame
    assert first.time_us == round(100 * 1e6 / 240.0)  # frame counter / rate
    np.testing.assert_array_equal(first.ids, [0, 1, 2, 3])
    assert first.cond[2] <= 0 and first.cond[0] > 0
    np.testing.assert_allclose(first.xyz_mm[1], [10001.0, 201.0, 301.0])
    assert batch.frames[0].arrival_s == 7.0
    waits = [call[1] for call in owl.CONTEXTS[-1].calls if call[0] == 'nextEvent']
    assert waits[0] == 500000 and set(waits[1:]) == {0}  # wait once, then drain
    assert not source.read(0.0)
    source.close()


def test_owl_uses_the_rate_the_server_reports(owl):
    owl.SCENARIO.update(frames=[960], frequency=960.0)
    source = OwlMarkerSource('server', frequency_hz=240.0)
    source.open()
    assert source.read(0.1).frames[0].frame.time_us == 1_000_000
    source.close()


def test_owl_server_errors_are_reported_and_a_lost_connection_raises(owl):
    owl.SCENARIO.update(error_after=1, close_after=2)
    source = OwlMarkerSource('server')
    source.open()
    batch = source.read(0.1)
    assert len(batch.frames) == 2
    assert batch.errors == ['PhaseSpace server: stand-in error']
    with pytest.raises(SourceError, match='closed'):
        source.read(0.1)
    source.close()


def test_an_unreachable_server_is_a_clear_error(owl):
    owl.SCENARIO['reachable'] = False
    with pytest.raises(SourceError, match="cannot connect to the PhaseSpace server 'pi-lab'"):
        OwlMarkerSource('pi-lab').open()
    assert owl.CONTEXTS[-1].calls[-1] == ('close',)


@pytest.mark.parametrize('kwargs, message', [
    ({'server': ''}, 'owl.server'),
    ({'server': 's', 'frequency_hz': 2000.0}, 'owl.frequency'),
    ({'server': 's', 'streaming': 4}, 'owl.streaming'),
    ({'server': 's', 'options': 'timebase=1,1000000'}, 'timebase'),
])
def test_owl_settings_are_checked(kwargs, message):
    with pytest.raises(ValueError, match=message):
        OwlMarkerSource(**kwargs)
