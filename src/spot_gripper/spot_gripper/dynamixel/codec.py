"""What differs between the protocols, one codec object per bank, built for its servo model.

The bank chooses a codec at construction (:func:`codec_for`) and asks it, never the protocol
number: which registers hold the settings, how a state read is fetched and decoded, what
the status error byte means, how a shut-down servo is recognised and whether a hardware
error is cleared by REBOOT. What a servo has (its effort register and unit, its velocity
unit, a Bus Watchdog, its operating modes and position limit registers) the codec reads from
the model's control table (:attr:`Codec.model`).

- :class:`Protocol2Codec` (MX(2.0) firmware, XM430): the state block (:func:`state_layout2`,
  register 70 and the model's effort register included) is mapped into Indirect Data 1.. so
  one SYNC_READ fetches it for every servo; the Bus Watchdog, where the model has one, is
  armed with torque and cleared at set-up; a hardware error latches register 70 and only
  REBOOT clears it.
- :class:`Protocol1Codec` (legacy firmware): no sync read (and the SDK's bulk read is broken
  there), so one READ per servo of the contiguous block from Torque Enable to Present
  Temperature, decoded by the control table's names; a hardware error is an alarm bit of the
  status error byte, Torque Limit 0 means the alarm shut the servo down, and restoring
  Torque Limit clears it.

Both decode through :meth:`Codec.decode` into one
:class:`~spot_gripper.dynamixel.status.Measurement`.
"""

from collections.abc import Collection

from spot_gripper.dynamixel import control_table as ct
from spot_gripper.dynamixel import models
from spot_gripper.dynamixel.bank_config import BankConfig
from spot_gripper.dynamixel.status import Measurement, ServoStatus
from spot_gripper.dynamixel.transaction import ServoBus


def state_layout2(model: ct.ServoModel) -> tuple[str, ...]:
    """Return the 2.0 state block of ``model``, mapped into Indirect Data 1.. in this order.

    16 bytes on the MX-28(2.0) and the XM430: the effort register is the model's (Present
    Load or Present Current), the Bus Watchdog is there where the model has one.
    """
    watchdog = ('bus_watchdog',) if model.has_bus_watchdog else ()
    return ('hardware_error_status', 'torque_enable', *watchdog, model.effort.register,
            'present_velocity', 'present_position', model.voltage_register,
            'present_temperature')


# The MX-28(2.0)'s state block.
STATE_LAYOUT2: tuple[str, ...] = state_layout2(models.MX28_PROTOCOL2)
# The 1.0 state read: the registers read from the block Torque Enable .. Present Temperature.
STATE_REGISTERS1: tuple[str, ...] = (
    'torque_enable', 'torque_limit', 'present_position', 'present_speed', 'present_load',
    'present_voltage', 'present_temperature',
)


class Codec:
    """The protocol-independent part; a subclass fills in its firmware's differences.

    Attributes
    ----------
    model
        The servos' model (:class:`~.control_table.ServoModel`).
    protocol
        2.0 or 1.0 (the model's).
    table
        The model's control table.
    recovers_by_reboot
        Whether a hardware error is cleared by REBOOT (else by restoring the settings).
    block_address, block_length
        Where the state read starts and how many bytes it takes.

    """

    protocol: float
    recovers_by_reboot: bool
    block_address: int

    def __init__(self, config: BankConfig) -> None:
        self.config = config
        self.model = config.model
        if self.model.protocol != self.protocol:
            raise ValueError(f'the {self.model.label} is not read by the Protocol '
                             f'{self.protocol} codec')
        self.table = self.model.table
        self.voltage_register = self.model.voltage_register
        self._layout = self._state_layout()
        self.block_length = max(offset + self.table[name].size for name, offset in self._layout)
        overload = 1 << ct.OVERLOAD_BIT
        default = self.model.default('shutdown')
        self.shutdown_mask = default | overload if config.shutdown_on_overload \
            else default & ~overload

    # --- what the firmware says --------------------------------------------------------

    def refused(self, error: int) -> bool:
        """Return whether a status error byte says the instruction was refused."""
        raise NotImplementedError

    def status_text(self, error: int) -> str:
        """Describe a status error byte."""
        raise NotImplementedError

    def hardware_fault(self, servo: ServoStatus) -> str:
        """Return the hardware fault of an answering servo in words ('' if none)."""
        raise NotImplementedError

    def fault_conditions(self, bus: ServoBus, servo: ServoStatus) -> list[str]:
        """Read the conditions that keep a servo faulted now; each says what to wait for.

        An MX-28 that shut down stays faulted while its cause lasts (the e-Manual: an
        overheated servo until it has cooled below its Temperature Limit; a supply outside
        the voltage limits until it is back within them), whatever a reboot or a restored
        Torque Limit clears. Read from the servo itself, not the last state read, in one READ
        from Temperature Limit to Present Temperature: a length no other transaction uses, so
        a late reply to an earlier one cannot pass for it. Raises
        :class:`~.transaction.ServoError` if the servo does not answer (and
        :class:`~.transaction.PortLost` if the port is gone).
        """
        names = ('temperature_limit', 'min_voltage_limit', 'max_voltage_limit',
                 self.voltage_register, 'present_temperature')
        registers = {name: self.table[name] for name in names}
        start = min(r.address for r in registers.values())
        block = bus.read_block(servo, start, max(r.address + r.size
                                                 for r in registers.values()) - start)
        value = {name: int.from_bytes(block[r.address - start:r.address - start + r.size],
                                      'little') for name, r in registers.items()}
        problems = []
        temperature, limit = value['present_temperature'], value['temperature_limit']
        if temperature >= limit:
            problems.append(f'temperature {temperature} degC at or over its limit of {limit} '
                            f'degC: wait until it has cooled below {limit} degC')
        volts, low, high = (value[name] * ct.VOLT_PER_UNIT for name in (
            self.voltage_register, 'min_voltage_limit', 'max_voltage_limit'))
        if not low <= volts <= high:
            problems.append(f'input voltage {volts:.1f} V outside its limits {low:.1f}..'
                            f'{high:.1f} V: wait until the supply is back within them')
        return problems

    # --- set-up ------------------------------------------------------------------------

    def eeprom_settings(self, servo: ServoStatus) -> dict[str, int]:
        """Return the EEPROM registers the configuration sets, ``{name: value}``."""
        return {'return_delay_time': self.config.return_delay_us // 2,
                'shutdown': self.shutdown_mask}

    def needs_remap(self, bus: ServoBus, servo: ServoStatus) -> bool:
        """Return whether the state block's address mapping must be written again."""
        return False

    def setup_ram(self, bus: ServoBus, servo: ServoStatus, remap: bool) -> None:
        """Write the RAM settings (lost at every reboot, so also part of a recovery)."""
        raise NotImplementedError

    def shut_down(self, bus: ServoBus, servo: ServoStatus) -> bool:
        """Return whether the servo has cut its torque for a hardware error."""
        raise NotImplementedError

    def arm_watchdog(self, bus: ServoBus, servo: ServoStatus) -> None:
        """Arm the Bus Watchdog before torque on, where the firmware has one."""

    def restore_torque_limit(self, bus: ServoBus, servo: ServoStatus) -> None:
        """Restore Torque Limit before torque on, where the firmware needs it."""

    # --- the state read ----------------------------------------------------------------

    def fetch_states(self, bus: ServoBus,
                     servos: Collection[ServoStatus]) -> dict[int, tuple[bytes, int]]:
        """Read the servos' state blocks; return ``{id: (block, error byte)}`` of the answers."""
        raise NotImplementedError

    def decode(self, block: bytes, error: int) -> Measurement:
        """Decode a state block (and the status error byte) into a measurement."""
        values = {}
        for name, offset in self._layout:
            register = self.table[name]
            raw = int.from_bytes(block[offset:offset + register.size], 'little')
            values[name] = ct.to_signed(raw, register.size) if register.signed else raw
        return self._measurement(values, error)

    def _state_layout(self) -> tuple[tuple[str, int], ...]:
        """Return ``(register name, offset in the block)`` of the state read."""
        raise NotImplementedError

    def _measurement(self, values: dict[str, int], error: int) -> Measurement:
        raise NotImplementedError

    def _units(self, hardware_error: int, torque_enabled: bool, values: dict[str, int],
               velocity: int, load: int, voltage: int) -> Measurement:
        """Build a measurement from register units (signed velocity and load)."""
        return Measurement(
            hardware_error=hardware_error, torque_enabled=torque_enabled,
            position_ticks=float(values['present_position']),
            velocity_rad_s=self.model.velocity_to_rad_s(velocity),
            load_fraction=self.model.effort.fraction(load), voltage_v=voltage * ct.VOLT_PER_UNIT,
            temperature_c=float(values['present_temperature']),
            bus_watchdog_tripped=values.get('bus_watchdog', 0) < 0)


class Protocol2Codec(Codec):
    """Protocol 2.0: indirect-address SYNC_READ, register 70, the Bus Watchdog if any."""

    protocol = ct.PROTOCOL_2
    recovers_by_reboot = True
    block_address = ct.INDIRECT_DATA_START

    def __init__(self, config: BankConfig) -> None:
        self.layout = state_layout2(config.model)
        super().__init__(config)
        self.indirect_map = [self.table[name].address + k for name in self.layout
                             for k in range(self.table[name].size)]

    def refused(self, error: int) -> bool:  # noqa: D102 - see Codec
        return bool(error & 0x7F)  # the alert bit alone is not a refusal

    def status_text(self, error: int) -> str:  # noqa: D102 - see Codec
        return ct.status_error_text(error)

    def hardware_fault(self, servo: ServoStatus) -> str:  # noqa: D102 - see Codec
        if servo.hardware_error:
            return 'hardware error ' + ', '.join(servo.error_names(self.protocol))
        return ''

    def eeprom_settings(self, servo: ServoStatus) -> dict[str, int]:  # noqa: D102
        settings = super().eeprom_settings(servo)
        settings['operating_mode'] = self.model.operating_modes[self.config.operating_mode]
        if self.config.operating_mode == 'position':
            low, high = servo.require_transmission().tick_range()
            low_register, high_register = self.model.position_limits
            settings[low_register] = low
            settings[high_register] = high
        return settings

    def needs_remap(self, bus: ServoBus, servo: ServoStatus) -> bool:
        """Return whether the indirect addresses do not hold the state layout."""
        current = bus.read_block(servo, ct.INDIRECT_ADDRESS_START, 2 * len(self.indirect_map))
        return [int.from_bytes(current[2 * i:2 * i + 2], 'little')
                for i in range(len(self.indirect_map))] != self.indirect_map

    def setup_ram(self, bus: ServoBus, servo: ServoStatus, remap: bool) -> None:  # noqa: D102
        bus.write(servo, 'status_return_level', 2)
        if remap:
            for slot, address in enumerate(self.indirect_map):
                bus.write(servo, f'indirect_address_{slot + 1}', address)
        bus.write(servo, 'profile_acceleration',
                  ct.rad_s2_to_acceleration(self.config.profile_acceleration))
        bus.write(servo, 'profile_velocity',
                  self.model.rad_s_to_velocity(self.config.profile_velocity))
        if self.model.has_bus_watchdog:
            bus.write(servo, 'bus_watchdog', 0)  # cleared (a trip too); armed with torque

    def shut_down(self, bus: ServoBus, servo: ServoStatus) -> bool:
        """Return whether Hardware Error Status (70) is not 0."""
        return bool(bus.read(servo, 'hardware_error_status'))

    def arm_watchdog(self, bus: ServoBus, servo: ServoStatus) -> None:
        """Arm the Bus Watchdog; a tripped one (goal registers read-only) is cleared first."""
        if not self.model.has_bus_watchdog:
            return
        if bus.read(servo, 'bus_watchdog') < 0:
            bus.write(servo, 'bus_watchdog', 0)
        bus.write(servo, 'bus_watchdog', ct.bus_watchdog_units(self.config.bus_watchdog_s))

    def fetch_states(self, bus: ServoBus,  # noqa: D102 - see Codec
                     servos: Collection[ServoStatus]) -> dict[int, tuple[bytes, int]]:
        return bus.sync_read(servos, self.block_address, self.block_length)

    def _state_layout(self) -> tuple[tuple[str, int], ...]:
        layout, offset = [], 0
        for name in self.layout:
            layout.append((name, offset))
            offset += self.table[name].size
        return tuple(layout)

    def _measurement(self, values: dict[str, int], error: int) -> Measurement:
        return self._units(values['hardware_error_status'], values['torque_enable'] == 1,
                           values, values['present_velocity'],
                           values[self.model.effort.register], values[self.voltage_register])


class Protocol1Codec(Codec):
    """The legacy firmware: a READ per servo, alarm bits, Torque Limit as the shutdown."""

    protocol = ct.PROTOCOL_1
    recovers_by_reboot = False

    def __init__(self, config: BankConfig) -> None:
        self.block_address = config.model.table[STATE_REGISTERS1[0]].address
        super().__init__(config)

    def refused(self, error: int) -> bool:  # noqa: D102 - see Codec
        return bool(error & ~ct.PROTOCOL1_HARDWARE_MASK & 0x7F)

    def status_text(self, error: int) -> str:  # noqa: D102 - see Codec
        return ', '.join(ct.error_names(error, self.protocol)) or 'no error'

    def hardware_fault(self, servo: ServoStatus) -> str:
        """Return the alarm bits that the Alarm Shutdown register makes cut torque."""
        shutdown = servo.hardware_error & self.shutdown_mask
        if shutdown:
            return 'alarm ' + ', '.join(ct.error_names(shutdown, self.protocol))
        return ''

    def eeprom_settings(self, servo: ServoStatus) -> dict[str, int]:  # noqa: D102
        low, high = servo.require_transmission().tick_range()
        low_register, high_register = self.model.position_limits
        return {**super().eeprom_settings(servo), low_register: low, high_register: high,
                'status_return_level': 2}

    def setup_ram(self, bus: ServoBus, servo: ServoStatus, remap: bool) -> None:  # noqa: D102
        bus.write(servo, 'moving_speed',
                  min(1023, self.model.rad_s_to_velocity(self.config.profile_velocity)))
        self.restore_torque_limit(bus, servo)

    def shut_down(self, bus: ServoBus, servo: ServoStatus) -> bool:
        """Return whether Torque Limit is 0 (the alarm shutdown)."""
        return bus.read(servo, 'torque_limit') == 0

    def restore_torque_limit(self, bus: ServoBus, servo: ServoStatus) -> None:
        """Set Torque Limit back to Max Torque (which also clears a resolved alarm)."""
        bus.write(servo, 'torque_limit', bus.read(servo, 'max_torque'))

    def fetch_states(self, bus: ServoBus,  # noqa: D102 - see Codec
                     servos: Collection[ServoStatus]) -> dict[int, tuple[bytes, int]]:
        replies = {}
        for servo in servos:
            reply = bus.read_once(servo, self.block_address, self.block_length)
            if reply is not None:
                replies[servo.servo_id] = reply
        return replies

    def _state_layout(self) -> tuple[tuple[str, int], ...]:
        return tuple((name, self.table[name].address - self.block_address)
                     for name in STATE_REGISTERS1)

    def _measurement(self, values: dict[str, int], error: int) -> Measurement:
        return self._units(error & ct.PROTOCOL1_HARDWARE_MASK,
                           values['torque_enable'] == 1 and values['torque_limit'] > 0, values,
                           ct.from_direction_bit(values['present_speed']),
                           ct.from_direction_bit(values['present_load']),
                           values['present_voltage'])


def codec_for(config: BankConfig) -> Codec:
    """Return the codec of the configured model's protocol."""
    codecs = {codec.protocol: codec for codec in (Protocol2Codec, Protocol1Codec)}
    return codecs[config.model.protocol](config)
