"""Instruction handling of an emulated MX-28 bus, Protocol 2.0 and 1.0, with one reply path.

:class:`BusDispatch` takes a parsed instruction packet and returns the status packets the
addressed servos send back. The two protocols differ only in what :class:`Wire` describes
(address and length widths, which group instructions exist, how a ping, an ACTION and a
bulk read look); everything else, including the reply rules (booting servos are silent,
Status Return Level, injected ``no_reply`` / ``corrupt_reply``), is written once.

Where the emulator checks the line's baud rate, a packet reaches only the servos listening
at that rate (:meth:`~.emulated_memory.ControlTableMemory.hears`); a servo whose Baud Rate
was just written moves to the new rate after its reply.
"""

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

from spot_gripper.dynamixel import packets as pk
from spot_gripper.dynamixel.control_table import BROADCAST_ID, PROTOCOL_1, PROTOCOL_2
from spot_gripper.dynamixel.emulated_firmware import Reject
from spot_gripper.dynamixel.emulated_servo import EmulatedServo


def _bulk_reads2(params: bytes) -> Iterator[tuple[int, int, int]]:
    for offset in range(0, len(params) - 4, 5):
        yield (params[offset], _word(params, offset + 1, 2), _word(params, offset + 3, 2))


def _bulk_reads1(params: bytes) -> Iterator[tuple[int, int, int]]:
    for offset in range(1, len(params) - 2, 3):  # params[0] is 0x00; then (length, id, address)
        count, servo_id, address = params[offset:offset + 3]
        yield servo_id, address, count


def _ping_body2(servo: EmulatedServo) -> bytes:
    model = servo.get('model_number')
    return bytes([model & 0xFF, model >> 8, servo.get('firmware_version')])


@dataclass(frozen=True)
class Wire:
    """What an instruction packet's parameters look like in one protocol.

    Attributes
    ----------
    width
        Bytes of an address and of a length in the parameters (2 in 2.0, 1 in 1.0).
    status
        Builds a status packet ``(id, error byte, parameters)``.
    groups
        The group instructions the protocol has (others go to the addressed servos).
    bulk_reads
        Splits BULK_READ parameters into ``(id, address, length)``.
    ping_body
        The parameters of a ping's status packet.
    answers_broadcast_ping, answers_action, reboots, reset_option
        Whether a broadcast PING is answered, an ACTION is answered (unicast), REBOOT exists,
        and FACTORY_RESET takes an option byte.
    registered
        The register that flags a pending REG_WRITE.

    """

    width: int
    status: Callable[[int, int, bytes], bytes]
    groups: frozenset[int]
    bulk_reads: Callable[[bytes], Iterator[tuple[int, int, int]]]
    ping_body: Callable[[EmulatedServo], bytes]
    answers_broadcast_ping: bool
    answers_action: bool
    reboots: bool
    reset_option: bool
    registered: str


WIRES = {
    PROTOCOL_2: Wire(2, pk.status2, frozenset({pk.SYNC_READ, pk.SYNC_WRITE, pk.BULK_READ,
                                               pk.BULK_WRITE}),
                     _bulk_reads2, _ping_body2, answers_broadcast_ping=True,
                     answers_action=True, reboots=True, reset_option=True,
                     registered='registered_instruction'),
    PROTOCOL_1: Wire(1, pk.packet1, frozenset({pk.SYNC_WRITE, pk.BULK_READ}),
                     _bulk_reads1, lambda _servo: b'', answers_broadcast_ping=False,
                     answers_action=False, reboots=False, reset_option=False,
                     registered='registered'),
}


def _word(data: bytes, offset: int, width: int) -> int:
    return int.from_bytes(data[offset:offset + width], 'little')


class BusDispatch:
    """Answer instruction packets as the servos of one bus would (call with the lock held)."""

    def __init__(self, protocol: float, servos: Mapping[int, EmulatedServo]) -> None:
        self.wire = WIRES[protocol]
        self.servos = servos
        self.bad_packets = 0
        self._registered: dict[int, tuple[int, bytes]] = {}

    def handle(self, packet: pk.Packet, now: float, line_baud: int | None = None) -> bytes:
        """Return the status packets that answer ``packet`` (maybe none).

        ``line_baud``: the rate the line runs at (None: every servo hears every packet).
        """
        hearing = {i: s for i, s in self.servos.items() if s.hears(line_baud)}
        try:
            return self._handle(packet, now, hearing)
        finally:
            for servo in hearing.values():
                servo.apply_baud_rate()

    def _handle(self, packet: pk.Packet, now: float,
                servos: Mapping[int, EmulatedServo]) -> bytes:
        unicast = packet.servo_id != BROADCAST_ID
        targets = [servos[packet.servo_id]] if packet.servo_id in servos else []
        if not unicast:
            targets = list(servos.values())
        if not packet.valid:
            self.bad_packets += 1
            if unicast and targets:
                return self._reply(targets[0], now, kind='crc')
            return b''
        if packet.instruction in self.wire.groups:
            return self._group(packet.instruction, packet.params, now, servos)
        out = bytearray()
        for servo in targets:
            if not servo.booting(now):
                servo.note_instruction(now)
                out += self._instruction(servo, packet.instruction, packet.params, unicast, now)
        return bytes(out)

    def _instruction(self, servo: EmulatedServo, inst: int, params: bytes, unicast: bool,
                     now: float) -> bytes:
        wire, width = self.wire, self.wire.width
        if inst == pk.PING:
            if unicast or wire.answers_broadcast_ping:
                return self._reply(servo, now, wire.ping_body(servo), is_ping=True)
            return b''
        if inst == pk.READ:
            if not unicast:
                return b''
            if len(params) != 2 * width:
                return self._reply(servo, now, kind='length', is_read=True)
            return self._read(servo, _word(params, 0, width), _word(params, width, width), now)
        kind = None
        if inst in (pk.WRITE, pk.REG_WRITE):
            if len(params) < width + 1:
                kind = 'length'
            elif inst == pk.REG_WRITE:
                self._registered[servo.get('id')] = (_word(params, 0, width),
                                                     bytes(params[width:]))
                servo.put(wire.registered, 1)
            else:
                kind = self._write(servo, _word(params, 0, width), params[width:])
        elif inst == pk.ACTION:
            pending = self._registered.pop(servo.get('id'), None)
            if pending is not None:
                servo.put(wire.registered, 0)
                self._write(servo, *pending)
            if not wire.answers_action:
                return b''
        elif inst == pk.REBOOT and wire.reboots:
            reply = self._reply(servo, now) if unicast else b''
            servo.reboot(now)
            return reply
        elif inst == pk.FACTORY_RESET:
            reply = self._reply(servo, now) if unicast else b''
            servo.factory_reset(params[0] if wire.reset_option and params else 0xFF)
            return reply
        else:
            kind = 'instruction'
        return self._reply(servo, now, kind=kind) if unicast else b''

    def _group(self, inst: int, params: bytes, now: float,
               servos: Mapping[int, EmulatedServo]) -> bytes:
        """SYNC_READ / SYNC_WRITE (one address for all), BULK_READ / BULK_WRITE (each its own)."""
        width = self.wire.width
        out = bytearray()
        if inst in (pk.SYNC_READ, pk.SYNC_WRITE):
            if len(params) < 2 * width + (inst == pk.SYNC_READ):
                return b''
            address, count = _word(params, 0, width), _word(params, width, width)
            body = params[2 * width:]
            if inst == pk.SYNC_READ:
                for servo in self._listening(servos, body, now):
                    out += self._read(servo, address, count, now)
                return bytes(out)
            step = 1 + count
            for offset in range(0, len(body) - step + 1, step):
                for servo in self._listening(servos, body[offset:offset + 1], now):
                    self._write(servo, address, body[offset + 1:offset + step])
        elif inst == pk.BULK_READ:
            for servo_id, address, count in self.wire.bulk_reads(params):
                for servo in self._listening(servos, (servo_id,), now):
                    out += self._read(servo, address, count, now)
        elif inst == pk.BULK_WRITE:
            offset = 0
            while offset + 5 <= len(params):
                servo_id, address, count = (params[offset], _word(params, offset + 1, 2),
                                            _word(params, offset + 3, 2))
                data = params[offset + 5:offset + 5 + count]
                offset += 5 + count
                for servo in self._listening(servos, (servo_id,), now):
                    self._write(servo, address, data)
        return bytes(out)

    def _listening(self, servos: Mapping[int, EmulatedServo], ids: bytes | tuple[int, ...],
                   now: float) -> Iterator[EmulatedServo]:
        """Yield the servos among ``ids`` that hear the line and are not booting, noting each."""
        for servo_id in ids:
            servo = servos.get(servo_id)
            if servo is not None and not servo.booting(now):
                servo.note_instruction(now)
                yield servo

    def _read(self, servo: EmulatedServo, address: int, count: int, now: float) -> bytes:
        try:
            data = servo.read(address, count)
        except Reject as reject:
            return self._reply(servo, now, kind=reject.kind, is_read=True)
        return self._reply(servo, now, data, is_read=True)

    def _write(self, servo: EmulatedServo, address: int, data: bytes) -> str | None:
        try:
            servo.write(address, data)
        except Reject as reject:
            return reject.kind
        return None

    def _reply(self, servo: EmulatedServo, now: float, params: bytes = b'',
               kind: str | None = None, is_read: bool = False, is_ping: bool = False) -> bytes:
        """Return a servo's status packet, or none, as its state decides.

        A booting servo is silent; the Status Return Level silences replies; injected
        ``no_reply`` and ``corrupt_reply`` faults drop one or spoil its last byte.
        """
        if servo.booting(now):
            return b''
        level = servo.status_return_level()
        if not is_ping and (level == 0 or (level == 1 and not is_read)):
            return b''
        if servo.no_reply > 0:
            servo.no_reply -= 1
            return b''
        if servo.replies_left <= 0:
            return b''
        servo.replies_left -= 1
        packet = self.wire.status(servo.get('id'), servo.error_byte(kind), params)
        if servo.corrupt_replies > 0:
            servo.corrupt_replies -= 1
            packet = packet[:-1] + bytes([packet[-1] ^ 0x5A])
        return packet
