"""``spot-gripper servo-scan``: find every servo on a port and hold the bus against the file.

Tries each rate (default: the known models' from 57 600 bps to 4.5 Mbps) on both protocols
unless ``--baud`` / ``--protocol`` narrow it, lists each servo found - id, model number and
name, firmware, rate, protocol - and compares them with the bank's parameter file (default
``config/actuator_bank.yaml``, or ``--params``): the configured ids missing, the extra ones,
a rate, protocol or model that differs, and the lines of the file to change. ``--json``
prints one object: ``servos`` (``id``, ``model_number``, ``model``, ``firmware``, ``baud``,
``protocol``), ``missing``, ``extra``, ``problems``, ``changes``, ``matches``, ``tried``,
``not_tried``, ``seconds``.

Exit status: 0 when the bus matches the file, 1 when it does not (or a servo stopped
answering during the scan), 2 when the port cannot be used (absent, a directory, a regular
file, busy) - each failure one line on stderr. Reading only: nothing is written to a servo.
"""

import argparse
import json
import sys

from spot_gripper.commands.options import number, whole
from spot_gripper.config import config_path
from spot_gripper.dynamixel import control_table as ct
from spot_gripper.dynamixel.bank_config import BankConfig
from spot_gripper.dynamixel.port import port_problem
from spot_gripper.dynamixel.scan import ServoVanished, compare, default_baud_rates, scan
from spot_gripper.dynamixel.transaction import BusError

NAME = 'spot-gripper servo-scan'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the command's options."""
    rates = ', '.join(str(r) for r in sorted(set(default_baud_rates(ct.PROTOCOL_2))
                                             | set(default_baud_rates(ct.PROTOCOL_1))))
    parser.add_argument('--port', required=True, help='serial device of the servo bus')
    parser.add_argument('--baud', type=whole(1), nargs='+', metavar='BPS',
                        help=f'rates to try (default: {rates})')
    parser.add_argument('--protocol', type=float, choices=(2.0, 1.0),
                        help='only this protocol (default: 2.0, then 1.0)')
    add_file_options(parser)


def add_file_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--params`` and ``--latency-timer-ms`` (shared with ``servo-audit``)."""
    parser.add_argument('--params', default=str(config_path('actuator_bank.yaml')),
                        metavar='FILE', help='the bank\'s parameter file to compare with '
                        '(default config/actuator_bank.yaml; its port is replaced by --port)')
    parser.add_argument('--latency-timer-ms', type=number(0.0, 255.0), metavar='MS',
                        help='the USB adapter\'s latency timer (default: the file\'s '
                        'latency_timer_ms; 16 on an adapter without the udev rule)')


def port_refusal(name: str, port: str) -> int | None:
    """Print why ``port`` cannot be used and return 2, or return None if it can."""
    problem = port_problem(port)
    if problem is None:
        return None
    print(f'{name}: {port}: {problem}', file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    """Scan the bus, compare with the file; return the exit status."""
    config = BankConfig.from_file(args.params, port=args.port)
    refused = port_refusal(NAME, args.port)
    if refused is not None:
        return refused
    latency = config.latency_timer_ms if args.latency_timer_ms is None else args.latency_timer_ms
    protocols = (args.protocol,) if args.protocol else (ct.PROTOCOL_2, ct.PROTOCOL_1)

    def progress(text: str) -> None:  # at a terminal only: a failure stays one line in logs
        if not args.json and sys.stderr.isatty():
            print(f'  trying {text}', file=sys.stderr, flush=True)

    try:
        result = scan(args.port, args.baud, protocols, latency, progress)
    except BusError as error:
        print(f'{NAME}: {error}', file=sys.stderr)
        return 2
    except ServoVanished as error:
        print(f'{NAME}: {error}', file=sys.stderr)
        return 1
    comparison = compare(result, config)
    if args.json:
        print(json.dumps({
            'port': args.port, 'params': args.params,
            'servos': [servo.as_dict() for servo in result.servos],
            'missing': list(comparison.missing), 'extra': list(comparison.extra),
            'problems': list(comparison.problems), 'changes': list(comparison.changes),
            'matches': comparison.matches,
            'tried': [{'protocol': p, 'baud': b} for p, b in result.tried],
            'not_tried': [{'protocol': p, 'baud': b, 'reason': r}
                          for p, b, r in result.not_tried],
            'seconds': round(result.seconds, 3)}))
    else:
        _print_table(args, result, comparison, config)
    return 0 if comparison.matches else 1


def _print_table(args: argparse.Namespace, result, comparison, config: BankConfig) -> None:
    tried = ', '.join(f'{b}' for _, b in result.tried)
    print(f'{args.port}: {len(result.servos)} servo(s) in {result.seconds:.1f} s '
          f'(tried {tried} bps)')
    for protocol, baud, reason in result.not_tried:
        print(f'  not tried: Protocol {protocol} at {baud} bps ({reason})')
    if result.servos:
        print(f'  {"id":>3}  {"model":<18} {"firmware":>8}  {"baud":>8}  protocol')
    for servo in result.servos:
        model = f'{servo.model_number} {servo.model_name}'
        firmware = servo.firmware if servo.firmware >= 0 else '?'
        print(f'  {servo.servo_id:>3}  {model:<18} {firmware:>8}  {servo.baud:>8}  '
              f'{servo.protocol}')
    joints = ', '.join(f'{j.name} {j.servo_id}' for j in config.joints)
    print(f'against {args.params} ({config.servo_model}, {config.baud_rate} bps, Protocol '
          f'{config.protocol_version}; ids {joints}):')
    if comparison.matches:
        print('  the bus matches the file')
        return
    if comparison.missing:
        print(f'  missing: {", ".join(map(str, comparison.missing))}')
    if comparison.extra:
        print(f'  extra: {", ".join(map(str, comparison.extra))}')
    for problem in comparison.problems:
        print(f'  {problem}')
    if comparison.changes:
        print('  to match, change in the file:')
        for change in comparison.changes:
            print(f'    {change}')
