"""``spot-gripper l1-check FILE``: the L1 stability and sampling conditions per joint.

For every joint listed in a ``joint_controller`` parameter file, whatever its active type
(the law can be switched to ``l1`` at run time), prints ``||G(s)||_L1``, ``L``, their product
at the worst input gain of ``[input_gain_min, input_gain_max]`` and whether
``||G||_L1 L < 1`` holds (Eqs. 47-51), then the conditions the sampled implementation needs
at the joint's ``l1.control_period`` (:func:`spot_gripper.controllers.l1.sampling_for`): the
forward-Euler filter's ``k input_gain_max T < 2`` and the estimator loop's spectral radius
below 1. Exit status 0 when every condition holds for every joint, 1 when any fails (each
failed one is named), 2 when the file cannot be read or has an unknown key or a bad value
(in any section: the file is checked as the node checks it).
"""

import argparse
import json
import sys

from spot_gripper.config import ConfigError
from spot_gripper.controllers.factory import read_controller_file
from spot_gripper.controllers.l1 import condition_for, sampling_for


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's arguments."""
    parser.add_argument('file', metavar='FILE', help='a joint_controller parameter file '
                        '(e.g. config/controllers/l1.yaml)')


def check_file(path: str) -> dict[str, dict]:
    """Return ``{joint: condition}`` for the joints of a parameter file (see module doc)."""
    # every key checked by the node's schema; no law built, so a failing condition is
    # reported here rather than refused
    parsed = read_controller_file(path, build=False)
    results = {}
    for joint in parsed.joints:
        settings = parsed.settings[joint]
        l1, limits = settings.laws['l1'], settings.limits
        condition = condition_for(l1)
        sampling = [c.as_dict() for c in sampling_for({**l1, **limits})]
        results[joint] = {'type': settings.type, **condition.as_dict(),
                          'l1_satisfied': condition.satisfied,
                          'satisfied': condition.satisfied and all(
                              c['satisfied'] for c in sampling),
                          'sampling': sampling, 'control_period': l1['control_period'],
                          'allow_unstable': l1['allow_unstable'], 'order': l1['order'],
                          'k': l1['k'], 'input_gain_min': l1['input_gain_min'],
                          'input_gain_max': l1['input_gain_max']}
    return results


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit status."""
    try:
        results = check_file(args.file)
    except ConfigError as error:
        print(f'spot-gripper l1-check: {error}', file=sys.stderr)
        return 2
    satisfied = all(r['satisfied'] for r in results.values())
    if args.json:
        print(json.dumps({'file': args.file, 'satisfied': satisfied, 'joints': results}))
    else:
        print(f'{"joint":<16}{"type":<10}{"||G||_L1":>10}{"L":>8}{"product":>10}'
              f'{"worst gamma":>13}  condition')
        allowed = ', allowed by allow_unstable'
        for joint, r in results.items():
            verdict = 'met (< 1)' if r['l1_satisfied'] else 'NOT met (>= 1)'
            if not r['l1_satisfied'] and r['allow_unstable']:
                verdict += allowed
            print(f'{joint:<16}{r["type"]:<10}{r["g_l1_norm"]:>10.4f}{r["L"]:>8.3g}'
                  f'{r["product"]:>10.4f}{r["worst_gamma"]:>13.3g}  {verdict}')
            for c in r['sampling']:
                verdict = f'met (< {c["limit"]:g})'
                if not c['satisfied']:
                    verdict = f'NOT met (>= {c["limit"]:g})'
                    verdict += allowed if r['allow_unstable'] else ''
                print(f'{"":<16}T = {r["control_period"]:g} s, {c["name"]}: {c["meaning"]} '
                      f'= {c["value"]:.4g}  {verdict}')
        for joint, r in results.items():
            failed = [c['name'] for c in r['sampling'] if not c['satisfied']]
            failed = (['L1 condition'] if not r['l1_satisfied'] else []) + failed
            if failed:
                print(f'{joint}: failed: {", ".join(failed)}', file=sys.stderr)
    return 0 if satisfied else 1
