"""Frames per second the phasespace_bridge sustains, and the latency it adds.

Runs the bridge as its own process (``config/phasespace_bridge.yaml`` on a free loopback
port) and sends it marker datagrams of 11 markers (the gripper's LEDs) at rising rates, each
for ``--seconds``. For each rate it prints, from the bridge's own ``/diagnostics`` counters:
frames received and published per second, the share lost before the bridge read it (socket
buffer overflow), the share skipped (drained when the bridge fell
behind), and the added latency (datagram received by the reader -> message published, mean
and worst per diagnostics period). At the PhaseSpace rates (240 and 960 Hz) it also prints the
end-to-end delay datagram sent -> PointCloud2 received by a subscriber in this process. The
bridge's CPU time per frame (all its threads, from /proc) is the figure least disturbed by
other load on the machine: one core sustains about 1e6 / (CPU us per frame) frames per second.

    python bench/phasespace_bridge.py [--rates 240 960 2000 ...] [--seconds S]
"""

import argparse
import os
from pathlib import Path
import socket
import statistics
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2

from spot_gripper.config import config_path
from spot_gripper.phasespace.datagram import MarkerFrame, encode
from spot_gripper_ros.marker_messages import marker_arrays
from spot_gripper_ros.processes import NodeProcess, ros_arguments
from spot_gripper_ros.testing import Probe, isolated_domain, wait_for

MARKERS = 11
DIAGNOSTICS_PERIOD_S = 0.5


def free_udp_port() -> int:
    """Return a UDP port free on loopback now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def cpu_seconds(pid: int) -> float:
    """Return the CPU time (user + system, all threads) process ``pid`` has used."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def bridge_status(diagnostics: list) -> dict | None:
    """Return the newest bridge status values, or None."""
    for array in reversed(list(diagnostics)):
        for status in array.status:
            if status.name.startswith('phasespace_bridge'):
                return {kv.key: kv.value for kv in status.values}
    return None


def send_stream(port: int, rate_hz: float, seconds: float, first_frame: int,
                sent_at: dict | None) -> tuple[int, float]:
    """Send paced datagrams; return (frames sent, achieved rate)."""
    rng = np.random.default_rng(0)
    xyz = rng.uniform(0, 3000, (MARKERS, 3))
    ids = np.arange(MARKERS)
    cond = np.ones(MARKERS)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    count = int(rate_hz * seconds)
    start = time.perf_counter()
    for index in range(count):
        # sleep until due (no busy wait: this machine's CPUs are shared with the bridge);
        # above what sleep can pace, frames go out as fast as this loop runs
        delay = start + index / rate_hz - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        number = first_frame + index
        xyz[0, 0] = number % 100_000  # lets a received cloud name its frame
        now = time.time()
        data = encode(MarkerFrame.build(number, round(now * 1e6), ids, cond, xyz))
        if sent_at is not None:
            sent_at[number] = now
        sock.sendto(data, ('127.0.0.1', port))
    elapsed = time.perf_counter() - start
    sock.close()
    return count, count / elapsed if elapsed > 0 else 0.0


def main() -> int:
    """Run the benchmark; print one line per rate."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rates', type=float, nargs='+',
                        default=[240, 960, 2000, 4000, 8000, 16000])
    parser.add_argument('--seconds', type=float, default=3.0)
    parser.add_argument('--reliability', choices=('reliable', 'best_effort'),
                        default='reliable', help="the bridge's qos.reliability")
    parser.add_argument('--no-subscriber', action='store_true',
                        help='measure the bridge with nobody subscribed to its markers')
    args = parser.parse_args()
    os.environ.update(isolated_domain())

    port = free_udp_port()
    bridge = NodeProcess('phasespace_bridge', ros_arguments(
        params_files=[config_path('phasespace_bridge.yaml')],
        parameters={'udp.port': port, 'diagnostics.period_s': DIAGNOSTICS_PERIOD_S,
                    'qos.reliability': args.reliability,
                    'udp.receive_buffer_bytes': 4 * 1024 * 1024})).start()
    probe = Probe('bench_probe')
    lock = threading.Lock()
    clouds = []

    def on_cloud(msg: PointCloud2) -> None:
        now = time.time()
        with lock:
            clouds.append((msg, now))

    try:
        if not args.no_subscriber:
            qos = qos_profile_sensor_data if args.reliability == 'best_effort' else 100
            probe.node.create_subscription(PointCloud2, 'phasespace/markers', on_cloud, qos)
        diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
        probe.wait_publishers('phasespace/markers', timeout=30)
        wait_for(lambda: bridge_status(diagnostics), 30, 'bridge diagnostics')
        print(f'phasespace_bridge on udp://127.0.0.1:{port}, {MARKERS} markers per frame, '
              f'{args.seconds:g} s per rate, {os.cpu_count()} CPUs, {args.reliability}, '
              f'{"no subscriber" if args.no_subscriber else "one subscriber in this process"}, '
              f'load average {os.getloadavg()[0]:.1f}')
        print(f'{"sent Hz":>9} {"recv Hz":>9} {"publ Hz":>9} {"lost":>6} {"skipped":>8} '
              f'{"CPU us/frame":>12} '
              f'{"added ms mean":>14} {"added ms max":>13} {"send->sub ms p50/p99":>21}')
        first = 0
        for rate in args.rates:
            end_to_end = rate <= 1000 and not args.no_subscriber
            sent_at: dict[int, float] | None = {} if end_to_end else None
            with lock:
                clouds.clear()
            before = bridge_status(diagnostics)
            before_count = len(diagnostics)
            cpu_before = cpu_seconds(bridge.process.pid)
            sent, achieved = send_stream(port, rate, args.seconds, first, sent_at)
            first += sent
            # two diagnostics periods after the last frame so every counter has settled
            target = before_count + 3 + int(args.seconds / DIAGNOSTICS_PERIOD_S)
            wait_for(lambda target=target: len(diagnostics) >= target, 30,
                     'diagnostics after the stream')
            cpu_per_frame = (cpu_seconds(bridge.process.pid) - cpu_before) / sent
            statuses = [bridge_status([a]) for a in list(diagnostics)[before_count:]]
            after = bridge_status(diagnostics)
            received = int(after['frames_received']) - int(before['frames_received'])
            published = int(after['frames_published']) - int(before['frames_published'])
            skipped = int(after['frames_skipped']) - int(before['frames_skipped'])
            means = [float(s['latency_ms_mean']) for s in statuses if s['latency_ms_mean']]
            worst = [float(s['latency_ms_max']) for s in statuses if s['latency_ms_max']]
            elapsed = sent / achieved if achieved else float('nan')
            delay = ''
            if sent_at:
                with lock:
                    pairs = list(clouds)
                delays = _end_to_end(pairs, sent_at)
                if delays:
                    delay = (f'{statistics.median(delays):.3f}/'
                             f'{float(np.percentile(delays, 99)):.3f}')
            print(f'{achieved:9.0f} {received / elapsed:9.0f} {published / elapsed:9.0f} '
                  f'{1 - received / sent:6.1%} '
                  f'{skipped / max(received, 1):8.1%} {1e6 * cpu_per_frame:12.0f} '
                  f'{statistics.fmean(means) if means else float("nan"):14.3f} '
                  f'{max(worst) if worst else float("nan"):13.3f} {delay:>21}', flush=True)
    finally:
        probe.close()
        bridge.stop()
    return 0


def _end_to_end(pairs: list, sent_at: dict[int, float]) -> list[float]:
    """Return send -> subscriber delays in ms; marker 0's x names the frame (mm)."""
    by_key = {number % 100_000: at for number, at in sent_at.items()}
    delays = []
    for msg, at in pairs:
        _, _, xyz = marker_arrays(msg)
        key = int(round(xyz[0, 0] * 1e3))
        if key in by_key:
            delays.append(1e3 * (at - by_key[key]))
    return delays


if __name__ == '__main__':
    raise SystemExit(main())
