"""The LED check against the PhaseSpace emulator: LEDs missing, swapped, on the wrong body.

``spot-gripper phasespace-emulate`` sends the arm's LEDs (config/geometry.yaml) as datagrams
on loopback, wired right or wrong (``--swap A B``, ``--missing ID``); ``spot-gripper
led-check`` listens on the port as its own process and names what is wrong.
"""

import json
import socket
import subprocess
import sys

import numpy as np
import pytest

from spot_gripper.commissioning.leds import LedTally, analyse
from spot_gripper.geometry import load_geometry
from spot_gripper.joints import ALL_JOINTS
from spot_gripper.kinematics import marker_frame


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def cli(*arguments: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'spot_gripper.cli', *arguments],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def check_with_emulator(*wiring: str) -> tuple[int, dict, str]:
    """Run the check while the emulator sends; return its status, JSON and stderr."""
    port = free_udp_port()
    check = cli('led-check', '--port', str(port), '--duration', '1.5', '--json')
    emulator = cli('phasespace-emulate', '--to', f'127.0.0.1:{port}', '--duration', '30',
                   '--rate', '120', '--noise-mm', '0.3', *wiring)
    try:
        out, err = check.communicate(timeout=60)
    finally:
        emulator.terminate()
        emulator.communicate(timeout=30)
    return check.returncode, (json.loads(out) if out.strip() else {}), err


def test_the_lab_gripper_wired_right_passes():
    status, report, err = check_with_emulator()
    assert status == 0, (report, err)
    assert report['ok'] and report['problems'] == []
    assert report['frames'] > 60
    assert all(led['visibility'] > 0.99 for led in report['leds'].values())
    assert report['leds']['7']['body'] == 'left distal link'
    assert all(r is not None and r < 2.0 for r in report['residual_mm'].values())


def test_a_swapped_and_a_missing_led_are_named():
    # LED 7 (left distal joint) and 10 (right fingertip) plugged into each other's place,
    # LED 3 (a base corner) never arriving
    status, report, err = check_with_emulator('--swap', '7', '10', '--missing', '3')
    assert status == 1, (report, err)
    problems = report['problems']
    assert any(p.startswith('LED 3 (base) missing: tracked in 0 of') for p in problems), problems
    assert any(p.startswith('LEDs 7 (left distal link) and 10 (right distal link) swapped')
               for p in problems), problems
    assert len(problems) == 2, problems
    assert report['residual_mm']['base'] < 2.0  # fitted to the three base LEDs that arrive


def test_a_base_swap_is_named():
    status, report, _ = check_with_emulator('--swap', '0', '1')
    assert status == 1
    assert report['problems'] == [p for p in report['problems'] if 'LEDs 0 (base) and 1 (base)'
                                  in p] and report['problems']


def test_an_led_on_the_wrong_body_is_named_and_an_unknown_one_listed():
    geometry = load_geometry()
    tally = LedTally()
    # a gripper seen at rest; LED 8 moved 20 mm off its fingertip, an unknown LED 42 seen
    ids, cond, xyz = marker_frame(dict.fromkeys(ALL_JOINTS, 0.1), (1.2, 1.0, 0.0), geometry,
                                  z_m=0.1)
    xyz = np.array(xyz)
    xyz[list(ids).index(8)] += (0.02, 0.0, 0.0)
    for _ in range(50):
        tally.add([*ids, 42], [*cond, 1.0], np.vstack([xyz, [1.0, 1.0, 0.1]]))
    report = analyse(tally, geometry)
    assert report.extra == (42,)
    assert 'LED 42 arrives but is not in the geometry file' in report.problems
    assert any(p.startswith('left distal link does not fit its shape') and 'LEDs 7, 8' in p
               for p in report.problems), report.problems


@pytest.mark.parametrize('arguments, status, words', [
    (['led-check', '--duration', '0.5', '--port', 'PORT'], 1, 'no marker datagrams on'),
    (['led-check', '--port', '70000'], 2, '--port'),
    (['led-check', '--axes', 'x,x,z', '--duration', '0.5'], 2, 'axes'),
    (['phasespace-emulate', '--swap', '7', '99', '--frames', '1'], 2, 'LED 99 is not in'),
])
def test_bad_input_is_one_line_and_a_non_zero_exit(arguments, status, words):
    arguments = [str(free_udp_port()) if a == 'PORT' else a for a in arguments]
    done = subprocess.run([sys.executable, '-m', 'spot_gripper.cli', *arguments],
                          capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == status, done.stderr
    assert words in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_a_port_in_use_is_one_line_and_exit_1():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(('127.0.0.1', 0))
        port = busy.getsockname()[1]
        done = subprocess.run([sys.executable, '-m', 'spot_gripper.cli', 'led-check', '--port',
                               str(port), '--duration', '0.5'], capture_output=True, text=True,
                              timeout=60, check=False)
    assert done.returncode == 1, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and str(port) in done.stderr
