"""``spot-gripper phasespace-forward``: on the ground station, read PhaseSpace and send markers.

Opens the PhaseSpace server with PhaseSpace's own Python module ``owl`` (installed by the lab,
never shipped here) and sends every frame's markers as one marker datagram
(``docs/architecture.md``, "Wire format") to each ``--to`` destination, typically the
platform's Pi running ``phasespace_bridge`` with ``source: udp``. Positions go as the server
reports them (millimetres, server axes); the bridge converts.
"""

import argparse
import sys
import time

from spot_gripper.commands.options import OptionError, checked, number, whole
from spot_gripper.commands.summary import print_summary
from spot_gripper.phasespace.sender import DEFAULT_PORT, DatagramSender, parse_destination
from spot_gripper.phasespace.sources import OwlMarkerSource, SourceError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's arguments."""
    parser.add_argument('--server', required=True,
                        help='PhaseSpace server, host or host:offset')
    parser.add_argument('--to', action='append', type=checked(parse_destination, 'destination'),
                        required=True,
                        metavar='HOST:PORT',
                        help=f'where to send (repeatable), e.g. 192.168.1.20:{DEFAULT_PORT}')
    parser.add_argument('--frequency', type=number(above=0.0, high=960.0), default=240.0,
                        help='frame rate, Hz (240; the server allows up to 960)')
    parser.add_argument('--streaming', type=int, choices=(1, 2, 3), default=1,
                        help='OWL streaming: 1 TCP (default), 2 UDP, 3 UDP broadcast')
    parser.add_argument('--slave', action='store_true',
                        help='join a session another client runs')
    parser.add_argument('--options', default='', help='extra OWL initialize options')
    parser.add_argument('--timeout', type=number(above=0.0), default=5.0,
                        help='connection timeout, s')
    parser.add_argument('--frames', type=whole(0), default=None,
                        help='stop after forwarding this many frames')
    parser.add_argument('--duration', type=number(0.0), default=None,
                        help='stop after this long, s')
    parser.add_argument('--report', type=number(0.0), default=0.0,
                        help='print a status line every this many seconds (0: only at the end)')


def run(args: argparse.Namespace) -> int:
    """Forward frames until the count, the duration, a lost connection or Ctrl-C."""
    try:
        source = OwlMarkerSource(args.server, args.frequency, args.streaming, args.slave,
                                 args.options, args.timeout)
    except ValueError as error:
        raise OptionError(str(error)) from None
    try:
        source.open()
    except SourceError as error:
        print(f'spot-gripper phasespace-forward: {error}', file=sys.stderr)
        return 1
    sender = DatagramSender(args.to)
    forwarded = 0
    errors: list[str] = []
    status = 0
    start = last_report = time.monotonic()
    try:
        while args.frames is None or forwarded < args.frames:
            now = time.monotonic()
            if args.duration is not None and now - start >= args.duration:
                break
            if args.report > 0 and now - last_report >= args.report:
                last_report = now
                print(f'forwarded {forwarded} frames ({forwarded / (now - start):.1f}/s)',
                      file=sys.stderr, flush=True)
            batch = source.read(0.1)
            errors.extend(batch.errors)
            for received in batch.frames:
                if args.frames is not None and forwarded >= args.frames:
                    break
                sender.send(received.frame)
                forwarded += 1
    except SourceError as error:
        print(f'spot-gripper phasespace-forward: {error}', file=sys.stderr)
        status = 1
    except KeyboardInterrupt:
        pass
    finally:
        source.close()
        sender.close()
    elapsed = time.monotonic() - start
    summary = {'server': args.server, 'destinations': [f'{h}:{p}' for h, p in args.to],
               'frames_forwarded': forwarded, 'seconds': round(elapsed, 3),
               'send_errors': sender.send_errors, 'server_errors': errors[-5:]}
    print_summary(summary, args.json)
    return status
