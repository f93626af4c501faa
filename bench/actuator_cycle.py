"""Time per actuator-bank command cycle: one sync write of 4 goals + one state read of 4 servos.

Prints two things:

1. The wire-time model: bytes on the bus per cycle and their time at each baud rate, with the
   servos' return delay at 0 and at the factory 500 us, plus the USB turnaround of the read
   (the FTDI latency timer: about 1 ms per read transaction with the udev rule, 16 ms without).
2. Measured cycles of :class:`spot_gripper.dynamixel.bank.ActuatorBank` (the real
   dynamixel-sdk code path) against the MX-28 bus emulator on a pseudo-terminal, with the
   emulator in this process (a thread, sharing the GIL) and in its own process
   (``spot-gripper mx28-emulate``), for Protocol 2.0 and 1.0; wall time and CPU time per
   cycle, and the same with the SDK's stock busy-waiting ``PortHandler``.

A pseudo-terminal has no baud-rate timing and no USB latency: the measured figures are the
software's own cost per cycle; add the wire time of part 1 for a real bus.

Run: ``python bench/actuator_cycle.py [--cycles N]``.
"""

import argparse
import math
import os
import statistics
import subprocess
import sys
import time

import dynamixel_sdk as sdk

from spot_gripper.dynamixel.bank import STATE_LAYOUT2, ActuatorBank, BankConfig, BankError
from spot_gripper.dynamixel.control_table import PROTOCOL2_TABLE
from spot_gripper.dynamixel.emulator import Mx28BusEmulator

JOINTS = ('left_proximal', 'left_distal', 'right_proximal', 'right_distal')
SERVOS = 4


def wire_bytes(protocol: float, state_bytes: int) -> dict[str, int]:
    """Bytes per cycle: sync write of 4 goals, the state read request(s) and the replies."""
    if protocol == 2.0:
        write = 14 + SERVOS * (1 + 4)         # header..len 7, inst, addr 2, len 2, CRC 2
        request = 14 + SERVOS                  # SYNC_READ with the ids
        replies = SERVOS * (11 + state_bytes)  # status: 11 bytes + data
        transactions = 1
    else:
        write = 8 + SERVOS * (1 + 2)           # FF FF ID LEN INST addr len ... CHK
        request = SERVOS * 8                   # one READ per servo (no sync read in 1.0)
        replies = SERVOS * (6 + state_bytes)
        transactions = SERVOS
    return {'write': write, 'request': request, 'replies': replies,
            'transactions': transactions}


def print_wire_model() -> None:
    """Print the wire-time table."""
    block = sum(PROTOCOL2_TABLE[name].size for name in STATE_LAYOUT2)
    cases = [
        ('2.0, state block 126..146 (21 B)', 2.0, 21),
        (f'2.0, indirect state block ({block} B, incl. register 70)', 2.0, block),
        ('1.0, per-servo read 24..43 (20 B)', 1.0, 20),
    ]
    print('Wire-time model per cycle (10 bits per byte; return delay once per status packet)')
    print(f'{"case":<52} {"bytes":>5} {"baud":>9} {"delay 0":>9} {"delay 500us":>12}'
          f' {"+USB 1 ms":>10}')
    for label, protocol, state in cases:
        counts = wire_bytes(protocol, state)
        total = counts['write'] + counts['request'] + counts['replies']
        for baud in (1_000_000, 2_000_000, 4_000_000, 57_600):
            wire_ms = total * 10 / baud * 1e3
            delayed_ms = wire_ms + SERVOS * 0.5
            usb_ms = wire_ms + counts['transactions'] * 1.0
            print(f'{label:<52} {total:>5} {baud:>9} {wire_ms:>7.2f}ms {delayed_ms:>10.2f}ms'
                  f' {usb_ms:>8.2f}ms')
            label = ''


def bank_for(path: str, protocol: float, stock_port: bool) -> ActuatorBank:
    """Return a configured bank with torque on (SDK timeouts: latency timer 16 ms)."""
    params = {'port': path, 'protocol_version': protocol, 'latency_timer_ms': 16.0,
              'joints': list(JOINTS)}
    for servo_id, joint in enumerate(JOINTS, start=1):
        params[joint] = {'id': servo_id, 'ratio': 1.0, 'zero': 2048, 'min': -1.0, 'max': 1.0}
    factory = sdk.PortHandler if stock_port else None
    bank = ActuatorBank(BankConfig.from_parameters(params), port_factory=factory)
    bank.open()
    bank.configure()
    bank.enable_torque(True, time.monotonic())
    return bank


def measure(bank: ActuatorBank, cycles: int) -> dict[str, float]:
    """Run command + state cycles; return wall-time statistics (ms) and CPU ms per cycle."""
    samples = []
    missed = 0
    cpu_start = time.process_time()
    for k in range(cycles):
        angle = 0.5 * math.sin(k * 0.01)
        start = time.perf_counter()
        bank.command({joint: angle for joint in JOINTS}, time.monotonic())
        state = bank.read_state(time.monotonic())
        samples.append((time.perf_counter() - start) * 1e3)
        missed += sum(1 for p in state.positions if not math.isfinite(p))
    cpu_ms = (time.process_time() - cpu_start) / cycles * 1e3
    samples.sort()
    return {'median': statistics.median(samples), 'p90': samples[int(0.90 * len(samples))],
            'p99': samples[int(0.99 * len(samples))], 'max': samples[-1], 'cpu': cpu_ms,
            'missed': missed}


def external_emulator(protocol: float) -> tuple[subprocess.Popen, str]:
    """Start ``spot-gripper mx28-emulate`` as its own process; return it and the path."""
    command = [sys.executable, '-m', 'spot_gripper.cli', 'mx28-emulate',
               '--protocol', str(protocol)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True,
                               env=dict(os.environ))
    path = process.stdout.readline().strip()
    if not path:
        process.kill()
        raise RuntimeError('the emulator process printed no path')
    return process, path


def main() -> int:
    """Print the model and the measurements."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--cycles', type=int, default=2000)
    args = parser.parse_args()
    print_wire_model()
    print()
    load = ', '.join(f'{v:.1f}' for v in os.getloadavg())
    print(f'Measured against the emulator on a pseudo-terminal, {args.cycles} cycles each '
          f'(command = sync write of 4 goals, then the state read); {os.cpu_count()} CPUs, '
          f'load average {load}')
    print(f'{"setup":<64} {"median":>8} {"p90":>8} {"p99":>8} {"max":>8} {"CPU/cycle":>10}'
          f' {"missed":>6}')
    for protocol in (2.0, 1.0):
        for where in ('thread', 'process'):
            for stock in (False, True):
                if where == 'process':
                    process, path = external_emulator(protocol)
                    bus = None
                else:
                    bus = Mx28BusEmulator(protocol=protocol)
                    path = bus.start()
                    process = None
                port = 'SDK PortHandler (busy wait)' if stock else 'BusPort'
                label = f'Protocol {protocol}, emulator in a {where}, {port}'
                try:
                    bank = bank_for(path, protocol, stock)
                    figures = measure(bank, args.cycles)
                    bank.close()
                except BankError as error:
                    print(f'{label:<64} failed: {error}')
                    continue
                finally:
                    if bus is not None:
                        bus.stop()
                    if process is not None:
                        process.terminate()
                        process.wait(timeout=10)
                print(f'{label:<64} {figures["median"]:>6.3f}ms {figures["p90"]:>6.3f}ms '
                      f'{figures["p99"]:>6.3f}ms {figures["max"]:>6.2f}ms '
                      f'{figures["cpu"]:>8.3f}ms {figures["missed"]:>6d}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
