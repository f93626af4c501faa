"""Bus transactions over dynamixel-sdk: the lock, the retry, and SDK results as typed errors.

:class:`ServoBus` owns the port and the SDK's ``PacketHandler``. Every transaction holds one
lock (the SDK's ``PortHandler`` is not thread safe); a single-register read or write is
repeated once after a lost or corrupt reply; a reply the servo refused or that never came
becomes a :class:`ServoError` naming the servo and the register, a port that vanishes a
:class:`PortLost`. Timeouts and CRC errors are counted on the servo's
:class:`~spot_gripper.dynamixel.status.ServoStatus`. What the error byte of a status packet
means differs by protocol: the codec (:mod:`.codec`) says.
"""

from collections.abc import Callable, Collection, Mapping
import inspect
import termios
import threading
from typing import Any, Protocol

import dynamixel_sdk as sdk
import serial

from spot_gripper.dynamixel import control_table as ct
from spot_gripper.dynamixel.port import BusPort
from spot_gripper.dynamixel.status import ServoStatus

PING_ATTEMPTS = 3  # at configure: a servo must miss three pings to count as missing
TRANSACTION_ATTEMPTS = 2  # a single-register read/write is repeated once after a lost reply
_RETRY_RESULTS = (sdk.COMM_RX_TIMEOUT, sdk.COMM_RX_CORRUPT)
PORT_ERRORS = (serial.SerialException, OSError, termios.error)


class BankError(RuntimeError):
    """Base of the actuator bank's errors."""


class BusError(BankError):
    """The port cannot be opened or used."""


class PortLost(BusError):  # noqa: N818 - it names the event, like ConnectionRefused
    """The port went away while in use (adapter unplugged, emulator stopped)."""


class ServoError(BankError):
    """A servo is missing, is not the configured model, refused a setting or is unsafe."""


class StatusMeaning(Protocol):
    """What a protocol's status-packet error byte means (a codec provides it)."""

    @property
    def protocol(self) -> float:
        """The protocol version, 1.0 or 2.0."""

    @property
    def table(self) -> Mapping[str, ct.Register]:
        """The control table, by register name."""

    def refused(self, error: int) -> bool:
        """Return whether the servo refused the instruction."""

    def status_text(self, error: int) -> str:
        """Describe the error byte."""


class ServoBus:
    """The transactions of one bus.

    Parameters
    ----------
    port_name, baud_rate
        Where and how fast.
    codec
        The protocol's register table and error-byte meaning.
    port_factory
        Builds the port from its name.
    report
        ``report(level, message)``: where a lost port is told.

    """

    def __init__(self, port_name: str, baud_rate: int, codec: StatusMeaning,
                 port_factory: Callable[[str], sdk.PortHandler],
                 report: Callable[[str, str], None]) -> None:
        self.port_name = port_name
        self.baud_rate = baud_rate
        self.codec = codec
        self.lock = threading.RLock()
        self.port: sdk.PortHandler | None = None
        self.connected = False
        self.packets = sdk.PacketHandler(codec.protocol)
        self.port_losses = 0
        self.bus_crc_errors = 0  # corrupt replies no servo could be blamed for
        self._port_factory = port_factory
        self._report = report
        self._rx_takes_fast_option = len(inspect.signature(self.packets.rxPacket).parameters) >= 2

    # --- the port ----------------------------------------------------------------------

    def open(self) -> None:
        """Open the port at the configured baud rate; raise :class:`BusError` if impossible."""
        with self.lock:
            if self.port is not None:
                _close_quietly(self.port)
            port = self._port_factory(self.port_name)
            try:
                opened = port.setBaudRate(self.baud_rate)
            except PORT_ERRORS as error:
                raise BusError(f'cannot open {self.port_name}: {error}') from error
            if not opened:
                raise BusError(f'cannot open {self.port_name} at {self.baud_rate} baud (rate '
                               f'not supported by the port driver)')
            self.port = port
            self.connected = True

    def drop(self) -> None:
        """Close the port, tolerating one that has vanished; :meth:`open` opens it again."""
        if self.port is not None:
            _close_quietly(self.port)
        self.connected = False

    def close(self) -> None:
        """Close the port and forget it."""
        self.drop()
        self.port = None

    def io(self, call: Callable, *args: Any) -> Any:
        """Run one SDK call on the port under the lock; a vanished port raises PortLost."""
        with self.lock:
            if self.port is None or not self.connected:
                raise PortLost(f'port {self.port_name} is not open')
            try:
                return call(self.port, *args)
            except PORT_ERRORS as error:
                self.port_losses += 1
                self._report('error', f'port {self.port_name} lost ({error}); will reconnect')
                self.drop()
                raise PortLost(f'port {self.port_name} went away: {error}') from error

    # --- single-servo transactions -----------------------------------------------------

    def model_number(self, servo: ServoStatus) -> int:
        """Ping a servo (up to :data:`PING_ATTEMPTS` times); raise ServoError if it is silent."""
        for _ in range(PING_ATTEMPTS):
            model, result, error = self.io(self.packets.ping, servo.servo_id)
            self._count(servo, result)
            if result == sdk.COMM_SUCCESS:
                return model
        raise ServoError(f'{servo.label} does not answer on {self.port_name} at '
                         f'{self.baud_rate} baud, Protocol {self.codec.protocol}: '
                         f'{self._failure(result, error)}')

    def answers(self, servo: ServoStatus) -> bool:
        """Ping once, uncounted (a servo that is booting is expected to be silent)."""
        _, result, _ = self.io(self.packets.ping, servo.servo_id)
        return result == sdk.COMM_SUCCESS

    def read(self, servo: ServoStatus, name: str) -> int:
        """Read one register (sign-extended); raise ServoError on failure."""
        register = self.codec.table[name]
        data = self._read_bytes(servo, register.address, register.size, name)
        value = int.from_bytes(data, 'little')
        return ct.to_signed(value, register.size) if register.signed else value

    def write(self, servo: ServoStatus, name: str, value: int, check: bool = True) -> bool:
        """Write one register and wait for the status; raise ServoError if refused.

        With ``check`` False a failure returns False instead (best-effort writes).
        """
        register = self.codec.table[name]
        raw = ct.to_unsigned(int(value), register.size) if register.signed else int(value)
        method = {1: self.packets.write1ByteTxRx, 2: self.packets.write2ByteTxRx,
                  4: self.packets.write4ByteTxRx}[register.size]
        result, error = self._retried(servo, method, register.address, raw)
        failure = self._failure(result, error)
        if failure and check:
            raise ServoError(f'{servo.label}: writing {name} = {value} failed: {failure}')
        return not failure

    def read_registers(self, servo: ServoStatus, names: Collection[str]) -> dict[str, int]:
        """Read several registers in one READ of the span they cover; return ``{name: value}``.

        Values are sign-extended where the register is signed. Raises ServoError on failure.
        """
        registers = [self.codec.table[name] for name in names]
        start = min(r.address for r in registers)
        block = self.read_block(servo, start, max(r.address + r.size for r in registers) - start)
        values = {}
        for register in registers:
            raw = int.from_bytes(block[register.address - start:
                                       register.address - start + register.size], 'little')
            values[register.name] = ct.to_signed(raw, register.size) if register.signed else raw
        return values

    def read_block(self, servo: ServoStatus, address: int, length: int) -> bytes:
        """Read ``length`` bytes from ``address``; raise ServoError on failure."""
        return self._read_bytes(servo, address, length, f'{length} bytes at {address}')

    def read_once(self, servo: ServoStatus, address: int,
                  length: int) -> tuple[bytes, int] | None:
        """Read a block once (a state read: the next cycle reads again); None if no data."""
        data, result, error = self.io(self.packets.readTxRx, servo.servo_id, address, length)
        self._count(servo, result)
        if result != sdk.COMM_SUCCESS:
            return None
        if len(data) < length:  # an error status without data (a refused read)
            servo.status_errors += 1
            return None
        return bytes(data), error

    def reboot(self, servo: ServoStatus) -> None:
        """Send REBOOT (Protocol 2.0); the servo is silent while it boots."""
        result, _ = self.io(self.packets.reboot, servo.servo_id)
        self._count(servo, result)

    # --- group transactions ------------------------------------------------------------

    def broadcast_write(self, name: str, value: int) -> None:
        """Write one register of every servo at once, without a status packet."""
        register = self.codec.table[name]
        method = {1: self.packets.write1ByteTxOnly, 2: self.packets.write2ByteTxOnly,
                  4: self.packets.write4ByteTxOnly}[register.size]
        self.io(method, ct.BROADCAST_ID, register.address, value)

    def sync_write(self, name: str, values: Mapping[int, int]) -> None:
        """Write one register of several servos, ``{id: value}``, in one packet."""
        register = self.codec.table[name]
        with self.lock:
            group = sdk.GroupSyncWrite(self.port, self.packets, register.address, register.size)
            for servo_id, value in values.items():
                raw = ct.to_unsigned(value, register.size)
                group.addParam(servo_id, list(raw.to_bytes(register.size, 'little')))
            result = self.io(lambda _port: group.txPacket())
        if result != sdk.COMM_SUCCESS:
            raise BusError(f'sync write of {name} failed: {self.packets.getTxRxResult(result)}')

    def sync_read(self, servos: Collection[ServoStatus], address: int,
                  length: int) -> dict[int, tuple[bytes, int]]:
        """Read the same block of several servos (2.0 SYNC_READ); return ``{id: (data, error)}``.

        The servos' status packets are collected one by one (the SDK's group read would drop
        the error byte); a corrupt one is counted on its servo, a timeout on every servo
        still silent.
        """
        wanted = {servo.servo_id: servo for servo in servos}
        replies: dict[int, tuple[bytes, int]] = {}
        with self.lock:
            group = sdk.GroupSyncRead(self.port, self.packets, address, length)
            for servo_id in wanted:
                group.addParam(servo_id)
            result = self.io(lambda _port: group.txPacket())
            if result != sdk.COMM_SUCCESS:
                raise BusError(f'sync read failed to send: {self.packets.getTxRxResult(result)}')
            pending = dict(wanted)
            while pending:
                packet, result = self.io(self._rx)
                servo = pending.get(packet[4]) if len(packet) > 4 else None
                if result == sdk.COMM_SUCCESS:
                    if servo is None:
                        continue
                    del pending[servo.servo_id]
                    if len(packet) >= 9 + length + 2:
                        replies[servo.servo_id] = bytes(packet[9:9 + length]), packet[8]
                    else:  # an error status without data (e.g. a refused read)
                        servo.status_errors += 1
                elif result == sdk.COMM_RX_CORRUPT:
                    if servo is None:
                        self.bus_crc_errors += 1
                    else:
                        servo.crc_errors += 1
                        del pending[servo.servo_id]
                else:
                    break  # timeout: whoever is still pending did not answer
        for servo in pending.values():
            servo.timeouts += 1
        return replies

    # --- helpers -----------------------------------------------------------------------

    def _rx(self, port: sdk.PortHandler) -> tuple[list[int], int]:
        if self._rx_takes_fast_option:
            return self.packets.rxPacket(port, False)
        return self.packets.rxPacket(port)

    def _retried(self, servo: ServoStatus, method: Callable, *args: Any) -> tuple:
        """Run a unicast transaction, once more after a lost or corrupt reply."""
        for _ in range(TRANSACTION_ATTEMPTS):
            reply = self.io(method, servo.servo_id, *args)
            self._count(servo, reply[-2])
            if reply[-2] not in _RETRY_RESULTS:
                break
        return reply

    def _read_bytes(self, servo: ServoStatus, address: int, length: int, what: str) -> bytes:
        """Read and check ``length`` bytes (retried once); raise ServoError naming ``what``.

        The length is checked here: the SDK's sized reads index data that a status packet
        without data (a refused read) does not have.
        """
        data, result, error = self._retried(servo, self.packets.readTxRx, address, length)
        failure = self._failure(result, error)
        if not failure and len(data) < length:
            failure = 'a status packet without the data'
        if failure:
            raise ServoError(f'{servo.label}: reading {what} failed: {failure}')
        return bytes(data[:length])

    def _count(self, servo: ServoStatus, result: int) -> None:
        if result == sdk.COMM_RX_TIMEOUT:
            servo.timeouts += 1
        elif result == sdk.COMM_RX_CORRUPT:
            servo.crc_errors += 1

    def _failure(self, result: int, error: int) -> str:
        """Describe a failed transaction ('' when it succeeded and was not refused)."""
        if result != sdk.COMM_SUCCESS:
            return self.packets.getTxRxResult(result)
        if self.codec.refused(error):
            return self.codec.status_text(error)
        return ''


def wire_safe_goal(ticks: int, size: int) -> int:
    """Return ``ticks``, moved by one tick if its bytes would contain ``FF FF FD``.

    dynamixel-sdk 4.1.0 does not byte-stuff outgoing packets (its ``addStuffing`` result is
    discarded), so a parameter holding the header pattern would be sent unescaped and
    misread by the servos. Among goal positions only -131073 (extended position mode) has
    the pattern; one tick (0.088 deg) away is harmless.
    """
    while b'\xff\xff\xfd' in ct.to_unsigned(ticks, size).to_bytes(size, 'little'):
        ticks += 1
    return ticks


def _close_quietly(port: sdk.PortHandler) -> None:
    if isinstance(port, BusPort):
        port.close()
        return
    try:
        port.closePort()
    except (AttributeError, *PORT_ERRORS):
        pass
    port.is_using = False
