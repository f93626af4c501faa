"""Ctrl-C, as a terminal and a launcher give it: two SIGINTs, every node clean, servos safe.

A terminal's Ctrl-C reaches every process of its group, and the launcher (``ros2 launch``,
``bringup``) sends each node its own SIGINT on top, the second while the node shuts down.
Every node executable must then exit 0 with no traceback (no ``KeyboardInterrupt``, no
``terminate called after throwing an instance of 'pybind11::error_already_set'``, no
``[FATAL] Exception in ... callback``, no ``Failed to publish``), the actuator bank must turn
torque off before the emulated bus goes away, and the recorder's bag must read back.
"""

import os
from pathlib import Path
import re
import signal
import subprocess

from diagnostic_msgs.msg import DiagnosticArray

from spot_gripper.bags import BagReader
from spot_gripper_ros import suite_description as suite
from spot_gripper_ros.bringup import Bringup, bringup_nodes
from spot_gripper_ros.processes import executable_path
from spot_gripper_ros.testing import Probe, wait_for

#: what a clean exit never prints
UNCLEAN = re.compile(r'Traceback|terminate called|\[FATAL\]|KeyboardInterrupt|Failed to '
                     r'publish|went away|still holds the emulated bus')
#: the longest wait for an exit before the second signal, s: it comes while the node shuts down
SECOND_SIGNAL_AFTER_S = 0.02


def unclean_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if UNCLEAN.search(line)]


def test_two_sigints_to_every_node_of_the_devices_suite_leave_exit_0_and_the_servos_safe(
        tmp_path):
    # every node executable: the mock on emulated devices under the real bridge and bank,
    # the estimator, the controller, the maneuver and the recorder (link and port: this run's)
    bag = tmp_path / 'bag'
    nodes = bringup_nodes('pid', mock_mode='devices', record=str(bag), duration_s=600.0)
    assert sorted({n.executable for n in nodes}) == sorted(suite.NODES)
    probe = Probe('ctrl_c_probe')
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
    bringup = Bringup(nodes, log_dir=tmp_path / 'logs').start()
    try:
        process = {p.name: p for p in bringup.processes}
        wait_for(lambda: 'active: torque on' in process['actuator_bank'].output(), 90,
                 'the bank to take the emulated servos')
        wait_for(lambda: 'recording 7 topic(s)' in process['recorder'].output(), 60,
                 'the recorder to record')
        wait_for(lambda: 'controller switched' in process['maneuver'].output(), 60,
                 'the maneuver to run')
        wait_for(lambda: recorded(diagnostics, '/joint_states') > 0, 60,
                 'joint states in the bag')
        probe.close()
        for p in bringup.processes:  # the terminal's Ctrl-C, to every process at once
            p.send_signal(signal.SIGINT)
        for p in reversed(bringup.processes):  # the launcher's, in its order, to those left
            if p.wait(SECOND_SIGNAL_AFTER_S) is None:
                p.send_signal(signal.SIGINT)
        statuses = {p.name: p.wait(60) for p in bringup.processes}
    finally:
        bringup.stop()
        probe.close()
    logs = {p.name: p.output() for p in bringup.processes}
    assert statuses == dict.fromkeys(statuses, 0), {n: logs[n][-1500:] for n in statuses
                                                    if statuses[n] != 0}
    for name, text in logs.items():
        assert not unclean_lines(text), (name, unclean_lines(text))
    assert 'shutting down: torque off' in logs['actuator_bank']
    assert 'torque off before closing failed' not in logs['actuator_bank']
    with BagReader(bag) as reader:  # closed and readable
        assert sum(1 for _ in reader.raw_messages(["/joint_states"])) > 0


def recorded(diagnostics: list, topic: str) -> int:
    """Return how many messages of ``topic`` the recorder last said it wrote (0 before)."""
    for array in reversed(list(diagnostics)):
        for status in array.status:
            if status.name == 'recorder: bag':
                values = {kv.key: kv.value for kv in status.values}
                return int(values.get(topic, 0))
    return 0


def run_in_its_own_session(command: list[str], log: Path) -> subprocess.Popen:
    """Start ``command`` as a terminal would run it: its own process group."""
    with log.open('wb') as output:
        return subprocess.Popen(command, stdout=output, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)


def ctrl_c_twice(process: subprocess.Popen) -> None:
    """Press Ctrl-C twice in the process's terminal: SIGINT to its whole group, twice."""
    os.killpg(process.pid, signal.SIGINT)
    try:
        process.wait(SECOND_SIGNAL_AFTER_S)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGINT)


def test_ctrl_c_twice_on_bringup_mock_and_on_composed_leaves_every_process_clean(tmp_path):
    bringup_log, composed_log = tmp_path / 'bringup.log', tmp_path / 'composed.log'
    bringup = run_in_its_own_session(
        [str(executable_path('bringup')), 'mock', '--duration', '600'], bringup_log)
    composed_env = dict(os.environ, ROS_DOMAIN_ID=str((int(os.environ['ROS_DOMAIN_ID']) + 1)
                                                      % 100 + 1))
    with composed_log.open('wb') as output:
        composed = subprocess.Popen([str(executable_path('composed')), '--duration', '600'],
                                    stdout=output, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, start_new_session=True,
                                    env=composed_env)
    try:
        wait_for(lambda: 'logs in' in bringup_log.read_text(), 60, 'the bring-up to start')
        log_dir = Path(re.search(r'logs in (\S+);', bringup_log.read_text()).group(1))
        wait_for(lambda: (log_dir / 'maneuver.log').exists()
                 and 'controller switched' in (log_dir / 'maneuver.log').read_text(), 90,
                 'the maneuver to run')
        wait_for(lambda: 'nodes on one' in composed_log.read_text(), 90,
                 'the composed suite to spin')
        ctrl_c_twice(bringup)
        ctrl_c_twice(composed)
        assert bringup.wait(120) == 0, bringup_log.read_text()[-3000:]
        assert composed.wait(120) == 0, composed_log.read_text()[-3000:]
    finally:
        for process in (bringup, composed):
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
    exits = re.findall(r'bringup: (\w+) exited with (-?\d+|None)', bringup_log.read_text())
    assert sorted(name for name, _ in exits) == sorted(
        ['mock_hardware', 'joint_estimator', 'joint_controller', 'maneuver'])
    assert all(code == '0' for _, code in exits), exits
    for log in [bringup_log, composed_log, *log_dir.glob('*.log')]:
        assert not unclean_lines(log.read_text()), (log.name, unclean_lines(log.read_text()))
