"""Every ``spot-gripper`` subcommand on bad input: one line naming it, the right exit status.

Each option of each subcommand gets the values a user gets wrong (zero, negative, huge, NaN,
infinity, not a number; a path that is a file, a folder, missing, or in a folder that cannot
be written): a bad option is one line on stderr and status 2 (argparse's, before any work), a
failure at run time one line and status 1, and never a traceback. The whole table runs through
``main`` (what the executable calls); the executable itself, in a subprocess as a user runs
it, gets each subcommand's share of the table, those the issue reported first.
"""

import os
from pathlib import Path
import resource
import shutil
import subprocess
import tempfile

import pytest

from spot_gripper.cli import COMMANDS, main

# (argv, exit status, text the one line names); {file} is an existing file, {folder} a folder,
# {missing} a path to nothing, {unwritable} a folder nothing can be written in
BAD_INPUTS: list[tuple[tuple[str, ...], int, str]] = [
    # simulate
    (('simulate', '--trials', '0'), 2, '--trials'),
    (('simulate', '--trials', 'many'), 2, '--trials'),
    (('simulate', '--trials', '100000000'), 2, '--trials'),
    (('simulate', '--duration', '-5'), 2, '--duration'),
    (('simulate', '--duration', 'nan'), 2, '--duration'),
    (('simulate', '--duration', 'inf'), 2, '--duration'),
    (('simulate', '--duration', '1e12'), 2, 'at most 1,000,000'),
    (('simulate', '--duration', '25'), 2, 'more than 30 s'),
    (('simulate', '--dt', '0'), 2, '--dt'),
    (('simulate', '--dt', '1e-9'), 2, 'at most 1,000,000'),
    (('simulate', '--dt', '1'), 1, 'max_dt'),
    (('simulate', '--seed', '-1'), 2, '--seed'),
    (('simulate', '--controller', 'bang-bang'), 2, '--controller'),
    (('simulate', '--params', '{folder}'), 1, 'Is a directory'),
    (('simulate', '--params', '{missing}'), 1, 'No such file'),
    (('simulate', '--plant', '{file}'), 1, 'expected a mapping'),
    (('simulate', '--maneuver-file', '{missing}'), 1, 'No such file'),
    # campaign
    (('campaign', '--trials', '0'), 2, '--trials'),
    (('campaign', '--trials', '100000000'), 2, 'at most 19 trial(s)'),
    (('campaign', '--trials', '6', '--duration', '20000'), 2, 'a shorter --duration'),
    (('campaign', '--jobs', '0'), 2, '--jobs'),
    (('campaign', '--jobs', '1000'), 2, '--jobs'),
    (('campaign', '--seed', '-1'), 2, '--seed'),
    (('campaign', '--duration', 'inf'), 2, '--duration'),
    (('campaign', '--duration', '25'), 2, 'more than 30 s'),
    (('campaign', '--arms', 'folded'), 2, '--arms'),
    (('campaign', '--plant', '{folder}', '--out', '{missing}'), 1, 'Is a directory'),
    (('campaign', '--out', '{file}'), 1, 'not a folder'),
    (('campaign', '--out', '{file}/report'), 1, 'is a file, not a folder'),
    (('campaign', '--out', '{unwritable}/report'), 1, 'cannot write in'),
    (('campaign', '--out', '{folder}'), 1, 'did not write'),
    # tune
    (('tune', '--controller', 'pid', '--seeds', '0'), 2, '--seeds'),
    (('tune', '--controller', 'pid', '--seeds', '1000000'), 2, '--seeds'),
    (('tune', '--controller', 'pid', '--validation-seeds', '-1'), 2, '--validation-seeds'),
    (('tune', '--controller', 'pid', '--validation-seeds', '1e3'), 2, '--validation-seeds'),
    (('tune', '--controller', 'pid', '--rounds', '-1'), 2, '--rounds'),
    (('tune', '--controller', 'pid', '--rounds', '1000000000'), 2, '--rounds'),
    (('tune', '--controller', 'pid', '--rounds', '0', '--duration', '25'), 2, 'more than 30'),
    (('tune', '--controller', 'pid', '--budget-s', '0'), 2, '--budget-s'),
    (('tune', '--controller', 'pid', '--budget-s', 'nan'), 2, '--budget-s'),
    (('tune', '--controller', 'pid', '--duration', '10'), 2, 'more than 30 s'),
    (('tune', '--controller', 'pid', '--duration', '1e9'), 2, 'at most 1,000,000'),
    (('tune', '--controller', 'pid', '--validation-duration', '10'), 2, 'more than 30 s'),
    (('tune', '--controller', 'pid', '--search-seed', '-1'), 2, '--search-seed'),
    (('tune', '--controller', 'none'), 2, '--controller'),
    (('tune', '--controller', 'pid', '--out', '{unwritable}/pid.yaml'), 1, 'cannot write in'),
    (('tune', '--controller', 'pid', '--out', '{folder}'), 1, 'is a folder'),
    (('tune', '--controller', 'pid', '--out', '{file}/pid.yaml'), 1, 'is a file, not a folder'),
    (('tune', '--controller', 'pid', '--out', '{file}'), 1, 'not a tuned parameter file'),
    (('tune', '--controller', 'pid', '--params', '{folder}'), 1, 'Is a directory'),
    (('tune', '--controller', 'pid', '--plant', '{missing}'), 1, 'No such file'),
    # identify (the options are checked before the bag is read)
    (('identify', '{folder}', '--joint', 'left_proximal', '--moment-arm', 'nan'), 2,
     '--moment-arm'),
    (('identify', '{folder}', '--joint', 'left_proximal', '--moment-arm', '-1'), 2,
     '--moment-arm'),
    (('identify', '{folder}', '--joint', 'left_proximal', '--start', 'nan'), 2, '--start'),
    (('identify', '{folder}', '--joint', 'left_proximal', '--start', '10', '--end', '5'), 2,
     '--end'),
    (('identify', '{folder}', '--joint', 'left_proximal', '--starts', '0'), 2, '--starts'),
    (('identify', '{folder}', '--joint', 'left_proximal', '--starts', '100000'), 2,
     '--starts'),
    (('identify', '{folder}', '--joint', 'thumb'), 2, '--joint'),
    (('identify', '{folder}', '--joint', 'left_proximal', '--arm', 'moving'), 2, '--arm'),
    (('identify', '{folder}', '{folder}', '--joint', 'left_proximal'), 2, 'same name'),
    (('identify', '{missing}', '--joint', 'left_proximal'), 1, 'does not exist'),
    (('identify', '{file}', '--joint', 'left_proximal'), 1, 'not a directory'),
    (('identify', '{folder}', '--joint', 'left_proximal', '--out', '{file}'), 1,
     'is a file, not a folder'),
    (('identify', '{folder}', '--joint', 'left_proximal', '--plant-out',
      '{unwritable}/plant.yaml', '--arm', 'bent'), 1, 'cannot write in'),
    (('identify', '{folder}', '--joint', 'left_proximal', '--plant-out', '{file}',
      '--arm', 'bent'), 1, 'not a plant file'),
    # l1-check (documented: 2 when the file cannot be read)
    (('l1-check', '{missing}'), 2, 'No such file'),
    (('l1-check', '{folder}'), 2, 'Is a directory'),
    (('l1-check', '{file}'), 2, 'expected a mapping'),
    # analyze (the options are checked before a bag is read)
    (('analyze', '{folder}', '--settle', 'nan'), 2, '--settle'),
    (('analyze', '{folder}', '--settle', '-1'), 2, '--settle'),
    (('analyze', '{folder}', '--min-steady', '0'), 2, '--min-steady'),
    (('analyze', '{folder}', '--switch-on', 'inf'), 2, '--switch-on'),
    (('analyze', '{missing}'), 1, 'does not exist'),
    # bag-recover
    (('bag-recover', '{missing}'), 1, 'does not exist'),
    (('bag-recover', '{folder}'), 1, 'expected one .mcap or .db3 file'),
    (('bag-recover', '{folder}', '--output', '{file}'), 1, 'is a file, not a folder'),
    (('bag-recover', '{folder}', '--output', '{unwritable}/bag'), 1, 'cannot write in'),
    # mx28-emulate
    (('mx28-emulate', '--duration', '-1'), 2, '--duration'),
    (('mx28-emulate', '--duration', 'nan'), 2, '--duration'),
    (('mx28-emulate', '--monitor', '-1'), 2, '--monitor'),
    (('mx28-emulate', '--ids', '300'), 2, '--ids'),
    (('mx28-emulate', '--ids', 'one'), 2, '--ids'),
    (('mx28-emulate', '--ids', '1', '1'), 2, '--ids'),
    (('mx28-emulate', '--protocol', '3'), 2, '--protocol'),
    (('mx28-emulate', '--fault', '1:gremlins'), 2, '--fault'),
    (('mx28-emulate', '--fault', '1:overload@-1'), 2, '--fault'),
    (('mx28-emulate', '--fault', '9:overload'), 2, 'not on the bus'),
    (('mx28-emulate', '--link', '{folder}'), 1, 'is not a link this emulator made'),
    (('mx28-emulate', '--model', '311'), 1, 'no servo model 311'),
    (('mx28-emulate', '--model', '1020', '--protocol', '1.0'), 1, 'does not speak Protocol'),
    (('mx28-emulate', '--set', '1:nothing=1'), 1, "no register 'nothing'"),
    (('mx28-emulate', '--set', '9:operating_mode=1'), 2, 'not on the bus'),
    (('mx28-emulate', '--baud', '12345'), 1, 'has no baud rate 12345'),
    # servo-scan, servo-audit
    (('servo-scan',), 2, '--port'),
    (('servo-scan', '--port', '{file}'), 2, 'a regular file'),
    (('servo-scan', '--port', '{folder}'), 2, 'a directory'),
    (('servo-scan', '--port', '{missing}'), 2, 'no such device'),
    (('servo-scan', '--port', '{file}', '--baud', '0'), 2, '--baud'),
    (('servo-scan', '--port', '{file}', '--params', '{missing}'), 1, 'missing.yaml'),
    (('servo-audit', '--port', '{folder}'), 2, 'a directory'),
    (('servo-audit', '--port', '{missing}'), 2, 'no such device'),
    (('servo-audit', '--port', '{file}', '--yes'), 2, '--yes only goes with --fix'),
    (('servo-audit', '--port', '{file}', '--params', '{file}'), 1, 'notes.txt'),
    # phasespace-emulate
    (('phasespace-emulate', '--duration', '-1'), 2, '--duration'),
    (('phasespace-emulate', '--duration', 'nan'), 2, '--duration'),
    (('phasespace-emulate', '--rate', '0'), 2, '--rate'),
    (('phasespace-emulate', '--rate', '1e12'), 2, '--rate'),
    (('phasespace-emulate', '--frames', '-1'), 2, '--frames'),
    (('phasespace-emulate', '--frames', '1.5'), 2, '--frames'),
    (('phasespace-emulate', '--noise-mm', '-1'), 2, '--noise-mm'),
    (('phasespace-emulate', '--occlusion', '2'), 2, '--occlusion'),
    (('phasespace-emulate', '--occlusion-frames', '0'), 2, '--occlusion-frames'),
    (('phasespace-emulate', '--drop', '-0.1'), 2, '--drop'),
    (('phasespace-emulate', '--drop-burst', '0'), 2, '--drop-burst'),
    (('phasespace-emulate', '--drop-every', '-1'), 2, '--drop-every'),
    (('phasespace-emulate', '--seed', '-1'), 2, '--seed'),
    (('phasespace-emulate', '--clock-offset', 'nan'), 2, '--clock-offset'),
    (('phasespace-emulate', '--first-frame', '-1'), 2, '--first-frame'),
    (('phasespace-emulate', '--gripper-deg', 'nan'), 2, '--gripper-deg'),
    (('phasespace-emulate', '--swing-hz', '-1'), 2, '--swing-hz'),
    (('phasespace-emulate', '--base', 'nan', '0', '0'), 2, '--base'),
    (('phasespace-emulate', '--height-m', 'inf'), 2, '--height-m'),
    (('phasespace-emulate', '--to', '127.0.0.1:0'), 2, 'port must be in 1..65535'),
    (('phasespace-emulate', '--server-axes', 'q'), 2, 'three axes'),
    # phasespace-view
    (('phasespace-view', '--port', '70000'), 2, '--port'),
    (('phasespace-view', '--port', '-1'), 2, '--port'),
    (('phasespace-view', '--timeout', '-1'), 2, '--timeout'),
    (('phasespace-view', '--timeout', 'nan'), 2, '--timeout'),
    (('phasespace-view', '--interval', '-1'), 2, '--interval'),
    (('phasespace-view', '--frames', '-1'), 2, '--frames'),
    (('phasespace-view', '--max-markers', '0'), 2, '--max-markers'),
    (('phasespace-view', '--max-markers', '100000'), 2, '--max-markers'),
    (('phasespace-view', '--bind', '300.1.2.3'), 2, 'not an IPv4 address'),
    (('phasespace-view', '--axes', 'q'), 2, 'three axes'),
    # phasespace-forward
    (('phasespace-forward', '--server', 'x', '--to', '1:2', '--frequency', '0'), 2,
     '--frequency'),
    (('phasespace-forward', '--server', 'x', '--to', '1:2', '--frequency', '5000'), 2,
     '--frequency'),
    (('phasespace-forward', '--server', 'x', '--to', '1:2', '--timeout', 'nan'), 2,
     '--timeout'),
    (('phasespace-forward', '--server', 'x', '--to', '1:2', '--frames', '-1'), 2, '--frames'),
    (('phasespace-forward', '--server', 'x', '--to', '1:2', '--duration', '-1'), 2,
     '--duration'),
    (('phasespace-forward', '--server', 'x', '--to', '1:2', '--report', '-1'), 2,
     '--report'),
    (('phasespace-forward', '--server', 'x', '--to', 'nowhere'), 2, 'HOST:PORT'),
    (('phasespace-forward', '--server', 'x', '--to', '1:2'), 1, 'owl'),
    # led-check
    (('led-check', '--duration', '0'), 2, '--duration'),
    (('led-check', '--port', '0'), 2, '--port'),
    (('led-check', '--tolerance-mm', 'nan'), 2, '--tolerance-mm'),
    (('led-check', '--min-visibility', '2'), 2, '--min-visibility'),
    (('led-check', '--geometry', '{missing}'), 1, 'No such file'),
    (('led-check', '--geometry', '{folder}'), 1, 'Is a directory'),
    # calibrate
    (('calibrate', '--span-deg', '-20', 'x'), 2, '--span-deg'),
    (('calibrate',), 2, '--span-deg'),
    (('calibrate', '--span-deg', '-20', '20', '--steps', '1'), 2, '--steps'),
    (('calibrate', '--span-deg', '-20', '20', '--settle', 'inf'), 2, '--settle'),
    (('calibrate', '--span-deg', '-20', '20', '--params', '{missing}'), 1, 'No such file'),
    (('calibrate', '--span-deg', '-20', '20', '--plant', '{folder}'), 1, 'Is a directory'),
    (('calibrate', '--span-deg', '-20', '20', '--out', '{folder}'), 1, 'is a folder'),
    (('calibrate', '--span-deg', '-20', '20', '--out', '{file}', '--yes'), 1,
     'not a calibrated bank file'),
    # preflight
    (('preflight', '--timeout', '0'), 2, '--timeout'),
    (('preflight', '--timeout', '1'), 1, 'did not appear within 1 s'),
    # the command itself
    (('fly',), 2, 'invalid choice'),
    ((), 2, 'required'),
]

# What the executable runs, per subcommand: the reported cases first, then one of each kind.
EXECUTABLE_CASES = {
    'simulate': [('simulate', '--trials', '100000000'), ('simulate', '--duration', 'inf'),
                 ('simulate', '--dt', '1'), ('simulate', '--params', '{folder}')],
    'campaign': [('campaign', '--trials', '100000000'), ('campaign', '--out', '{file}'),
                 ('campaign', '--out', '{unwritable}/report'), ('campaign', '--duration', '25')],
    'tune': [('tune', '--controller', 'pid', '--duration', '10'),
             ('tune', '--controller', 'pid', '--rounds', '0', '--duration', '25'),
             ('tune', '--controller', 'pid', '--out', '{unwritable}/pid.yaml'),
             ('tune', '--controller', 'pid', '--seeds', '1000000')],
    'identify': [('identify', '{folder}', '--joint', 'left_proximal', '--starts', '0'),
                 ('identify', '{missing}', '--joint', 'left_proximal'),
                 ('identify', '{folder}', '--joint', 'left_proximal', '--plant-out', '{file}',
                  '--arm', 'bent')],
    'l1-check': [('l1-check', '{folder}')],
    'bag-recover': [('bag-recover', '{folder}', '--output', '{file}')],
    'analyze': [('analyze', '{folder}', '--settle', 'nan')],
    'mx28-emulate': [('mx28-emulate', '--duration', '-1'), ('mx28-emulate', '--ids', '1', '1')],
    'servo-scan': [('servo-scan', '--port', '{file}')],
    'servo-audit': [('servo-audit', '--port', '{missing}')],
    'phasespace-emulate': [('phasespace-emulate', '--duration', '-1'),
                           ('phasespace-emulate', '--clock-offset', 'nan'),
                           ('phasespace-emulate', '--server-axes', 'q')],
    'phasespace-view': [('phasespace-view', '--timeout', 'nan')],
    'led-check': [('led-check', '--duration', '0'), ('led-check', '--geometry', '{missing}')],
    'calibrate': [('calibrate',), ('calibrate', '--span-deg', '-20', '20', '--out', '{folder}')],
    'preflight': [('preflight', '--timeout', '1')],
    'phasespace-forward': [('phasespace-forward', '--server', 'x', '--to', '1:2',
                            '--frequency', '0')],
}


@pytest.fixture
def places(tmp_path, monkeypatch):
    """Return the paths the table names: a file, a folder, a missing path, an unwritable one.

    The commands run in ``tmp_path``, where their default outputs would go.
    """
    monkeypatch.chdir(tmp_path)
    (tmp_path / 'notes.txt').write_text('a note\n', encoding='utf-8')
    folder = tmp_path / 'folder'
    folder.mkdir()
    (folder / 'kept.txt').write_text('kept\n', encoding='utf-8')
    return {'file': str(tmp_path / 'notes.txt'), 'folder': str(folder),
            'missing': str(tmp_path / 'missing.yaml'), 'unwritable': unwritable_folder(tmp_path)}


def unwritable_folder(tmp_path: Path) -> str:
    """Return a folder in which no file can be made (sysfs where the tests run as root)."""
    locked = tmp_path / 'locked'
    locked.mkdir()
    locked.chmod(0o555)
    for candidate in (locked, Path('/sys/kernel')):
        if candidate.is_dir() and not can_write_in(candidate):
            return str(candidate)
    pytest.skip('no folder here refuses to be written in (root without sysfs)')


def can_write_in(folder: Path) -> bool:
    try:
        handle, name = tempfile.mkstemp(dir=folder)
    except OSError:
        return False
    os.close(handle)
    os.unlink(name)
    return True


def filled(argv: tuple[str, ...], places: dict[str, str]) -> list[str]:
    return [word.format(**places) for word in argv]


def test_the_table_covers_every_subcommand():
    named = {argv[0] for argv, _, _ in BAD_INPUTS if argv}
    assert set(COMMANDS) <= named
    assert set(EXECUTABLE_CASES) == named - {'fly'}
    table = {argv for argv, _, _ in BAD_INPUTS}
    assert all(case in table for cases in EXECUTABLE_CASES.values() for case in cases)


@pytest.mark.parametrize(('argv', 'status', 'named'), BAD_INPUTS,
                         ids=[' '.join(argv) or '(none)' for argv, _, _ in BAD_INPUTS])
def test_a_bad_input_is_one_line_and_its_status(argv, status, named, places, capsys):
    try:
        result = main(filled(argv, places))
    except SystemExit as stop:  # argparse's exit, as the executable gets it
        result = stop.code
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert result == status, captured.err
    assert len(lines) == 1, captured.err
    assert named in lines[0], lines[0]
    assert lines[0].startswith('spot-gripper'), lines[0]
    assert Path(places['file']).read_text(encoding='utf-8') == 'a note\n'
    assert sorted(p.name for p in Path(places['folder']).iterdir()) == ['kept.txt']


def spot_gripper(*arguments: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run the installed executable, its memory capped.

    A regression then fails with MemoryError instead of eating the machine.
    """
    exe = shutil.which('spot-gripper')
    assert exe, 'spot-gripper is not on PATH: source tools/env.sh'

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))

    return subprocess.run([exe, *arguments], capture_output=True, text=True, timeout=timeout,
                          preexec_fn=cap, check=False)


@pytest.mark.parametrize('command', sorted(EXECUTABLE_CASES))
def test_the_executable_reports_bad_input_in_one_line(command, places):
    expected = {argv: (status, named) for argv, status, named in BAD_INPUTS}
    for argv in EXECUTABLE_CASES[command]:
        status, named = expected[argv]
        result = spot_gripper(*filled(argv, places))
        assert 'Traceback' not in result.stderr, result.stderr
        lines = result.stderr.strip().splitlines()
        assert (result.returncode, len(lines)) == (status, 1), (argv, result.stderr)
        assert named in lines[0], lines[0]
