"""The ``spot-gripper`` command: the core's tools, usable without ROS.

Every subcommand lives in its own module under :mod:`spot_gripper.commands` and takes
``--json`` to print one JSON object instead of a table. A subcommand whose part is not built
yet says so and exits with status 2. Only the chosen subcommand's module is imported (the
list of subcommands and ``--help`` import none), so a command starts without loading what
the others need (plotting, bags, ROS messages).
"""

import argparse
import importlib
import sys

# name -> (module under spot_gripper.commands, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    'simulate': ('simulate', 'run a controller on the simulated plant (no ROS); print metrics'),
    'analyze': ('analyze', 'metrics and figures from recorded bags'),
    'campaign': ('campaign', "the paper's 12 cases x N trials, and a report"),
    'identify': ('identify', 'fit the Bouc-Wen CSTM parameters from a bag'),
    'tune': ('tune', "robust gains for a law on the simulated plant, beside the paper's"),
    'bag-recover': ('bag_recover', 'rebuild a bag whose recorder was killed before closing it'),
    'l1-check': ('l1_check', 'the L1 stability and sampling conditions for a parameter file'),
    'phasespace-forward': ('phasespace_forward',
                           'ground station: read PhaseSpace OWL, send marker datagrams'),
    'phasespace-emulate': ('phasespace_emulate',
                           'send simulated marker datagrams (for tests and demos)'),
    'phasespace-view': ('phasespace_view', 'print the marker datagrams arriving on a UDP port'),
    'mx28-emulate': ('mx28_emulate', 'run an emulated MX-28 bus on a pseudo-terminal'),
}


def build_parser(chosen: str | None = None) -> argparse.ArgumentParser:
    """Return the argument parser; only subcommand ``chosen`` gets its arguments (imported)."""
    parser = argparse.ArgumentParser(prog='spot-gripper', description=__doc__.splitlines()[0])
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
    """Run the command line; return the exit status."""
    words = sys.argv[1:] if argv is None else list(argv)
    chosen = next((word for word in words if not word.startswith('-')), None)
    args = build_parser(chosen if chosen in COMMANDS else None).parse_args(words)
    return int(args.handler(args) or 0)


if __name__ == '__main__':
    sys.exit(main())
