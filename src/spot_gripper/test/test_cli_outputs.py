"""What the writing subcommands leave behind: never a shipped file, never half a run.

``identify --plant-out``, ``tune --out`` and ``campaign --out`` never write under the
shipped parameter files (the checkout's ``config/`` and an installed share), never over a
file or folder of another kind without ``--force`` (a folder: never), and an interrupted run
(Ctrl-C to its process group, as a terminal sends it, or SIGTERM) exits 130 / 143 with one
line and leaves every earlier output byte for byte as it was, with no temporary beside it.
"""

import os
from pathlib import Path
import queue
import resource
import shutil
import signal
import subprocess
import threading

import pytest

from spot_gripper.bags import write_joint_run
from spot_gripper.cli import main
from spot_gripper.commands.outputs import RECORD, OutputFile, shipped_config_dirs
from spot_gripper.commands.tune import TUNED_FILE
from spot_gripper.config import config_path
from spot_gripper.plant_parameters import load_plant_parameters
from spot_gripper.simulation import run_closed_loop


def executable() -> str:
    exe = shutil.which('spot-gripper')
    assert exe, 'spot-gripper is not on PATH: source tools/env.sh'
    return exe


def _cap_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))


def _as_a_terminal_runs() -> None:
    """Start the command as a terminal's foreground job: memory capped, Ctrl-C not ignored.

    A suite started in the background (``tools/test.sh &``) has SIGINT ignored, and a child
    inherits that: the command would never see the Ctrl-C the test sends.
    """
    _cap_memory()
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def spot_gripper(*arguments: str, env: dict[str, str] | None = None
                 ) -> subprocess.CompletedProcess:
    """Run the installed command line (memory capped: a regression fails, the machine lives)."""
    return subprocess.run([executable(), *arguments], capture_output=True, text=True,
                          timeout=120, env=env, preexec_fn=_cap_memory, check=False)


def one_line(result: subprocess.CompletedProcess, status: int, *named: str) -> str:
    assert 'Traceback' not in result.stderr, result.stderr
    lines = result.stderr.strip().splitlines()
    assert (result.returncode, len(lines)) == (status, 1), result.stderr
    assert all(text in lines[0] for text in named), lines[0]
    return lines[0]


def contents(folder: Path) -> dict[str, bytes]:
    """Return every file under ``folder`` (relative path -> bytes)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob('*'))
            if p.is_file()}


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob('*') if '.partial-' in p.name)


@pytest.fixture(scope='module')
def recorded():
    """Return an uncontrolled run of the bent arm, as campaign --bags records it."""
    return run_closed_loop('none', 'bent', 'hold', duration=60.0, seed=1)


@pytest.fixture
def bag(tmp_path, recorded):
    return str(write_joint_run(tmp_path / 'run', recorded.joint, recorded.t,
                               recorded.reference, recorded.measured, recorded.command))


# ------------------------------------------------------------------ shipped files and kinds
@pytest.mark.parametrize('shipped', ['actuator_bank.yaml', 'controllers/l1.yaml', 'plant.yaml'])
def test_identify_never_writes_over_a_shipped_file(shipped, bag, tmp_path):
    target = config_path(shipped)
    before = target.read_bytes()
    fit = ['identify', bag, '--joint', 'left_proximal', '--starts', '1',
           '--out', str(tmp_path / 'plots'), '--plant-out', str(target), '--arm', 'bent']
    one_line(spot_gripper(*fit), 1, str(target), 'shipped')
    assert target.read_bytes() == before
    one_line(spot_gripper(*fit, '--force'), 1, str(target), 'shipped')   # not even forced
    assert target.read_bytes() == before
    assert not (tmp_path / 'plots').exists()


def test_nothing_is_written_in_an_installed_share(bag, tmp_path):
    prefix = tmp_path / 'install'
    share = prefix / 'share' / 'spot_gripper' / 'config'
    share.mkdir(parents=True)
    installed = share / 'plant.yaml'
    installed.write_bytes(config_path('plant.yaml').read_bytes())
    env = dict(os.environ, AMENT_PREFIX_PATH=os.pathsep.join(
        [str(prefix), os.environ.get('AMENT_PREFIX_PATH', '')]))
    for target in (installed, share / 'new_plant.yaml'):
        result = spot_gripper('identify', bag, '--joint', 'left_proximal', '--out',
                              str(tmp_path / 'plots'), '--plant-out', str(target), '--arm',
                              'bent', env=env)
        one_line(result, 1, str(share), 'shipped')
    result = spot_gripper('tune', '--controller', 'pid', '--out', str(share / 'pid.yaml'),
                          env=env)
    one_line(result, 1, 'shipped')
    assert sorted(p.name for p in share.iterdir()) == ['plant.yaml']
    assert installed.read_bytes() == config_path('plant.yaml').read_bytes()
    # where the build installed the package, its share is protected the same way
    assert config_path('plant.yaml').parent.resolve() in shipped_config_dirs()


def test_identify_replaces_only_a_plant_file_it_wrote_unless_forced(bag, tmp_path, capsys):
    notes = tmp_path / 'robot.yaml'
    notes.write_text('# my notes on the robot\nmass: 3\n', encoding='utf-8')
    fit = ['identify', bag, '--joint', 'left_proximal', '--starts', '1',
           '--out', str(tmp_path / 'plots'), '--arm', 'bent']
    result = spot_gripper(*fit, '--plant-out', str(notes))
    one_line(result, 1, str(notes), 'not a plant file', '--force')
    assert notes.read_text(encoding='utf-8') == '# my notes on the robot\nmass: 3\n'
    assert not (tmp_path / 'plots').exists()
    # forced, it is written; then it is a plant file identify wrote, replaced without --force
    assert main([*fit, '--plant-out', str(notes), '--force']) == 0
    nominal = load_plant_parameters()
    assert load_plant_parameters(notes).bent.cstm.nu != nominal.bent.cstm.nu
    assert main([*fit, '--plant-out', str(notes), '--arm', 'straight']) == 0
    assert load_plant_parameters(notes).straight.cstm.nu != nominal.straight.cstm.nu
    # the file the fit copies is never its target, forced or not
    assert main([*fit, '--plant', str(notes), '--plant-out', str(notes), '--force']) == 1
    assert 'reads' in capsys.readouterr().err
    # the plot: a file of another kind where it goes is left alone
    plot = tmp_path / 'plots' / 'identify_left_proximal_run.png'
    plot.write_text('not a figure\n', encoding='utf-8')
    assert main(fit) == 1
    assert 'not a PNG figure' in capsys.readouterr().err
    assert plot.read_text(encoding='utf-8') == 'not a figure\n'
    assert leftovers(tmp_path) == []


def test_tune_replaces_only_a_tuned_file_and_never_what_it_reads(tmp_path, capsys):
    notes = tmp_path / 'gains.yaml'
    notes.write_text('kp: 1\n', encoding='utf-8')
    result = spot_gripper('tune', '--controller', 'pid', '--out', str(notes))
    one_line(result, 1, str(notes), 'not a tuned parameter file', '--force')
    assert notes.read_text(encoding='utf-8') == 'kp: 1\n'
    earlier = tmp_path / 'tuned_pid.yaml'   # what tune writes: a tuned file may be replaced
    earlier.write_bytes(config_path('controllers/tuned/pid.yaml').read_bytes())
    OutputFile(earlier, TUNED_FILE, option='--out')
    params = tmp_path / 'start.yaml'
    params.write_bytes(earlier.read_bytes())
    assert main(['tune', '--controller', 'pid', '--params', str(params), '--out',
                 str(params), '--force']) == 1
    assert 'reads' in capsys.readouterr().err


def test_campaign_replaces_only_an_earlier_campaign_holding_nothing_else(tmp_path, capsys):
    out = tmp_path / 'campaign'
    run = ['campaign', '--trials', '1', '--duration', '31', '--arms', 'straight',
           '--controllers', 'pid', '--out', str(out)]
    assert main(run) == 0
    assert (out / 'straight_hold_pid.png').is_file()
    assert (out / RECORD).read_text(encoding='utf-8').splitlines()[0] == 'spot-gripper campaign'
    assert main([*run, '--no-figures', '--bags']) == 0   # an earlier campaign: replaced whole
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [RECORD, 'bags', 'campaign.csv', 'report.md', 'trials.csv'])
    (out / 'notes.txt').write_text('mine\n', encoding='utf-8')
    before = contents(out)
    capsys.readouterr()
    assert main([*run, '--no-figures']) == 1
    assert 'notes.txt' in capsys.readouterr().err
    assert contents(out) == before
    foreign = tmp_path / 'results'
    foreign.mkdir()
    (foreign / 'report.md').write_text('somebody else\'s report\n', encoding='utf-8')
    result = spot_gripper(*run[:-1], str(foreign), '--no-figures')
    one_line(result, 1, str(foreign), 'did not write')
    assert contents(foreign) == {'report.md': b'somebody else\'s report\n'}
    assert leftovers(tmp_path) == []


# ------------------------------------------------------------------ interrupted runs
class Running:
    """A command line started in its own process group, its stderr read line by line."""

    def __init__(self, *arguments: str) -> None:
        self.process = subprocess.Popen([executable(), *arguments], stdout=subprocess.DEVNULL,
                                        stderr=subprocess.PIPE, text=True,
                                        start_new_session=True, preexec_fn=_as_a_terminal_runs)
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        assert self.process.stderr is not None
        for line in self.process.stderr:
            self.lines.put(line)

    def wait_for_line(self, text: str, timeout_s: float = 120.0) -> None:
        """Wait (bounded) until a stderr line holds ``text``."""
        while not any(text in line for line in self.seen):
            try:
                self.seen.append(self.lines.get(timeout=timeout_s))
            except queue.Empty:
                raise AssertionError(f'no {text!r} on stderr: {self.seen}') from None

    def stop(self, signum: int) -> tuple[int, list[str]]:
        """Send ``signum`` to the process group (a terminal's Ctrl-C); return status, stderr."""
        os.killpg(self.process.pid, signum)
        status = self.process.wait(timeout=120)
        self.reader.join(timeout=30)
        while not self.lines.empty():
            self.seen.append(self.lines.get())
        return status, self.seen

    def kill(self) -> None:
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()


def assert_stopped(status: int, lines: list[str], signum: int) -> None:
    text = ''.join(lines)
    assert 'Traceback' not in text, text
    assert status == 128 + signum, text
    what = 'interrupted' if signum == signal.SIGINT else 'terminated'
    assert lines[-1].startswith('spot-gripper') and f': {what}; nothing written' in lines[-1]


@pytest.mark.parametrize(('signum', 'jobs', 'when'), [
    (signal.SIGINT, '1', 'campaign: case 2/4'),     # among the figures (the report)
    (signal.SIGTERM, '1', 'campaign: case 2/4'),
    (signal.SIGINT, '2', 'simulating'),             # while the worker processes simulate
])
def test_an_interrupted_campaign_leaves_the_earlier_report_as_it_was(signum, jobs, when,
                                                                     tmp_path):
    out = tmp_path / 'campaign'
    assert main(['campaign', '--trials', '1', '--duration', '31', '--arms', 'straight',
                 '--controllers', 'none', '--no-figures', '--out', str(out)]) == 0
    before = contents(out)
    running = Running('campaign', '--trials', '1', '--duration', '200', '--jobs', jobs,
                      '--arms', 'straight', 'bent', '--controllers', 'none', 'pid',
                      '--bags', '--out', str(out))
    try:
        running.wait_for_line(when)
        status, lines = running.stop(signum)
    finally:
        running.kill()
    assert_stopped(status, lines, signum)
    assert contents(out) == before
    assert leftovers(tmp_path) == []


def test_an_interrupted_tune_leaves_the_earlier_tuned_file_as_it_was(tmp_path):
    out = tmp_path / 'tuned_pid.yaml'
    out.write_bytes(config_path('controllers/tuned/pid.yaml').read_bytes())
    before = out.read_bytes()
    running = Running('tune', '--controller', 'pid', '--seeds', '1', '--validation-seeds', '1',
                      '--rounds', '100', '--duration', '60', '--validation-duration', '60',
                      '--out', str(out))
    try:
        running.wait_for_line('round 1 of')
        status, lines = running.stop(signal.SIGINT)
    finally:
        running.kill()
    assert_stopped(status, lines, signal.SIGINT)
    assert out.read_bytes() == before
    assert leftovers(tmp_path) == []
