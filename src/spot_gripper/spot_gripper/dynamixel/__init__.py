"""MX-28 actuator bank over dynamixel-sdk, control tables, units, and a bus emulator.

- :mod:`.control_table`: both firmwares' control tables, units, sign extension.
- :mod:`.packets`: Protocol 2.0/1.0 framing (CRC-16, stuffing, checksum), used by the emulator.
- :mod:`.transmission`: joint-equivalent radians <-> servo ticks.
- :mod:`.watchdog`: the command watchdog.
- :mod:`.bank`: the driver (:class:`~.bank.ActuatorBank`), over dynamixel-sdk.
- :mod:`.emulator`: :class:`~.emulator.Mx28BusEmulator`, MX-28 servos on a pseudo-terminal.
"""
