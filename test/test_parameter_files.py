"""Parameter files apply in any namespace and under any node name, or the node refuses to start.

Real node processes: the shipped files are keyed ``/**:``, so ``-r __ns:=/lab`` or
``-r __node:=jc_left`` (two grippers, a launch ``namespace=``) still runs the file's law; a file
none of whose keys reached the node (keyed for another name, a typo in the key) stops the node
at start-up naming the file, instead of running on the defaults (law ``none``).
"""

from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.parameter_client import AsyncParameterClient

from spot_gripper.config import config_dir, load_yaml
from spot_gripper_ros.processes import NodeProcess, ros_arguments
from spot_gripper_ros.testing import Probe, wait_for

TIMEOUT = 30.0
SHIPPED = sorted(config_dir().rglob('*.yaml'))


@pytest.mark.parametrize('path', SHIPPED, ids=lambda p: str(p.relative_to(config_dir())))
def test_every_shipped_file_is_keyed_for_any_namespace_and_name(path: Path):
    assert list(load_yaml(path)) == ['/**'], f'{path}: key the file /**: (any node, any ns)'


@pytest.mark.parametrize('remap, node_name', [
    ('__ns:=/lab', '/lab/joint_controller'),
    ('__node:=jc_left', '/jc_left'),
])
def test_joint_controller_runs_the_files_law_in_a_namespace_and_under_another_name(
        tmp_path, remap, node_name):
    arguments = ros_arguments(params_files=[config_dir() / 'controllers' / 'l1.yaml'])
    process = NodeProcess('joint_controller', arguments + ['-r', remap],
                          log_dir=tmp_path).start()
    probe = Probe('parameter_file_probe')
    try:
        diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
        client = AsyncParameterClient(probe.node, node_name)
        wait_for(lambda: client.services_are_ready() or process.returncode is not None,
                 TIMEOUT, f'the parameter services of {node_name}')
        assert process.returncode is None, process.output()
        future = client.get_parameters(['left_proximal.type', 'left_proximal.l1.gamma'])
        response = wait_for(lambda: future.result() if future.done() else None, TIMEOUT,
                            'the parameters')
        law, gain = (value for value in response.values)
        assert law.string_value == 'l1'
        # the law that runs: the controller's own report of it
        status = wait_for(lambda: next(
            (s for a in list(diagnostics) for s in a.status
             if s.hardware_id == 'left_proximal'), None),
            TIMEOUT, f'diagnostics of {node_name}')
        assert {kv.key: kv.value for kv in status.values}['type'] == 'l1'
        assert gain.double_value == load_yaml(config_dir() / 'controllers' / 'l1.yaml')[
            '/**']['ros__parameters']['left_proximal']['l1']['gamma']
    finally:
        probe.close()
        process.stop()


def test_a_file_that_does_not_apply_to_the_node_stops_it_naming_the_file(tmp_path):
    shipped = (config_dir() / 'controllers' / 'l1.yaml').read_text()
    path = tmp_path / 'typo.yaml'
    path.write_text(shipped.replace('/**:', 'joint_controler:', 1))
    process = NodeProcess('joint_controller', ros_arguments(params_files=[path]),
                          log_dir=tmp_path).start()
    try:
        status = process.wait(TIMEOUT)
    finally:
        process.stop()
    output = process.output()
    assert status == 1, output
    assert str(path) in output and 'Traceback' not in output


def test_a_command_line_value_a_file_would_hide_or_a_bad_file_stops_the_node(tmp_path):
    # rcl keeps one value per type: with the file's integer port, -p udp.port:=abc would be
    # dropped without a word; a YAML alias bomb would be expanded by a reader that takes it.
    bomb = tmp_path / 'bomb.yaml'
    bomb.write_text('/**:\n  ros__parameters:\n    a: &a {x: 1, y: 1}\n    b: {p: *a, q: *a}\n')
    cases = [
        ('phasespace_bridge', [config_dir() / 'phasespace_bridge.yaml'], ['-p', 'udp.port:=abc'],
         "parameter 'udp.port': -p udp.port:=abc (type string) did not apply"),
        ('actuator_bank', [config_dir() / 'actuator_bank.yaml'],
         ['-p', 'command_timeout:=never'],
         "parameter 'command_timeout': -p command_timeout:=never (type string) did not apply"),
        ('phasespace_bridge', [bomb], [], f'{bomb}, line 4: YAML aliases (*a) are not read'),
    ]
    processes = [NodeProcess(name, ros_arguments(params_files=files) + extra,
                             log_dir=tmp_path / str(i)).start()
                 for i, (name, files, extra, _) in enumerate(cases)]  # started together
    try:
        statuses = [process.wait(TIMEOUT) for process in processes]
    finally:
        for process in processes:
            process.stop()
    for process, status, (name, _, _, message) in zip(processes, statuses, cases, strict=True):
        output = process.output()
        assert status == 1, output
        assert f'[{name}] cannot start: {message}' in output, output
        assert 'Traceback' not in output
