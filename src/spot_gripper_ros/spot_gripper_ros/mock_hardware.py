"""The ``mock_hardware`` node: the simulated robot, in place of the bridge and the servo bank.

It runs :class:`spot_gripper.mock_robot.MockRobot` (the plant of ``config/plant.yaml``) driven
by ``actuator_bank/command`` and publishes what the real devices would:

- ``phasespace/markers`` (``sensor_msgs/PointCloud2``, best effort, one per frame, stamped
  with the capture time) from the forward kinematics, with optional marker noise and
  occlusion bursts;
- ``actuator_bank/state`` (``sensor_msgs/JointState``): servo position and velocity
  (joint-equivalent rad, rad/s) and load (fraction of max), stamped like the frame, at most
  ``servo_state.rate_hz`` per second of the frames' time (default 50 Hz, the paper's frame
  rate: every frame at 50 Hz or below; 0 = every frame);
- ``/clock`` in ``sim`` and ``lockstep`` time (run the other nodes with ``use_sim_time``);
- ``/diagnostics`` once a second of wall time, stamped like the frames (the simulated time in
  ``sim`` and ``lockstep``); in real time it includes
  ``command_latency_ms``, "p50 / p99 / max" over that second of (command received - capture
  stamp of the frame it answers): the loop's end-to-end latency up to the servo write.

Time modes (``time_mode``):

- ``real``: frames at ``frame_rate`` on the wall clock, stamped with the node's clock.
- ``sim``: simulated time on ``/clock``, advanced by ``1/frame_rate`` per frame at
  ``real_time_factor`` times real time.
- ``lockstep``: as fast as the nodes answer, deterministic under ``seed``
  (:class:`spot_gripper.stepping.FrameStepper` sequences it). For frame k the
  node publishes ``/clock`` = t_k, waits for the reference stamped t_k (when a maneuver
  publishes; ``lockstep.wait_for_reference``), publishes the markers of t_k, waits for the
  command stamped t_k (the controller copies the measurement's stamp), then holds that
  command over [t_k, t_k+1]. A wait longer than ``lockstep.timeout_s`` (wall) is counted as
  a miss and the last command is held, so a dead controller leaves the robot holding still.
  Stepping starts once the estimator subscribes, a controller publishes and (with
  ``lockstep.wait_for_reference``) a maneuver publishes, or after
  ``lockstep.startup_timeout_s``.

A command that is NaN or missing for a joint keeps that servo's last goal (the plant holds
it), so the mock is safe whatever the controller does; NaN commands are counted.

Devices mode (``mode: devices``, real time only): instead of the topics above, the node drives
emulated devices so that the real ``phasespace_bridge`` and ``actuator_bank`` run unchanged —
an MX-28 bus on a pseudo-terminal (:class:`spot_gripper.dynamixel.emulator.Mx28BusEmulator`,
reached at ``devices.serial_link``) and a PhaseSpace marker stream over loopback UDP
(:class:`spot_gripper.phasespace.StreamEmulator`, to ``devices.udp_port``). Each frame the
plant takes the servos' goal positions (through the transmission of
``devices.actuator_bank_file``; a servo with torque off holds), and the servos report the
plant's servo position back. The servos sit on the plant as that file says unless
``truth.<joint>.zero_offset_ticks``, ``.direction`` or ``.ratio`` say otherwise
(:class:`spot_gripper.mock_robot.ServoTruth`: a robot whose calibration is off, so that
markers and servos disagree as on the real gripper; devices mode only).
"""

import math
import sys
import time
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState, PointCloud2

from spot_gripper.config import ConfigError, config_path, load_yaml, node_parameters
from spot_gripper.dynamixel.bank import BankConfig
from spot_gripper.dynamixel.emulator import Mx28BusEmulator
from spot_gripper.mock_robot import (
    MOCK_ROBOT_SPECS,
    MockRobot,
    ServoTruth,
    mock_robot_from_values,
    servo_truths,
)
from spot_gripper.phasespace import StreamEmulator
from spot_gripper.schema import NodeSchema, ParamSpec
from spot_gripper.stamps import stamp_nanoseconds
from spot_gripper.stepping import FrameStepper, RateGate
from spot_gripper_ros import endpoints
from spot_gripper_ros.diagnostics import DiagnosticsTimer, diagnostic_status
from spot_gripper_ros.marker_messages import SerializedMarkerCloud
from spot_gripper_ros.messages import SerializedJointState, joint_state_fields, to_stamp
from spot_gripper_ros.node_main import run_node
from spot_gripper_ros.parameters import DeclaredParameters
from spot_gripper_ros.suite_description import (
    CLOCK_TOPIC,
    COMMAND_TOPIC,
    MARKERS_TOPIC,
    MOCK_MODES,
    REFERENCE_TOPIC,
    SERVO_STATE_TOPIC,
    TIME_MODES,
    devices_endpoints,
)

#: The node's parameters (all read-only): the robot's (:data:`MOCK_ROBOT_SPECS`), then how
#: it is run and published.
NODE_NAME = 'mock_hardware'
MOCK_HARDWARE_SCHEMA = NodeSchema(NODE_NAME, {
    **MOCK_ROBOT_SPECS,
    'frame_rate': ParamSpec(float, 50.0, 'marker frames per second (simulated time)',
                            minimum=1.0, maximum=960.0, read_only=True),
    'time_mode': ParamSpec(str, 'real', 'how time runs: the wall clock, /clock at '
                           'real_time_factor, or lockstep with the nodes', choices=TIME_MODES,
                           read_only=True),
    'real_time_factor': ParamSpec(float, 1.0, 'speed-up of simulated time in sim mode',
                                  minimum=0.01, maximum=1000.0, read_only=True),
    'frame_id': ParamSpec(str, 'phasespace', 'frame of the marker clouds', read_only=True),
    'servo_state.rate_hz': ParamSpec(float, 50.0, f'most {SERVO_STATE_TOPIC} messages per '
                                     'second of frame time (0 = every frame)', minimum=0.0,
                                     maximum=960.0, read_only=True),
    'lockstep.timeout_s': ParamSpec(float, 0.5, 'wall time to wait for an answer before '
                                    'stepping on', minimum=0.001, maximum=60.0, read_only=True),
    'lockstep.wait_for_reference': ParamSpec(bool, True, 'lockstep: wait for the reference of '
                                             'each step when a maneuver publishes',
                                             read_only=True),
    'lockstep.marker_subscribers': ParamSpec(int, 1, 'lockstep: marker subscribers to wait for '
                                             'before stepping (the estimator, plus any '
                                             'listener that must hear the run from its start)',
                                             minimum=0, maximum=100, read_only=True),
    'lockstep.startup_timeout_s': ParamSpec(float, 30.0, 'lockstep: wall time to wait for the '
                                            'estimator and controller to appear', minimum=0.0,
                                            maximum=600.0, read_only=True),
    'mode': ParamSpec(str, 'topics', 'topics, or devices (emulated MX-28 bus and PhaseSpace '
                      'stream)', choices=MOCK_MODES, read_only=True),
    'devices.serial_link': ParamSpec(str, '', 'devices mode: path of the link to the emulated '
                                     'MX-28 bus (actuator_bank.port); empty: a path of this '
                                     'run in the temporary directory (logged)', read_only=True),
    'devices.udp_port': ParamSpec(int, 31535, 'devices mode: UDP port of the phasespace_bridge',
                                  minimum=1, maximum=65535, read_only=True),
    'devices.actuator_bank_file': ParamSpec(str, '', 'devices mode: actuator bank file (servo '
                                            'ids, transmission); empty = '
                                            'config/actuator_bank.yaml', read_only=True),
})


#: devices mode, at shutdown: longest wait for the bank to let go of the emulated bus, s: a
#: loaded host can take seconds to run the bank's torque-off; below the 10 s after which
#: ros2 launch kills a process that its SIGINT and SIGTERM did not end (a SIGTERM meanwhile
#: does not cut the wait short)
RELEASE_TIMEOUT_S = 8.0
#: silence on the bus that says the bank has closed its port, s (its cycle is 10 ms)
RELEASE_QUIET_S = 0.2


def _check_parameters(values: dict[str, Any]) -> None:
    if values['mode'] == 'devices' and values['time_mode'] != 'real':
        raise ConfigError('devices mode runs in real time only (time_mode: real): the real '
                          'bridge and actuator bank run on the wall clock')
    if values['mode'] != 'devices':
        moved = [name for name, spec in MOCK_ROBOT_SPECS.items()
                 if name.startswith('truth.') and values[name] != spec.default]
        if moved:
            raise ConfigError(f'{moved[0]}: the servos\' truth applies to devices mode only '
                              '(mode: devices), where a bank file maps them')


class MockHardware(Node):
    """The simulated robot on topics: markers and servo state out, commands in."""

    SCHEMA = MOCK_HARDWARE_SCHEMA

    #: the marker clouds' serializer and the servo states' template, made at the first frame
    _clouds: SerializedMarkerCloud | None = None
    _servo_states: SerializedJointState | None = None

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        p = DeclaredParameters(self, MOCK_HARDWARE_SCHEMA, validate=_check_parameters).values
        if self.get_parameter('use_sim_time').value:
            raise ValueError('mock_hardware is the clock source: do not set use_sim_time on it')
        self.mode = p['mode']
        self.time_mode = p['time_mode']
        self.robot = mock_robot_from_values(p)
        self.frame_id = p['frame_id']
        self.commands: dict[str, float] = {}
        self.counts = {'frames': 0, 'commands': 0, 'nan_commands': 0}
        self._latencies_ns: list[int] = []  # real time: command receipt - its capture stamp
        self._wait_for_reference = p['lockstep.wait_for_reference']
        self._marker_subscribers = p['lockstep.marker_subscribers']
        self.stepper = FrameStepper(
            int(round(1e9 / p['frame_rate'])), self._publish_clock, self._publish_frame,
            self._step_plant, self._reference_expected, p['lockstep.timeout_s'],
            p['lockstep.startup_timeout_s'])
        self._wall_start = time.monotonic()
        self._servo_state_gate = RateGate(p['servo_state.rate_hz'])

        self.devices: _Devices | None = None
        if self.mode == 'devices':
            link, _ = devices_endpoints(p['devices.serial_link'], p['devices.udp_port'])
            self.devices = _Devices(link, p['devices.udp_port'], p['devices.actuator_bank_file'],
                                    servo_truths(p))
            self.get_logger().info(
                f'devices: MX-28 bus at {self.devices.bus.path}, marker datagrams to '
                f'127.0.0.1:{p["devices.udp_port"]}')
        self._markers = endpoints.publisher(self, NODE_NAME, MARKERS_TOPIC, PointCloud2)
        self._state = endpoints.publisher(self, NODE_NAME, SERVO_STATE_TOPIC, JointState)
        self._clock_pub = (endpoints.publisher(self, NODE_NAME, CLOCK_TOPIC, ClockMsg)
                           if self.time_mode != 'real' else None)
        if self.devices is None:
            endpoints.subscription(self, NODE_NAME, COMMAND_TOPIC, JointState, self._on_command,
                                   raw=True)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.time_mode == 'lockstep':
            endpoints.subscription(self, NODE_NAME, REFERENCE_TOPIC, JointState,
                                   self._on_reference)
            self.create_timer(0.05, self._lockstep_watchdog, clock=steady)
        else:
            rate = p['frame_rate'] * (p['real_time_factor'] if self.time_mode == 'sim' else 1.0)
            self.create_timer(1.0 / rate, self.stepper.tick, clock=steady)
        # stamped like everything the mock publishes: in sim and lockstep time the simulated
        # time, so that a bag's /diagnostics lie on the same time line as its other topics
        self._diagnostics = DiagnosticsTimer(self, 1.0, self._diagnostic_status, clock=steady,
                                             stamp=self._stamp)
        self.get_logger().info(
            f'mock robot: {p["arm"]} arm, {p["frame_rate"]:g} Hz, {self.time_mode} time'
            + (f' x{p["real_time_factor"]:g}' if self.time_mode == 'sim' else '')
            + f', seed {p["seed"]}')

    # --- inputs ---------------------------------------------------------------------------
    def _on_command(self, data: bytes) -> None:
        """Take one command, serialized (its stamp, names and positions read from the CDR)."""
        try:
            msg = joint_state_fields(data)
        except ValueError as error:
            self.get_logger().warning(f'{COMMAND_TOPIC}: {error}', throttle_duration_sec=5.0)
            return
        self.counts['commands'] += 1
        stamp_ns = stamp_nanoseconds(msg.stamp)
        if self.time_mode == 'real':
            self._latencies_ns.append(self.get_clock().now().nanoseconds - stamp_ns)
        for name, value in zip(msg.name, msg.position, strict=False):
            if math.isnan(value):
                self.counts['nan_commands'] += 1
                continue
            self.commands[name] = value
        if self.time_mode == 'lockstep':
            self.stepper.on_command(stamp_ns)

    def _on_reference(self, msg: JointState) -> None:
        self.stepper.on_reference(stamp_nanoseconds(msg.header.stamp))

    # --- stepping: the stepper's hooks ----------------------------------------------------
    def _publish_clock(self, step_ns: int) -> None:
        if self._clock_pub is not None:
            self._clock_pub.publish(ClockMsg(clock=to_stamp(step_ns * 1e-9)))

    def _step_plant(self, dt_s: float) -> None:
        """Hold the last command (devices mode: the servos' goals) over one frame."""
        if self.devices is not None:
            self.commands = self.devices.goals()
        self.robot.step(self.commands, dt_s)

    def _reference_expected(self) -> bool:
        return self._wait_for_reference and self.count_publishers(REFERENCE_TOPIC) > 0

    def _lockstep_ready(self) -> bool:
        return (self._markers.get_subscription_count() >= self._marker_subscribers
                and self.count_publishers(COMMAND_TOPIC) > 0
                and (not self._wait_for_reference
                     or self.count_publishers(REFERENCE_TOPIC) > 0))

    def _lockstep_watchdog(self) -> None:
        notice = self.stepper.watchdog(self._lockstep_ready)
        if notice is None:
            return
        if notice.kind == 'miss':
            self.get_logger().warn(notice.message, throttle_duration_sec=5.0)
        else:
            self.get_logger().warn(notice.message)

    def _stamp(self) -> Time:
        if self.time_mode == 'real':
            return self.get_clock().now().to_msg()
        return to_stamp(self.stepper.step_ns * 1e-9)

    def _publish_frame(self) -> None:
        if self.devices is not None:
            self.devices.publish(self.robot)
            self.counts['frames'] += 1
            return
        stamp = self._stamp()
        _, ids, cond, xyz = self.robot.marker_frame()
        if self._clouds is None:
            self._clouds = SerializedMarkerCloud(self.frame_id)
        self._markers.publish(self._clouds.serialize(ids, cond, xyz, stamp))
        if self._servo_state_gate.due(stamp_nanoseconds(stamp)):
            servo = self.robot.servo_state()
            names = tuple(servo)
            states = self._servo_states
            if states is None or states.names != names:
                states = self._servo_states = SerializedJointState(
                    names, with_velocities=True, with_efforts=True)
            positions, velocities, efforts = list(zip(*servo.values(), strict=True)) or [()] * 3
            self._state.publish(states.serialize(stamp, positions, velocities, efforts))
        self.counts['frames'] += 1

    def _diagnostic_status(self) -> DiagnosticStatus:
        elapsed = time.monotonic() - self._wall_start
        sim_s = self.stepper.step_ns * 1e-9
        misses = self.stepper.misses
        level, message = 'ok', f'{self.time_mode} time, t = {sim_s:.1f} s'
        if misses or self.counts['nan_commands']:
            level = 'warn'
            message += (f'; {misses} lockstep misses, '
                        f'{self.counts["nan_commands"]} NaN commands ignored')
        values = {**self.counts, 'lockstep_misses': misses, 'sim_time_s': f'{sim_s:.3f}',
                  'real_time_factor': f'{sim_s / elapsed:.2f}' if elapsed > 0 else ''}
        if self._latencies_ns:
            ms = sorted(v * 1e-6 for v in self._latencies_ns)
            values['command_latency_ms'] = (f'{ms[len(ms) // 2]:.2f} / '
                                            f'{ms[int(0.99 * (len(ms) - 1))]:.2f} / {ms[-1]:.2f}')
            self._latencies_ns = []
        return diagnostic_status(f'{self.get_name()}: simulated robot', 'mock', level, message,
                                 values)

    def destroy_node(self) -> None:
        """Stop the emulated devices once the bank has let go of them, then the node."""
        if self.devices is not None:
            if not self.devices.wait_released():
                self.get_logger().warning(
                    f'the actuator bank still holds the emulated bus after '
                    f'{RELEASE_TIMEOUT_S:g} s (torque on, or still talking): closing it anyway')
            self.devices.close()
            self.devices = None
        super().destroy_node()


class _Devices:
    """The emulated MX-28 bus and PhaseSpace stream of devices mode."""

    def __init__(self, serial_link: str, udp_port: int, bank_file: str,
                 truths: dict[str, ServoTruth]) -> None:
        path = bank_file or config_path('actuator_bank.yaml')
        bank = BankConfig.from_parameters(
            node_parameters(load_yaml(path), 'actuator_bank', str(path)), where=str(path))
        self.joints = {j.name: j for j in bank.joints}
        # how each servo really sits on the plant: the bank file's transmission, or the truth
        self.truth = {j.name: truths.get(j.name, ServoTruth()).transmission(j.transmission)
                      for j in bank.joints}
        self.bus = Mx28BusEmulator(
            ids=[j.servo_id for j in bank.joints], protocol=bank.protocol_version,
            link=serial_link,
            initial_positions={j.servo_id: self.truth[j.name].to_ticks(0.0)
                               for j in bank.joints})
        for joint in bank.joints:
            # the plant moves the servos; the emulator only answers the bus
            self.bus.servo(joint.servo_id).external_motion = True
        self.bus.start()
        self.stream = StreamEmulator([('127.0.0.1', int(udp_port))])

    def goals(self) -> dict[str, float]:
        """Return the joint-equivalent goal of every servo with torque on (others hold)."""
        goals = {}
        for name, joint in self.joints.items():
            servo = self.bus.servo(joint.servo_id)
            if servo.torque_enabled:
                goals[name] = self.truth[name].to_joint(servo.goal_position)
        return goals

    def publish(self, robot: MockRobot) -> None:
        """Report the plant's servos on the bus and send the markers of this frame."""
        for name, (position, _, load) in robot.servo_state().items():
            joint = self.joints.get(name)
            if joint is not None:
                servo = self.bus.servo(joint.servo_id)
                servo.set_present_position(self.truth[name].to_ticks(position))
                servo.set_external_load(load)
        number, ids, cond, xyz = robot.marker_frame()
        self.stream.send_markers(number, self.stream.server_time_us(), ids, cond, xyz * 1e3)

    def wait_released(self, timeout_s: float = RELEASE_TIMEOUT_S) -> bool:
        """Wait until the bank has let go of the bus; return False at ``timeout_s``.

        Let go: every servo's torque off and no packet on the bus for
        :data:`RELEASE_QUIET_S` (the bank turned torque off and closed its port, or was never
        there). A Ctrl-C reaches the mock and the bank together: closing the bus at once would
        take the port from under the bank's torque-off.
        """
        deadline = time.monotonic() + timeout_s
        packets, quiet_since = self.bus.received_packets, time.monotonic()
        while time.monotonic() < deadline:
            if self.bus.received_packets != packets:
                packets, quiet_since = self.bus.received_packets, time.monotonic()
            torque = any(self.bus.servo(j.servo_id).torque_enabled
                         for j in self.joints.values())
            if not torque and time.monotonic() - quiet_since >= RELEASE_QUIET_S:
                return True
            time.sleep(0.02)
        return False

    def close(self) -> None:
        """Stop the bus and close the socket."""
        self.bus.stop()
        self.stream.close()


def main(args: list[str] | None = None) -> None:
    """Run the mock hardware node."""
    sys.exit(run_node(MockHardware, args, 'mock_hardware'))

