"""The ``spot-gripper`` command: the core's tools, usable without ROS.

Every subcommand lives in its own module under :mod:`spot_gripper.commands` and takes
``--json`` to print one JSON object instead of a table. A subcommand whose part is not built
yet says so and exits with status 2. Only the chosen subcommand's module is imported (the
list of subcommands and ``--help`` import none), so a command starts without loading what
the others need (plotting, bags, ROS messages). How a command fails (one line, the exit
status) is :func:`main`'s; how it writes, :mod:`spot_gripper.commands.outputs`'.
"""

import argparse
import importlib
import signal
import sys
import threading
from typing import NoReturn

from spot_gripper.commands.options import CommandError, Interrupted, OptionError
from spot_gripper.config import ConfigError

# name -> (module under spot_gripper.commands, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    'simulate': ('simulate', 'run a controller on the simulated plant (no ROS); print metrics'),
    'analyze': ('analyze', 'metrics and figures from recorded bags'),
    'campaign': ('campaign', "the paper's 12 cases x N trials, and a report"),
    'identify': ('identify', "fit the plant's model (Bouc-Wen, play, link, latency) to bags"),
    'tune': ('tune', "robust gains for a law on the simulated plant, beside the paper's"),
    'bag-recover': ('bag_recover', 'rebuild a bag whose recorder was killed before closing it'),
    'l1-check': ('l1_check', 'the L1 stability and sampling conditions for a parameter file'),
    'phasespace-forward': ('phasespace_forward',
                           'ground station: read PhaseSpace OWL, send marker datagrams'),
    'phasespace-emulate': ('phasespace_emulate',
                           'send simulated marker datagrams (for tests and demos)'),
    'phasespace-view': ('phasespace_view', 'print the marker datagrams arriving on a UDP port'),
    'mx28-emulate': ('mx28_emulate', 'run an emulated MX-28 bus on a pseudo-terminal'),
    'servo-scan': ('servo_scan', 'find the servos on a port and compare them with the file'),
    'servo-audit': ('servo_audit', "check (and --fix) the servos' settings the bank relies on"),
    'led-check': ('led_check', 'which PhaseSpace LEDs arrive, on which body; missing, swapped'),
    'calibrate': ('calibrate', "fit each servo's zero, direction and ratio from the markers"),
    'preflight': ('preflight', "the actuator bank's checklist before torque, without it"),
}


class _Parser(argparse.ArgumentParser):
    """An argument parser whose every error is one line (the usage is what ``--help`` shows)."""

    def error(self, message: str) -> NoReturn:
        """Print ``message`` as one line and exit with status 2."""
        self.exit(2, f'{self.prog}: {message} (see {self.prog} --help)\n')


def _stop(signum: int, frame: object) -> None:
    """Raise SIGTERM where the command runs, so that it unwinds as on Ctrl-C."""
    raise Interrupted(signum)


def build_parser(chosen: str | None = None) -> argparse.ArgumentParser:
    """Return the argument parser; only subcommand ``chosen`` gets its arguments (imported)."""
    parser = _Parser(prog='spot-gripper', description=__doc__.splitlines()[0])
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for name, (module_name, help_text) in COMMANDS.items():
        sub = subparsers.add_parser(name, help=help_text, description=help_text)
        sub.add_argument('--json', action='store_true', help='print one JSON object')
        if name != chosen:
            sub.add_argument('rest', nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
            continue
        module = _load(module_name)
        if module is None:
            sub.add_argument('rest', nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
            sub.set_defaults(handler=_not_built(name))
        else:
            module.add_arguments(sub)
            sub.set_defaults(handler=module.run)
    return parser


def _load(module_name: str):
    full_name = f'spot_gripper.commands.{module_name}'
    try:
        return importlib.import_module(full_name)
    except ModuleNotFoundError as error:
        if error.name == full_name:
            return None
        raise


def _not_built(name: str):
    def handler(args: argparse.Namespace) -> int:
        print(f'spot-gripper {name}: this part is not built yet', file=sys.stderr)
        return 2
    return handler


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status.

    A bad option is one line and status 2 (argparse's, or an :class:`OptionError` the command
    raises); a failure at run time (:class:`CommandError`, a file that cannot be read or
    written, a bad parameter file) one line and status 1; Ctrl-C one line and 130 (SIGTERM:
    143), the outputs left as they were before the run (see
    :mod:`spot_gripper.commands.outputs`).
    """
    words = sys.argv[1:] if argv is None else list(argv)
    chosen = next((word for word in words if not word.startswith('-')), None)
    if chosen not in COMMANDS:
        chosen = None
    name = f'spot-gripper {chosen}' if chosen else 'spot-gripper'
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _stop) if in_main_thread else None
    try:
        args = build_parser(chosen).parse_args(words)
        return int(args.handler(args) or 0)
    except OptionError as error:
        print(f'{name}: {error} (see {name} --help)', file=sys.stderr)
        return 2
    except (CommandError, ConfigError) as error:
        print(f'{name}: {error}', file=sys.stderr)
        return 1
    except OSError as error:
        print(f'{name}: {os_error_text(error)}', file=sys.stderr)
        return 1
    except KeyboardInterrupt as stop:
        signum = getattr(stop, 'signum', signal.SIGINT)
        what = 'interrupted' if signum == signal.SIGINT else 'terminated'
        print(f'{name}: {what}; {getattr(stop, "note", "nothing written")}', file=sys.stderr)
        return 128 + int(signum)
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)


def os_error_text(error: OSError) -> str:
    """Return an :class:`OSError` as one line: what failed on which path."""
    text = error.strerror or str(error)
    if error.filename is not None:
        text = f'{error.filename}: {text}'
    return text


if __name__ == '__main__':
    sys.exit(main())
