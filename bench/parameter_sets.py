"""Run-time parameter sets on a running joint_controller: how fast each is answered, memory.

The real executable on ``config/controllers/l1.yaml``, fed measurements, servo states and a
reference at 50 Hz; each set is sent through the parameter service (as ``ros2 param set``).
Printed per set: accepted or refused (with the start of the reason), the answer time (ms),
the node's resident memory after it (MB) and the commands it sent meanwhile::

    python bench/parameter_sets.py

Figures, not a test (``test/test_parameter_sets.py`` checks the refusals).
"""

import os
from pathlib import Path
import sys
import tempfile
import time

from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState

from spot_gripper.config import config_dir
from spot_gripper_ros.messages import joint_state, to_stamp
from spot_gripper_ros.processes import NodeProcess, ros_arguments
from spot_gripper_ros.testing import Probe, isolated_domain, wait_for

JOINT = 'left_proximal'
SETS = [('l1.k', 1e308), ('l1.k', 1e6), ('l1.input_gain_max', 1e308),
        ('l1.settling_time', 1e-6), ('pid.kp', 1e308), ('indirect.k1', 1e308),
        ('limits.command_rate_max', 0.0), ('limits.max_dt', 1e308),
        # in range, at the stiff end: answered after the L1 condition is evaluated
        ('l1.k', 1e4), ('l1.settling_time', 0.01), ('l1.k', 1.0), ('l1.settling_time', 2.0),
        # second order: the condition integrated, not in closed form
        ('l1.order', 2), ('l1.settling_time', 0.01), ('l1.settling_time', 2.0), ('l1.order', 1)]


def resident_mb(pid: int) -> float:
    """Return a process's resident memory (MB) from /proc."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    return float('nan')


def main() -> int:
    """Start the node, send the sets, print the figures; return the exit status."""
    os.environ.update(isolated_domain())
    log_dir = tempfile.mkdtemp(prefix='parameter_sets_')
    process = NodeProcess('joint_controller', ros_arguments(
        params_files=[config_dir() / 'controllers' / 'l1.yaml']), log_dir=log_dir).start()
    qos = QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.BEST_EFFORT)
    with Probe('parameter_set_bench') as probe:
        commands = probe.subscribe('actuator_bank/command', JointState, qos)
        measurements = probe.publisher('joint_states', JointState, 10)
        servo = probe.publisher('actuator_bank/state', JointState, 10)
        reference = probe.publisher('gripper/reference', JointState, 10)
        clock = {'t': 100.0}

        def frame() -> None:
            clock['t'] += 0.02
            servo.publish(joint_state([JOINT], [-0.5], stamp=to_stamp(clock['t'])))
            reference.publish(joint_state([JOINT], [-0.6]))
            measurements.publish(joint_state([JOINT], [-0.5], stamp=to_stamp(clock['t'])))
        probe.node.create_timer(0.02, frame)
        client = AsyncParameterClient(probe.node, 'joint_controller')
        try:
            wait_for(client.services_are_ready, 30.0, 'the parameter services')
            wait_for(lambda: len(commands) > 50, 30.0, 'the loop running')
            print(f'start: {resident_mb(process.process.pid):.1f} MB')
            for key, value in SETS:
                sent = len(commands)
                start = time.monotonic()
                future = client.set_parameters([Parameter(f'{JOINT}.{key}', value=value)])
                wait_for(lambda f=future: f.done() or process.returncode is not None, 60.0,
                         f'the answer to {key}')
                elapsed_ms = (time.monotonic() - start) * 1e3
                if process.returncode is not None:
                    print(f'{key} = {value:g}: the node exited ({process.returncode})')
                    return 1
                (result,) = future.result().results
                said = 'accepted' if result.successful else f'refused: {result.reason[:60]}'
                print(f'{key} = {value:g}: {said}; {elapsed_ms:.1f} ms, '
                      f'{resident_mb(process.process.pid):.1f} MB, '
                      f'{len(commands) - sent} commands meanwhile')
        finally:
            process.stop()
    print(f'load average (1 min): {os.getloadavg()[0]:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
