"""An MX-28 bus emulator on a pseudo-terminal, for tests, demos and the mock hardware.

:class:`Mx28BusEmulator` opens a pseudo-terminal (``os.openpty``, raw mode) and answers on the
master side, from a background thread, as a chain of MX-28 servos would: Protocol 2.0 (MX(2.0)
firmware) or Protocol 1.0 (legacy firmware), with real framing, CRC/checksum, byte stuffing
and status packets. The slave path (``start()`` returns it) is opened by dynamixel-sdk like a
serial port, so the driver's real code path runs.

Control-table semantics: EEPROM writable only with torque off (2.0) or unless Lock is set
(1.0); read-only registers; goal limits; indirect addresses (2.0); status return level;
REBOOT (2.0) resets the RAM area.

Bus Watchdog (2.0, address 98), as the ROBOTIS e-Manual describes it: 1..127 arms it (units
of 20 ms; anything else is a data range error), 0 disarms it. It is watched only while Torque
Enable is 1: when no instruction packet has reached the servo for longer than the setting,
the motor stops where it is (torque stays on, velocity 0), the register reads -1 (0xFF), and
every goal register (Goal PWM, Velocity, Position) refuses writes with a data range error
until 0 is written to the Bus Watchdog (a non-zero write leaves it tripped).

Physics (believable, not identified): in position modes the shaft approaches the goal as a
first-order lag (time constant :attr:`EmulatedServo.time_constant_s`) limited to the profile
velocity, or to the velocity limit when no profile is set; load is the external load set by
a simulated plant plus a small speed-dependent term; temperature rises with the square of the
load; the input voltage sags with load. Sustained load above 95 % for
:attr:`EmulatedServo.overload_time_s` raises the overload error. Only errors enabled in the
Shutdown register are latched (and cut torque); the pseudo-terminal has no baud-rate timing.

Injectable faults (:meth:`Mx28BusEmulator.inject_fault`): ``overload``, ``overheating`` (the
temperature jumps above its limit and cools slowly, so it persists through a reboot),
``motor_encoder``, ``electrical_shock``, ``input_voltage`` (the supply drops below the limit),
``no_reply``, ``corrupt_reply`` (a wrong CRC/checksum), ``bus_watchdog`` (a trip now).
:meth:`Mx28BusEmulator.disconnect` makes the port vanish (as an unplugged USB adapter would)
and :meth:`Mx28BusEmulator.reconnect` brings it back at the same ``link`` path.

This is a device emulator: it uses real time (``clock``, default ``time.monotonic``) and a
thread, isolated here.
"""

from collections.abc import Callable, Iterable, Mapping
import math
import os
from pathlib import Path
import select
import threading
import time
import tty

from spot_gripper.dynamixel import packets as pk
from spot_gripper.dynamixel.control_table import (
    BROADCAST_ID,
    BUS_WATCHDOG_MAX_UNITS,
    BUS_WATCHDOG_TRIPPED,
    BUS_WATCHDOG_UNIT_S,
    EXTENDED_POSITION_TICKS,
    INDIRECT_COUNT,
    INDIRECT_DATA_START,
    INPUT_VOLTAGE_BIT,
    OPERATING_MODES,
    OVERHEATING_BIT,
    OVERLOAD_BIT,
    PROTOCOL_1,
    PROTOCOL_2,
    RPM_PER_VELOCITY_UNIT,
    TABLE_SIZE,
    TABLES,
    TICKS_PER_REV,
    Register,
    check_protocol,
    from_direction_bit,
    to_direction_bit,
    to_signed,
    to_unsigned,
)

FAULT_KINDS = ('overload', 'overheating', 'motor_encoder', 'electrical_shock',
               'input_voltage', 'no_reply', 'corrupt_reply', 'bus_watchdog')
_FAULT_BITS = {'overload': OVERLOAD_BIT, 'overheating': OVERHEATING_BIT, 'motor_encoder': 3,
               'electrical_shock': 4}

# error kinds -> 2.0 status error number / 1.0 error bits
_ERRORS2 = {'result': 1, 'instruction': 2, 'crc': 3, 'range': 4, 'length': 5, 'limit': 6,
            'access': 7}
_ERRORS1 = {'result': 1 << 6, 'instruction': 1 << 6, 'crc': 1 << 4, 'range': 1 << 3,
            'length': 1 << 3, 'limit': 1 << 1, 'access': 1 << 3}

_TICKS_PER_S_PER_RPM = TICKS_PER_REV / 60.0
_LEGACY_MAX_SPEED_UNITS = 481  # Moving Speed 0 means "as fast as it goes": about 55 rpm


class EmulatorError(RuntimeError):
    """The emulator cannot start, or was asked about a servo it does not have."""


class LinkRefused(EmulatorError, ValueError):  # noqa: N818 - names the refusal, like the OS
    """The ``link`` path names something this emulator did not make: it is left alone.

    Also a :class:`ValueError` (a bad value of ``--link`` / ``devices.serial_link``), so a
    node that starts an emulator fails at start-up with this one line.
    """


class _Reject(Exception):  # noqa: N818 - internal control flow, not an error type users see
    def __init__(self, kind: str) -> None:
        super().__init__(kind)
        self.kind = kind


class EmulatedServo:
    """One emulated MX-28: its control table and a simple motor, thermal and supply model.

    Access from another thread (a simulated plant) is safe: every public method takes the
    bus lock. Positions are in ticks, loads are fractions of the maximum (-1 ... 1).
    """

    time_constant_s = 0.03
    thermal_time_constant_s = 60.0
    overload_time_s = 1.0

    def __init__(self, servo_id: int, protocol: float, lock: threading.RLock,
                 clock: Callable[[], float], initial_position: float = 2048.0,
                 supply_voltage: float = 12.0, ambient_c: float = 30.0,
                 boot_time_s: float = 0.0) -> None:
        self.protocol = check_protocol(protocol)
        self.table = TABLES[self.protocol]
        self._lock = lock
        self._clock = clock
        self._by_address = {}
        for register in self.table.values():
            for offset in range(register.size):
                self._by_address[register.address + offset] = register
        self.memory = bytearray(TABLE_SIZE[self.protocol])
        for register in self.table.values():
            self._store(register, register.default or 0)
        self._store(self.table['id'], servo_id)
        self.position = float(initial_position)
        self.velocity = 0.0  # ticks/s
        self.load = 0.0
        self.external_load = 0.0
        self.external_motion = False
        self.temperature_c = ambient_c
        self.ambient_c = ambient_c
        self.supply_voltage = supply_voltage
        self.boot_time_s = boot_time_s
        self.latched = 0  # latched (shutdown) hardware-error bits
        self.no_reply: float = 0  # replies to swallow (math.inf = until cleared)
        self.corrupt_replies: float = 0
        self.reboots = 0
        self.instructions = 0
        self._watchdog_tripped = False
        self.watchdog_trips = 0
        self.watchdog_tripped_at = math.nan  # clock time of the last trip
        self._overload_for = 0.0
        self._booting_until = -math.inf
        now = clock()
        self._last_update = now
        self._last_instruction = now
        self._store(self.table['goal_position'], int(round(self.position)))
        self._refresh_measurements(now)

    # --- register storage --------------------------------------------------------------

    def _store(self, register: Register, value: int) -> None:
        raw = to_unsigned(int(value), register.size) if register.signed else int(value)
        raw &= (1 << (8 * register.size)) - 1
        self.memory[register.address:register.address + register.size] = \
            raw.to_bytes(register.size, 'little')

    def _load(self, register: Register) -> int:
        raw = int.from_bytes(self.memory[register.address:register.address + register.size],
                             'little')
        return to_signed(raw, register.size) if register.signed else raw

    def _get(self, name: str) -> int:
        return self._load(self.table[name])

    def _set(self, name: str, value: int) -> None:
        self._store(self.table[name], value)

    # --- the public, thread-safe surface for plants and tests ---------------------------

    @property
    def servo_id(self) -> int:
        """The servo's bus id."""
        with self._lock:
            return self._get('id')

    def register(self, name: str) -> int:
        """Return a register's value (signed where the register is), up to date."""
        with self._lock:
            self.advance()
            return self._get(name)

    def set_register(self, name: str, value: int) -> None:
        """Write a register directly, bypassing access rules (test and plant backdoor)."""
        with self._lock:
            self._set(name, value)

    @property
    def torque_enabled(self) -> bool:
        """Whether torque is on (for 1.0: Torque Enable set and Torque Limit above 0)."""
        with self._lock:
            self.advance()
            return self._torque_on()

    @property
    def goal_position(self) -> int:
        """The Goal Position register, ticks."""
        with self._lock:
            return self._get('goal_position')

    @property
    def present_position(self) -> float:
        """The shaft position, ticks (fractional; the register holds it rounded)."""
        with self._lock:
            self.advance()
            return self.position

    @property
    def hardware_error(self) -> int:
        """Latched hardware-error bits (register 70 in 2.0, the error byte bits in 1.0)."""
        with self._lock:
            self.advance()
            return self.latched

    def set_present_position(self, ticks: float) -> None:
        """Move the shaft to ``ticks`` (a plant that computes the motion itself)."""
        with self._lock:
            self.advance()
            self.position = float(ticks)
            self._refresh_measurements(self._clock())

    def set_external_load(self, fraction: float) -> None:
        """Set the load the mechanism puts on the shaft, fraction of the maximum (-1 ... 1)."""
        with self._lock:
            self.advance()
            self.external_load = max(-1.0, min(1.0, float(fraction)))

    def set_temperature(self, celsius: float) -> None:
        """Set the motor temperature (it then relaxes toward ambient plus load heating)."""
        with self._lock:
            self.advance()
            self.temperature_c = float(celsius)

    # --- model -------------------------------------------------------------------------

    def _torque_on(self) -> bool:
        on = self._get('torque_enable') == 1
        if self.protocol == PROTOCOL_1:
            on = on and self._get('torque_limit') > 0
        return on

    def _max_speed(self) -> float:
        """Return the speed limit in ticks/s."""
        unit = RPM_PER_VELOCITY_UNIT[self.protocol] * _TICKS_PER_S_PER_RPM
        if self.protocol == PROTOCOL_2:
            profile = self._get('profile_velocity')
            limit = self._get('velocity_limit')
            units = min(profile, limit) if profile > 0 else limit
        else:
            units = self._get('moving_speed') & 0x3FF or _LEGACY_MAX_SPEED_UNITS
        return max(units, 1) * unit

    def _mode(self) -> int:
        if self.protocol == PROTOCOL_2:
            return self._get('operating_mode')
        cw, ccw = self._get('cw_angle_limit'), self._get('ccw_angle_limit')
        if cw == 0 and ccw == 0:
            return OPERATING_MODES['velocity']
        if cw == 4095 and ccw == 4095:
            return OPERATING_MODES['extended_position']
        return OPERATING_MODES['position']

    def advance(self, now: float | None = None) -> None:
        """Integrate the model up to ``now`` (default: the clock); call with the lock held."""
        now = self._clock() if now is None else now
        deadline = self._watchdog_deadline()
        if self._last_update < deadline < now:  # the motor stops at the trip, not later
            self.advance(deadline)
            self._trip_watchdog(deadline)
        dt = now - self._last_update
        if dt <= 0.0:
            return
        self._last_update = now
        torque = self._torque_on()
        if not self.external_motion:
            self._move(dt, torque)
        max_speed = self._max_speed()
        if torque:
            self.load = max(-1.0, min(1.0, self.external_load + 0.15 * self.velocity / max_speed))
        else:
            self.load = 0.0
        self._check_overload(dt, torque)
        relax = 1.0 - math.exp(-dt / self.thermal_time_constant_s)
        target_c = self.ambient_c + 40.0 * self.load ** 2
        self.temperature_c += (target_c - self.temperature_c) * relax
        if self.temperature_c > self._get('temperature_limit'):
            self._raise_error(OVERHEATING_BIT)
        if not self._voltage_ok() and self._shutdown_mask() & (1 << INPUT_VOLTAGE_BIT):
            self._raise_error(INPUT_VOLTAGE_BIT)
        self._refresh_measurements(now)

    def _move(self, dt: float, torque: bool) -> None:
        mode = self._mode()
        if not torque or self._watchdog_tripped:
            self.velocity = 0.0
            return
        if mode == OPERATING_MODES['velocity']:
            if self.protocol == PROTOCOL_2:
                goal_units = self._get('goal_velocity')
            else:
                goal_units = from_direction_bit(self._get('moving_speed'))
            unit = RPM_PER_VELOCITY_UNIT[self.protocol] * _TICKS_PER_S_PER_RPM
            self.velocity = goal_units * unit
            self.position += self.velocity * dt
            return
        if mode not in (OPERATING_MODES['position'], OPERATING_MODES['extended_position']):
            self.velocity = 0.0
            return
        goal = float(self._get('goal_position'))
        speed = self._max_speed()
        tau = self.time_constant_s
        error = goal - self.position
        band = speed * tau  # beyond this the motor runs at its speed limit
        if abs(error) > band:
            linear_time = (abs(error) - band) / speed
            direction = math.copysign(1.0, error)
            if dt <= linear_time:
                self.position += direction * speed * dt
                self.velocity = direction * speed
                return
            dt -= linear_time
            error = direction * band
        error *= math.exp(-dt / tau)
        self.position = goal - error
        self.velocity = error / tau

    def _check_overload(self, dt: float, torque: bool) -> None:
        if torque and abs(self.load) >= 0.95:
            self._overload_for += dt
            if self._overload_for >= self.overload_time_s:
                self._raise_error(OVERLOAD_BIT)
        else:
            self._overload_for = 0.0

    def _voltage_ok(self) -> bool:
        volts = self._present_voltage()
        unit = 0.1
        return (self._get('min_voltage_limit') * unit <= volts
                <= self._get('max_voltage_limit') * unit)

    def _present_voltage(self) -> float:
        return self.supply_voltage - 0.4 * abs(self.load)

    def _shutdown_mask(self) -> int:
        return self._get('shutdown')

    def _raise_error(self, bit: int) -> None:
        """Latch a hardware error if Shutdown enables it; torque goes off."""
        if not self._shutdown_mask() & (1 << bit):
            return
        self.latched |= 1 << bit
        self._set('torque_enable', 0)
        if self.protocol == PROTOCOL_2:
            self._set('hardware_error_status', self.latched)
        else:
            self._set('torque_limit', 0)
        self.velocity = 0.0

    def _watchdog_deadline(self) -> float:
        """Return when the Bus Watchdog trips if no instruction comes (inf: not watching)."""
        if self.protocol != PROTOCOL_2 or self._watchdog_tripped or not self._torque_on():
            return math.inf
        setting = self._get('bus_watchdog')
        if setting <= 0:
            return math.inf
        return self._last_instruction + setting * BUS_WATCHDOG_UNIT_S

    def _trip_watchdog(self, now: float) -> None:
        self._watchdog_tripped = True
        self.watchdog_trips += 1
        self.watchdog_tripped_at = now
        self._set('bus_watchdog', BUS_WATCHDOG_TRIPPED)
        self._set('goal_position', int(round(self.position)))
        self.velocity = 0.0

    def _refresh_measurements(self, now: float) -> None:
        max_speed = self._max_speed()
        moving = abs(self.velocity) > 10.0 * RPM_PER_VELOCITY_UNIT[self.protocol] \
            * _TICKS_PER_S_PER_RPM
        unit = RPM_PER_VELOCITY_UNIT[self.protocol] * _TICKS_PER_S_PER_RPM
        velocity_units = int(round(self.velocity / unit))
        load_units = int(round(self.load * 1000.0))
        temperature = max(0, min(255, int(round(self.temperature_c))))
        position = int(round(self.position))
        if self.protocol == PROTOCOL_2:
            self._set('present_position', position)
            self._set('present_velocity', velocity_units)
            self._set('present_load', load_units)
            self._set('present_pwm', int(round(self.load * 885)))
            self._set('present_input_voltage', int(round(self._present_voltage() * 10)))
            self._set('present_temperature', temperature)
            self._set('moving', int(moving))
            self._set('realtime_tick', int(now * 1000.0) % 32768)
            self._set('position_trajectory', self._get('goal_position'))
            self._set('velocity_trajectory', int(round(min(abs(self.velocity), max_speed)
                                                       / unit)))
        else:
            self._set('present_position', max(0, min(4095, position)))
            self._set('present_speed', to_direction_bit(velocity_units))
            self._set('present_load', to_direction_bit(max(-1023, min(1023, load_units))))
            self._set('present_voltage', int(round(self._present_voltage() * 10)))
            self._set('present_temperature', temperature)
            self._set('moving', int(moving))

    # --- instruction semantics (called by the bus, lock held) ---------------------------

    def note_instruction(self, now: float) -> None:
        """Record that an instruction addressed this servo (feeds the Bus Watchdog)."""
        self.instructions += 1
        self._last_instruction = now

    def booting(self, now: float) -> bool:
        """Return whether the servo is still booting after a reboot (it answers nothing)."""
        return now < self._booting_until

    def status_return_level(self) -> int:
        """Return the Status Return Level (0 ping only, 1 ping and reads, 2 everything)."""
        return self._get('status_return_level')

    def error_byte(self, kind: str | None = None) -> int:
        """Return the status packet error byte for a reply (``kind`` names a packet error)."""
        if self.protocol == PROTOCOL_2:
            number = _ERRORS2[kind] if kind else 0
            return number | (0x80 if self.latched else 0)
        bits = _ERRORS1[kind] if kind else 0
        if not self._voltage_ok():
            bits |= 1 << INPUT_VOLTAGE_BIT
        return bits | self.latched

    def _expand(self, address: int, count: int) -> list[int]:
        """Map a byte range through the indirect data area (2.0) to real addresses."""
        if address < 0 or count < 0 or address + count > len(self.memory):
            raise _Reject('range')
        addresses = []
        for a in range(address, address + count):
            if self.protocol == PROTOCOL_2 and \
                    INDIRECT_DATA_START <= a < INDIRECT_DATA_START + INDIRECT_COUNT:
                slot = a - INDIRECT_DATA_START
                pointer = self._get(f'indirect_address_{slot + 1}')
                if pointer < len(self.memory) and not (
                        INDIRECT_DATA_START <= pointer < INDIRECT_DATA_START + INDIRECT_COUNT):
                    addresses.append(pointer)
                    continue
            addresses.append(a)
        return addresses

    def read(self, address: int, count: int) -> bytes:
        """Return ``count`` bytes from ``address`` (through indirect data); may raise _Reject."""
        self.advance()
        return bytes(self.memory[a] for a in self._expand(address, count))

    def write(self, address: int, data: bytes) -> None:
        """Apply a WRITE with the control table's rules; raise _Reject naming the error."""
        self.advance()
        targets = self._expand(address, len(data))
        touched: dict[str, tuple[Register, bytearray]] = {}
        for target, byte in zip(targets, data, strict=True):
            register = self._by_address.get(target)
            if register is None:
                continue  # reserved bytes: ignored
            if register.name not in touched:
                current = self.memory[register.address:register.address + register.size]
                touched[register.name] = (register, bytearray(current))
            touched[register.name][1][target - register.address] = byte
        new_values = {}
        for name, (register, raw) in touched.items():
            self._check_access(register)
            value = int.from_bytes(raw, 'little')
            if register.signed:
                value = to_signed(value, register.size)
            self._check_value(register, value)
            new_values[name] = value
        for name, value in new_values.items():
            self._commit(name, value)

    def _check_access(self, register: Register) -> None:
        if not register.writable:
            raise _Reject('access')
        if self.protocol == PROTOCOL_2:
            torque = self._get('torque_enable') == 1
            if register.eeprom and torque:
                raise _Reject('access')
            if register.name.startswith('indirect_address') and torque:
                raise _Reject('access')
            if self._watchdog_tripped and register.name.startswith('goal_'):
                raise _Reject('range')  # the e-Manual: a tripped watchdog, a range error
        elif register.eeprom and self._get('lock') == 1:
            raise _Reject('access')

    def _check_value(self, register: Register, value: int) -> None:
        name = register.name
        if self.protocol == PROTOCOL_2:
            if name == 'operating_mode' and value not in OPERATING_MODES.values():
                raise _Reject('range')
            if name == 'torque_enable' and value not in (0, 1):
                raise _Reject('range')
            if name == 'goal_position':
                mode = self._mode()
                if mode == OPERATING_MODES['position']:
                    low, high = self._get('min_position_limit'), self._get('max_position_limit')
                else:
                    low, high = EXTENDED_POSITION_TICKS
                if not low <= value <= high:
                    raise _Reject('limit')
            if name == 'goal_velocity' and abs(value) > self._get('velocity_limit'):
                raise _Reject('limit')
            if name == 'bus_watchdog' and not (value == 0
                                               or 1 <= value <= BUS_WATCHDOG_MAX_UNITS):
                raise _Reject('range')
            if name == 'return_delay_time' and value > 254:
                raise _Reject('range')
            if name.startswith('indirect_address') and not 64 <= value < len(self.memory):
                raise _Reject('range')
        else:
            if name == 'torque_enable' and value not in (0, 1):
                raise _Reject('range')
            if name in ('goal_position', 'cw_angle_limit', 'ccw_angle_limit') and value > 4095:
                raise _Reject('range')
            if name == 'goal_position' and self._mode() == OPERATING_MODES['position']:
                if not self._get('cw_angle_limit') <= value <= self._get('ccw_angle_limit'):
                    raise _Reject('limit')
            if name in ('torque_limit', 'max_torque') and value > 1023:
                raise _Reject('range')

    def _commit(self, name: str, value: int) -> None:
        if name == 'torque_enable' and value == 1 and self.latched:
            if self.protocol == PROTOCOL_2:
                raise _Reject('result')  # only REBOOT restores Torque Enable after a shutdown
            return  # 1.0: ignored until Torque Limit is restored
        if name == 'operating_mode' and value != self._get('operating_mode'):
            for reset in ('profile_velocity', 'profile_acceleration', 'position_p_gain',
                          'position_i_gain', 'position_d_gain', 'velocity_p_gain',
                          'velocity_i_gain', 'goal_pwm', 'goal_velocity'):
                register = self.table[reset]
                self._store(register, register.default or 0)
        if name == 'bus_watchdog':
            if value == 0:
                self._watchdog_tripped = False
            elif self._watchdog_tripped:
                return  # only 0 clears a trip: it keeps reading -1
        if name == 'torque_enable' and value == 1:
            self._last_instruction = self._clock()
        self._set(name, value)
        if self.protocol == PROTOCOL_1 and name == 'torque_limit' and value > 0:
            self._clear_resolved_errors()

    def _clear_resolved_errors(self) -> None:
        """1.0: restoring Torque Limit clears latched errors whose condition has gone."""
        still = 0
        if self.latched & (1 << OVERHEATING_BIT) and \
                self.temperature_c > self._get('temperature_limit'):
            still |= 1 << OVERHEATING_BIT
        self.latched = still
        self._overload_for = 0.0
        if still:
            self._set('torque_limit', 0)

    def reboot(self, now: float) -> None:
        """REBOOT: RAM back to defaults, errors cleared, goal = present; boot for a while."""
        for register in self.table.values():
            if not register.eeprom and register.default is not None:
                self._store(register, register.default)
        self._set('goal_position', int(round(self.position)))
        self.latched = 0
        self._set('hardware_error_status', 0)
        self._watchdog_tripped = False
        self._overload_for = 0.0
        self.velocity = 0.0
        self.reboots += 1
        self._booting_until = now + self.boot_time_s
        self._last_instruction = now

    def factory_reset(self, option: int) -> None:
        """FACTORY_RESET: every register to default (0x01 keeps ID, 0x02 keeps ID and baud)."""
        keep = {}
        if option in (0x01, 0x02):
            keep['id'] = self._get('id')
        if option == 0x02:
            keep['baud_rate'] = self._get('baud_rate')
        for register in self.table.values():
            if register.default is not None:
                self._store(register, register.default)
        for name, value in keep.items():
            self._set(name, value)
        self.latched = 0

    def inject(self, kind: str, count: int | None = None) -> None:
        """Inject a fault (see the module docstring); lock held by the caller."""
        self.advance()
        if kind in _FAULT_BITS:
            if kind == 'overheating':
                self.temperature_c = self._get('temperature_limit') + 10.0
            elif kind == 'overload':
                self._overload_for = self.overload_time_s
            self._force_error(_FAULT_BITS[kind])
        elif kind == 'input_voltage':
            self.supply_voltage = self._get('min_voltage_limit') * 0.1 - 2.0
        elif kind == 'no_reply':
            self.no_reply = math.inf if count is None else count
        elif kind == 'corrupt_reply':
            self.corrupt_replies = math.inf if count is None else count
        elif kind == 'bus_watchdog':
            if self.protocol != PROTOCOL_2:
                raise EmulatorError('the bus watchdog exists in Protocol 2.0 only')
            self._trip_watchdog(self._clock())
        else:
            raise EmulatorError(f'unknown fault {kind!r}; expected one of {FAULT_KINDS}')
        self._refresh_measurements(self._clock())

    def _force_error(self, bit: int) -> None:
        """Raise a hardware error as the firmware would, even if Shutdown does not enable it."""
        mask = self._shutdown_mask()
        if not mask & (1 << bit):
            self._set('shutdown', mask | (1 << bit))
            self._raise_error(bit)
            self._set('shutdown', mask)
        else:
            self._raise_error(bit)

    def clear(self, kind: str | None = None, supply_voltage: float = 12.0) -> None:
        """Remove injected communication faults and restore the supply and ambient."""
        if kind in (None, 'no_reply'):
            self.no_reply = 0
        if kind in (None, 'corrupt_reply'):
            self.corrupt_replies = 0
        if kind in (None, 'input_voltage'):
            self.supply_voltage = supply_voltage
        if kind in (None, 'overheating'):
            self.temperature_c = self.ambient_c


def _reply(servo: EmulatedServo, build: Callable[[int, int, bytes], bytes], params: bytes,
           kind: str | None, is_read: bool, is_ping: bool) -> bytes:
    """Return a servo's status packet (built by ``build``), or none, as its state decides.

    The Status Return Level silences replies; injected ``no_reply`` and ``corrupt_reply``
    faults drop one or spoil its last byte. Both protocols answer this way.
    """
    level = servo.status_return_level()
    if not is_ping and (level == 0 or (level == 1 and not is_read)):
        return b''
    if servo.no_reply > 0:
        servo.no_reply -= 1
        return b''
    packet = build(servo._get('id'), servo.error_byte(kind), params)
    if servo.corrupt_replies > 0:
        servo.corrupt_replies -= 1
        packet = packet[:-1] + bytes([packet[-1] ^ 0x5A])
    return packet


class Mx28BusEmulator:
    """A chain of emulated MX-28 servos on a pseudo-terminal.

    Parameters
    ----------
    ids
        Servo ids on the bus.
    protocol
        2.0 (MX(2.0) firmware, model 30) or 1.0 (legacy firmware, model 29).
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
                 supply_voltage: float = 12.0, boot_time_s: float = 0.02) -> None:
        self.protocol = check_protocol(protocol)
        ids = list(ids)
        if not ids or len(set(ids)) != len(ids) or not all(0 <= i <= 252 for i in ids):
            raise EmulatorError(f'servo ids must be distinct and in 0..252, got {ids}')
        self._lock = threading.RLock()
        self._clock = clock
        positions = dict(initial_positions or {})
        self._servos = {
            servo_id: EmulatedServo(servo_id, self.protocol, self._lock, clock,
                                    positions.get(servo_id, 2048.0), supply_voltage,
                                    boot_time_s=boot_time_s)
            for servo_id in sorted(ids)}
        self.link = Path(link) if link is not None else None
        self._link_target: str | None = None  # the pty this emulator's link points to
        self._master: int | None = None
        self._slave: int | None = None
        self._slave_path: str | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._reader = pk.PacketReader(self.protocol)
        self._registered: dict[int, tuple[int, bytes]] = {}
        self.received_packets = 0
        self.bad_packets = 0
        self.thread_error: BaseException | None = None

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
        self._slave_path = os.ttyname(slave)
        if self.link is not None:
            try:
                self._make_link()
            except LinkRefused:
                self._close_terminal()
                self._slave_path = None
                raise
        self._reader = pk.PacketReader(self.protocol)
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve, name='mx28-bus', daemon=True)
        self._thread.start()
        return self.path

    def _make_link(self) -> None:
        """Create ``link`` -> the pty slave; refuse if anything is already at that path.

        ``os.symlink`` fails on an existing path (file, directory, anyone's link, a stale
        one), so nothing is ever replaced, and there is no window between a check and the
        creation.
        """
        try:
            os.symlink(self._slave_path, self.link)
        except FileExistsError:
            raise LinkRefused(f'{self.link} exists ({_describe(self.link)}) and is not a link '
                              f'this emulator made: left alone; remove it yourself if it is '
                              f'a stale link, or choose another path') from None
        except OSError as error:
            raise LinkRefused(f'cannot make the link {self.link}: {error.strerror}') from None
        self._link_target = self._slave_path

    def _remove_link(self) -> None:
        """Remove ``link`` only if it is the one this emulator made, still to its terminal."""
        target, self._link_target = self._link_target, None
        if target is None:
            return
        try:
            if os.readlink(self.link) == target:
                os.unlink(self.link)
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
            return {i: s._get('goal_position') for i, s in self._servos.items()}

    def set_loads(self, loads: Mapping[int, float]) -> None:
        """Set the external load on several servos, ``{id: fraction of max}``."""
        for servo_id, fraction in loads.items():
            self.servo(servo_id).set_external_load(fraction)

    # --- the bus thread ----------------------------------------------------------------

    def _serve(self) -> None:
        master = self._master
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
                    for packet in self._reader.packets():
                        self.received_packets += 1
                        replies += self._handle(packet, now)
                if replies:
                    self._send(master, bytes(replies))
        except Exception as error:  # noqa: BLE001 - kept for the tests to report
            self.thread_error = error
            raise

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

    def _handle(self, packet: pk.Packet, now: float) -> bytes:
        if self.protocol == PROTOCOL_2:
            return self._handle2(packet, now)
        return self._handle1(packet, now)

    # --- Protocol 2.0 ------------------------------------------------------------------

    def _reply2(self, servo: EmulatedServo, now: float, params: bytes = b'',
                kind: str | None = None, is_read: bool = False, is_ping: bool = False) -> bytes:
        if servo.booting(now):
            return b''
        return _reply(servo, pk.status2, params, kind, is_read, is_ping)

    def _addressed(self, servo_id: int) -> list[EmulatedServo]:
        if servo_id == BROADCAST_ID:
            return list(self._servos.values())
        servo = self._servos.get(servo_id)
        return [servo] if servo is not None else []

    def _handle2(self, packet: pk.Packet, now: float) -> bytes:
        targets = self._addressed(packet.servo_id)
        if not packet.valid:
            self.bad_packets += 1
            if packet.servo_id != BROADCAST_ID and targets:
                return self._reply2(targets[0], now, kind='crc')
            return b''
        inst, params = packet.instruction, packet.params
        unicast = packet.servo_id != BROADCAST_ID
        out = bytearray()
        if inst in (pk.SYNC_READ, pk.SYNC_WRITE, pk.BULK_READ, pk.BULK_WRITE):
            return self._group2(inst, params, now)
        for servo in targets:
            if servo.booting(now):
                continue
            servo.note_instruction(now)
            if inst == pk.PING:
                model = servo._get('model_number')
                body = bytes([model & 0xFF, model >> 8, servo._get('firmware_version')])
                out += self._reply2(servo, now, body, is_ping=True)
            elif inst == pk.READ:
                if not unicast:
                    continue
                out += self._read2(servo, params, now)
            elif inst in (pk.WRITE, pk.REG_WRITE):
                kind = None
                if len(params) < 3:
                    kind = 'length'
                elif inst == pk.REG_WRITE:
                    self._registered[servo._get('id')] = (
                        params[0] | params[1] << 8, bytes(params[2:]))
                    servo._set('registered_instruction', 1)
                else:
                    kind = self._apply_write(servo, params[0] | params[1] << 8, params[2:])
                if unicast:
                    out += self._reply2(servo, now, kind=kind)
            elif inst == pk.ACTION:
                pending = self._registered.pop(servo._get('id'), None)
                if pending is not None:
                    servo._set('registered_instruction', 0)
                    self._apply_write(servo, *pending)
                if unicast:
                    out += self._reply2(servo, now)
            elif inst == pk.REBOOT:
                if unicast:
                    out += self._reply2(servo, now)
                servo.reboot(now)
            elif inst == pk.FACTORY_RESET:
                if unicast:
                    out += self._reply2(servo, now)
                servo.factory_reset(params[0] if params else 0xFF)
            elif unicast:
                out += self._reply2(servo, now, kind='instruction')
        return bytes(out)

    def _read2(self, servo: EmulatedServo, params: bytes, now: float) -> bytes:
        if len(params) != 4:
            return self._reply2(servo, now, kind='length', is_read=True)
        address, count = params[0] | params[1] << 8, params[2] | params[3] << 8
        try:
            data = servo.read(address, count)
        except _Reject as reject:
            return self._reply2(servo, now, kind=reject.kind, is_read=True)
        return self._reply2(servo, now, data, is_read=True)

    def _apply_write(self, servo: EmulatedServo, address: int, data: bytes) -> str | None:
        try:
            servo.write(address, data)
        except _Reject as reject:
            return reject.kind
        return None

    def _group2(self, inst: int, params: bytes, now: float) -> bytes:
        out = bytearray()
        if inst == pk.SYNC_READ:
            if len(params) < 5:
                return b''
            address, count = params[0] | params[1] << 8, params[2] | params[3] << 8
            for servo_id in params[4:]:
                servo = self._servos.get(servo_id)
                if servo is None or servo.booting(now):
                    continue
                servo.note_instruction(now)
                out += self._read2(servo, bytes([address & 0xFF, address >> 8,
                                                 count & 0xFF, count >> 8]), now)
        elif inst == pk.SYNC_WRITE:
            if len(params) < 4:
                return b''
            address, count = params[0] | params[1] << 8, params[2] | params[3] << 8
            body = params[4:]
            step = 1 + count
            for offset in range(0, len(body) - step + 1, step):
                servo = self._servos.get(body[offset])
                if servo is None or servo.booting(now):
                    continue
                servo.note_instruction(now)
                self._apply_write(servo, address, body[offset + 1:offset + step])
        elif inst == pk.BULK_READ:
            for offset in range(0, len(params) - 4, 5):
                servo = self._servos.get(params[offset])
                if servo is None or servo.booting(now):
                    continue
                servo.note_instruction(now)
                out += self._read2(servo, params[offset + 1:offset + 5], now)
        elif inst == pk.BULK_WRITE:
            offset = 0
            while offset + 5 <= len(params):
                servo_id = params[offset]
                address = params[offset + 1] | params[offset + 2] << 8
                count = params[offset + 3] | params[offset + 4] << 8
                data = params[offset + 5:offset + 5 + count]
                offset += 5 + count
                servo = self._servos.get(servo_id)
                if servo is None or servo.booting(now):
                    continue
                servo.note_instruction(now)
                self._apply_write(servo, address, data)
        return bytes(out)

    # --- Protocol 1.0 ------------------------------------------------------------------

    def _reply1(self, servo: EmulatedServo, params: bytes = b'', kind: str | None = None,
                is_read: bool = False, is_ping: bool = False) -> bytes:
        return _reply(servo, pk.packet1, params, kind, is_read, is_ping)

    def _handle1(self, packet: pk.Packet, now: float) -> bytes:
        targets = self._addressed(packet.servo_id)
        unicast = packet.servo_id != BROADCAST_ID
        if not packet.valid:
            self.bad_packets += 1
            if unicast and targets:
                return self._reply1(targets[0], kind='crc')
            return b''
        inst, params = packet.instruction, packet.params
        if inst == pk.SYNC_WRITE:
            if len(params) >= 2:
                address, count = params[0], params[1]
                step = 1 + count
                for offset in range(2, len(params) - step + 1, step):
                    servo = self._servos.get(params[offset])
                    if servo is not None:
                        servo.note_instruction(now)
                        self._apply_write(servo, address, params[offset + 1:offset + step])
            return b''
        if inst == pk.BULK_READ:
            out = bytearray()
            for offset in range(1, len(params) - 2, 3):
                count, servo_id, address = params[offset:offset + 3]
                servo = self._servos.get(servo_id)
                if servo is not None:
                    servo.note_instruction(now)
                    out += self._read1(servo, address, count)
            return bytes(out)
        out = bytearray()
        for servo in targets:
            servo.note_instruction(now)
            if inst == pk.PING:
                if unicast:
                    out += self._reply1(servo, is_ping=True)
            elif inst == pk.READ:
                if unicast and len(params) == 2:
                    out += self._read1(servo, params[0], params[1])
                elif unicast:
                    out += self._reply1(servo, kind='length', is_read=True)
            elif inst in (pk.WRITE, pk.REG_WRITE):
                kind = None
                if len(params) < 2:
                    kind = 'length'
                elif inst == pk.REG_WRITE:
                    self._registered[servo._get('id')] = (params[0], bytes(params[1:]))
                    servo._set('registered', 1)
                else:
                    kind = self._apply_write(servo, params[0], params[1:])
                if unicast:
                    out += self._reply1(servo, kind=kind)
            elif inst == pk.ACTION:
                pending = self._registered.pop(servo._get('id'), None)
                if pending is not None:
                    servo._set('registered', 0)
                    self._apply_write(servo, *pending)
            elif inst == pk.FACTORY_RESET:
                if unicast:
                    out += self._reply1(servo)
                servo.factory_reset(0xFF)
            elif unicast:
                out += self._reply1(servo, kind='instruction')
        return bytes(out)

    def _read1(self, servo: EmulatedServo, address: int, count: int) -> bytes:
        try:
            data = servo.read(address, count)
        except _Reject as reject:
            return self._reply1(servo, kind=reject.kind, is_read=True)
        return self._reply1(servo, data, is_read=True)


def _describe(path: Path) -> str:
    """Say what is at ``path``, for an error message."""
    if path.is_symlink():
        return f'a symlink to {os.readlink(path)}'
    if path.is_dir():
        return 'a directory'
    return 'a file'
