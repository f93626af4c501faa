"""A dynamixel-sdk ``PortHandler`` with sane timeouts, no busy-wait and a guarded low latency.

The SDK sizes every reply timeout for a 16 ms USB latency timer (a missing servo costs about
34 ms) and polls the port in a tight loop. :class:`BusPort` keeps the SDK's framing and
protocol logic and changes only the port:

- the timeout uses the configured latency timer (1 ms on the robot, see the udev rule);
- a read that finds no bytes waits on the file descriptor (``select``, at most
  ``poll_slice_s``) instead of spinning, which frees the CPU and the GIL;
- ``set_low_latency_mode`` (FTDI ``ASYNC_LOW_LATENCY``) is tried and its failure tolerated:
  it raises on a pseudo-terminal and on adapters without the flag;
- the port is opened with an exclusive lock (``flock``, pyserial's ``exclusive``), so a
  second program on the same bus (a scan while the bank runs, two banks) is refused instead
  of interleaving its packets with the first one's.

:func:`port_problem` says, in one line, why a path is no serial port to open (absent, a
directory, a regular file, busy), for the tools that must say so before they try.

This is serial I/O: it uses real time, isolated here.
"""

import errno
import fcntl
import os
import select
import stat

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

    is_open: bool  # the SDK's PortHandler sets it

    def __init__(self, port_name: str, latency_timer_ms: float = 16.0,
                 margin_ms: float = 2.0, poll_slice_s: float = 0.01) -> None:
        super().__init__(port_name)
        self.latency_timer_ms = float(latency_timer_ms)
        self.margin_ms = float(margin_ms)
        self.poll_slice_s = float(poll_slice_s)
        self.low_latency = False

    def setupPort(self, cflag_baud: int) -> bool:  # noqa: N802 - SDK method name
        """Open the serial port, locked (SDK hook), and ask for low latency where supported.

        As the SDK's own, but with pyserial's exclusive lock; a port another program holds
        raises ``serial.SerialException`` saying it could not be locked.
        """
        if self.is_open:
            self.closePort()
        self.ser = serial.Serial(port=self.port_name, baudrate=self.baudrate,
                                 bytesize=serial.EIGHTBITS, timeout=0, exclusive=True)
        self.is_open = True
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        try:
            self.ser.set_low_latency_mode(True)
            self.low_latency = True
        except (ValueError, OSError, AttributeError, NotImplementedError):
            self.low_latency = False  # a pty or an adapter without ASYNC_LOW_LATENCY
        return True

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


def port_problem(path: str) -> str | None:
    """Return why ``path`` cannot be opened as a servo bus, in a few words (None: it can).

    Absent, a directory, a regular file, something else that is not a terminal, not
    permitted, or busy (another program holds its lock: the bank, a scan, an emulator's
    client).
    """
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return 'no such device (is the adapter plugged in?)'
    except OSError as error:
        return error.strerror or str(error)
    if stat.S_ISDIR(mode):
        return 'a directory, not a serial device'
    if stat.S_ISREG(mode):
        return 'a regular file, not a serial device'
    if not stat.S_ISCHR(mode):
        return 'not a serial device'
    try:
        fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    except OSError as error:
        return error.strerror or str(error)
    try:
        if not os.isatty(fd):
            return 'not a serial device (not a terminal)'
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as error:
        if error.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
            return 'busy: another program has it open (the actuator bank? stop it first)'
        return error.strerror or str(error)
    finally:
        os.close(fd)
    return None
