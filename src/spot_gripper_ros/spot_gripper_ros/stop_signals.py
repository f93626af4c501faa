"""SIGINT and SIGTERM as a request to stop, taken between callbacks: the node processes' way.

Standard library only, so that a node executable takes the signals from its first line on
(:mod:`spot_gripper_ros.entry` installs :data:`PROCESS_STOP` before it imports rclpy and the
node): a launch that stops a few hundred milliseconds after it started (its recording could
not start) signals nodes that are still importing. Why not rclpy's handler or Python's own:
:mod:`spot_gripper_ros.executors`.
"""

import signal
from types import FrameType


class StopSignals:
    """SIGINT and SIGTERM noted as a request to stop, never raised (see the module docstring).

    :meth:`install` makes :meth:`note` the Python handler of both (initialise rclpy without
    its own, ``signal_handler_options=SignalHandlerOptions.NO``); :func:`spin_until_stopped`
    ends at the first, between callbacks. A second one while the nodes shut down is only
    counted; :meth:`ignore` at the very end keeps one that comes while the interpreter exits
    (which puts the default handlers back) from killing the process.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.received = 0

    def install(self) -> 'StopSignals':
        """Make :meth:`note` the handler of SIGINT and SIGTERM; return self."""
        for signum in self.SIGNALS:
            signal.signal(signum, self.note)
        return self

    def note(self, signum: int = signal.SIGINT, frame: FrameType | None = None) -> None:
        """Count one stop request (the signal handler; also callable directly)."""
        self.received += 1

    @classmethod
    def ignore(cls) -> None:
        """Ignore SIGINT and SIGTERM from now on (the process is done)."""
        for signum in cls.SIGNALS:
            signal.signal(signum, signal.SIG_IGN)


#: the process's one instance: installed by the entry points, used by node_main and composed
PROCESS_STOP = StopSignals()
