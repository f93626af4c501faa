"""Every node executable answers --help without starting, and a bad --params-file in one line.

Real processes of the installed executables (what ``ros2 run`` starts).
"""

import pytest

from spot_gripper_ros import suite_description as suite
from spot_gripper_ros.processes import NodeProcess

TIMEOUT = 60.0
NODE_EXECUTABLES = sorted(suite.NODES)


def run(tmp_path, executable: str, *arguments: str) -> tuple[int | None, str]:
    process = NodeProcess(executable, list(arguments), log_dir=tmp_path).start()
    try:
        status = process.wait(TIMEOUT)
    finally:
        process.stop()
    return status, process.output()


@pytest.mark.parametrize('executable', NODE_EXECUTABLES)
def test_help_is_a_one_screen_summary_of_topics_and_parameters(tmp_path, executable):
    status, output = run(tmp_path, executable, '--help')
    assert status == 0, output
    lines = output.splitlines()
    assert len(lines) <= 30 and max(len(line) for line in lines) <= 110, output
    assert lines[0].startswith(f'{executable}: ')
    for topic in suite.NODES[executable].publishes + suite.NODES[executable].subscribes:
        assert f' {topic.name}  {topic.type}' in output
    assert 'parameters' in output
    assert '[INFO]' not in output  # nothing started


@pytest.mark.parametrize('executable', NODE_EXECUTABLES)
def test_a_missing_or_non_yaml_parameter_file_is_one_line_naming_it(tmp_path, executable):
    missing = tmp_path / 'missing.yaml'
    not_yaml = tmp_path / 'not_yaml.yaml'
    not_yaml.write_text('/**:\n  ros__parameters: [\n')
    for path in (missing, not_yaml):
        status, output = run(tmp_path / path.stem, executable, '--ros-args', '--params-file',
                             str(path))
        assert status == 1, output
        assert 'Traceback' not in output, output
        (line,) = [line for line in output.splitlines() if 'cannot start' in line]
        assert str(path) in line
