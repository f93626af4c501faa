"""``spot-gripper preflight``: the actuator bank's checklist before torque, without torque.

Calls the running bank's ``~/preflight`` service (``std_srvs/srv/Trigger``; the same as
``ros2 service call /actuator_bank/preflight std_srvs/srv/Trigger``) and prints every check
with its figure: the servos (answer, hardware error, temperature and voltage, joint range),
the audit, the commander and, where the markers are part of the setup, ``joint_states`` and
the agreement of each joint's measured angle with its servo. Nothing is activated, nothing
moves. Exit 0 when every check passed, 1 when one failed or the bank cannot be reached.
"""

import argparse
import importlib
import json

from spot_gripper.commands.options import CommandError, number


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the command's options."""
    parser.add_argument('--timeout', type=number(1.0, 600.0), default=15.0,
                        help='longest wait for the bank, s (15)')


def run(args: argparse.Namespace) -> int:
    """Print the checklist; return 0 if every check passed."""
    try:
        client = importlib.import_module('spot_gripper_ros.commissioning_client')
    except ModuleNotFoundError as error:
        raise CommandError(f'this command talks to the running bank over ROS ({error.name} '
                           'is missing): source tools/env.sh in the built workspace') from None
    passed, text = client.preflight_checklist(args.timeout)
    lines = text.splitlines()
    if args.json:
        print(json.dumps({'passed': passed, 'checks': [
            line for line in lines if line.startswith('[')], 'verdict': lines[-1] if lines
            else ''}, indent=2))
    else:
        print(text)
    return 0 if passed else 1
