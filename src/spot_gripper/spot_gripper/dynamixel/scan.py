"""The bus scan: which servos answer on a port, at which rate and protocol, against the file.

:func:`scan` opens the port at each rate in turn (dynamixel-sdk's ``PortHandler`` through
:class:`~.port.BusPort`, locked, with a short reply timeout) and finds the servos: on
Protocol 2.0 with one broadcast PING (every servo answers with its model number and
firmware), on Protocol 1.0 - which has no broadcast ping - with a PING per id 0..252. Each
servo found is then asked again, alone (a PING, and a READ of its Baud Rate register where
its model is known), so that a servo that stops answering during the scan is reported, not
listed. :func:`compare` holds what was found against the bank's configuration: the
configured ids missing, the extra ones, a rate, protocol or model that differs, and the
lines of the parameter file to change.

The rates tried by default (:func:`default_baud_rates`) are those of the known models from
57 600 bps up; a rate dynamixel-sdk cannot open a port at (4.5 Mbps) is reported as not
tried. A Protocol 1.0 pass costs 253 reply timeouts per rate (about 1 s at a 1 ms latency
timer), a Protocol 2.0 pass the SDK's broadcast wait (about 0.8 s at 1 Mbps).
"""

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
import time

import dynamixel_sdk as sdk

from spot_gripper.dynamixel import control_table as ct
from spot_gripper.dynamixel import models
from spot_gripper.dynamixel.bank_config import SDK_BAUD_RATES, BankConfig
from spot_gripper.dynamixel.port import BusPort
from spot_gripper.dynamixel.transaction import PORT_ERRORS, BusError

PROTOCOLS = (ct.PROTOCOL_2, ct.PROTOCOL_1)
LOWEST_DEFAULT_BAUD = 57_600
CONFIRM_ATTEMPTS = 3  # a servo found must answer one of this many pings on its own


class ServoVanished(RuntimeError):  # noqa: N818 - names the event
    """A servo that answered the scan stopped answering before it was confirmed."""


@dataclass(frozen=True)
class FoundServo:
    """One servo that answered: its id, model, firmware, and the rate and protocol."""

    servo_id: int
    model_number: int
    firmware: int  # -1: not read (a model this driver does not know)
    baud: int
    protocol: float

    @property
    def model(self) -> ct.ServoModel | None:
        """The known model of that number (None: unknown here)."""
        return models.by_number(self.model_number)

    @property
    def model_name(self) -> str:
        """The model's name, or ``unknown``."""
        model = self.model
        return model.name if model is not None else 'unknown'

    def as_dict(self) -> dict:
        """Return the servo as a JSON-ready dictionary."""
        return {'id': self.servo_id, 'model_number': self.model_number,
                'model': self.model_name, 'firmware': self.firmware, 'baud': self.baud,
                'protocol': self.protocol}


@dataclass
class ScanResult:
    """What a scan found, and what it tried."""

    port: str
    servos: list[FoundServo] = field(default_factory=list)
    tried: list[tuple[float, int]] = field(default_factory=list)
    not_tried: list[tuple[float, int, str]] = field(default_factory=list)
    seconds: float = 0.0


def default_baud_rates(protocol: float) -> tuple[int, ...]:
    """Return the rates a scan tries on ``protocol``: the known models', 57 600 bps and up."""
    rates = {rate for model in models.MODELS if model.protocol == protocol
             for rate in model.baud_rates.values() if rate >= LOWEST_DEFAULT_BAUD}
    return tuple(sorted(rates))


def scan(port_name: str, bauds: Sequence[int] | None = None,
         protocols: Iterable[float] = PROTOCOLS, latency_timer_ms: float = 1.0,
         progress: Callable[[str], None] | None = None,
         clock: Callable[[], float] = time.monotonic) -> ScanResult:
    """Find every servo on ``port_name`` at each rate (default :func:`default_baud_rates`).

    Raises :class:`~.transaction.BusError` if the port cannot be opened or is lost, and
    :class:`ServoVanished` if a servo that answered stops answering.
    """
    start = clock()
    result = ScanResult(port_name)
    for protocol in protocols:
        packets = sdk.PacketHandler(protocol)
        for baud in bauds or default_baud_rates(protocol):
            if baud not in SDK_BAUD_RATES:
                result.not_tried.append((protocol, baud, 'dynamixel-sdk cannot open a port '
                                                         'at this rate'))
                continue
            if progress is not None:
                progress(f'Protocol {protocol} at {baud} bps')
            port = _open(port_name, baud, latency_timer_ms)
            try:
                result.servos += _find(port, packets, protocol, baud)
            except PORT_ERRORS as error:
                raise BusError(f'{port_name} went away during the scan: {error}') from error
            finally:
                port.close()
            result.tried.append((protocol, baud))
    result.seconds = clock() - start
    return result


def _open(port_name: str, baud: int, latency_timer_ms: float) -> BusPort:
    port = BusPort(port_name, latency_timer_ms=latency_timer_ms)
    try:
        opened = port.setBaudRate(baud)
    except PORT_ERRORS as error:
        raise BusError(f'cannot open {port_name}: {error}') from error
    if not opened:
        raise BusError(f'cannot open {port_name} at {baud} bps')
    return port


def _find(port: BusPort, packets: sdk.PacketHandler, protocol: float,
          baud: int) -> list[FoundServo]:
    """Return the servos that answer at this rate and protocol, each confirmed alone."""
    if protocol == ct.PROTOCOL_2:
        answered, _ = packets.broadcastPing(port)
        candidates = {servo_id: (info[0], info[1]) for servo_id, info in answered.items()}
    else:  # Protocol 1.0 has no broadcast ping: one per id
        candidates = {}
        for servo_id in range(ct.MAX_ID + 1):
            model_number, result, _ = packets.ping(port, servo_id)
            if result == sdk.COMM_SUCCESS:
                candidates[servo_id] = (model_number, -1)
    found = []
    for servo_id, (model_number, firmware) in sorted(candidates.items()):
        found.append(_confirm(port, packets, protocol, baud, servo_id, model_number,
                              firmware))
    return found


def _confirm(port: BusPort, packets: sdk.PacketHandler, protocol: float, baud: int,
             servo_id: int, model_number: int, firmware: int) -> FoundServo:
    """Ask a servo found again, alone; raise ServoVanished if it no longer answers."""
    where = f'id {servo_id} (Protocol {protocol}, {baud} bps)'
    for _ in range(CONFIRM_ATTEMPTS):
        number, result, _ = packets.ping(port, servo_id)
        if result == sdk.COMM_SUCCESS:
            break
    else:
        raise ServoVanished(f'{where} answered the scan, then stopped answering: '
                            f'{packets.getTxRxResult(result)}; check its cable and supply')
    model = models.by_number(number)
    if model is None or model.protocol != protocol:
        return FoundServo(servo_id, number, firmware, baud, protocol)
    values = {}
    for name in ('firmware_version', 'baud_rate'):
        register = model.table[name]
        value, result, _ = packets.read1ByteTxRx(port, servo_id, register.address)
        if result != sdk.COMM_SUCCESS:
            raise ServoVanished(f'{where} answered the scan, then stopped answering a READ '
                                f'of {name}: {packets.getTxRxResult(result)}')
        values[name] = value
    rate = model.baud_rates.get(values['baud_rate'])
    if rate is not None and abs(rate - baud) > 0.03 * baud:
        raise ServoVanished(f'{where}: its Baud Rate register ({values["baud_rate"]}) says '
                            f'{rate} bps; another servo with this id may be answering')
    return FoundServo(servo_id, number, values['firmware_version'], baud, protocol)


# --- against the file --------------------------------------------------------------------

@dataclass(frozen=True)
class Comparison:
    """A scan held against the bank's configuration."""

    missing: tuple[int, ...]  # configured ids not found (at any rate or protocol)
    extra: tuple[int, ...]  # ids found, not configured
    problems: tuple[str, ...]  # each difference in words
    changes: tuple[str, ...]  # parameter-file lines that would make the file match

    @property
    def matches(self) -> bool:
        """Whether the bus is what the file says."""
        return not (self.missing or self.extra or self.problems)


def compare(result: ScanResult, config: BankConfig) -> Comparison:
    """Hold a scan against ``config``: ids, rate, protocol and model, with the lines to change."""
    by_id: dict[int, list[FoundServo]] = {}
    for servo in result.servos:
        by_id.setdefault(servo.servo_id, []).append(servo)
    configured = {joint.servo_id: joint.name for joint in config.joints}
    missing = tuple(sorted(set(configured) - set(by_id)))
    extra = tuple(sorted(set(by_id) - set(configured)))
    problems, changes = [], []
    expected = config.model
    settings = {(s.baud, s.protocol) for s in result.servos}
    if len(settings) == 1 and settings != {(config.baud_rate, config.protocol_version)}:
        ((baud, protocol),) = settings
        if baud != config.baud_rate:
            problems.append(f'the servos answer at {baud} bps; the file says baud_rate: '
                            f'{config.baud_rate}')
            changes.append(f'baud_rate: {baud}')
        if protocol != config.protocol_version:
            problems.append(f'the servos speak Protocol {protocol}; the file says '
                            f'protocol_version: {config.protocol_version}')
            changes.append(f'protocol_version: {protocol}')
    elif len(settings) > 1:
        for servo in result.servos:
            if (servo.baud, servo.protocol) != (config.baud_rate, config.protocol_version):
                problems.append(f'id {servo.servo_id} answers at {servo.baud} bps, Protocol '
                                f'{servo.protocol}; the file says {config.baud_rate} bps, '
                                f'Protocol {config.protocol_version}: set the servo to it')
    for servo in result.servos:
        if servo.servo_id in configured and servo.model_number != expected.model_number:
            model = servo.model
            problems.append(f'id {servo.servo_id} ({configured[servo.servo_id]}) is model '
                            f'{servo.model_number} ({servo.model_name}); the file expects '
                            f'{expected.model_number} ({expected.label})')
            if model is not None and model.name != config.servo_model:
                changes.append(f'servo_model: {model.name}')
    spare = list(extra)
    for servo_id in missing:
        joint = configured[servo_id]
        if spare:
            candidate = spare.pop(0)
            changes.append(f'{joint}: {{id: {candidate}, ...}}   # no servo {servo_id}; '
                           f'servo {candidate} is not configured (or set its ID to '
                           f'{servo_id})')
    return Comparison(missing, extra, tuple(problems), tuple(dict.fromkeys(changes)))
