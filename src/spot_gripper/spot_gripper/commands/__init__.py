"""Subcommands of the ``spot-gripper`` command, one module each.

Each module defines ``add_arguments(parser)`` and ``run(args) -> int`` (the exit status);
:mod:`spot_gripper.cli` lists them. A subcommand prints a table by default, one JSON object
with ``--json``. Two modules are shared by all: :mod:`~spot_gripper.commands.options` (the
checked option types and the failures a command raises) and
:mod:`~spot_gripper.commands.outputs` (where and how a command writes).
"""
