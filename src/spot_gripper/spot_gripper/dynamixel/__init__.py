"""MX-28 actuator bank over dynamixel-sdk, control tables, units, and a bus emulator.

- :mod:`.control_table`: both firmwares' control tables, units, sign extension.
- :mod:`.packets`: Protocol 2.0/1.0 framing (CRC-16, stuffing, checksum), used by the emulator.
- :mod:`.transmission`: joint-equivalent radians <-> servo ticks.
- :mod:`.watchdog`: the command watchdog.
- The driver, :class:`~.bank.ActuatorBank` (:mod:`.bank`, the facade) over
  :mod:`.bank_config` (the configuration), :mod:`.transaction` (the SDK's transactions:
  lock, retry, typed errors), :mod:`.codec` (one codec per protocol), :mod:`.status` (what
  is known per servo), :mod:`.recovery` and :mod:`.supervisor` (fault handling and the
  recovery policy).
- The emulator, :class:`~.emulator.Mx28BusEmulator` (:mod:`.emulator`, the pty transport)
  over :mod:`.emulator_dispatch` (instruction handling), :mod:`.emulated_servo` (the servo
  model) and :mod:`.emulated_firmware` (each firmware's control-table rules).
"""
