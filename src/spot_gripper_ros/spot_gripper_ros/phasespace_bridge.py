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
it. Its parameters are :data:`BRIDGE_SCHEMA` (``config/phasespace_bridge.yaml`` shows them
with their defaults); ``axes`` and ``clock.window_s`` may be changed at run time.
"""

import math
import sys
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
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
from spot_gripper.schema import NodeSchema, ParamSpec
from spot_gripper_ros import endpoints
from spot_gripper_ros.clock_guard import ClockGuard
from spot_gripper_ros.diagnostics import DiagnosticsTimer, diagnostic_status
from spot_gripper_ros.marker_messages import marker_cloud
from spot_gripper_ros.messages import to_stamp
from spot_gripper_ros.node_main import run_node
from spot_gripper_ros.parameters import DeclaredParameters
from spot_gripper_ros.suite_description import MARKERS_TOPIC

NODE_NAME = 'phasespace_bridge'
DEFAULT_UDP_PORT = 31535  # next to SPOT 4.0's rigid-body datagram port 31534
#: the marker topic's reliability choices (``endpoints.qos_profile`` takes either)
_RELIABILITY = ('reliable', 'best_effort')

#: The node's parameters; ``axes`` and ``clock.window_s`` may change at run time.
BRIDGE_SCHEMA = NodeSchema(NODE_NAME, {
    'source': ParamSpec(str, 'udp', 'where markers come from: udp (marker datagrams) or owl '
                        '(PhaseSpace owl module on this machine)', choices=('udp', 'owl'),
                        read_only=True),
    'udp.port': ParamSpec(int, DEFAULT_UDP_PORT, 'UDP port of the marker datagrams (0 picks a '
                          'free port)', minimum=0, maximum=65535, read_only=True),
    'udp.bind_address': ParamSpec(str, '127.0.0.1', 'local IPv4 address to listen on: '
                                  '127.0.0.1 hears only this machine; the Pi\'s address or '
                                  '0.0.0.0 to hear a ground station (then set allowed_sender)',
                                  read_only=True),
    'udp.allowed_sender': ParamSpec(str, '', 'IPv4 address of the only sender accepted (empty: '
                                    'any sender)', read_only=True),
    'udp.max_markers': ParamSpec(int, DEFAULT_MAX_MARKERS, 'datagrams announcing more markers '
                                 'than this are counted malformed', minimum=1,
                                 maximum=MAX_MARKERS_PER_DATAGRAM, read_only=True),
    'udp.receive_buffer_bytes': ParamSpec(int, 0, 'socket receive buffer SO_RCVBUF in bytes '
                                          '(0: system default)', minimum=0,
                                          maximum=64 * 1024 * 1024, read_only=True),
    'owl.server': ParamSpec(str, '', 'PhaseSpace server for source owl: host or host:offset',
                            read_only=True),
    'owl.frequency': ParamSpec(float, 240.0, 'requested PhaseSpace frame rate, Hz (source owl)',
                               minimum=1.0, maximum=960.0, read_only=True),
    'owl.streaming': ParamSpec(int, 1, 'OWL streaming mode: 1 TCP, 2 UDP unicast, 3 UDP '
                               'broadcast', minimum=1, maximum=3, read_only=True),
    'owl.slave': ParamSpec(bool, False, 'join a session another OWL client runs instead of '
                           'configuring the server', read_only=True),
    'owl.options': ParamSpec(str, '', 'extra OWL initialize options, space-separated (e.g. '
                             '"profile=all120")', read_only=True),
    'owl.timeout_s': ParamSpec(float, 5.0, 'OWL connection timeout, s', minimum=0.1,
                               maximum=60.0, read_only=True),
    'frame_id': ParamSpec(str, 'phasespace', 'header.frame_id of the marker clouds (not empty)',
                          read_only=True),
    'axes': ParamSpec(str, 'x,y,z', 'output x,y,z from signed server axes, e.g. "x,-z,y" for a '
                      'Y-up server; "x,y,z" when the server is aligned table x-y, z up'),
    'backlog_frames': ParamSpec(int, 2, 'frames queued behind the newest that are still '
                                'published when several arrive at once (older ones are skipped '
                                'and counted); 0: only the newest', minimum=0, maximum=100,
                                read_only=True),
    'clock.window_s': ParamSpec(float, 5.0, 'window of the capture->ROS clock offset estimate '
                                '(minimum delay), s', minimum=0.1, maximum=600.0),
    'clock.reset_threshold_s': ParamSpec(float, 1.0, 'a capture time this much earlier than '
                                         'the last one restarts the estimate', minimum=0.001,
                                         maximum=3600.0, read_only=True),
    'qos.reliability': ParamSpec(str, 'reliable', 'marker topic reliability: reliable (matches '
                                 'every subscriber) or best_effort', choices=_RELIABILITY,
                                 read_only=True),
    'qos.depth': ParamSpec(int, 10, 'marker topic queue depth', minimum=1, maximum=1000,
                           read_only=True),
    'diagnostics.period_s': ParamSpec(float, 1.0, 'period of the /diagnostics status, s',
                                      minimum=0.1, maximum=60.0, read_only=True),
})


def _check_parameters(values: dict[str, Any]) -> None:
    """Refuse an empty ``frame_id`` and ``axes`` that are no rotation (start-up and sets)."""
    if not values['frame_id']:
        raise ConfigError("parameter 'frame_id' must not be empty")
    AxisMap.parse(values['axes'], 'parameter axes')


class PhaseSpaceBridge(Node):
    """Marker source -> ``phasespace/markers`` (see the module docstring)."""

    SCHEMA = BRIDGE_SCHEMA

    def __init__(self, **node_options) -> None:
        super().__init__(NODE_NAME, **node_options)
        self._clock_guard = ClockGuard(self)
        params = DeclaredParameters(self, BRIDGE_SCHEMA, validate=_check_parameters,
                                    apply=self._apply_parameters).values
        source_kind = params['source']
        self._frame_id = params['frame_id']
        try:
            tracker = ClockOffsetTracker(params['clock.window_s'],
                                         params['clock.reset_threshold_s'])
        except ValueError as error:
            raise ConfigError(f'clock: {error}') from error
        self._core = MarkerBridge(AxisMap.parse(params['axes'], 'parameter axes'), tracker,
                                  backlog_frames=params['backlog_frames'])
        self._source = self._make_source(source_kind, params)
        self._publisher = endpoints.publisher(
            self, NODE_NAME, MARKERS_TOPIC, PointCloud2, depth=params['qos.depth'],
            reliability=params['qos.reliability'])
        try:
            self._source.open()
        except SourceError as error:
            raise ConfigError(f'source {source_kind}: {error}') from error
        try:
            self._lock = threading.Lock()
            self._source_error = ''
            self._latency = [0, 0.0, 0.0]  # count, sum, max since the last report (s)
            self._last_report = self._report_snapshot(time.monotonic())
            self._diagnostics = DiagnosticsTimer(self, params['diagnostics.period_s'],
                                                 self._locked_status)
            self._reader = SourceReader(self._source, self._on_batch, self._on_source_error)
            self._reader.start()
        except BaseException:
            self._source.close()
            raise
        self.get_logger().info(
            f'publishing {MARKERS_TOPIC} from {self._source.describe()} (axes {self._core.axes}, '
            f'frame_id {self._frame_id!r})')

    # --- set-up ----------------------------------------------------------------------------

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _make_source(self, kind: str, params: dict[str, Any]
                     ) -> UdpMarkerSource | OwlMarkerSource:
        try:
            if kind == 'udp':
                return UdpMarkerSource(
                    params['udp.port'], params['udp.bind_address'], params['udp.allowed_sender'],
                    params['udp.max_markers'], self._now_s, params['udp.receive_buffer_bytes'])
            return OwlMarkerSource(
                params['owl.server'], params['owl.frequency'], params['owl.streaming'],
                params['owl.slave'], params['owl.options'], params['owl.timeout_s'], self._now_s)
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
        # Ctrl-C shuts the context down from the signal handler while this thread may be
        # between frames, before destroy_node() stops it: from then on nothing is published.
        with self._lock:
            if not self.context.ok():
                return
            try:
                self._publish_batch(batch)
            except RuntimeError:  # rclpy's RCLError: "publisher's context is invalid"
                if self.context.ok():
                    raise

    def _publish_batch(self, batch: SourceBatch) -> None:
        """Convert and publish one batch (the lock held, the context up)."""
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

    def _apply_parameters(self, changed: set[str], values: dict[str, Any]) -> None:
        axes = AxisMap.parse(values['axes'], 'parameter axes') if 'axes' in changed else None
        with self._lock:
            if axes is not None:
                self._core.axes = axes
            if 'clock.window_s' in changed:
                self._core.clock.window_s = values['clock.window_s']
        if axes is not None:
            self.get_logger().info(f'axes set to {axes}')

    # --- diagnostics -----------------------------------------------------------------------

    def _report_snapshot(self, now: float) -> dict:
        stats = self._core.stats
        return {'time': now, 'published': stats.published, 'received': stats.received,
                'dropped': stats.dropped, 'skipped': stats.skipped,
                'malformed': stats.malformed_total, 'rejected': stats.rejected_senders,
                'jumped': stats.clock_outliers + stats.frame_number_outliers,
                'resets': self._core.clock.resets}

    def _locked_status(self) -> DiagnosticStatus:
        with self._lock:
            return self._diagnostic_status()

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

        level = DiagnosticStatus.OK
        problems = []
        if self._source_error:
            level = DiagnosticStatus.ERROR
            problems.append(self._source_error)
        elif delta['published'] == 0:
            level = DiagnosticStatus.WARN
            problems.append('no frames')
        if delta['dropped'] or delta['malformed'] or delta['rejected']:
            level = max(level, DiagnosticStatus.WARN)
            problems.append(f"{delta['dropped']} dropped, {delta['malformed']} malformed, "
                            f"{delta['rejected']} from other senders")
        if delta['jumped'] or delta['resets']:
            level = max(level, DiagnosticStatus.WARN)
            problems.append(f"{delta['jumped']} frames whose capture time or number jumped "
                            f"dropped, {delta['resets']} new time base(s)")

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
        return diagnostic_status(f'{self.get_name()}: marker stream', self._source.describe(),
                                 level, '; '.join(problems) if problems
                                 else f'{rate:.1f} frames/s', values)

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
