"""``spot-gripper phasespace-emulate``: send simulated marker datagrams at a chosen rate.

The default marker set is the gripper's LEDs (``config/geometry.yaml``) in a fixed arm pose
(:func:`spot_gripper.kinematics.marker_frame`), optionally with the gripper joints swinging;
``--markers synthetic`` sends a ring of markers instead. Noise, occlusions and dropped frames
are added as asked; ``--server-axes`` sends on the axes a differently aligned server would use
(give the bridge the same string as its ``axes`` parameter). ``--swap A B`` and ``--missing ID``
wire the arm's LEDs wrong (two exchanged, one never sent), for ``spot-gripper led-check``.
"""

import argparse
import math
import sys

import numpy as np

from spot_gripper.commands.options import (
    SEED,
    OptionError,
    checked,
    number,
    probability,
    whole,
)
from spot_gripper.commands.summary import print_summary
from spot_gripper.config import ConfigError
from spot_gripper.joints import ARM_JOINTS, GRIPPER_JOINTS
from spot_gripper.phasespace.emulator import (
    MarkerFunction,
    StreamEmulator,
    StreamPatterns,
    synthetic_markers,
)
from spot_gripper.phasespace.sender import DEFAULT_PORT, parse_destination
from spot_gripper.phasespace.transform import AxisMap

MAX_RATE_HZ = 10_000.0
#: Bounds that keep every frame's number and capture time within the datagram's fields.
MAX_CLOCK_OFFSET_S = 1e9
MAX_FIRST_FRAME = 2 ** 62


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's arguments."""
    parser.add_argument('--to', action='append', type=checked(parse_destination, 'destination'),
                        metavar='HOST:PORT',
                        help=f'destination, repeatable (default 127.0.0.1:{DEFAULT_PORT})')
    parser.add_argument('--rate', type=number(above=0.0, high=MAX_RATE_HZ), default=240.0,
                        help=f'frame rate, Hz (240; at most {MAX_RATE_HZ:g})')
    parser.add_argument('--duration', type=number(0.0), default=None,
                        help='seconds to send (default: until Ctrl-C)')
    parser.add_argument('--frames', type=whole(0), default=None,
                        help='number of frames to send')
    parser.add_argument('--markers', choices=('arm', 'synthetic'), default='arm',
                        help='gripper LEDs in an arm pose (default) or a ring of markers')
    parser.add_argument('--base', type=number(), nargs=3, default=(1.2, 1.0, 0.0),
                        metavar=('X_M', 'Y_M', 'YAW_DEG'),
                        help='base pose for --markers arm (default 1.2 1.0 0)')
    parser.add_argument('--arm-deg', type=number(), nargs=3, default=(0.0, 0.0, 0.0),
                        metavar=('SHOULDER', 'ELBOW', 'WRIST'), help='arm joint angles, deg')
    parser.add_argument('--gripper-deg', type=number(), default=10.0,
                        help='every gripper joint angle, deg (10)')
    parser.add_argument('--swing-deg', type=number(), default=0.0,
                        help='amplitude of a sine on the gripper joints, deg (0: fixed pose)')
    parser.add_argument('--swing-hz', type=number(0.0), default=0.2,
                        help='frequency of the swing')
    parser.add_argument('--height-m', type=number(), default=0.1, help='LED height above table')
    parser.add_argument('--noise-mm', type=number(0.0), default=0.0,
                        help='position noise, 1 sigma')
    parser.add_argument('--occlusion', type=probability, default=0.0,
                        help='per frame and marker, the chance an occlusion starts')
    parser.add_argument('--occlusion-frames', type=whole(1), default=10,
                        help='frames an occlusion lasts (10)')
    parser.add_argument('--drop', type=probability, default=0.0,
                        help='per frame, the chance a burst of dropped frames starts')
    parser.add_argument('--drop-burst', type=whole(1), default=1,
                        help='frames per drop burst (1)')
    parser.add_argument('--drop-every', type=whole(0), default=0,
                        help='also drop every K-th frame (0: never)')
    parser.add_argument('--seed', type=SEED, default=0, help='random seed (0)')
    parser.add_argument('--clock-offset', type=number(-MAX_CLOCK_OFFSET_S, MAX_CLOCK_OFFSET_S),
                        default=0.0,
                        help='the emulated server clock runs this many seconds ahead')
    parser.add_argument('--first-frame', type=whole(0, MAX_FIRST_FRAME), default=0,
                        help='first frame number')
    parser.add_argument('--swap', type=whole(0), nargs=2, action='append', default=[],
                        metavar=('A', 'B'),
                        help='send LED A at B\'s position and B at A\'s (repeat; arm markers)')
    parser.add_argument('--missing', type=whole(0), action='append', default=[],
                        metavar='ID', help='never send LED ID (repeat; arm markers)')
    parser.add_argument('--server-axes', default='x,y,z',
                        help='send on the axes a server needing bridge axes AXES would use')


def arm_markers(base: tuple[float, float, float], arm_deg: tuple[float, float, float],
                gripper_deg: float, swing_deg: float, swing_hz: float,
                height_m: float) -> MarkerFunction:
    """Return a marker function: the gripper's LEDs in mm, gripper joints optionally swinging."""
    from spot_gripper.kinematics import marker_frame

    base_pose = (base[0], base[1], math.radians(base[2]))
    arm = dict(zip(ARM_JOINTS, (math.radians(a) for a in arm_deg), strict=True))

    def markers(frame_number: int, time_s: float):
        grip = math.radians(gripper_deg + swing_deg * math.sin(2 * math.pi * swing_hz * time_s))
        angles = dict(arm, **{name: grip for name in GRIPPER_JOINTS})
        ids, cond, xyz_m = marker_frame(angles, base_pose, z_m=height_m)
        return ids, cond, np.asarray(xyz_m) * 1e3

    return markers


def wired_wrong(markers: MarkerFunction, swaps: list[list[int]],
                missing: list[int]) -> MarkerFunction:
    """Return ``markers`` with LED ids exchanged in pairs and some LEDs never sent.

    What a gripper wired wrong looks like to the server: two LEDs plugged into each other's
    place, one unplugged. Raises ``ValueError`` naming an id the marker set does not have.
    """
    ids, _, _ = markers(0, 0.0)
    known = {int(i) for i in ids}
    for marker in [m for pair in swaps for m in pair] + list(missing):
        if marker not in known:
            raise ValueError(f'LED {marker} is not in the marker set {sorted(known)}')
    exchange: dict[int, int] = {}
    for a, b in swaps:
        exchange[a], exchange[b] = b, a

    def wrong(frame_number: int, time_s: float):
        ids, cond, xyz = markers(frame_number, time_s)
        relabelled = np.array([exchange.get(int(i), int(i)) for i in ids])
        kept = np.array([int(i) not in missing for i in relabelled], dtype=bool)
        return relabelled[kept], np.asarray(cond)[kept], np.asarray(xyz)[kept]
    return wrong


def _on_server_axes(markers: MarkerFunction, axes: AxisMap) -> MarkerFunction:
    def on_server(frame_number: int, time_s: float):
        ids, cond, xyz = markers(frame_number, time_s)
        return ids, cond, axes.invert(np.asarray(xyz, dtype=float))
    return on_server


def run(args: argparse.Namespace) -> int:
    """Send the stream; print what was sent."""
    try:
        axes = AxisMap.parse(args.server_axes, '--server-axes')
    except ConfigError as error:
        raise OptionError(str(error)) from None
    try:
        patterns = StreamPatterns(args.noise_mm, args.occlusion, args.occlusion_frames,
                                  args.drop, args.drop_burst, args.drop_every, args.seed)
        if (args.swap or args.missing) and args.markers != 'arm':
            raise OptionError('--swap and --missing apply to the arm markers (--markers arm)')
        if args.markers == 'arm':
            markers = arm_markers(tuple(args.base), tuple(args.arm_deg), args.gripper_deg,
                                  args.swing_deg, args.swing_hz, args.height_m)
            markers(0, 0.0)  # fail now, not in the loop, if the geometry cannot load
            if args.swap or args.missing:
                markers = wired_wrong(markers, args.swap, args.missing)
        else:
            markers = synthetic_markers(center_mm=(1200.0, 1000.0, 1e3 * args.height_m))
        destinations = args.to or [('127.0.0.1', DEFAULT_PORT)]
        emulator = StreamEmulator(destinations, _on_server_axes(markers, axes), args.rate,
                                  patterns, args.clock_offset, args.first_frame)
    except ConfigError as error:   # the geometry file
        print(f'spot-gripper phasespace-emulate: {error}', file=sys.stderr)
        return 1
    except ValueError as error:
        raise OptionError(str(error)) from None
    interrupted = False
    with emulator:
        try:
            emulator.run(frames=args.frames, duration_s=args.duration)
        except KeyboardInterrupt:
            interrupted = True
    stats = emulator.stats
    summary = {
        'destinations': [f'{h}:{p}' for h, p in emulator.sender.destinations],
        'rate_hz': args.rate, 'frames': stats.frames, 'sent': stats.sent,
        'dropped': stats.dropped, 'occluded_markers': stats.occluded_markers,
        'send_errors': emulator.sender.send_errors, 'interrupted': interrupted,
    }
    print_summary(summary, args.json)
    return 0
