"""Subcommands of the ``spot-gripper`` command, one module each.

Each module defines ``add_arguments(parser)`` and ``run(args) -> int`` (the exit status);
:mod:`spot_gripper.cli` lists them. A subcommand prints a table by default, one JSON object
with ``--json``.
"""
