"""``spot-gripper phasespace-view``: print the marker datagrams arriving on a UDP port.

A readable look at the stream (``ros2 topic echo`` of a PointCloud2 is not): each frame as a
table of id, cond, x, y, z. By default in the server's millimetres; ``--axes`` shows what the
bridge would publish (metres on the ``phasespace`` axes, NaN for untracked markers). The port
cannot be shared with a running bridge: send to both (``--to`` twice on the emulator or
forwarder) or view instead of bridging.
"""

import argparse
import json
import sys
import time

from spot_gripper.commands.options import OptionError, number, whole
from spot_gripper.config import ConfigError
from spot_gripper.phasespace.datagram import DEFAULT_MAX_MARKERS, MAX_MARKERS_PER_DATAGRAM
from spot_gripper.phasespace.sender import DEFAULT_PORT
from spot_gripper.phasespace.sources import SourceBatch, SourceError, UdpMarkerSource
from spot_gripper.phasespace.transform import AxisMap, frame_to_metres
from spot_gripper.phasespace.view import format_frame, format_markers, frame_record


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's arguments."""
    parser.add_argument('--port', type=whole(0, 65535), default=DEFAULT_PORT,
                        help=f'UDP port ({DEFAULT_PORT}; 0: any free port)')
    parser.add_argument('--bind', default='127.0.0.1', help='local address (127.0.0.1)')
    parser.add_argument('--allowed-sender', default='', help='accept only this sender')
    parser.add_argument('--max-markers', type=whole(1, MAX_MARKERS_PER_DATAGRAM),
                        default=DEFAULT_MAX_MARKERS,
                        help=f'largest marker count accepted ({DEFAULT_MAX_MARKERS})')
    parser.add_argument('--frames', type=whole(0), default=0,
                        help='stop after printing this many frames (0: until Ctrl-C)')
    parser.add_argument('--interval', type=number(0.0), default=0.5,
                        help='print at most one frame per this many seconds (0: every frame)')
    parser.add_argument('--timeout', type=number(above=0.0), default=10.0,
                        help='give up (exit 1) when nothing arrives for this long, s')
    parser.add_argument('--axes', default=None,
                        help='show metres on the bridge axes AXES (e.g. "x,-z,y")')


def run(args: argparse.Namespace) -> int:
    """Print frames until the count, a timeout or Ctrl-C."""
    try:
        axes = AxisMap.parse(args.axes, '--axes') if args.axes else None
        source = UdpMarkerSource(args.port, args.bind, args.allowed_sender, args.max_markers)
    except (ValueError, ConfigError) as error:
        raise OptionError(str(error)) from None
    try:
        source.open()
    except SourceError as error:
        print(f'spot-gripper phasespace-view: {error}', file=sys.stderr)
        return 1
    records = []
    totals = SourceBatch()
    received = 0
    printed = 0
    last_print = -float('inf')
    last_data = time.monotonic()
    status = 0
    try:
        while not args.frames or printed < args.frames:
            batch = source.read(0.2)
            now = time.monotonic()
            totals.malformed.update(batch.malformed)
            totals.rejected_senders += batch.rejected_senders
            if not batch.frames:
                if now - last_data > args.timeout:
                    print(f'spot-gripper phasespace-view: nothing on {source.describe()} for '
                          f'{args.timeout:g} s', file=sys.stderr)
                    status = 1
                    break
                continue
            last_data = now
            received += len(batch.frames)
            if now - last_print < args.interval:
                continue
            last_print = now
            frame = batch.frames[-1].frame
            printed += 1
            if args.json:
                records.append(frame_record(frame))
            elif axes is None:
                print(format_frame(frame) + '\n', flush=True)
            else:
                ids, cond, xyz = frame_to_metres(frame, axes)
                title = f'frame {frame.frame}  time {frame.time_s:.6f} s  axes {axes}'
                print(format_markers(ids, cond, xyz, 'm', title) + '\n', flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        source.close()
    counts = {'frames_received': received, 'frames_printed': printed,
              'malformed': dict(totals.malformed), 'rejected_senders': totals.rejected_senders}
    if args.json:
        print(json.dumps({'frames': records, **counts}))
    else:
        print(' '.join(f'{k}={v}' for k, v in counts.items()))
    return status
