"""The whole suite on the mock in real time: end-to-end latency, dropped frames, CPU, memory.

For each bring-up mode (``separate``: one process per node, as ``bringup`` starts them;
``composed``: every node in one process, the ``composed`` executable; ``devices``: separate
processes with the real ``phasespace_bridge`` and ``actuator_bank`` against the mock's
emulated PhaseSpace stream and MX-28 bus, ``--mock-mode devices``), beside the floor of
rclpy itself measured in the same run (``chain``: three plain rclpy processes,
``bench/minimal_chain.py``: a PointCloud2 source of the mock's frame size, a relay to a
4-joint JointState, a relay to a command, same topics and QoS; ``chain-raw``: the same with
the relays taking and publishing serialized messages), for each executor kind
(``--executor``: ``single``, rclpy's default, and ``events``, through
``spot_gripper_ros.executors`` and ``$SPOT_GRIPPER_EXECUTOR``) and each PhaseSpace frame rate
(the paper ran at 50 Hz; PhaseSpace streams at up to 240 Hz) the suite runs on the mock
hardware in ``time_mode: real`` with the controller ON (the maneuver's ``start_s`` is moved to
2 s), and for ``--duration`` wall seconds this script measures:

- latency: capture stamp -> the marker frame reaching a probe node in this process, capture
  stamp -> the command (which carries the stamp of the frame it answers) reaching the probe,
  and capture stamp -> the command reaching the mock hardware (the servo write), from the
  mock's ``command_latency_ms`` diagnostics (p50 / p99 / max per second: the table shows the
  median of the per-second p50s, the worst per-second p99 and the maximum). In real time the
  stamps are the mock's clock at capture, the same machine clock the receive times use;
- frames dropped: marker frames the mock published against commands it received (from the
  mock's diagnostics counts), and frames the probe saw that no command answered, with when
  they were lost (a run of frames is a stall) and, with ``--hops`` (the probe then also hears
  ``joint_states``: one reader more for the estimator), on which hop;
- CPU (% of one core) and CPU time per frame of each process (``/proc/<pid>/stat``), and a
  fit of CPU = fixed + cost per frame over the rates; peak resident memory (``VmHWM`` in
  ``/proc/<pid>/status``) and the proportional set size at the end (``Pss`` in
  ``/proc/<pid>/smaps_rollup``: shared library pages split between the processes, so the
  PSS of the processes adds up to what they take of the RAM);
- the cost of one controller update in the core (``bench/controller_update.py``);
- the ratio of each case's CPU per frame to the default-executor chain's at the same rate
  (the machine's load moves both alike), and a budget table for the Raspberry Pi 3 of the
  paper: per process, the CPU per frame here and the Pi 3 cores it would take at 50 and
  240 Hz, taking one Pi 3 core as 5-10 times slower than one core here (the CPU per frame
  includes each process's fixed cost at the measured rate, so the estimate errs high).

The floor to compare with: one 240 Hz frame is 4.17 ms; one DDS hop between processes on this
machine has a median of about 0.4 ms. The load average is printed with each table: other jobs
on the machine move these figures.

    python bench/suite.py [--rate 50 240] [--mode separate composed devices chain chain-raw]
                          [--duration S] [--controller l1] [--executor single events] [--hops]

The suite's processes get ``$SPOT_GRIPPER_EXECUTOR``; where the launchers (``node_main``,
``composed``) do not make their executor through ``spot_gripper_ros.executors`` yet, the suite
runs on the default executor whatever ``--executor`` says, and the script says so.
"""

import argparse
import inspect
import os
from pathlib import Path
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time

from controller_update import time_updates  # bench/controller_update.py, beside this file
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState, PointCloud2
import yaml

from spot_gripper.controllers import CONTROLLER_TYPES
from spot_gripper.geometry import load_geometry
from spot_gripper.mock_robot import MockRobot
from spot_gripper.plant_parameters import load_plant_parameters
from spot_gripper.stamps import stamp_nanoseconds
from spot_gripper_ros import composed, node_main
from spot_gripper_ros.bringup import Bringup, bringup_nodes
from spot_gripper_ros.executors import EXECUTOR_ENVIRONMENT, EXECUTOR_KINDS
from spot_gripper_ros.processes import NodeProcess
from spot_gripper_ros.testing import Probe, wait_for

MODES = ('separate', 'composed', 'devices', 'chain', 'chain-raw')
CHAIN = Path(__file__).with_name('minimal_chain.py')
PI3_SLOWDOWN = (5.0, 10.0)  # one Pi 3 core against one core here: the assumption
QOS = QoSProfile(depth=2000, reliability=QoSReliabilityPolicy.BEST_EFFORT)
CLOCK_TICKS = os.sysconf('SC_CLK_TCK')
CONTROLLER_ON_S = 2.0   # maneuver start_s: the controller switches ON here
WARM_UP_S = 3.0         # after the first command at the probe, before measuring


def stamp_ns(msg) -> int:
    """Return a message's header stamp in nanoseconds."""
    return stamp_nanoseconds(msg.header.stamp)


def cpu_seconds(pid: int) -> float:
    """Return user + system CPU time of process ``pid`` so far, seconds."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS  # utime, stime


def peak_rss_mb(pid: int) -> float:
    """Return the peak resident set size (VmHWM) of process ``pid``, MB."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmHWM:'):
            return int(line.split()[1]) / 1024.0
    return float('nan')


def pss_mb(pid: int) -> float:
    """Return the proportional set size of process ``pid`` now (shared pages split), MB."""
    for line in Path(f'/proc/{pid}/smaps_rollup').read_text().splitlines():
        if line.startswith('Pss:'):
            return int(line.split()[1]) / 1024.0
    return float('nan')


def percentiles(values_ms: list[float]) -> tuple[int, float, float, float]:
    """Return (n, p50, p99, max) of ``values_ms``."""
    if not values_ms:
        return 0, float('nan'), float('nan'), float('nan')
    ms = sorted(values_ms)
    return len(ms), ms[len(ms) // 2], ms[int(0.99 * (len(ms) - 1))], ms[-1]


class Listener:
    """The probe's view: receive times of marker frames and commands, the mock's diagnostics.

    ``start()`` opens the measurement window.
    """

    def __init__(self, domain_id: int, hops: bool = False) -> None:
        self.probe = Probe('suite_bench_probe', domain_id=domain_id)
        self._lock = threading.Lock()
        self.markers: list[tuple[int, int]] = []    # (capture stamp, received), ns
        self.commands: list[tuple[int, int]] = []
        #: with ``hops``: the joint_states too (a reader more for the estimator to serve)
        self.states: list[tuple[int, int]] | None = [] if hops else None
        self.diagnostics: list[tuple[float, dict[str, str]]] = []  # (monotonic, values)
        self.measuring = False
        node = self.probe.node
        node.create_subscription(PointCloud2, 'phasespace/markers',
                                 lambda m: self._keep(self.markers, m), QOS)
        node.create_subscription(JointState, 'actuator_bank/command',
                                 lambda m: self._keep(self.commands, m), QOS)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)
        if self.states is not None:
            states = self.states
            node.create_subscription(JointState, 'joint_states',
                                     lambda m: self._keep(states, m), QOS)

    def _keep(self, kept: list, msg) -> None:
        received = time.time_ns()
        if self.measuring or not kept:
            with self._lock:
                kept.append((stamp_ns(msg), received))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith('mock_hardware'):
                with self._lock:
                    self.diagnostics.append((time.monotonic(),
                                             {kv.key: kv.value for kv in status.values}))

    def start(self) -> None:
        """Forget what came before and start measuring."""
        with self._lock:
            self.markers.clear()
            self.commands.clear()
            if self.states is not None:
                self.states.clear()
            self.measuring = True

    def stop(self) -> None:
        """Stop measuring (the lists keep what was measured)."""
        self.measuring = False

    def close(self) -> None:
        """Shut the probe down."""
        self.probe.close()


class ChainProcesses:
    """The three processes of ``bench/minimal_chain.py``; stop() ends them (SIGINT)."""

    def __init__(self, rate: float, executor: str, raw: bool, env: dict,
                 log_dir: Path) -> None:
        points = MockRobot(load_plant_parameters(None),
                           geometry=load_geometry(None)).marker_frame()[1].size
        common = ['--rate', str(rate), '--points', str(points), '--executor', executor]
        self.processes = []
        for role in ('command', 'joints', 'source'):
            log = open(log_dir / f'chain_{role}.log', 'w')  # noqa: SIM115 - kept open
            self.processes.append(subprocess.Popen(
                [sys.executable, str(CHAIN), role, *common, *(['--raw'] if raw else [])],
                env=env, stdout=log, stderr=subprocess.STDOUT))

    def stop(self) -> None:
        """SIGINT each process, then wait for it."""
        for process in self.processes:
            process.send_signal(signal.SIGINT)
        for process in self.processes:
            try:
                process.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                process.kill()


def free_udp_port() -> int:
    """Return a UDP port on the loopback that nothing listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp:
        udp.bind(('127.0.0.1', 0))
        return udp.getsockname()[1]


def start_suite(mode: str, rate: float, controller: str, executor: str, env: dict,
                log_dir: Path) -> tuple[object, dict[str, int]]:
    """Start the suite (or the chain); return (what to stop, {process name: pid})."""
    duration_s = 3600.0  # the maneuver outlasts the measurement
    if mode in ('chain', 'chain-raw'):
        chain = ChainProcesses(rate, executor, mode == 'chain-raw', env, log_dir)
        names = ('chain_command', 'chain_joints', 'chain_source')
        return chain, {n: p.pid for n, p in zip(names, chain.processes, strict=True)}
    if mode in ('separate', 'devices'):
        devices = {'mock_mode': 'devices', 'devices_link': str(log_dir / 'mx28'),
                   'devices_udp_port': free_udp_port()} if mode == 'devices' else {}
        specs = bringup_nodes(controller, time_mode='real', duration_s=duration_s, **devices)
        for spec in specs:
            if spec.executable == 'mock_hardware':
                spec.parameters['frame_rate'] = float(rate)
            if spec.executable == 'maneuver':
                spec.parameters['start_s'] = CONTROLLER_ON_S
        bringup = Bringup(specs, env=env, log_dir=log_dir).start()
        return bringup, {p.name: p.process.pid for p in bringup.processes}
    # composed: the same command line as bringup; the two bench settings go in as global
    # --ros-args, a parameter file whose sections only the named nodes read.
    overrides = log_dir / 'bench_overrides.yaml'
    overrides.write_text(yaml.safe_dump({
        'mock_hardware': {'ros__parameters': {'frame_rate': float(rate)}},
        'maneuver': {'ros__parameters': {'start_s': CONTROLLER_ON_S}}}))
    process = NodeProcess('composed', [
        '--controller', controller, '--time-mode', 'real', '--duration', str(duration_s),
        *(['--executor', executor] if executor == 'multi' else []),
        '--ros-args', '--params-file', str(overrides)],
        env=env, log_dir=log_dir).start()
    return process, {'composed': process.process.pid}


def launchers_use_executor_kind() -> bool:
    """Return whether node_main and composed make their executor through executors.py."""
    return all('make_executor' in inspect.getsource(module) for module in (node_main, composed))


def run_case(mode: str, rate: float, duration_s: float, controller: str, executor: str,
             domain_id: int, hops: bool = False) -> dict:
    """Run one (mode, rate) case; return its figures (``hops``: hear joint_states too)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    if executor in EXECUTOR_KINDS:
        env[EXECUTOR_ENVIRONMENT] = executor
    log_dir = Path(tempfile.mkdtemp(prefix=f'spot_gripper_bench_suite_{mode}_{rate:g}_'))
    listener = Listener(domain_id, hops)
    suite = None
    try:
        started = time.monotonic()
        suite, pids = start_suite(mode, rate, controller, executor, env, log_dir)
        wait_for(lambda: listener.commands, 180.0, f'the first command ({mode}, {rate:g} Hz)')
        ready_s = time.monotonic() - started
        time.sleep(CONTROLLER_ON_S + WARM_UP_S)
        load_before = os.getloadavg()
        cpu_before = {name: cpu_seconds(pid) for name, pid in pids.items()}
        listener.start()
        t0 = time.monotonic()
        time.sleep(duration_s)
        listener.stop()
        wall_s = time.monotonic() - t0
        cpu = {name: cpu_seconds(pid) - cpu_before[name] for name, pid in pids.items()}
        rss = {name: peak_rss_mb(pid) for name, pid in pids.items()}
        pss = {name: pss_mb(pid) for name, pid in pids.items()}
        load_after = os.getloadavg()
        time.sleep(1.2)  # the mock's next diagnostics closes the window
    finally:
        if suite is not None:
            suite.stop()
        listener.close()
    windows = [(when, values) for when, values in listener.diagnostics
               if t0 <= when <= t0 + wall_s + 1.2]
    return {'mode': mode, 'rate': rate, 'wall_s': wall_s, 'ready_s': ready_s,
            'executor': executor,
            'load': (load_before, load_after), 'cpu': cpu, 'rss': rss, 'pss': pss,
            'markers': list(listener.markers), 'commands': list(listener.commands),
            'states': None if listener.states is None else list(listener.states),
            'windows': windows, 'log_dir': log_dir}


def mock_figures(windows: list[tuple[float, dict[str, str]]]) -> dict:
    """Return the mock's latency summary and its frame/command counts over the windows."""
    latency = [tuple(float(v) for v in w['command_latency_ms'].split('/'))
               for _, w in windows if 'command_latency_ms' in w]
    counted = [(when, w) for when, w in windows if 'frames' in w and 'commands' in w]
    figures = {'latency': None, 'frames': 0, 'commands': 0, 'span_s': 0.0}
    if latency:
        figures['latency'] = (len(latency), statistics.median(p50 for p50, _, _ in latency),
                              max(p99 for _, p99, _ in latency),
                              max(worst for _, _, worst in latency))
    if len(counted) >= 2:
        (first_s, first), (last_s, last) = counted[0], counted[-1]
        figures['frames'] = int(last['frames']) - int(first['frames'])
        figures['commands'] = int(last['commands']) - int(first['commands'])
        figures['span_s'] = last_s - first_s
    return figures


def print_case(r: dict) -> None:
    """Print one table."""
    rate = r['rate']
    mode = f'{r["mode"]} ({r["executor"]} executor)'
    print(f'\n== {mode}, {rate:g} Hz (frame {1e3 / rate:.2f} ms), '
          f'{r["wall_s"]:.1f} s measured; first command {r["ready_s"]:.1f} s after start; '
          'load average '
          + ' '.join(f'{v:.1f}' for v in r['load'][0]) + ' -> '
          + ' '.join(f'{v:.1f}' for v in r['load'][1]))
    print(f'  {"latency from capture (ms)":<40}{"n":>7}{"p50":>8}{"p99":>8}{"max":>8}')
    rows = [('markers at the probe', [(rx - st) * 1e-6 for st, rx in r['markers']]),
            ('command at the probe', [(rx - st) * 1e-6 for st, rx in r['commands']])]
    for label, values in rows:
        n, p50, p99, worst = percentiles(values)
        print(f'  {label:<40}{n:>7}{p50:>8.2f}{p99:>8.2f}{worst:>8.2f}')
    mock = mock_figures(r['windows'])
    if mock['latency']:
        n, p50, p99, worst = mock['latency']
        print(f'  {"command at the mock (servo write) [1]":<40}{str(n) + " s":>7}{p50:>8.2f}'
              f'{p99:>8.2f}{worst:>8.2f}')
    answered = {st for st, _ in r['commands']}
    # frames of the last 0.1 s may have been answered after the window closed
    last = max((st for st, _ in r['markers']), default=0) - 100_000_000
    unanswered = sum(1 for st, _ in r['markers'] if st <= last and st not in answered)
    seen = sum(1 for st, _ in r['markers'] if st <= last)
    if mock['frames'] and r['mode'] == 'devices':  # commands go to the bus, not the mock
        achieved = mock['frames'] / mock['span_s']
        print(f'  frames: mock published {mock["frames"]} ({achieved:.1f} Hz achieved) to the '
              f'emulated stream; probe: {seen} frames, {unanswered} without a command')
    elif mock['frames']:
        dropped = mock['frames'] - mock['commands']
        share = 100.0 * dropped / mock['frames']
        achieved = mock['frames'] / mock['span_s']
        print(f'  frames: mock published {mock["frames"]} ({achieved:.1f} Hz achieved), '
              f'received {mock["commands"]} commands -> {dropped} dropped ({share:.2f} %; +-1 '
              f'in flight at the edges); probe: {seen} frames, {unanswered} without a command')
    else:  # the chain: what the probe heard
        achieved = len(r['markers']) / r['wall_s']
        print(f'  frames: probe heard {len(r["markers"])} ({achieved:.1f} Hz), {unanswered} of '
              f'{seen} without a command')
    print_unanswered(r, last)
    frames = achieved * r['wall_s']
    print(f'  {"process":<22}{"CPU % of a core":>16}{"CPU ms/frame":>14}{"peak RSS MB":>13}'
          f'{"PSS MB":>9}')
    for name in r['cpu']:
        cpu = r['cpu'][name]
        print(f'  {name:<22}{100.0 * cpu / r["wall_s"]:>16.1f}{1e3 * cpu / frames:>14.3f}'
              f'{r["rss"][name]:>13.1f}{r["pss"][name]:>9.1f}')
    if len(r['cpu']) > 1:
        total = sum(r['cpu'].values())
        print(f'  {"all":<22}{100.0 * total / r["wall_s"]:>16.1f}{1e3 * total / frames:>14.3f}'
              f'{sum(r["rss"].values()):>13.1f}{sum(r["pss"].values()):>9.1f}')
    r['frames_per_s'] = achieved
    r['cpu_share'] = sum(r['cpu'].values()) / r['wall_s']
    r['ms_per_frame'] = {name: 1e3 * cpu / frames for name, cpu in r['cpu'].items()}
    r['command_p99_ms'] = percentiles([(rx - st) * 1e-6 for st, rx in r['commands']])[2]


def print_unanswered(r: dict, last: int) -> None:
    """Print where the frames without a command were lost, and when.

    With the joint_states heard (``--hops``): a frame without joint_states was lost on the
    marker hop (or in the estimator), joint_states without a command on the joint_states hop
    (or in the controller). The times (s into the window) show a stall (a run of frames) or
    lone losses.
    """
    answered = {st for st, _ in r['commands']}
    lost = sorted(st for st, _ in r['markers'] if st <= last and st not in answered)
    if not lost:
        return
    start = min(st for st, _ in r['markers'])
    if r['states'] is not None:
        states = {st for st, _ in r['states']}
        at_markers = sum(1 for st in lost if st not in states)
        print(f'  hops: {at_markers} lost between markers and joint_states, '
              f'{len(lost) - at_markers} between joint_states and the command')
    shown = ', '.join(f'{(st - start) * 1e-9:.3f}' for st in lost[:20])
    print(f'  frames without a command, s into the window: {shown}'
          + (' ...' if len(lost) > 20 else ''))


def case_name(r: dict) -> str:
    """Return ``mode (executor)``."""
    return f'{r["mode"]} ({r["executor"]})'


def print_ratios(results: list[dict]) -> None:
    """Print each case's CPU per frame against the default-executor chain's at its rate."""
    for rate in sorted({r['rate'] for r in results}):
        runs = [r for r in results if r['rate'] == rate]
        floor = next((r for r in runs if r['mode'] == 'chain' and r['executor'] == 'single'),
                     None)
        print(f'\n== {rate:g} Hz, all processes: CPU per frame, against the minimal chain on '
              'the default executor in the same run')
        print(f'  {"case":<28}{"ms/frame":>10}{"x chain":>9}{"cmd p99 ms":>12}'
              f'{"load average (1 min) at start":>32}')
        for r in runs:
            total = sum(r['ms_per_frame'].values())
            ratio = total / sum(floor['ms_per_frame'].values()) if floor else float('nan')
            print(f'  {case_name(r):<28}{total:>10.3f}{ratio:>9.2f}{r["command_p99_ms"]:>12.2f}'
                  f'{r["load"][0][0]:>32.1f}')


def print_pi3_budget(results: list[dict]) -> None:
    """Print, per process, CPU per frame here and the Pi 3 cores it would take."""
    low, high = PI3_SLOWDOWN
    print(f'\n== Raspberry Pi 3 budget: one Pi 3 core taken as {low:g}-{high:g}x slower than '
          'one core here; cores = CPU per frame here x slowdown x rate (the CPU per frame '
          'includes the fixed cost at the measured rate)')
    print(f'  {"case, rate here":<34}{"process":<20}{"ms/frame":>9}'
          f'{"Pi 3 cores at 50 Hz":>22}{"at 240 Hz":>14}')
    for r in results:
        if r['mode'] in ('chain', 'chain-raw'):
            continue
        rows = [*r['ms_per_frame'].items(), ('all', sum(r['ms_per_frame'].values()))]
        label = f'{case_name(r)}, {r["rate"]:g} Hz'
        for name, ms in rows:
            cores = [f'{ms * 1e-3 * factor * hz:.2f}' for hz in (50, 240)
                     for factor in (low, high)]
            print(f'  {label:<34}{name:<20}{ms:>9.3f}'
                  f'{cores[0] + "-" + cores[1]:>22}{cores[2] + "-" + cores[3]:>14}')


def print_cpu_model(results: list[dict]) -> None:
    """Fit CPU = fixed + per-frame cost over the rates of each mode, and print it."""
    by_mode: dict[str, list[dict]] = {}
    for r in results:
        by_mode.setdefault(case_name(r), []).append(r)
    for mode, runs in by_mode.items():
        if len({r['rate'] for r in runs}) < 2:
            continue
        short = [r for r in runs if not r['frames_per_s'] >= 0.95 * r['rate']]
        if short:
            print(f'CPU of {mode}: not fitted: the frames fell short of '
                  + ', '.join(f'{r["rate"]:g} Hz' for r in short) + ' (machine load?)')
            continue
        low, high = min(runs, key=lambda r: r['frames_per_s']), max(
            runs, key=lambda r: r['frames_per_s'])
        per_frame = (high['cpu_share'] - low['cpu_share']) / (
            high['frames_per_s'] - low['frames_per_s'])
        fixed = low['cpu_share'] - per_frame * low['frames_per_s']
        print(f'CPU of {mode}: {100 * fixed:.1f} % of a core at no frames + '
              f'{1e3 * per_frame:.2f} ms per frame (fit through {low["rate"]:g} and '
              f'{high["rate"]:g} Hz)')


def main() -> int:
    """Run the cases and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rate', type=float, nargs='+', default=[50.0, 240.0],
                        help='PhaseSpace frame rates, Hz')
    parser.add_argument('--mode', nargs='+', choices=MODES, default=list(MODES))
    parser.add_argument('--duration', type=float, default=20.0,
                        help='measured wall seconds per case')
    parser.add_argument('--controller', choices=CONTROLLER_TYPES, default='l1')
    parser.add_argument('--executor', nargs='+', choices=(*EXECUTOR_KINDS, 'multi'),
                        default=['single', 'events'],
                        help='executor kinds ($SPOT_GRIPPER_EXECUTOR); multi: composed only')
    parser.add_argument('--hops', action='store_true',
                        help='hear joint_states too, to tell on which hop frames are lost '
                             '(one reader more for the estimator)')
    parser.add_argument('--domain', type=int,
                        default=int(os.environ.get('ROS_DOMAIN_ID', '30')),
                        help='DDS domain id (default $ROS_DOMAIN_ID)')
    args = parser.parse_args()
    if any(not 1.0 <= rate <= 960.0 for rate in args.rate):
        parser.error('--rate must be within 1..960 Hz (the mock frame_rate range)')
    print(f'spot_gripper suite on the mock in real time: {args.controller} controller, '
          f'{os.cpu_count()} CPUs, load average '
          + ' '.join(f'{v:.1f}' for v in os.getloadavg()))
    print('controller update in the core (us): ' + ', '.join(
        f'{kind} {statistics.median(time_updates(kind, 5000) for _ in range(3)):.1f}'
        for kind in CONTROLLER_TYPES))
    print('floor: one 240 Hz frame is 4.17 ms; one DDS hop between processes here ~0.4 ms '
          'median')
    if not launchers_use_executor_kind():
        print(f'note: node_main and composed do not make their executor through '
              f'spot_gripper_ros.executors yet: the suite runs on the default executor whatever '
              f'${EXECUTOR_ENVIRONMENT} says (the chain follows it)')
    cases = [(mode, executor) for executor in args.executor for mode in args.mode
             if executor != 'multi' or mode == 'composed'
             if not (mode == 'chain-raw' and executor == 'single')]
    results = []
    for mode, executor in cases:
        for rate in args.rate:
            try:
                result = run_case(mode, rate, args.duration, args.controller, executor,
                                  args.domain, args.hops)
            except TimeoutError as error:
                print(f'\n== {mode}, {rate:g} Hz: {error}', file=sys.stderr)
                return 1
            print_case(result)
            results.append(result)
    print_ratios(results)
    print_pi3_budget(results)
    print()
    print_cpu_model(results)
    print('\n[1] from the mock\'s command_latency_ms diagnostics (p50/p99/max per second): '
          'median of the p50s, worst p99, max; n = seconds')
    return 0


if __name__ == '__main__':
    sys.exit(main())
