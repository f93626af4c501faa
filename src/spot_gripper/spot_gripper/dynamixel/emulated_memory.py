"""An emulated servo's control-table memory: the bytes of its model's table, by name.

:class:`ControlTableMemory` stores the registers of a
:class:`~spot_gripper.dynamixel.control_table.ServoModel` (factory values at start, the id
and baud given), maps a byte range through the Indirect Data area where the model has one,
and turns the bytes of a WRITE into the registers it touches. No rules live here: what may be
written when is the firmware's (:mod:`.emulated_firmware`), what a value does the servo's
(:mod:`.emulated_servo`). The Baud Rate register is the rate the servo listens at
(:meth:`ControlTableMemory.hears`); a new one takes effect after the status packet that
confirms it (:meth:`ControlTableMemory.apply_baud_rate`), as the e-Manual says.
"""

from spot_gripper.dynamixel.control_table import (
    INDIRECT_COUNT,
    INDIRECT_DATA_START,
    Register,
    ServoModel,
    to_signed,
    to_unsigned,
)


class ControlTableMemory:
    """The control table of one emulated servo of ``model`` (callers hold the bus lock).

    ``baud_rate`` (bps) sets the Baud Rate register (default: the factory value); a rate the
    model does not have raises ValueError.
    """

    def __init__(self, model: ServoModel, servo_id: int, baud_rate: int | None = None) -> None:
        self.model = model
        self.table = model.table
        self._indirect = model.has_indirect
        self._by_address: dict[int, Register] = {}
        for register in self.table.values():
            for offset in range(register.size):
                self._by_address[register.address + offset] = register
        self.memory = bytearray(model.table_size)
        for register in self.table.values():
            self._store(register, register.default or 0)
        self.put('id', servo_id)
        if baud_rate is not None:
            value = model.baud_register(baud_rate)
            if value is None:
                raise ValueError(f'the {model.label} has no baud rate {baud_rate}; it has '
                                 f'{sorted(model.baud_rates.values())}')
            self.put('baud_rate', value)
        self.listening_baud = model.baud_rates.get(self.get('baud_rate'))

    def _store(self, register: Register, value: int) -> None:
        raw = to_unsigned(int(value), register.size) if register.signed else int(value)
        raw &= (1 << (8 * register.size)) - 1
        self.memory[register.address:register.address + register.size] = \
            raw.to_bytes(register.size, 'little')

    def _load(self, register: Register) -> int:
        raw = int.from_bytes(self.memory[register.address:register.address + register.size],
                             'little')
        return to_signed(raw, register.size) if register.signed else raw

    def get(self, name: str) -> int:
        """Return a register's stored value (signed where the register is)."""
        return self._load(self.table[name])

    def put(self, name: str, value: int) -> None:
        """Store a register's value, no rules applied."""
        self._store(self.table[name], value)

    def hears(self, line_baud: int | None) -> bool:
        """Return whether the servo hears a line at ``line_baud`` bps (None: any rate)."""
        return line_baud is None or line_baud == self.listening_baud

    def apply_baud_rate(self) -> None:
        """Listen at the Baud Rate register's rate from now on."""
        self.listening_baud = self.model.baud_rates.get(self.get('baud_rate'))

    def addresses(self, address: int, count: int) -> list[int] | None:
        """Map a byte range through the Indirect Data area; None if it leaves the table."""
        if address < 0 or count < 0 or address + count > len(self.memory):
            return None
        mapped = []
        indirect = range(INDIRECT_DATA_START, INDIRECT_DATA_START + INDIRECT_COUNT)
        for a in range(address, address + count):
            if self._indirect and a in indirect:
                pointer = self.get(f'indirect_address_{a - INDIRECT_DATA_START + 1}')
                if pointer < len(self.memory) and pointer not in indirect:
                    mapped.append(pointer)
                    continue
            mapped.append(a)
        return mapped

    def touched(self, addresses: list[int], data: bytes) -> dict[str, tuple[Register, int]]:
        """Return ``{name: (register, new value)}`` that writing ``data`` there would leave.

        Bytes at reserved addresses are ignored; a register partly written keeps its other
        bytes.
        """
        raw: dict[str, tuple[Register, bytearray]] = {}
        for target, byte in zip(addresses, data, strict=True):
            register = self._by_address.get(target)
            if register is None:
                continue
            if register.name not in raw:
                current = self.memory[register.address:register.address + register.size]
                raw[register.name] = (register, bytearray(current))
            raw[register.name][1][target - register.address] = byte
        values = {}
        for name, (register, data_bytes) in raw.items():
            value = int.from_bytes(data_bytes, 'little')
            values[name] = (register, to_signed(value, register.size) if register.signed
                            else value)
        return values
