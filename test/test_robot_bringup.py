"""The robot bring-up against the MX-28 emulator on a pseudo-terminal: a deactivate stays one.

``bringup robot --activate true`` (the project's launcher, what ``robot.launch.py
activate:=true`` does where ``ros2 launch`` is missing) with the real ``actuator_bank`` on the
real dynamixel-sdk, talking to :class:`~spot_gripper.dynamixel.emulator.Mx28BusEmulator`; the
servo port and the PhaseSpace port come from the bring-up's own options. After the operator's
deactivate the bank must stay inactive with every servo's torque off: nothing the bring-up
started may activate it again. (The launch file's own handler is held to the same rule in
``test_launch_files.py``.)
"""

from pathlib import Path
import shutil
import signal
import socket
import time

from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState

from spot_gripper.config import config_dir
from spot_gripper.dynamixel.emulator import Mx28BusEmulator
from spot_gripper_ros.processes import NodeProcess, executable_path
from spot_gripper_ros.testing import Probe, wait_for

#: how long the bank must stay inactive after the deactivate, s
STAYS_INACTIVE_S = 5.0


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def pty_config(tmp_path: Path) -> Path:
    """Return a copy of config/ whose bank waits as long as a pty needs (as the devices mock).

    No PhaseSpace stream comes here: the bank's preflight runs without its marker checks, as
    on a bench (``preflight.markers: false``).
    """
    directory = tmp_path / 'config'
    shutil.copytree(config_dir(), directory)
    bank = directory / 'actuator_bank.yaml'
    text = bank.read_text()
    assert 'latency_timer_ms: 1.0 ' in text and '      markers: true ' in text
    bank.write_text(text.replace('latency_timer_ms: 1.0 ', 'latency_timer_ms: 16.0')
                    .replace('      markers: true ', '      markers: false'))
    return directory


def bank_state(probe: Probe, client) -> int:
    return probe.call(client, GetState.Request()).current_state.id


def test_a_deactivate_after_the_bring_ups_activation_stays_a_deactivate(tmp_path):
    bus = Mx28BusEmulator(link=tmp_path / 'mx28')
    bus.start()
    command = [str(executable_path('bringup')), 'robot', '--activate', 'true',
               '--servo-port', str(tmp_path / 'mx28'), '--phasespace-port',
               str(free_udp_port()), '--config-dir', str(pty_config(tmp_path))]
    bringup = NodeProcess('bringup', log_dir=tmp_path, command=command).start()
    try:
        with Probe() as probe:
            get_state = probe.node.create_client(GetState, '/actuator_bank/get_state')
            change_state = probe.node.create_client(ChangeState, '/actuator_bank/change_state')
            wait_for(lambda: 'actuator_bank activated' in bringup.output(), 90,
                     'the bring-up to activate the bank')
            assert bank_state(probe, get_state) == State.PRIMARY_STATE_ACTIVE
            assert all(bus.servo(i).torque_enabled for i in bus.ids)

            request = ChangeState.Request()
            request.transition.id = Transition.TRANSITION_DEACTIVATE
            assert probe.call(change_state, request).success
            deactivated_at = time.monotonic()
            answers = []
            # every answer of the bank's state service for 5 s: inactive, torque off
            def five_seconds_inactive() -> bool:
                answers.append(bank_state(probe, get_state))
                torque = [bus.servo(i).torque_enabled for i in bus.ids]
                assert answers[-1] == State.PRIMARY_STATE_INACTIVE, (
                    f'the bank is {answers[-1]} {time.monotonic() - deactivated_at:.2f} s '
                    'after the deactivate')
                assert not any(torque), torque
                return time.monotonic() - deactivated_at > STAYS_INACTIVE_S
            wait_for(five_seconds_inactive, STAYS_INACTIVE_S + 30, '5 s after the deactivate',
                     interval=0.05)
            assert len(answers) >= 10, answers
        bringup.send_signal(signal.SIGINT)
        assert bringup.wait(60) == 0, bringup.output()[-3000:]
    finally:
        bringup.stop()
        bus.stop()
    assert 'Traceback' not in bringup.output()
