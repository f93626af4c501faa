"""One emulated servo: control-table state, the motor, heat and supply, faults, Bus Watchdog.

:class:`EmulatedServo` holds the control table of its model (an MX-28 of either firmware, an
XM430-W350: :mod:`spot_gripper.dynamixel.models`; bytes, with the access and value rules of
its firmware, :mod:`.emulated_firmware`) and a believable (not identified) model:

- position modes: the shaft approaches the goal as a first-order lag (time constant
  :attr:`EmulatedServo.time_constant_s`) limited to the profile velocity, or to the velocity
  limit when no profile is set; velocity mode runs at the goal velocity;
- load is the external load set by a simulated plant plus a small speed-dependent term,
  published in the model's effort register (Present Load, or Present Current at the same
  fraction of the Current Limit); temperature rises with the square of the load; the input
  voltage sags with load;
- sustained load above 95 % for :attr:`EmulatedServo.overload_time_s` raises the overload
  error. Only errors enabled in the Shutdown register are latched (and cut torque);
- Bus Watchdog (2.0, address 98), as the ROBOTIS e-Manual describes it: 1..127 arms it (units
  of 20 ms; anything else is a data range error), 0 disarms it. It is watched only while
  Torque Enable is 1: when no instruction packet has reached the servo for longer than the
  setting, the motor stops where it is (torque stays on, velocity 0), the register reads -1
  (0xFF), and every goal register (Goal PWM, Velocity, Position) refuses writes with a data
  range error until 0 is written to the Bus Watchdog (a non-zero write leaves it tripped);
- REBOOT resets the RAM area; FACTORY_RESET every register;
- the Baud Rate register is the rate the servo listens at (:meth:`EmulatedServo.hears`):
  a bus emulator that checks the line's rate answers only from the servos at that rate, and
  a new Baud Rate takes effect after the status packet that confirms it, as on the servo.

Injectable faults (:meth:`EmulatedServo.inject`): ``overload``, ``overheating`` (10 degC over
the limit, cooling with a 60 s time constant: the error returns after every reboot for about
11 s, as the e-Manual describes; :meth:`EmulatedServo.clear` cools it),
``motor_encoder``, ``electrical_shock``, ``input_voltage`` (the supply drops below the limit),
``no_reply``, ``corrupt_reply`` (a wrong CRC/checksum), ``bus_watchdog`` (a trip now),
``stops_answering`` (``count`` more replies, default 1, then silence until cleared: a cable
pulled during a scan).

:meth:`EmulatedServo.trace_motion` records position and goal at every model step.

Time comes from ``clock`` (seconds); the bus lock guards every public method.
"""

from collections.abc import Callable
import math
import threading

from spot_gripper.dynamixel import models
from spot_gripper.dynamixel.control_table import (
    BUS_WATCHDOG_TRIPPED,
    BUS_WATCHDOG_UNIT_S,
    INPUT_VOLTAGE_BIT,
    OPERATING_MODE_VALUES,
    OVERHEATING_BIT,
    OVERLOAD_BIT,
    TICKS_PER_REV,
    Register,
    check_protocol,
)
from spot_gripper.dynamixel.emulated_firmware import Reject, firmware_for
from spot_gripper.dynamixel.emulated_memory import ControlTableMemory


class EmulatorError(RuntimeError):
    """The emulator cannot start, or was asked about a servo it does not have."""


FAULT_KINDS = ('overload', 'overheating', 'motor_encoder', 'electrical_shock',
               'input_voltage', 'no_reply', 'corrupt_reply', 'bus_watchdog', 'stops_answering')
_FAULT_BITS = {'overload': OVERLOAD_BIT, 'overheating': OVERHEATING_BIT, 'motor_encoder': 3,
               'electrical_shock': 4}
_TICKS_PER_S_PER_RPM = TICKS_PER_REV / 60.0
# The operating modes the motor model moves in: following the goal position, or the velocity.
_POSITION_MODES = (OPERATING_MODE_VALUES['position'], OPERATING_MODE_VALUES['extended_position'],
                   OPERATING_MODE_VALUES['current_based_position'])


class EmulatedServo(ControlTableMemory):
    """One emulated servo: its control table and a simple motor, thermal and supply model.

    Access from another thread (a simulated plant) is safe: every public method takes the
    bus lock. Positions are in ticks, loads are fractions of the maximum (-1 ... 1).
    ``model`` is the servo's model number (default: the MX-28 of ``protocol``); ``baud_rate``
    (bps) sets the Baud Rate register (default: the factory value).
    """

    time_constant_s = 0.03
    thermal_time_constant_s = 60.0
    overload_time_s = 1.0

    def __init__(self, servo_id: int, protocol: float, lock: threading.RLock,
                 clock: Callable[[], float], initial_position: float = 2048.0,
                 supply_voltage: float = 12.0, ambient_c: float = 30.0,
                 boot_time_s: float = 0.0, model: int | None = None,
                 baud_rate: int | None = None) -> None:
        try:
            super().__init__(models.resolve(check_protocol(protocol), model), servo_id,
                             baud_rate)
        except ValueError as error:
            raise EmulatorError(str(error)) from None
        self.protocol = self.model.protocol
        self._lock = lock
        self._clock = clock
        self.firmware = firmware_for(self)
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
        self.replies_left: float = math.inf  # replies before it goes silent (stops_answering)
        self.reboots = 0
        self.instructions = 0
        self.watchdog_tripped = False
        self.watchdog_trips = 0
        self.watchdog_tripped_at = math.nan  # clock time of the last trip
        self.overload_for = 0.0
        self._booting_until = -math.inf
        self.trace: list[tuple[float, float, int]] | None = None  # see trace_motion
        now = clock()
        self._last_update = now
        self._last_instruction = now
        self._store(self.table['goal_position'], int(round(self.position)))
        self._refresh_measurements(now)

    # --- the public, thread-safe surface for plants and tests ---------------------------

    @property
    def servo_id(self) -> int:
        """The servo's bus id."""
        with self._lock:
            return self.get('id')

    def register(self, name: str) -> int:
        """Return a register's value (signed where the register is), up to date."""
        with self._lock:
            self.advance()
            return self.get(name)

    def set_register(self, name: str, value: int) -> None:
        """Write a register directly, bypassing access rules (test and plant backdoor)."""
        with self._lock:
            self.put(name, value)
            if name == 'baud_rate':
                self.apply_baud_rate()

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
            return self.get('goal_position')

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

    def trace_motion(self) -> list[tuple[float, float, int]]:
        """Record ``(time s, position ticks, goal ticks)`` per model step, in the list returned."""
        with self._lock:
            self.trace = []
            return self.trace

    def set_external_load(self, fraction: float) -> None:
        """Set the load the mechanism puts on the shaft, fraction of the maximum (-1 ... 1)."""
        with self._lock:
            self.advance()
            self.external_load = max(-1.0, min(1.0, float(fraction)))

    # --- model -------------------------------------------------------------------------

    def _torque_on(self) -> bool:
        return self.firmware.torque_on()

    def _velocity_unit(self) -> float:
        """Return one velocity unit in ticks/s."""
        return self.model.velocity_rpm_per_unit * _TICKS_PER_S_PER_RPM

    def _max_speed(self) -> float:
        """Return the speed limit in ticks/s."""
        return max(self.firmware.speed_limit_units(), 1) * self._velocity_unit()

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
        if self.temperature_c > self.get('temperature_limit'):
            self._raise_error(OVERHEATING_BIT)
        if not self.voltage_ok() and self._shutdown_mask() & (1 << INPUT_VOLTAGE_BIT):
            self._raise_error(INPUT_VOLTAGE_BIT)
        self._refresh_measurements(now)
        if self.trace is not None:
            self.trace.append((now, self.position, self.get('goal_position')))

    def _move(self, dt: float, torque: bool) -> None:
        mode = self.firmware.mode()
        if not torque or self.watchdog_tripped:
            self.velocity = 0.0
            return
        if mode == OPERATING_MODE_VALUES['velocity']:
            self.velocity = self.firmware.goal_velocity_units() * self._velocity_unit()
            self.position += self.velocity * dt
            return
        if mode not in _POSITION_MODES:
            self.velocity = 0.0
            return
        goal = float(self.get('goal_position'))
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
            self.overload_for += dt
            if self.overload_for >= self.overload_time_s:
                self._raise_error(OVERLOAD_BIT)
        else:
            self.overload_for = 0.0

    def voltage_ok(self) -> bool:
        """Return whether the input voltage is within the voltage limits."""
        volts = self._present_voltage()
        unit = 0.1
        return (self.get('min_voltage_limit') * unit <= volts
                <= self.get('max_voltage_limit') * unit)

    def _present_voltage(self) -> float:
        return self.supply_voltage - 0.4 * abs(self.load)

    def _shutdown_mask(self) -> int:
        return self.get('shutdown')

    def _raise_error(self, bit: int) -> None:
        """Latch a hardware error if Shutdown enables it; torque goes off."""
        if not self._shutdown_mask() & (1 << bit):
            return
        self.latched |= 1 << bit
        self.put('torque_enable', 0)
        self.firmware.shut_down()
        self.velocity = 0.0

    def _watchdog_deadline(self) -> float:
        """Return when the Bus Watchdog trips if no instruction comes (inf: not watching)."""
        if 'bus_watchdog' not in self.table or self.watchdog_tripped or not self._torque_on():
            return math.inf
        setting = self.get('bus_watchdog')
        if setting <= 0:
            return math.inf
        return self._last_instruction + setting * BUS_WATCHDOG_UNIT_S

    def _trip_watchdog(self, now: float) -> None:
        self.watchdog_tripped = True
        self.watchdog_trips += 1
        self.watchdog_tripped_at = now
        self.put('bus_watchdog', BUS_WATCHDOG_TRIPPED)
        self.put('goal_position', int(round(self.position)))
        self.velocity = 0.0

    def _refresh_measurements(self, now: float) -> None:
        unit = self._velocity_unit()
        self.firmware.publish(
            position=int(round(self.position)), velocity_units=int(round(self.velocity / unit)),
            load=self.load, voltage_units=int(round(self._present_voltage() * 10)),
            temperature_c=max(0, min(255, int(round(self.temperature_c)))),
            moving=abs(self.velocity) > 10.0 * unit, now=now)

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
        return self.get('status_return_level')

    def error_byte(self, kind: str | None = None) -> int:
        """Return the status packet error byte for a reply (``kind`` names a packet error)."""
        return self.firmware.error_byte(kind)

    def _expand(self, address: int, count: int) -> list[int]:
        """Map a byte range through the indirect data area (2.0); Reject beyond the table."""
        addresses = self.addresses(address, count)
        if addresses is None:
            raise Reject('range')
        return addresses

    def read(self, address: int, count: int) -> bytes:
        """Return ``count`` bytes from ``address`` (through indirect data); may raise Reject."""
        self.advance()
        return bytes(self.memory[a] for a in self._expand(address, count))

    def write(self, address: int, data: bytes) -> None:
        """Apply a WRITE with the control table's rules; raise Reject naming the error."""
        self.advance()
        new_values = {}
        for name, (register, value) in self.touched(self._expand(address, len(data)),
                                                    data).items():
            self._check_access(register)
            self.firmware.check_value(register, value)
            new_values[name] = value
        for name, value in new_values.items():
            self._commit(name, value)

    def _check_access(self, register: Register) -> None:
        if not register.writable:
            raise Reject('access')
        self.firmware.check_access(register)

    def _commit(self, name: str, value: int) -> None:
        if name == 'torque_enable' and value == 1 and self.latched:
            self.firmware.refuse_torque_on()
            return  # ignored (1.0: until Torque Limit is restored)
        if name == 'operating_mode' and value != self.get('operating_mode'):
            for reset in ('profile_velocity', 'profile_acceleration', 'position_p_gain',
                          'position_i_gain', 'position_d_gain', 'velocity_p_gain',
                          'velocity_i_gain', 'goal_pwm', 'goal_current', 'goal_velocity'):
                register = self.table.get(reset)
                if register is None:
                    continue
                self._store(register, register.default or 0)
        if name == 'bus_watchdog':
            if value == 0:
                self.watchdog_tripped = False
            elif self.watchdog_tripped:
                return  # only 0 clears a trip: it keeps reading -1
        if name == 'torque_enable' and value == 1:
            self._last_instruction = self._clock()
        self.put(name, value)
        self.firmware.written(name, value)

    def reboot(self, now: float) -> None:
        """REBOOT: RAM back to defaults, errors cleared, goal = present; boot for a while."""
        for register in self.table.values():
            if not register.eeprom and register.default is not None:
                self._store(register, register.default)
        self.put('goal_position', int(round(self.position)))
        self.latched = 0  # Hardware Error Status (RAM) is back at its default, 0
        self.watchdog_tripped = False
        self.overload_for = 0.0
        self.velocity = 0.0
        self.reboots += 1
        self._booting_until = now + self.boot_time_s
        self._last_instruction = now

    def factory_reset(self, option: int) -> None:
        """FACTORY_RESET: every register to default (0x01 keeps ID, 0x02 keeps ID and baud)."""
        keep = {}
        if option in (0x01, 0x02):
            keep['id'] = self.get('id')
        if option == 0x02:
            keep['baud_rate'] = self.get('baud_rate')
        for register in self.table.values():
            if register.default is not None:
                self._store(register, register.default)
        for name, value in keep.items():
            self.put(name, value)
        self.latched = 0

    def inject(self, kind: str, count: int | None = None) -> None:
        """Inject a fault (see the module docstring); lock held by the caller."""
        self.advance()
        if kind in _FAULT_BITS:
            if kind == 'overheating':
                self.temperature_c = self.get('temperature_limit') + 10.0
            elif kind == 'overload':
                self.overload_for = self.overload_time_s
            self._force_error(_FAULT_BITS[kind])
        elif kind == 'input_voltage':
            self.supply_voltage = self.get('min_voltage_limit') * 0.1 - 2.0
        elif kind == 'no_reply':
            self.no_reply = math.inf if count is None else count
        elif kind == 'stops_answering':
            self.replies_left = 1 if count is None else count
        elif kind == 'corrupt_reply':
            self.corrupt_replies = math.inf if count is None else count
        elif kind == 'bus_watchdog':
            if 'bus_watchdog' not in self.table:
                raise EmulatorError('the bus watchdog exists in Protocol 2.0 only')
            self._trip_watchdog(self._clock())
        else:
            raise EmulatorError(f'unknown fault {kind!r}; expected one of {FAULT_KINDS}')
        self._refresh_measurements(self._clock())

    def _force_error(self, bit: int) -> None:
        """Raise a hardware error as the firmware would, even if Shutdown does not enable it."""
        mask = self._shutdown_mask()
        if not mask & (1 << bit):
            self.put('shutdown', mask | (1 << bit))
            self._raise_error(bit)
            self.put('shutdown', mask)
        else:
            self._raise_error(bit)

    def clear(self, kind: str | None = None, supply_voltage: float = 12.0) -> None:
        """Remove injected communication faults and restore the supply and ambient."""
        if kind in (None, 'no_reply'):
            self.no_reply = 0
        if kind in (None, 'stops_answering'):
            self.replies_left = math.inf
        if kind in (None, 'corrupt_reply'):
            self.corrupt_replies = 0
        if kind in (None, 'input_voltage'):
            self.supply_voltage = supply_voltage
        if kind in (None, 'overheating'):
            self.temperature_c = self.ambient_c
