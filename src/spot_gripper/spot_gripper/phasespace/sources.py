"""Marker sources: where PhaseSpace frames come from.

Every source has the same small interface (:class:`MarkerSource`): ``open()``, ``read(timeout_s)``
returning a :class:`SourceBatch` of everything that arrived (waiting at most ``timeout_s`` for
the first item, then draining what is queued without waiting), ``close()`` and ``describe()``.

- :class:`UdpMarkerSource`: the project's marker datagram on a UDP port (a ground-station
  forwarder or the emulator sends it).
- :class:`OwlMarkerSource`: PhaseSpace's own Python module ``owl``, imported when the source
  opens; it is vendor software that is never shipped with this project.

:class:`SourceReader` runs a source on a thread of its own and hands each batch to a callback.
These are I/O classes: they use real sockets, real time for arrival stamps (through a ``clock``
callable the caller provides) and blocking waits.
"""

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
import importlib
import ipaddress
import math
import select
import socket
import threading
import time
from types import ModuleType
from typing import Any, Protocol

import numpy as np

from spot_gripper.phasespace.datagram import (
    DEFAULT_MAX_MARKERS,
    DatagramError,
    MarkerFrame,
    decode,
)

#: The most items one ``read`` drains, so a flood cannot hold the reader forever.
MAX_DRAIN = 4096
OWL_INSTALL_HINT = (
    "PhaseSpace's Python module 'owl' is not installed. Install owl.py from the PhaseSpace "
    'SDK (libowl2, the version that matches your server) into a directory on PYTHONPATH, '
    'e.g. `cp <sdk>/python/owl.py ~/.local/lib/python3/site-packages/`; it is vendor software '
    'and is not shipped with spot_gripper. Without it, run `spot-gripper phasespace-forward` '
    'on a machine that has it and use source:=udp here.')


class SourceError(RuntimeError):
    """A source cannot be opened or has lost its connection."""


class OwlNotInstalledError(SourceError):
    """The PhaseSpace ``owl`` module cannot be imported."""


@dataclass
class ReceivedFrame:
    """A frame and the time it arrived (on the caller's clock, seconds)."""

    frame: MarkerFrame
    arrival_s: float


@dataclass
class SourceBatch:
    """What one ``read`` found: frames in arrival order and what was thrown away."""

    frames: list[ReceivedFrame] = field(default_factory=list)
    malformed: Counter = field(default_factory=Counter)
    rejected_senders: int = 0
    errors: list[str] = field(default_factory=list)

    def __bool__(self) -> bool:
        return bool(self.frames or self.malformed or self.rejected_senders or self.errors)


class MarkerSource(Protocol):
    """The interface every marker source implements."""

    def open(self) -> None:
        """Acquire the resource (socket, server connection); raise :class:`SourceError`."""

    def read(self, timeout_s: float) -> SourceBatch:
        """Wait at most ``timeout_s`` for data, then drain what is queued without waiting."""

    def close(self) -> None:
        """Release the resource; safe to call twice."""

    def describe(self) -> str:
        """Return where the markers come from, e.g. ``udp://127.0.0.1:31535``."""


def check_ipv4(text: str, where: str) -> str:
    """Return ``text`` if it is a dotted IPv4 address; raise ``ValueError`` naming ``where``."""
    try:
        return str(ipaddress.IPv4Address(text))
    except ValueError as error:
        raise ValueError(f'{where}: {text!r} is not an IPv4 address ({error})') from None


class UdpMarkerSource:
    """Marker datagrams on a UDP port.

    Parameters
    ----------
    port
        UDP port to listen on (0 picks a free one; see :attr:`address`).
    bind_address
        Local IPv4 address to bind: ``127.0.0.1`` hears only this machine, ``0.0.0.0`` every
        interface (set ``allowed_sender`` then).
    allowed_sender
        If not empty, datagrams from any other IPv4 address are counted and dropped.
    max_markers
        Datagrams announcing more markers than this are counted as malformed.
    clock
        Returns the arrival time in seconds (the node passes its ROS clock).
    receive_buffer_bytes
        Socket receive buffer (``SO_RCVBUF``); 0 keeps the system default.

    """

    def __init__(self, port: int, bind_address: str = '127.0.0.1', allowed_sender: str = '',
                 max_markers: int = DEFAULT_MAX_MARKERS,
                 clock: Callable[[], float] = time.time, receive_buffer_bytes: int = 0) -> None:
        if not 0 <= int(port) <= 65535:
            raise ValueError(f'udp.port must be in 0..65535, got {port!r}')
        if max_markers < 1:
            raise ValueError(f'udp.max_markers must be >= 1, got {max_markers!r}')
        self.port = int(port)
        self.bind_address = check_ipv4(bind_address, 'udp.bind_address')
        self.allowed_sender = (check_ipv4(allowed_sender, 'udp.allowed_sender')
                               if allowed_sender else '')
        self.max_markers = int(max_markers)
        self.clock = clock
        self.receive_buffer_bytes = int(receive_buffer_bytes)
        self._socket: socket.socket | None = None
        self._poller: select.poll | None = None

    def open(self) -> None:
        """Bind the socket (non-blocking)."""
        if self._socket is not None:
            return
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if self.receive_buffer_bytes > 0:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, self.receive_buffer_bytes)
            sock.bind((self.bind_address, self.port))
        except OSError as error:
            sock.close()
            raise SourceError(f'cannot listen on udp://{self.bind_address}:{self.port}: '
                              f'{error.strerror or error}') from error
        sock.setblocking(False)
        self._poller = select.poll()  # not select(): no limit on the descriptor number
        self._poller.register(sock, select.POLLIN)
        self._socket = sock

    @property
    def address(self) -> tuple[str, int]:
        """Return the bound ``(address, port)``; raise :class:`SourceError` if not open."""
        if self._socket is None:
            raise SourceError('the UDP source is not open')
        return self._socket.getsockname()[:2]

    def describe(self) -> str:
        """Return ``udp://address:port``."""
        host, port = self.address if self._socket is not None else (self.bind_address,
                                                                    self.port)
        return f'udp://{host}:{port}'

    def read(self, timeout_s: float) -> SourceBatch:
        """Wait up to ``timeout_s`` for a datagram, then decode every datagram queued."""
        if self._socket is None or self._poller is None:
            raise SourceError('the UDP source is not open')
        batch = SourceBatch()
        try:
            ready = self._poller.poll(max(0, math.ceil(timeout_s * 1000)))
        except OSError as error:
            raise SourceError(f'{self.describe()}: {error}') from error
        if not ready:
            return batch
        for _ in range(MAX_DRAIN):
            try:
                data, sender = self._socket.recvfrom(65536)
            except BlockingIOError:
                break
            except OSError as error:
                # e.g. ECONNREFUSED reported for an earlier send on some stacks: not fatal
                batch.errors.append(f'{self.describe()}: {error.strerror or error}')
                break
            arrival = self.clock()
            if self.allowed_sender and sender[0] != self.allowed_sender:
                batch.rejected_senders += 1
                continue
            try:
                frame = decode(data, self.max_markers)
            except DatagramError as error:
                batch.malformed[error.reason] += 1
                continue
            batch.frames.append(ReceivedFrame(frame, arrival))
        return batch

    def close(self) -> None:
        """Close the socket."""
        if self._socket is not None:
            self._poller = None
            self._socket.close()
            self._socket = None


def load_owl_module(name: str = 'owl') -> ModuleType:
    """Import PhaseSpace's Python module; raise :class:`OwlNotInstalledError` with a hint."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as error:
        if error.name != name:
            raise
        raise OwlNotInstalledError(OWL_INSTALL_HINT) from None


class OwlMarkerSource:
    """PhaseSpace markers read with PhaseSpace's ``owl`` module (the OWL 2 Python API).

    The session is ``Context()`` -> ``open(server, "timeout=...")`` -> ``initialize(options)``
    -> ``streaming(n)``, then ``nextEvent(timeout_us)`` per read, and ``done()`` / ``close()``.
    Frames come from FRAME events' ``markers`` (``id, flags, time, x, y, z, cond``). Without a
    ``timebase`` option the event ``time`` is the server's frame counter, so the frame number is
    that counter and the capture time is ``counter / frequency`` (the frequency the server
    reports after ``initialize``, else the one requested).

    Parameters
    ----------
    server
        The PhaseSpace server, ``host`` or ``host:offset`` as OWL takes it.
    frequency_hz
        Requested frame rate (the server allows up to 960 Hz).
    streaming
        1 TCP, 2 UDP unicast, 3 UDP broadcast.
    slave
        Join a session another client runs (``slave=1``) instead of configuring the server;
        the frequency is then the session's (read back from the server when it reports it).
    options
        Extra ``initialize`` options (e.g. ``profile=all120``), space-separated.
    timeout_s
        Connection timeout.
    clock
        Returns the arrival time in seconds.
    module
        The ``owl`` module; imported when the source opens if not given.

    """

    def __init__(self, server: str, frequency_hz: float = 240.0, streaming: int = 1,
                 slave: bool = False, options: str = '', timeout_s: float = 5.0,
                 clock: Callable[[], float] = time.time, module: ModuleType | None = None,
                 module_name: str = 'owl') -> None:
        if not server:
            raise ValueError('owl.server must name the PhaseSpace server (host or host:offset)')
        if not 0 < frequency_hz <= 960:
            raise ValueError(f'owl.frequency must be in (0, 960] Hz, got {frequency_hz!r}')
        if streaming not in (1, 2, 3):
            raise ValueError(f'owl.streaming must be 1 (TCP), 2 (UDP) or 3 (broadcast), '
                             f'got {streaming!r}')
        if 'timebase' in options:
            raise ValueError('owl.options: do not set "timebase"; the source reads the frame '
                             'counter and converts it with the frequency')
        self.server = server
        self.frequency_hz = float(frequency_hz)
        self.streaming = int(streaming)
        self.slave = bool(slave)
        self.options = options.strip()
        self.timeout_s = float(timeout_s)
        self.clock = clock
        self._module = module
        self._module_name = module_name
        self._context: Any = None
        self._frame_type: Any = None
        self._error_type: Any = None
        self.server_frequency_hz = self.frequency_hz

    def describe(self) -> str:
        """Return ``owl://server``."""
        return f'owl://{self.server}'

    def initialize_options(self) -> str:
        """Return the options string passed to ``initialize``."""
        parts = [f'timeout={int(self.timeout_s * 1e6)}']
        if self.slave:
            parts.append('slave=1')  # the session's owner sets the rate
        else:
            parts.append(f'frequency={self.frequency_hz:g}')
        parts.append('event.markers=1')
        if self.options:
            parts.append(self.options)
        return ' '.join(parts)

    def open(self) -> None:
        """Connect to the server and start streaming."""
        if self._context is not None:
            return
        module = self._module or load_owl_module(self._module_name)
        kinds = getattr(module, 'Type', None)
        self._frame_type = getattr(kinds, 'FRAME', None)
        self._error_type = getattr(kinds, 'ERROR', None)
        context = module.Context()
        try:
            status = context.open(self.server, f'timeout={int(self.timeout_s * 1e6)}')
            if status is None or status <= 0:
                raise SourceError(f'cannot connect to the PhaseSpace server {self.server!r} '
                                  f'(open returned {status!r}{self._last_error(context)}); '
                                  f'check owl.server and that the server is on')
            status = context.initialize(self.initialize_options())
            if status is None or status <= 0:
                raise SourceError(f'the PhaseSpace server {self.server!r} refused initialize '
                                  f'{self.initialize_options()!r} (returned {status!r}'
                                  f'{self._last_error(context)})')
            context.streaming(self.streaming)
        except SourceError:
            self._close_context(context)
            raise
        except (OSError, RuntimeError) as error:
            self._close_context(context)
            raise SourceError(f'PhaseSpace server {self.server!r}: {error}') from error
        reported = self._property(context, 'frequency')
        if isinstance(reported, (int, float)) and reported > 0:
            self.server_frequency_hz = float(reported)
        self._context = context

    @staticmethod
    def _last_error(context: Any) -> str:
        getter = getattr(context, 'lastError', None)
        if callable(getter):
            message = getter()
            if message:
                return f': {message}'
        return ''

    @staticmethod
    def _property(context: Any, name: str) -> Any:
        getter = getattr(context, 'property', None)
        if not callable(getter):
            return None
        try:
            return getter(name)
        except (KeyError, ValueError, TypeError):
            return None

    def _is_frame(self, event: Any) -> bool:
        if self._frame_type is not None:
            return getattr(event, 'type_id', None) == self._frame_type
        return hasattr(event, 'markers')

    def _is_error(self, event: Any) -> bool:
        return self._error_type is not None and getattr(event, 'type_id', None) == \
            self._error_type

    def _frame(self, event: Any) -> MarkerFrame | None:
        markers = getattr(event, 'markers', None)
        if markers is None:
            return None
        counter = int(getattr(event, 'time', 0))
        count = len(markers)
        ids = np.empty(count, dtype=np.uint32)
        cond = np.empty(count, dtype=np.float32)
        xyz = np.empty((count, 3), dtype=np.float32)
        for i, marker in enumerate(markers):
            ids[i] = marker.id
            cond[i] = marker.cond
            xyz[i] = (marker.x, marker.y, marker.z)
        time_us = int(round(counter * 1e6 / self.server_frequency_hz))
        return MarkerFrame(counter, time_us, ids, cond, xyz)

    def read(self, timeout_s: float) -> SourceBatch:
        """Wait up to ``timeout_s`` for an event, then take every event already queued."""
        context = self._context
        if context is None:
            raise SourceError('the OWL source is not open')
        batch = SourceBatch()
        wait_us = max(0, int(timeout_s * 1e6))
        for _ in range(MAX_DRAIN):
            if callable(getattr(context, 'isOpen', None)) and not context.isOpen():
                if batch:
                    break  # hand over what came before; the next read reports the loss
                raise SourceError(f'the connection to the PhaseSpace server {self.server!r} '
                                  f'closed{self._last_error(context)}')
            try:
                event = context.nextEvent(wait_us)
            except (OSError, RuntimeError) as error:
                raise SourceError(f'PhaseSpace server {self.server!r}: {error}') from error
            if not event:
                break
            wait_us = 0
            if self._is_frame(event):
                frame = self._frame(event)
                if frame is not None:
                    batch.frames.append(ReceivedFrame(frame, self.clock()))
            elif self._is_error(event):
                text = getattr(event, 'str', '') or getattr(event, 'name', 'error')
                batch.errors.append(f'PhaseSpace server: {text}')
        return batch

    @staticmethod
    def _close_context(context: Any) -> None:
        for method in ('done', 'close'):
            call = getattr(context, method, None)
            if callable(call):
                try:
                    call()
                except (OSError, RuntimeError):
                    pass

    def close(self) -> None:
        """End the session (``done()``) and close the connection."""
        if self._context is not None:
            context, self._context = self._context, None
            self._close_context(context)


class SourceReader:
    """Runs ``source.read`` on a background thread and hands non-empty batches to a callback.

    On a :class:`SourceError` the reader reports it through ``on_error``, closes the source and
    tries to open it again every ``retry_period_s`` until stopped.
    """

    def __init__(self, source: MarkerSource, on_batch: Callable[[SourceBatch], None],
                 on_error: Callable[[SourceError], None] | None = None,
                 poll_timeout_s: float = 0.1, retry_period_s: float = 2.0,
                 name: str = 'marker-source') -> None:
        self.source = source
        self.on_batch = on_batch
        self.on_error = on_error
        self.poll_timeout_s = poll_timeout_s
        self.retry_period_s = retry_period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> 'SourceReader':
        """Start the thread (the source must already be open); return self."""
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        """Ask the thread to end and wait up to ``timeout_s`` for it."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout_s)

    @property
    def running(self) -> bool:
        """Return whether the thread is alive."""
        return self._thread.is_alive()

    def _run(self) -> None:
        healthy = True
        while not self._stop.is_set():
            try:
                if not healthy:
                    self.source.open()
                    healthy = True
                batch = self.source.read(self.poll_timeout_s)
            except SourceError as error:
                healthy = False
                self.source.close()
                if self.on_error is not None:
                    self.on_error(error)
                self._stop.wait(self.retry_period_s)
                continue
            if batch:
                self.on_batch(batch)

