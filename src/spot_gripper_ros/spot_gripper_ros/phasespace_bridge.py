"""The ``phasespace_bridge`` node: PhaseSpace markers -> ``phasespace/markers``.

Reads a marker source (``source: udp`` for the project's marker datagram sent by
``spot-gripper phasespace-forward`` or the emulator; ``source: owl`` for PhaseSpace's own
``owl`` module on this machine) on a reader thread, which also publishes (rclpy publishers are
thread-safe, so no executor hop per frame) one ``sensor_msgs/PointCloud2`` per PhaseSpace frame
(fields x, y, z float32 m, id uint32, cond float32; NaN positions for untracked markers),
stamped with the capture time mapped onto the ROS clock. When frames queue up, only the
newest ``backlog_frames`` + 1 are published and the others are counted as skipped. Counters,
the frame rate, the clock offset and the added latency go to ``/diagnostics`` once per
``diagnostics.period_s``. The logic lives in :mod:`spot_gripper.phasespace`; this node wires
it.
"""

import math
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2

from spot_gripper.config import ConfigError
from spot_gripper.phasespace.bridge import MarkerBridge
from spot_gripper.phasespace.clock import ClockOffsetTracker
from spot_gripper.phasespace.datagram import (
    DEFAULT_MAX_MARKERS,
    ERROR_REASONS,
    MAX_MARKERS_PER_DATAGRAM,
)
from spot_gripper.phasespace.sources import (
    OwlMarkerSource,
    SourceBatch,
    SourceError,
    SourceReader,
    UdpMarkerSource,
)
from spot_gripper.phasespace.transform import AxisMap
from spot_gripper_ros.messages import marker_cloud, to_stamp
from spot_gripper_ros.node_main import run_node
from spot_gripper_ros.parameters import accept_integers_for_floats, start_up_values

NODE_NAME = 'phasespace_bridge'
TOPIC = 'phasespace/markers'
DEFAULT_UDP_PORT = 31535  # next to SPOT 4.0's rigid-body datagram port 31534


def _descriptor(kind: int, description: str, read_only: bool = True,
                float_range: tuple[float, float] | None = None,
                int_range: tuple[int, int] | None = None) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(type=kind, description=description, read_only=read_only)
    if float_range is not None:
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float_range[0], to_value=float_range[1], step=0.0)]
    if int_range is not None:
        descriptor.integer_range = [
            IntegerRange(from_value=int_range[0], to_value=int_range[1], step=1)]
    return descriptor


_STRING = ParameterType.PARAMETER_STRING
_INTEGER = ParameterType.PARAMETER_INTEGER
_DOUBLE = ParameterType.PARAMETER_DOUBLE
_BOOL = ParameterType.PARAMETER_BOOL
_TYPE_NAMES = {_STRING: 'a string', _INTEGER: 'an integer', _DOUBLE: 'a number',
               _BOOL: 'true or false'}

#: name -> (default, descriptor)
PARAMETERS = {
    'source': ('udp', _descriptor(_STRING, 'where markers come from: udp (marker datagrams) '
                                           'or owl (PhaseSpace owl module on this machine)')),
    'udp.port': (DEFAULT_UDP_PORT, _descriptor(
        _INTEGER, 'UDP port of the marker datagrams (0 picks a free port)',
        int_range=(0, 65535))),
    'udp.bind_address': ('127.0.0.1', _descriptor(
        _STRING, 'local IPv4 address to listen on: 127.0.0.1 hears only this machine; the '
                 "Pi's address or 0.0.0.0 to hear a ground station (then set allowed_sender)")),
    'udp.allowed_sender': ('', _descriptor(
        _STRING, 'IPv4 address of the only sender accepted (empty: any sender)')),
    'udp.max_markers': (DEFAULT_MAX_MARKERS, _descriptor(
        _INTEGER, 'datagrams announcing more markers than this are counted malformed',
        int_range=(1, MAX_MARKERS_PER_DATAGRAM))),
    'udp.receive_buffer_bytes': (0, _descriptor(
        _INTEGER, 'socket receive buffer SO_RCVBUF in bytes (0: system default)',
        int_range=(0, 64 * 1024 * 1024))),
    'owl.server': ('', _descriptor(
        _STRING, 'PhaseSpace server for source owl: host or host:offset')),
    'owl.frequency': (240.0, _descriptor(
        _DOUBLE, 'requested PhaseSpace frame rate, Hz (source owl)', float_range=(1.0, 960.0))),
    'owl.streaming': (1, _descriptor(
        _INTEGER, 'OWL streaming mode: 1 TCP, 2 UDP unicast, 3 UDP broadcast',
        int_range=(1, 3))),
    'owl.slave': (False, _descriptor(
        _BOOL, 'join a session another OWL client runs instead of configuring the server')),
    'owl.options': ('', _descriptor(
        _STRING, 'extra OWL initialize options, space-separated (e.g. "profile=all120")')),
    'owl.timeout_s': (5.0, _descriptor(
        _DOUBLE, 'OWL connection timeout, s', float_range=(0.1, 60.0))),
    'frame_id': ('phasespace', _descriptor(_STRING, 'header.frame_id of the marker clouds')),
    'axes': ('x,y,z', _descriptor(
        _STRING, 'output x,y,z from signed server axes, e.g. "x,-z,y" for a Y-up server; '
                 '"x,y,z" when the server is aligned table x-y, z up', read_only=False)),
    'backlog_frames': (2, _descriptor(
        _INTEGER, 'frames queued behind the newest that are still published when several '
                  'arrive at once (older ones are skipped and counted); 0: only the newest',
        int_range=(0, 100))),
    'clock.window_s': (5.0, _descriptor(
        _DOUBLE, 'window of the capture->ROS clock offset estimate (minimum delay), s',
        read_only=False, float_range=(0.1, 600.0))),
    'clock.reset_threshold_s': (1.0, _descriptor(
        _DOUBLE, 'a capture time this much earlier than the last one restarts the estimate',
        float_range=(0.001, 3600.0))),
    'qos.reliability': ('reliable', _descriptor(
        _STRING, 'marker topic reliability: reliable (matches every subscriber) or '
                 'best_effort')),
    'qos.depth': (10, _descriptor(_INTEGER, 'marker topic queue depth', int_range=(1, 1000))),
    'diagnostics.period_s': (1.0, _descriptor(
        _DOUBLE, 'period of the /diagnostics status, s', float_range=(0.1, 60.0))),
}


def _range_error(name: str, value) -> str:
    """Return the one-line reason a value of parameter ``name`` is refused."""
    descriptor = PARAMETERS[name][1]
    allowed = ''
    if descriptor.integer_range:
        allowed = (f' in {descriptor.integer_range[0].from_value}..'
                   f'{descriptor.integer_range[0].to_value}')
    elif descriptor.floating_point_range:
        allowed = (f' in [{descriptor.floating_point_range[0].from_value:g}, '
                   f'{descriptor.floating_point_range[0].to_value:g}]')
    return (f'parameter {name!r} must be {_TYPE_NAMES[descriptor.type]}{allowed}, '
            f'got {value!r}')


class PhaseSpaceBridge(Node):
    """Marker source -> ``phasespace/markers`` (see the module docstring)."""

    def __init__(self, **node_options) -> None:
        super().__init__(NODE_NAME, **node_options)
        self._check_overrides()
        for name, (default, descriptor) in PARAMETERS.items():
            try:
                self.declare_parameter(name, default, descriptor)
            except ParameterException:
                raise ConfigError(_range_error(name, self._start_up_value(name))) from None
        value = self._value
        source_kind = value('source')
        if source_kind not in ('udp', 'owl'):
            raise ConfigError(f"parameter 'source' must be udp or owl, got {source_kind!r}")
        self._frame_id = value('frame_id')
        if not self._frame_id:
            raise ConfigError("parameter 'frame_id' must not be empty")
        reliability = value('qos.reliability')
        policies = {'reliable': ReliabilityPolicy.RELIABLE,
                    'best_effort': ReliabilityPolicy.BEST_EFFORT}
        if reliability not in policies:
            raise ConfigError(f"parameter 'qos.reliability' must be reliable or best_effort, "
                              f'got {reliability!r}')
        try:
            tracker = ClockOffsetTracker(value('clock.window_s'),
                                         value('clock.reset_threshold_s'))
        except ValueError as error:
            raise ConfigError(f'clock: {error}') from error
        self._core = MarkerBridge(AxisMap.parse(value('axes'), 'parameter axes'), tracker,
                                  backlog_frames=value('backlog_frames'))
        self._source = self._make_source(source_kind)
        self._publisher = self.create_publisher(
            PointCloud2, TOPIC,
            QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=value('qos.depth'),
                       reliability=policies[reliability]))
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        try:
            self._source.open()
        except SourceError as error:
            raise ConfigError(f'source {source_kind}: {error}') from error
        try:
            self._lock = threading.Lock()
            self._source_error = ''
            self._latency = [0, 0.0, 0.0]  # count, sum, max since the last report (s)
            self._last_report = self._report_snapshot(time.monotonic())
            self.add_on_set_parameters_callback(self._on_set_parameters)
            self._diagnostics_timer = self.create_timer(value('diagnostics.period_s'),
                                                        self._publish_diagnostics)
            self._reader = SourceReader(self._source, self._on_batch, self._on_source_error)
            self._reader.start()
        except BaseException:
            self._source.close()
            raise
        self.get_logger().info(
            f'publishing {TOPIC} from {self._source.describe()} (axes {self._core.axes}, '
            f'frame_id {self._frame_id!r})')

    # --- set-up ----------------------------------------------------------------------------

    def _check_overrides(self) -> None:
        """Refuse unknown keys (typos) and accept whole numbers for float parameters."""
        values = start_up_values(self)
        unknown = sorted(name for name in values
                         if name not in PARAMETERS and name != 'use_sim_time')
        if unknown:
            raise ConfigError(f'unknown parameter(s) {", ".join(unknown)} for {NODE_NAME}; '
                              f'known: {", ".join(PARAMETERS)}')
        accept_integers_for_floats(
            self, lambda name: name in PARAMETERS and PARAMETERS[name][1].type == _DOUBLE)
        for name, value in start_up_values(self).items():
            descriptor = PARAMETERS.get(name, (None, None))[1]
            if descriptor is not None and (
                    descriptor.type != Parameter.Type.from_parameter_value(value).value):
                raise ConfigError(f'parameter {name!r} must be {_TYPE_NAMES[descriptor.type]}, '
                                  f'got {value!r}')

    def _value(self, name: str):
        return self.get_parameter(name).value

    def _start_up_value(self, name: str):
        return start_up_values(self).get(name, PARAMETERS[name][0])

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _make_source(self, kind: str) -> UdpMarkerSource | OwlMarkerSource:
        value = self._value
        try:
            if kind == 'udp':
                return UdpMarkerSource(
                    value('udp.port'), value('udp.bind_address'), value('udp.allowed_sender'),
                    value('udp.max_markers'), self._now_s, value('udp.receive_buffer_bytes'))
            return OwlMarkerSource(
                value('owl.server'), value('owl.frequency'), value('owl.streaming'),
                value('owl.slave'), value('owl.options'), value('owl.timeout_s'), self._now_s)
        except ValueError as error:
            raise ConfigError(f'source {kind}: {error}') from error

    @property
    def source(self) -> UdpMarkerSource | OwlMarkerSource:
        """Return the marker source (tests read the bound UDP address from it)."""
        return self._source

    @property
    def core(self) -> MarkerBridge:
        """Return the bridge logic (its ``stats`` are what the diagnostics report)."""
        return self._core

    # --- reader thread ----------------------------------------------------------------------

    def _on_batch(self, batch: SourceBatch) -> None:
        # Runs on the reader thread: converting and publishing here, not through an executor
        # callback, keeps the added latency at the cost of the work itself (rclpy publishers
        # are thread-safe); the lock orders it with parameter changes and diagnostics.
        with self._lock:
            for message in batch.errors:
                self._source_error = message
                self.get_logger().warning(message, throttle_duration_sec=5.0)
            outputs = self._core.process(batch)
            if outputs:
                self._source_error = ''
            for output in outputs:
                self._publisher.publish(marker_cloud(output.ids, output.cond, output.xyz_m,
                                                     to_stamp(output.stamp_s), self._frame_id))
                latency = self._now_s() - output.arrival_s
                self._latency[0] += 1
                self._latency[1] += latency
                self._latency[2] = max(self._latency[2], latency)

    def _on_source_error(self, error: SourceError) -> None:
        with self._lock:
            self._source_error = f'source failed, retrying: {error}'
            self._core.stats.source_errors += 1
        self.get_logger().error(self._source_error, throttle_duration_sec=5.0)

    # --- parameters ------------------------------------------------------------------------

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        axes = None
        window = None
        for parameter in parameters:
            if parameter.name == 'axes':
                try:
                    axes = AxisMap.parse(parameter.value, 'axes')
                except ConfigError as error:
                    return SetParametersResult(successful=False, reason=str(error))
            elif parameter.name == 'clock.window_s':
                if not (isinstance(parameter.value, float) and math.isfinite(parameter.value)
                        and parameter.value > 0):
                    return SetParametersResult(
                        successful=False, reason=_range_error('clock.window_s',
                                                              parameter.value))
                window = parameter.value
        with self._lock:
            if axes is not None:
                self._core.axes = axes
            if window is not None:
                self._core.clock.window_s = window
        if axes is not None:
            self.get_logger().info(f'axes set to {axes}')
        return SetParametersResult(successful=True)

    # --- diagnostics -----------------------------------------------------------------------

    def _report_snapshot(self, now: float) -> dict:
        stats = self._core.stats
        return {'time': now, 'published': stats.published, 'received': stats.received,
                'dropped': stats.dropped, 'skipped': stats.skipped,
                'malformed': stats.malformed_total, 'rejected': stats.rejected_senders,
                'jumped': stats.clock_outliers + stats.frame_number_outliers,
                'resets': self._core.clock.resets}

    def _publish_diagnostics(self) -> None:
        with self._lock:
            status = self._diagnostic_status()
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)

    def _diagnostic_status(self) -> DiagnosticStatus:
        now = time.monotonic()
        snapshot = self._report_snapshot(now)
        last, self._last_report = self._last_report, snapshot
        elapsed = now - last['time']
        delta = {k: snapshot[k] - last[k] for k in snapshot if k != 'time'}
        stats = self._core.stats
        count, total, worst = self._latency
        self._latency = [0, 0.0, 0.0]
        rate = delta['published'] / elapsed if elapsed > 0 else 0.0
        offset = self._core.clock.offset_s

        status = DiagnosticStatus(name=f'{self.get_name()}: marker stream',
                                  hardware_id=self._source.describe())
        problems = []
        if self._source_error:
            status.level = DiagnosticStatus.ERROR
            problems.append(self._source_error)
        elif delta['published'] == 0:
            status.level = DiagnosticStatus.WARN
            problems.append('no frames')
        if delta['dropped'] or delta['malformed'] or delta['rejected']:
            status.level = max(status.level, DiagnosticStatus.WARN)
            problems.append(f"{delta['dropped']} dropped, {delta['malformed']} malformed, "
                            f"{delta['rejected']} from other senders")
        if delta['jumped'] or delta['resets']:
            status.level = max(status.level, DiagnosticStatus.WARN)
            problems.append(f"{delta['jumped']} frames whose capture time or number jumped "
                            f"dropped, {delta['resets']} new time base(s)")
        status.message = '; '.join(problems) if problems else f'{rate:.1f} frames/s'

        values = {
            'frame_rate_hz': f'{rate:.2f}',
            'receive_rate_hz': f"{delta['received'] / elapsed if elapsed > 0 else 0.0:.2f}",
            'frames_published': stats.published,
            'frames_received': stats.received,
            'frames_dropped': stats.dropped,
            'frames_skipped': stats.skipped,
            'frames_stale': stats.stale,
            'frame_counter_restarts': stats.restarts,
            'frame_number_outliers': stats.frame_number_outliers,
            'clock_outliers': stats.clock_outliers,
            'source_errors': stats.source_errors,
            'frames_waiting_for_clock': stats.waiting_for_clock,
            'malformed_datagrams': stats.malformed_total,
            'rejected_senders': stats.rejected_senders,
            'last_frame': '' if stats.last_frame is None else stats.last_frame,
            'markers': stats.markers,
            'untracked_markers': stats.untracked,
            'clock_offset_s': '' if math.isnan(offset) else f'{offset:.6f}',
            'clock_resets': self._core.clock.resets,
            'latency_ms_mean': f'{1e3 * total / count:.3f}' if count else '',
            'latency_ms_max': f'{1e3 * worst:.3f}' if count else '',
        }
        for reason in ERROR_REASONS:
            values[f'malformed_{reason}'] = stats.malformed.get(reason, 0)
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        return status

    def destroy_node(self) -> None:
        """Stop the reader thread and release the socket or server connection."""
        reader = getattr(self, '_reader', None)
        if reader is not None:
            reader.stop()
        source = getattr(self, '_source', None)
        if source is not None:
            source.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Run the ``phasespace_bridge`` node."""
    sys.exit(run_node(PhaseSpaceBridge, args, NODE_NAME))
