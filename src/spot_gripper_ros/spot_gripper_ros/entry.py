"""The entry points of the node executables and ``composed`` (``ros2 run spot_gripper_ros NAME``).

Importing this module takes SIGINT and SIGTERM at once (:data:`~spot_gripper_ros.stop_signals.
PROCESS_STOP`), before the node's module and rclpy are imported, then each entry point imports
its module and runs its ``main()``: a signal during those imports (a launch stopped just after
it started) ends the start with exit 0 instead of a ``KeyboardInterrupt`` traceback. Only the
executables import this module.
"""

import importlib

from spot_gripper_ros.stop_signals import PROCESS_STOP

PROCESS_STOP.install()

#: the executables whose entry point is here (the modules of the package with a main())
EXECUTABLES = ('phasespace_bridge', 'joint_estimator', 'joint_controller', 'actuator_bank',
               'mock_hardware', 'maneuver', 'recorder', 'composed')


def _main(module: str) -> None:
    importlib.import_module(f'spot_gripper_ros.{module}').main()


def phasespace_bridge() -> None:
    """Run ``phasespace_bridge``."""
    _main('phasespace_bridge')


def joint_estimator() -> None:
    """Run ``joint_estimator``."""
    _main('joint_estimator')


def joint_controller() -> None:
    """Run ``joint_controller``."""
    _main('joint_controller')


def actuator_bank() -> None:
    """Run ``actuator_bank``."""
    _main('actuator_bank')


def mock_hardware() -> None:
    """Run ``mock_hardware``."""
    _main('mock_hardware')


def maneuver() -> None:
    """Run ``maneuver``."""
    _main('maneuver')


def recorder() -> None:
    """Run ``recorder``."""
    _main('recorder')


def composed() -> None:
    """Run ``composed``."""
    _main('composed')
