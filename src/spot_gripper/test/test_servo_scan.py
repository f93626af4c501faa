"""``spot-gripper servo-scan`` against the emulated bus: what it finds, what it tells to change."""

import json

import pytest

from spot_gripper.cli import main
from spot_gripper.dynamixel.emulator import Mx28BusEmulator
from spot_gripper.dynamixel.port import BusPort


def scan(capsys, *args: str) -> tuple[int, str, str]:
    status = main(['servo-scan', *args])
    out, err = capsys.readouterr()
    return status, out, err


def test_a_wrong_bus_is_found_and_named(capsys):
    """IDs 3/7/1/2 at the factory 57 600 bps where 1-4 at 1 Mbps are configured."""
    with Mx28BusEmulator(ids=[3, 7, 1, 2], baud_rate=57_600) as bus:
        status, out, _ = scan(capsys, '--port', bus.path, '--baud', '57600', '1000000',
                              '--protocol', '2.0', '--json')
    assert status == 1
    found = json.loads(out)
    assert [(s['id'], s['model_number'], s['baud'], s['protocol']) for s in found['servos']] \
        == [(1, 30, 57600, 2.0), (2, 30, 57600, 2.0), (3, 30, 57600, 2.0), (7, 30, 57600, 2.0)]
    assert found['missing'] == [4] and found['extra'] == [7] and not found['matches']
    assert 'baud_rate: 57600' in found['changes']
    assert any(change.startswith('right_distal: {id: 7') for change in found['changes'])


def test_the_table_says_the_same(capsys):
    with Mx28BusEmulator(ids=[3, 7, 1, 2], baud_rate=57_600) as bus:
        status, out, _ = scan(capsys, '--port', bus.path, '--baud', '57600', '--protocol',
                              '2.0')
    assert status == 1
    assert '  missing: 4' in out and '  extra: 7' in out
    assert 'the servos answer at 57600 bps; the file says baud_rate: 1000000' in out
    assert '    baud_rate: 57600' in out


def test_the_default_rates_find_the_bus_and_a_matching_bus_exits_0(capsys):
    """Every default rate of Protocol 2.0 tried; 4.5 Mbps reported as not tried."""
    with Mx28BusEmulator(ids=[1, 2, 3, 4], baud_rate=1_000_000) as bus:
        status, out, _ = scan(capsys, '--port', bus.path, '--protocol', '2.0', '--json')
    found = json.loads(out)
    assert status == 0 and found['matches'], found
    assert [t['baud'] for t in found['tried']] == [57600, 115200, 1000000, 2000000, 3000000,
                                                  4000000]
    assert [n['baud'] for n in found['not_tried']] == [4500000]
    assert {s['baud'] for s in found['servos']} == {1_000_000}
    print(f"default Protocol 2.0 rates scanned in {found['seconds']} s")


def test_protocol1_servos_and_a_protocol_mismatch(capsys):
    with Mx28BusEmulator(ids=[1, 2, 3, 4], protocol=1.0, baud_rate=57_600) as bus:
        status, out, _ = scan(capsys, '--port', bus.path, '--baud', '57600', '--json')
    found = json.loads(out)
    assert status == 1
    assert [(s['id'], s['model_number'], s['firmware'], s['protocol'])
            for s in found['servos']] == [(i, 29, 36, 1.0) for i in (1, 2, 3, 4)]
    assert found['missing'] == [] and found['extra'] == []
    assert 'protocol_version: 1.0' in found['changes'] and 'baud_rate: 57600' in found['changes']


def test_a_model_that_differs_is_named(capsys):
    with Mx28BusEmulator(ids=[1, 2, 3, 4], model=1020, baud_rate=1_000_000) as bus:
        status, out, _ = scan(capsys, '--port', bus.path, '--baud', '1000000', '--protocol',
                              '2.0', '--json')
    found = json.loads(out)
    assert status == 1
    assert {s['model'] for s in found['servos']} == {'XM430-W350'}
    assert 'servo_model: XM430-W350' in found['changes']


def test_a_servo_that_stops_answering_mid_scan(capsys):
    with Mx28BusEmulator(ids=[1, 2, 3, 4], baud_rate=1_000_000) as bus:
        bus.inject_fault(3, 'stops_answering', count=1)  # the broadcast ping, then nothing
        status, out, err = scan(capsys, '--port', bus.path, '--baud', '1000000',
                                '--protocol', '2.0')
    assert status == 1 and out == ''
    assert err.count('\n') == 1
    assert 'id 3 (Protocol 2.0, 1000000 bps) answered the scan, then stopped answering' in err


@pytest.mark.parametrize('kind', ['absent', 'directory', 'regular file', 'busy'])
def test_a_bad_port_is_one_line_and_exit_2(capsys, tmp_path, kind):
    bus = Mx28BusEmulator(ids=[1])
    holder = None
    if kind == 'absent':
        port, words = str(tmp_path / 'ttyUSB9'), 'no such device'
    elif kind == 'directory':
        port, words = str(tmp_path), 'a directory'
    elif kind == 'regular file':
        (tmp_path / 'file').write_text('not a port')
        port, words = str(tmp_path / 'file'), 'a regular file'
    else:
        port, words = bus.start(), 'busy'
        holder = BusPort(port)
        assert holder.setBaudRate(1_000_000)  # another program holds the bus
    try:
        status, out, err = scan(capsys, '--port', port, '--baud', '1000000')
    finally:
        if holder is not None:
            holder.close()
        bus.stop()
    assert status == 2 and out == ''
    assert err.count('\n') == 1 and words in err and err.startswith('spot-gripper servo-scan:')
