"""The per-joint control laws: one small interface, four implementations, one factory.

- :class:`Controller`: ``update(reference, measurement, dt) -> command`` (radians; the command
  is the CSTM input as a joint-equivalent angle), ``reset()``, ``initialize(reference,
  measurement, command)`` for bumpless starts, ``state()`` for introspection, ``configure()``
  for live gain changes. The safety layer (limits, rate limit, holds on NaN or stale samples)
  lives in the base class, once, for every law.
- Laws: ``none`` (:class:`PassThrough`), ``pid`` (:class:`Pid`), ``indirect``
  (:class:`IndirectAdaptive`, Eqs. 7-25), ``l1`` (:class:`L1Adaptive`, Eqs. 26-46).
- :func:`make_controller`; from a file: :func:`read_joint_settings` (a joint's settings),
  :meth:`JointSettings.build` (its law), :func:`controller_from_file`.
- :class:`~.loop.JointLoop`: the one sequencer of a joint's law (start, holds, switches).
- :mod:`.stability`: the L1 condition ``||G||_L1 L < 1`` (Eqs. 47-51).
"""

from spot_gripper.controllers.base import SAFETY_SPECS, Controller
from spot_gripper.controllers.factory import (
    CONTROLLER_TYPES,
    JOINT_SPECS,
    LAWS,
    NODE_SPECS,
    ControllerFile,
    JointSettings,
    controller_from_file,
    make_controller,
    parse_controller_parameters,
    read_controller_file,
    read_joint_settings,
)
from spot_gripper.controllers.indirect import IndirectAdaptive
from spot_gripper.controllers.l1 import L1Adaptive, condition_for
from spot_gripper.controllers.passthrough import PassThrough
from spot_gripper.controllers.pid import Pid
from spot_gripper.schema import ParamSpec

__all__ = [
    'CONTROLLER_TYPES', 'JOINT_SPECS', 'LAWS', 'NODE_SPECS', 'SAFETY_SPECS', 'Controller',
    'ControllerFile', 'IndirectAdaptive', 'JointSettings', 'L1Adaptive', 'ParamSpec',
    'PassThrough', 'Pid', 'condition_for', 'controller_from_file',
    'make_controller', 'parse_controller_parameters',
    'read_controller_file', 'read_joint_settings',
]
