"""A running joint_controller refuses a set it cannot live with, and keeps controlling.

The real executable on the shipped L1 file, fed measurements, servo states and a reference at
50 Hz by another process; each set below is sent through the parameter service as
``ros2 param set`` sends it. Each is refused with its reason, the node stays up and small,
and one command still answers every measurement.
"""

from pathlib import Path

from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState

from spot_gripper.config import config_dir
from spot_gripper_ros.messages import joint_state, to_stamp
from spot_gripper_ros.processes import NodeProcess, ros_arguments
from spot_gripper_ros.testing import Probe, wait_for

QOS = QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.BEST_EFFORT)
TIMEOUT = 30.0
JOINT = 'left_proximal'
#: (parameter, value, what the refusal names): what crashed or filled the machine before
REFUSED = [
    ('left_proximal.l1.k', 1e308, 'l1.k'),
    ('left_proximal.l1.k', 1e6, 'l1.k'),
    ('left_proximal.l1.input_gain_max', 1e308, 'l1.input_gain_max'),
    ('left_proximal.l1.settling_time', 1e-6, 'l1.settling_time'),
    ('left_proximal.pid.kp', 1e308, 'pid.kp'),
    ('left_proximal.indirect.k1', 1e308, 'indirect.k1'),
    ('left_proximal.limits.command_rate_max', 0.0, 'limits.command_rate_max'),
    ('left_proximal.limits.max_dt', 1e308, 'limits.max_dt'),
]
#: the growth of the node's resident memory the sets may cost (MB): it grew to gigabytes
MEMORY_MARGIN_MB = 100.0


def resident_mb(pid: int) -> float:
    """Return a process's resident memory (MB) from /proc."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f'no VmRSS for process {pid}')


def test_sets_it_cannot_live_with_are_refused_and_the_loop_keeps_running(tmp_path):
    process = NodeProcess('joint_controller', ros_arguments(
        params_files=[config_dir() / 'controllers' / 'l1.yaml']), log_dir=tmp_path).start()
    with Probe('parameter_set_probe') as probe:
        commands = probe.subscribe('actuator_bank/command', JointState, QOS)
        measurements = probe.publisher('joint_states', JointState, 10)
        servo = probe.publisher('actuator_bank/state', JointState, 10)
        reference = probe.publisher('gripper/reference', JointState, 10)
        clock = {'t': 100.0}

        def frame() -> None:  # the markers' 50 Hz, the servo holding, the maneuver's reference
            clock['t'] += 0.02
            servo.publish(joint_state([JOINT], [-0.5], stamp=to_stamp(clock['t'])))
            reference.publish(joint_state([JOINT], [-0.6]))
            measurements.publish(joint_state([JOINT], [-0.5], stamp=to_stamp(clock['t'])))
        probe.node.create_timer(0.02, frame)
        client = AsyncParameterClient(probe.node, 'joint_controller')
        try:
            wait_for(lambda: client.services_are_ready() or process.returncode is not None,
                     TIMEOUT, 'the controller\'s parameter services')
            wait_for(lambda: sum(JOINT in m.name for m in list(commands)) > 50, TIMEOUT,
                     'the loop running')
            before_mb = resident_mb(process.process.pid)
            for name, value, named in REFUSED:
                answered = len(commands)
                future = client.set_parameters([Parameter(name, value=value)])
                wait_for(lambda f=future: f.done() or process.returncode is not None,
                         TIMEOUT, f'the answer to {name} = {value}')
                assert process.returncode is None, process.output()[-3000:]
                (result,) = future.result().results
                assert not result.successful, (name, value)
                assert named in result.reason, result.reason
                # commands went on: the loop was not held up by the set
                wait_for(lambda n=answered: len(commands) > n + 10, TIMEOUT,
                         f'commands after {name} = {value}')
            grown_mb = resident_mb(process.process.pid) - before_mb
            assert grown_mb < MEMORY_MARGIN_MB, grown_mb
            assert all(JOINT in m.name for m in list(commands)[-10:])
        finally:
            status = process.stop()
    assert status == 0, process.output()[-3000:]
    assert 'Traceback' not in process.output()
