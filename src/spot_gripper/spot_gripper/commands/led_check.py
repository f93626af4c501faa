"""``spot-gripper led-check``: which PhaseSpace LEDs arrive, on which body, and what is wrong.

Listens to the marker datagrams on the bridge's UDP port for ``--duration`` seconds (before
the bridge is started: the port cannot be shared; or send to both, ``--to`` twice on the
forwarder), then prints each LED of ``config/geometry.yaml`` with its body and visibility,
each rigid body's residual, and names an LED that is missing, one that arrives but is not in
the file, two that are swapped, or one off its body
(:mod:`spot_gripper.commissioning.leds`). Positions go through the bridge's ``axes``
(``config/phasespace_bridge.yaml``, or ``--axes``). Exit 0 when every LED is on its body, 1
when something is wrong or nothing arrives, 2 for a bad option.
"""

import argparse
import json
import time

from spot_gripper.commands.options import CommandError, OptionError, number, probability, whole
from spot_gripper.commissioning.leds import LedTally, analyse, report_lines
from spot_gripper.config import ConfigError, config_path, load_yaml, node_parameters
from spot_gripper.geometry import load_geometry
from spot_gripper.phasespace.sender import DEFAULT_PORT
from spot_gripper.phasespace.sources import SourceError, UdpMarkerSource
from spot_gripper.phasespace.transform import AxisMap, frame_to_metres


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the command's options."""
    parser.add_argument('--port', type=whole(1, 65535), default=DEFAULT_PORT,
                        help=f'UDP port of the marker datagrams ({DEFAULT_PORT})')
    parser.add_argument('--bind', default='127.0.0.1',
                        help='local address (127.0.0.1; 0.0.0.0 for a ground station)')
    parser.add_argument('--allowed-sender', default='', help='accept only this sender')
    parser.add_argument('--duration', type=number(0.5, 60.0), default=3.0,
                        help='how long to listen, s (3)')
    parser.add_argument('--geometry', default=None,
                        help='geometry file (default config/geometry.yaml)')
    parser.add_argument('--axes', default=None,
                        help="server -> table axes (default: the bridge file's axes)")
    parser.add_argument('--tolerance-mm', type=number(0.1, 100.0), default=5.0,
                        help="largest residual of a body's shape, mm (5)")
    parser.add_argument('--min-visibility', type=probability, default=0.9,
                        help='least fraction of frames an LED must be tracked in (0.9)')


def run(args: argparse.Namespace) -> int:
    """Listen, analyse, print; return 0 if every LED is on its body."""
    geometry = load_geometry(args.geometry)
    axes = _axes(args.axes)
    source = UdpMarkerSource(args.port, args.bind, args.allowed_sender)
    try:
        source.open()
    except SourceError as error:
        raise CommandError(str(error)) from None
    tally, malformed = LedTally(), 0
    try:
        deadline = time.monotonic() + args.duration
        while time.monotonic() < deadline:
            batch = source.read(min(0.2, max(0.0, deadline - time.monotonic())))
            malformed += sum(batch.malformed.values())
            for item in batch.frames:
                ids, cond, xyz = frame_to_metres(item.frame, axes)
                tally.add([int(i) for i in ids], list(cond), xyz)
    finally:
        source.close()
    if not tally.frames:
        raise CommandError(f'no marker datagrams on {args.bind}:{args.port} in '
                           f'{args.duration:g} s (is the PhaseSpace stream sent here, and the '
                           'bridge stopped?)')
    report = analyse(tally, geometry, args.tolerance_mm * 1e-3, args.min_visibility)
    if args.json:
        print(json.dumps({
            'frames': report.frames, 'malformed': malformed, 'ok': report.ok,
            'leds': {str(m): {'body': report.body_of[m], 'visibility': v}
                     for m, v in report.visibility.items()},
            'extra': list(report.extra),
            'residual_mm': {name: (None if r != r else 1e3 * r)
                            for name, r in report.residual_m.items()},
            'problems': report.problems}, indent=2))
    else:
        print('\n'.join(report_lines(report)))
    return 0 if report.ok else 1


def _axes(text: str | None) -> AxisMap:
    if text is None:
        path = config_path('phasespace_bridge.yaml')  # a bad file: one line, exit 1
        text = str(node_parameters(load_yaml(path), 'phasespace_bridge', str(path))
                   .get('axes', 'x,y,z'))
    try:
        return AxisMap.parse(text, '--axes')
    except ConfigError as error:
        raise OptionError(str(error)) from None
