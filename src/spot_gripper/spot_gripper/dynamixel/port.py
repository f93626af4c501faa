"""A dynamixel-sdk ``PortHandler`` with sane timeouts, no busy-wait and a guarded low latency.

The SDK sizes every reply timeout for a 16 ms USB latency timer (a missing servo costs about
34 ms) and polls the port in a tight loop. :class:`BusPort` keeps the SDK's framing and
protocol logic and changes only the port:

- the timeout uses the configured latency timer (1 ms on the robot, see the udev rule);
- a read that finds no bytes waits on the file descriptor (``select``, at most
  ``poll_slice_s``) instead of spinning, which frees the CPU and the GIL;
- ``set_low_latency_mode`` (FTDI ``ASYNC_LOW_LATENCY``) is tried and its failure tolerated:
  it raises on a pseudo-terminal and on adapters without the flag.

This is serial I/O: it uses real time, isolated here.
"""

import select

from dynamixel_sdk import PortHandler
import serial


class BusPort(PortHandler):
    """``PortHandler`` with a configurable latency timer and a blocking-wait read.

    Parameters
    ----------
    port_name
        Device path (``/dev/ttyUSB0``, a pty slave, a udev symlink).
    latency_timer_ms
        The adapter's latency timer; reply timeouts are ``bytes x byte time + 2 x latency +
        margin_ms``.
    margin_ms
        Extra allowance on every timeout (return delay, scheduling).

    """

    def __init__(self, port_name: str, latency_timer_ms: float = 16.0,
                 margin_ms: float = 2.0, poll_slice_s: float = 0.01) -> None:
        super().__init__(port_name)
        self.latency_timer_ms = float(latency_timer_ms)
        self.margin_ms = float(margin_ms)
        self.poll_slice_s = float(poll_slice_s)
        self.low_latency = False

    def setupPort(self, cflag_baud: int) -> bool:  # noqa: N802 - SDK method name
        """Open the serial port (SDK hook) and ask for low-latency mode where supported."""
        opened = super().setupPort(cflag_baud)
        try:
            self.ser.set_low_latency_mode(True)
            self.low_latency = True
        except (ValueError, OSError, AttributeError, NotImplementedError):
            self.low_latency = False  # a pty or an adapter without ASYNC_LOW_LATENCY
        return opened

    def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 - SDK method name
        """Start a reply timeout for ``packet_length`` bytes (SDK hook), ms."""
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = (self.tx_time_per_byte * packet_length
                               + 2.0 * self.latency_timer_ms + self.margin_ms)

    def readPort(self, length: int) -> bytes:  # noqa: N802 - SDK method name
        """Read up to ``length`` bytes; when none are waiting, wait briefly for some."""
        if self.ser.in_waiting == 0:
            remaining_s = (self.packet_timeout - self.getTimeSinceStart()) / 1000.0
            wait_s = max(0.0, min(self.poll_slice_s, remaining_s))
            if wait_s > 0.0:
                select.select([self.ser.fileno()], [], [], wait_s)
        return self.ser.read(length)

    def close(self) -> None:
        """Close the port if it is open, tolerating a port that has already vanished."""
        if self.ser is not None:
            try:
                self.ser.close()
            except (OSError, serial.SerialException):
                pass
        self.is_open = False
        self.is_using = False
