"""PhaseSpace motion capture: marker datagrams, sources, clock mapping and a stream emulator.

- :mod:`~spot_gripper.phasespace.datagram`: the marker datagram (encode / decode).
- :mod:`~spot_gripper.phasespace.sources`: UDP and OWL marker sources behind one interface.
- :mod:`~spot_gripper.phasespace.clock`: capture time -> ROS time (offset tracking).
- :mod:`~spot_gripper.phasespace.transform`: millimetres and server axes -> metres, z up.
- :mod:`~spot_gripper.phasespace.bridge`: the bridge's logic (drain, drops, stamps, counters).
- :mod:`~spot_gripper.phasespace.emulator`: a stream emulator for tests, demos and the mock.
- :mod:`~spot_gripper.phasespace.sender`: sending datagrams over UDP.
- :mod:`~spot_gripper.phasespace.view`: a readable table of a frame.
"""

from spot_gripper.phasespace.bridge import BridgeOutput, BridgeStats, FrameSequence, MarkerBridge
from spot_gripper.phasespace.clock import ClockOffsetTracker
from spot_gripper.phasespace.datagram import DatagramError, MarkerFrame, decode, encode
from spot_gripper.phasespace.emulator import (
    FrameEmulator,
    PatternApplier,
    StreamEmulator,
    StreamPatterns,
    synthetic_markers,
)
from spot_gripper.phasespace.sender import DatagramSender, parse_destination
from spot_gripper.phasespace.sources import (
    OwlMarkerSource,
    OwlNotInstalledError,
    SourceBatch,
    SourceError,
    SourceReader,
    UdpMarkerSource,
)
from spot_gripper.phasespace.transform import AxisMap, frame_to_metres
from spot_gripper.phasespace.view import format_frame, format_markers

__all__ = [
    'AxisMap', 'BridgeOutput', 'BridgeStats', 'ClockOffsetTracker', 'DatagramError',
    'DatagramSender', 'FrameEmulator', 'FrameSequence', 'MarkerBridge', 'MarkerFrame',
    'OwlMarkerSource', 'OwlNotInstalledError', 'PatternApplier', 'SourceBatch', 'SourceError',
    'SourceReader', 'StreamEmulator', 'StreamPatterns', 'UdpMarkerSource', 'decode', 'encode',
    'format_frame', 'format_markers', 'frame_to_metres', 'parse_destination',
    'synthetic_markers',
]
