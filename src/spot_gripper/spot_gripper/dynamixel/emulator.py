"""A servo bus emulator on a pseudo-terminal, for tests, demos and the mock hardware.

:class:`Mx28BusEmulator` opens a pseudo-terminal (``os.openpty``, raw mode) and answers on the
master side, from a background thread, as a chain of servos would: MX-28s on Protocol 2.0
(MX(2.0) firmware) or Protocol 1.0 (legacy firmware), or any other model of
:mod:`spot_gripper.dynamixel.models` (``model``, ``models``: an XM430-W350 bus), with real
framing, CRC/checksum, byte stuffing and status packets. The slave path (``start()`` returns
it) is opened by dynamixel-sdk like a serial port, so the driver's real code path runs. The
pseudo-terminal has no baud-rate timing. By default every servo hears every packet, whatever
rate the port was opened at; given ``baud_rate`` the emulator reads the rate the driver set
on the terminal and a servo answers only at the rate of its Baud Rate register (a bus at the
factory 57 600 bps, as a scan must find it).

This module is the transport (the terminal, the link, the bus thread); the servos are
:mod:`.emulated_servo` (control table, motion, faults, Bus Watchdog) with the rules of their
firmware (:mod:`.emulated_firmware`), and :mod:`.emulator_dispatch` answers the instructions.

How fast a servo was driven: :meth:`EmulatedServo.trace_motion` records its position and goal
at every step of the model (the bus thread steps it at least every 10 ms), and
:func:`peak_speed` reads the fastest speed from such a trace.

Faults are injected with :meth:`Mx28BusEmulator.inject_fault` (:data:`FAULT_KINDS`);
:meth:`Mx28BusEmulator.disconnect` makes the port vanish (as an unplugged USB adapter would)
and :meth:`Mx28BusEmulator.reconnect` brings it back at the same ``link`` path. A ``link`` is
made only where nothing exists, and removed only while it is the emulator's own.

This is a device emulator: it uses real time (``clock``, default ``time.monotonic``) and a
thread, isolated here.
"""

from collections.abc import Callable, Iterable, Mapping
import math
import os
from pathlib import Path
import select
import termios
import threading
import time
import tty

from spot_gripper.dynamixel import packets as pk
from spot_gripper.dynamixel.control_table import check_protocol
from spot_gripper.dynamixel.emulated_servo import FAULT_KINDS, EmulatedServo, EmulatorError
from spot_gripper.dynamixel.emulator_dispatch import BusDispatch

__all__ = ['FAULT_KINDS', 'EmulatedServo', 'EmulatorError', 'LinkRefused', 'Mx28BusEmulator',
           'peak_speed']

# termios speed constant -> bps, for the rates a servo bus uses
_TERMIOS_BAUD = {getattr(termios, f'B{rate}'): rate for rate in (
    9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600, 1000000,
    1152000, 2000000, 2500000, 3000000, 3500000, 4000000) if hasattr(termios, f'B{rate}')}


class LinkRefused(EmulatorError, ValueError):  # noqa: N818 - names the refusal, like the OS
    """The ``link`` path names something this emulator did not make: it is left alone.

    Also a :class:`ValueError` (a bad value of ``--link`` / ``devices.serial_link``), so a
    node that starts an emulator fails at start-up with this one line.
    """


class Mx28BusEmulator:
    """A chain of emulated MX-28 servos on a pseudo-terminal.

    Parameters
    ----------
    ids
        Servo ids on the bus.
    protocol
        2.0 (MX(2.0) firmware, model 30) or 1.0 (legacy firmware, model 29).
    model, models
        The servos' model number (default: the MX-28 of ``protocol``; 1020 XM430-W350), and
        ``{id: model number}`` for servos that differ (all of ``protocol``).
    baud_rate
        bps: every servo's Baud Rate register is set to it and the line's rate is checked (a
        servo answers only at its own rate). Default None: the factory register value, and
        every servo hears every packet at whatever rate.
    link
        Optional path of a symlink to the pseudo-terminal (a stable name, as udev gives
        ``/dev/ttyUSB0``); the same path is made again at :meth:`reconnect`. Nothing may
        exist at that path: :meth:`start` raises :class:`LinkRefused` rather than replace
        a file or a link it did not make, and :meth:`stop` removes only its own link.
    clock
        Time source in seconds (default ``time.monotonic``).
    initial_positions
        ``{id: ticks}``; default 2048 (mid-range) for every servo.
    boot_time_s
        How long a servo stays silent after a REBOOT.

    Examples
    --------
    >>> bus = Mx28BusEmulator(ids=[1, 2, 3, 4], protocol=2.0)
    >>> path = bus.start()      # open it with dynamixel_sdk.PortHandler(path)
    >>> bus.servo(1).goal_position
    2048
    >>> bus.stop()

    """

    def __init__(self, ids: Iterable[int] = (1, 2, 3, 4), protocol: float = 2.0, *,
                 link: str | os.PathLike | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 initial_positions: Mapping[int, float] | None = None,
                 supply_voltage: float = 12.0, boot_time_s: float = 0.02,
                 model: int | None = None, models: Mapping[int, int] | None = None,
                 baud_rate: int | None = None) -> None:
        self.protocol = check_protocol(protocol)
        ids = list(ids)
        if not ids or len(set(ids)) != len(ids) or not all(0 <= i <= 252 for i in ids):
            raise EmulatorError(f'servo ids must be distinct and in 0..252, got {ids}')
        self._lock = threading.RLock()
        self._clock = clock
        positions = dict(initial_positions or {})
        own_models = dict(models or {})
        unknown = sorted(set(own_models) - set(ids))
        if unknown:
            raise EmulatorError(f'models name id {unknown[0]}, which is not on the bus {ids}')
        self.checks_baud = baud_rate is not None
        self._servos = {
            servo_id: EmulatedServo(servo_id, self.protocol, self._lock, clock,
                                    positions.get(servo_id, 2048.0), supply_voltage,
                                    boot_time_s=boot_time_s,
                                    model=own_models.get(servo_id, model), baud_rate=baud_rate)
            for servo_id in sorted(ids)}
        self.link = Path(link) if link is not None else None
        self._link_target: str | None = None  # the pty this emulator's link points to
        self._master: int | None = None
        self._slave: int | None = None
        self._slave_path: str | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._reader = pk.PacketReader(self.protocol)
        self._dispatch = BusDispatch(self.protocol, self._servos)
        self.received_packets = 0
        self.thread_error: BaseException | None = None

    @property
    def bad_packets(self) -> int:
        """Instruction packets received with a wrong CRC or checksum."""
        return self._dispatch.bad_packets

    # --- lifetime ----------------------------------------------------------------------

    @property
    def path(self) -> str:
        """The path a driver opens: the link if one was asked for, else the pty slave."""
        if self._slave_path is None:
            raise EmulatorError('the emulator is not running: call start()')
        return str(self.link) if self.link is not None else self._slave_path

    @property
    def running(self) -> bool:
        """Whether the bus thread is serving."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> str:
        """Open the pseudo-terminal and start answering; return the path to open."""
        if self.running:
            return self.path
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._slave_path = slave_path = os.ttyname(slave)
        if self.link is not None:
            try:
                self._make_link(self.link, slave_path)
            except LinkRefused:
                self._close_terminal()
                self._slave_path = None
                raise
        self._reader = pk.PacketReader(self.protocol)
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve, args=(master,), name='mx28-bus',
                                        daemon=True)
        self._thread.start()
        return self.path

    def _make_link(self, link: Path, slave_path: str) -> None:
        """Create ``link`` -> the pty slave; refuse if anything is already at that path.

        ``os.symlink`` fails on an existing path (file, directory, anyone's link, a stale
        one), so nothing is ever replaced, and there is no window between a check and the
        creation.
        """
        try:
            os.symlink(slave_path, link)
        except FileExistsError:
            raise LinkRefused(f'{link} exists ({_describe(link)}) and is not a link '
                              f'this emulator made: left alone; remove it yourself if it is '
                              f'a stale link, or choose another path') from None
        except OSError as error:
            raise LinkRefused(f'cannot make the link {link}: {error.strerror}') from None
        self._link_target = slave_path

    def _remove_link(self) -> None:
        """Remove ``link`` only if it is the one this emulator made, still to its terminal."""
        target, self._link_target = self._link_target, None
        link = self.link
        if target is None or link is None:  # a target is only ever set with a link
            return
        try:
            if os.readlink(link) == target:
                os.unlink(link)
        except OSError:
            pass  # gone or replaced by something that is not a link: not ours to remove

    def _close_terminal(self) -> None:
        for fd in (self._master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = None

    def stop(self) -> None:
        """Stop answering and close the pseudo-terminal (the port vanishes).

        The link is removed only if this emulator made it and it still points to its
        terminal; whatever else is at that path by then is left alone.
        """
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self._close_terminal()
        self._remove_link()

    def disconnect(self) -> None:
        """Make the port vanish as an unplugged USB adapter would; servos keep their state."""
        self.stop()

    def reconnect(self) -> str:
        """Bring the port back (a new pseudo-terminal, the same ``link``); return the path."""
        self._slave_path = None
        return self.start()

    def __enter__(self) -> 'Mx28BusEmulator':
        self.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    # --- access for plants and tests ---------------------------------------------------

    @property
    def ids(self) -> list[int]:
        """The servo ids, ascending."""
        return list(self._servos)

    def servo(self, servo_id: int) -> EmulatedServo:
        """Return the emulated servo ``servo_id``."""
        try:
            return self._servos[servo_id]
        except KeyError:
            raise EmulatorError(f'no servo {servo_id} on this bus (ids {self.ids})') from None

    def inject_fault(self, servo_id: int, kind: str, count: int | None = None) -> None:
        """Inject ``kind`` (one of :data:`FAULT_KINDS`) into a servo.

        ``count`` limits ``no_reply`` / ``corrupt_reply`` to that many replies (default: until
        :meth:`clear_fault`).
        """
        with self._lock:
            self.servo(servo_id).inject(kind, count)

    def clear_fault(self, servo_id: int, kind: str | None = None) -> None:
        """Remove an injected communication/supply fault (latched errors need a reboot)."""
        with self._lock:
            self.servo(servo_id).clear(kind)

    def goal_positions(self) -> dict[int, int]:
        """Return ``{id: goal position ticks}`` (what a simulated plant follows)."""
        with self._lock:
            return {i: s.get('goal_position') for i, s in self._servos.items()}

    # --- the bus thread ----------------------------------------------------------------

    def _serve(self, master: int) -> None:
        try:
            while not self._stop.is_set():
                readable, _, _ = select.select([master], [], [], 0.01)
                data = b''
                if readable:
                    try:
                        data = os.read(master, 4096)
                    except BlockingIOError:
                        data = b''
                    except OSError:
                        return  # the terminal went away
                with self._lock:
                    now = self._clock()
                    for servo in self._servos.values():
                        servo.advance(now)
                    if not data:
                        continue
                    self._reader.feed(data)
                    replies = bytearray()
                    line_baud = self.line_baud() if self.checks_baud else None
                    for packet in self._reader.packets():
                        self.received_packets += 1
                        replies += self._dispatch.handle(packet, now, line_baud)
                if replies:
                    self._send(master, bytes(replies))
        except Exception as error:  # noqa: BLE001 - kept for the tests to report
            self.thread_error = error
            raise

    def line_baud(self) -> int | None:
        """Return the rate (bps) the driver set on the terminal (None: closed or unknown)."""
        if self._slave is None:
            return None
        try:
            speed = termios.tcgetattr(self._slave)[4]
        except termios.error:
            return None
        return _TERMIOS_BAUD.get(speed)

    def _send(self, master: int, data: bytes) -> None:
        view = memoryview(data)
        while view:
            try:
                written = os.write(master, view)
            except BlockingIOError:
                select.select([], [master], [], 0.05)
                continue
            except OSError:
                return
            view = view[written:]


def peak_speed(trace: list[tuple[float, float, int]], since: float = -math.inf) -> float:
    """Return the fastest shaft speed (ticks/s) between consecutive steps of a trace.

    ``trace`` is from :meth:`EmulatedServo.trace_motion`; only steps after ``since`` (clock
    time, s) count. 0 for fewer than two steps.
    """
    steps = [(t, p) for t, p, _ in list(trace) if t >= since]
    return max((abs(p1 - p0) / (t1 - t0) for (t0, p0), (t1, p1)
                in zip(steps, steps[1:], strict=False) if t1 > t0), default=0.0)


def _describe(path: Path) -> str:
    """Say what is at ``path``, for an error message."""
    if path.is_symlink():
        return f'a symlink to {os.readlink(path)}'
    if path.is_dir():
        return 'a directory'
    return 'a file'
