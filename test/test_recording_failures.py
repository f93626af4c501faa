"""A recording that fails ends its experiment: the maneuver stopped, a non-zero exit, why.

Recordings that really fail: ``ros2 bag record`` where ``ros2 bag`` is not installed (it
cannot start), and the project's recorder killed in the middle of a trial. Either way the
launcher must stop the maneuver (and on the mock the whole suite), exit non-zero and say in
one line that the trial is not recorded, instead of running an unrecorded maneuver to its
end. (``experiment.launch.py`` and ``mock.launch.py`` register the same rule as an event
handler: ``test_launch_files.py``.)
"""

import os
from pathlib import Path
import signal
import subprocess

from spot_gripper_ros.processes import executable_path
from spot_gripper_ros.testing import wait_for


def without_ros2(env: dict[str, str]) -> dict[str, str]:
    """Return ``env`` with no ``ros2`` on its PATH: rosbag2 is not installed there."""
    path = [d for d in env.get('PATH', '').split(os.pathsep)
            if d and not (Path(d) / 'ros2').exists()]
    return dict(env, PATH=os.pathsep.join(path))


def test_bringup_experiment_whose_recording_cannot_start_stops_the_maneuver(tmp_path):
    bag = tmp_path / 'bag'
    result = subprocess.run(
        [str(executable_path('bringup')), 'experiment', '--output', str(bag),
         '--recorder', 'rosbag2', '--duration', '600'],
        capture_output=True, text=True, timeout=120, env=without_ros2(dict(os.environ)))
    assert result.returncode == 1, result.stdout + result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert 'ros2_bag_record' in line and 'cannot start' in line, line
    assert 'Traceback' not in result.stdout + result.stderr
    assert not bag.exists()


def recorder_pid(bag: Path) -> int | None:
    """Return the pid of the recorder writing ``bag`` (its command line names it)."""
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            command = (entry / 'cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        if (any(part.endswith(b'/recorder') for part in command[:2])
                and any(str(bag).encode() in part for part in command)):
            return int(entry.name)
    return None


def test_an_experiment_whose_recorder_dies_mid_trial_stops_the_trial_and_says_why(tmp_path):
    out = tmp_path / 'bags'
    bag = out / 'pid_straight_hold_trial1'
    # 3000 s of simulated maneuver: far longer than the test lets it run, so an exit means the
    # trial was stopped, not finished
    experiment = subprocess.Popen(
        [str(executable_path('experiment')), '--trials', '2', '--duration', '3000', '--out',
         str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: (bag / 'metadata.yaml').exists() or list(bag.glob('*.mcap')), 120,
                 'the recorder to write its bag')
        pid = wait_for(lambda: recorder_pid(bag), 30, "the trial's recorder")
        os.kill(pid, signal.SIGKILL)  # the recording dies in the middle of the trial
        stdout, stderr = experiment.communicate(timeout=120)
    finally:
        if experiment.poll() is None:
            experiment.kill()
            experiment.communicate()
    assert experiment.returncode == 1, stdout[-2000:] + stderr[-2000:]
    (line,) = [line for line in stderr.splitlines() if line.strip()]
    assert 'trial 1 failed' in line and 'the recording (recorder) exited with -9' in line
    assert 'not recorded' in line and 'every node was stopped' in line
    assert 'Traceback' not in stderr
    assert not (out / 'pid_straight_hold_trial2').exists()  # no trial after it
    assert not (out / 'pid_straight_hold_report').exists()  # nothing that looks like a result
    # what it recorded is kept, under a name no analysis of the folder takes for a trial
    assert not bag.exists() and (out / 'pid_straight_hold_trial1.failed').is_dir()
    assert (out / 'pid_straight_hold_trial1.failed.yaml').is_file()
    assert 'kept as' in line and 'trial1.failed' in line
