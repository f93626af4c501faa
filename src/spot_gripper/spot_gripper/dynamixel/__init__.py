"""The actuator bank over dynamixel-sdk, the servo models, the bus tools, and a bus emulator.

- :mod:`.control_table`: what a control table is made of (:class:`~.control_table.Register`,
  :class:`~.control_table.ServoModel`), protocol constants, units, sign extension.
- :mod:`.models`: one module per servo model, keyed by model number (MX-28 on Protocol 2.0
  and 1.0, XM430-W350).
- :mod:`.packets`: Protocol 2.0/1.0 framing (CRC-16, stuffing, checksum), used by the emulator.
- :mod:`.transmission`: joint-equivalent radians <-> servo ticks.
- :mod:`.watchdog`: the command watchdog.
- The driver, :class:`~.bank.ActuatorBank` (:mod:`.bank`, the facade) over
  :mod:`.bank_config` (the configuration), :mod:`.transaction` (the SDK's transactions:
  lock, retry, typed errors), :mod:`.codec` (one codec per protocol, reading the model's
  table), :mod:`.audit` (the settings it refuses), :mod:`.status` (what is known per servo),
  :mod:`.recovery` and :mod:`.supervisor` (fault handling and the recovery policy);
  :mod:`.port` (the locked port).
- The bus tools: :mod:`.scan` (``spot-gripper servo-scan``) and :mod:`.audit`
  (``spot-gripper servo-audit``).
- The emulator, :class:`~.emulator.Mx28BusEmulator` (:mod:`.emulator`, the pty transport)
  over :mod:`.emulator_dispatch` (instruction handling), :mod:`.emulated_servo` (the servo
  model), :mod:`.emulated_memory` (its control-table memory) and :mod:`.emulated_firmware`
  (each firmware's control-table rules).
"""
