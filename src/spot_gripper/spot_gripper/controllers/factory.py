"""Building controllers from a type name and parameters, and from ``joint_controller`` files.

A ``joint_controller`` parameter file (``config/controllers/*.yaml``)::

    joint_controller:
      ros__parameters:
        joints: [left_proximal]          # the joints that get a controller
        enabled: true                    # global ON/OFF (off: reference passed through)
        debug: false                     # per-joint state topics
        left_proximal:
          type: indirect                 # none | pid | indirect | l1
          enabled: true                  # this joint's ON/OFF
          limits: {command_min: -2.0, command_max: 0.5, command_rate_max: 5.0, max_dt: 0.5}
          none: {transfer_time: 0.5}
          pid: {kp: 0.5, ki: 0.9, kd: 0.15}
          indirect: {k1: 2.0, k2: 1.0, ...}
          l1: {gamma: 2.5, k: 1.0, ...}

Every section present is validated (so a switch at run time to another type cannot meet a bad
value); missing keys take the defaults of the law's specs. The L1 stability condition is
enforced for the active type only: a switch to ``l1`` is refused when it fails (unless
``l1.allow_unstable``). Sections for gripper joints not in
``joints`` are allowed (one file may describe all four) and validated too.
"""

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
import os
from typing import Any

from spot_gripper.config import ConfigError, load_yaml, node_parameters
from spot_gripper.controllers.base import SAFETY_SPECS, Controller
from spot_gripper.controllers.indirect import IndirectAdaptive
from spot_gripper.controllers.l1 import L1Adaptive
from spot_gripper.controllers.passthrough import PassThrough
from spot_gripper.controllers.pid import Pid
from spot_gripper.joints import GRIPPER_JOINTS
from spot_gripper.schema import ParamSpec, check_params
from spot_gripper.topics import CONTROLLERS as CONTROLLER_TYPES

LAWS: dict[str, type[Controller]] = {
    'none': PassThrough, 'pid': Pid, 'indirect': IndirectAdaptive, 'l1': L1Adaptive,
}
NODE_NAME = 'joint_controller'

#: Node-level keys of a ``joint_controller`` file (besides the joint sections).
NODE_SPECS: dict[str, ParamSpec] = {
    'enabled': ParamSpec(bool, True, 'global ON/OFF switch; off passes the reference through'),
    'debug': ParamSpec(bool, False, 'publish each joint\'s controller state on '
                       '~/<joint>/state'),
    'diagnostics_period': ParamSpec(float, 1.0, 'period of /diagnostics (s)', minimum=0.0,
                                    min_open=True),
}
#: Joint-level keys besides the per-type sections and ``limits``.
JOINT_SPECS: dict[str, ParamSpec] = {
    'type': ParamSpec(str, 'none', 'control law: ' + ' | '.join(CONTROLLER_TYPES),
                      choices=CONTROLLER_TYPES),
    'enabled': ParamSpec(bool, True, 'this joint\'s ON/OFF switch (off: reference passed '
                         'through)'),
}
_ROS_KEYS = frozenset({'use_sim_time', 'start_type_description_service'})


def law_specs(kind: str) -> dict[str, ParamSpec]:
    """Return the parameter specs of law ``kind`` (without the shared safety keys)."""
    return dict(_law(kind).SPECS)


def _law(kind: str, where: str = 'type') -> type[Controller]:
    if kind not in LAWS:
        raise ConfigError(f'key {where!r}: unknown controller type {kind!r}; expected one of '
                          f'{list(CONTROLLER_TYPES)}')
    return LAWS[kind]


def make_controller(kind: str, params: Mapping[str, Any] | None = None,
                    where: str = '') -> Controller:
    """Return a controller of type ``kind`` built from ``params``.

    ``params`` holds the law's keys (e.g. ``{'kp': 0.5, 'ki': 0.9, 'kd': 0.15}``) and any of
    the shared safety keys (``command_min``, ``command_max``, ``command_rate_max``,
    ``max_dt``); missing keys take their defaults. Raises :class:`ConfigError` naming unknown
    keys and out-of-range values (prefixed by ``where``, default the type name), and for an L1
    configuration that fails the stability condition unless ``allow_unstable`` is true.
    """
    return _law(kind)(params, where or kind)


@dataclass
class JointSettings:
    """One joint's section of a ``joint_controller`` file, validated and complete."""

    type: str
    enabled: bool
    limits: dict[str, Any]
    laws: dict[str, dict[str, Any]] = field(default_factory=dict)

    def params(self, kind: str | None = None) -> dict[str, Any]:
        """Return the parameter dictionary of law ``kind`` (default: the active one)."""
        return {**self.laws[kind or self.type], **self.limits}

    def build(self, joint: str, kind: str | None = None) -> Controller:
        """Return law ``kind`` (default: the active one) of ``joint``: a law from a file.

        The one way a law is built from a parameter file; raises :class:`ConfigError` (e.g.
        for an ``l1`` section that fails the stability condition).
        """
        kind = kind or self.type
        return make_controller(kind, self.params(kind), f'{joint}.{kind}')


@dataclass
class ControllerFile:
    """A validated ``joint_controller`` parameter set."""

    joints: list[str]
    node: dict[str, Any]
    settings: dict[str, JointSettings]


def parse_controller_parameters(params: Mapping[str, Any], source: str = '') -> ControllerFile:
    """Validate the ``ros__parameters`` of a ``joint_controller`` (nested mapping).

    Raises :class:`ConfigError` naming the key path of the first problem.
    """
    prefix = f'{source}: ' if source else ''
    try:
        return _parse(params)
    except ConfigError as error:
        raise ConfigError(f'{prefix}{error}') from error


def _parse(params: Mapping[str, Any]) -> ControllerFile:
    joints = params.get('joints', ['left_proximal'])
    if (not isinstance(joints, list) or not joints
            or not all(isinstance(j, str) for j in joints)):
        raise ConfigError(f"key 'joints' must be a non-empty list of joint names, got "
                          f'{joints!r}')
    for joint in joints:
        if joint not in GRIPPER_JOINTS:
            raise ConfigError(f"key 'joints': unknown gripper joint {joint!r}; expected some "
                              f'of {list(GRIPPER_JOINTS)}')
    if len(set(joints)) != len(joints):
        raise ConfigError(f"key 'joints' lists a joint twice: {joints!r}")
    allowed = set(NODE_SPECS) | {'joints'} | set(GRIPPER_JOINTS) | _ROS_KEYS
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise ConfigError(f'unknown key(s) {", ".join(unknown)}; allowed: joints, '
                          f'{", ".join(sorted(NODE_SPECS))} and the gripper joints '
                          f'{list(GRIPPER_JOINTS)}')
    node = check_params(NODE_SPECS, {k: v for k, v in params.items() if k in NODE_SPECS})
    settings = {}
    for joint in GRIPPER_JOINTS:
        section = params.get(joint)
        if section is None:
            if joint in joints:
                section = {}
            else:
                continue
        settings[joint] = parse_joint_section(section, joint)
    return ControllerFile(list(joints), node, settings)


def parse_joint_section(section: Any, joint: str) -> JointSettings:
    """Validate one joint's section (``type``, ``enabled``, ``limits``, per-type sections)."""
    if not isinstance(section, Mapping):
        raise ConfigError(f'key {joint!r} must be a mapping, got {section!r}')
    allowed = set(JOINT_SPECS) | {'limits'} | set(CONTROLLER_TYPES)
    unknown = sorted(set(section) - allowed)
    if unknown:
        names = ', '.join(f'{joint}.{k}' for k in unknown)
        raise ConfigError(f'unknown key(s) {names}; allowed: {sorted(allowed)}')
    top = check_params(JOINT_SPECS, {k: section[k] for k in JOINT_SPECS if k in section}, joint)
    limits_section = section.get('limits', {})
    if not isinstance(limits_section, Mapping):
        raise ConfigError(f'key {joint + ".limits"!r} must be a mapping')
    limits = check_params(SAFETY_SPECS, limits_section, f'{joint}.limits')
    laws = {}
    for kind in CONTROLLER_TYPES:
        law_section = section.get(kind, {})
        if not isinstance(law_section, Mapping):
            raise ConfigError(f'key {joint}.{kind!r} must be a mapping')
        laws[kind] = check_params(LAWS[kind].SPECS, law_section, f'{joint}.{kind}')
    settings = JointSettings(top['type'], top['enabled'], limits, laws)
    # build every law once: relations between keys are checked here for every section; the
    # L1 stability condition only for an active l1 section (an inactive one is checked when
    # the joint is switched to l1, and `spot-gripper l1-check` reports it in any case)
    for kind in CONTROLLER_TYPES:
        params = settings.params(kind)
        if kind == 'l1' and settings.type != 'l1':
            params['allow_unstable'] = True
        make_controller(kind, params, f'{joint}.{kind}')
    return settings


def read_controller_file(path: str | os.PathLike) -> ControllerFile:
    """Load and validate a ``joint_controller`` parameter file."""
    document = load_yaml(path)
    params = node_parameters(document, NODE_NAME, str(path))
    return parse_controller_parameters(params, str(path))


def read_joint_settings(path: str | os.PathLike, joint: str,
                        kind: str | None = None) -> JointSettings:
    """Return the validated settings of ``joint`` in a ``joint_controller`` file.

    ``kind``, when given, replaces the file's ``type`` (so one file serves every law, as
    ``spot-gripper simulate --controller K --params FILE`` uses it); the law it selects is
    built once here, so an ``l1`` section failing the stability condition is refused.
    Raises :class:`ConfigError` naming the file and the problem.
    """
    parsed = read_controller_file(path)
    if joint not in parsed.settings:
        raise ConfigError(f'{path}: no controller for joint {joint!r} (joints: '
                          f'{parsed.joints})')
    settings = parsed.settings[joint]
    if kind is not None and kind != settings.type:
        _law(kind, f'{joint}.type')
        settings = replace(settings, type=kind)
        settings.build(joint)
    return settings


def controller_from_file(path: str | os.PathLike, joint: str) -> Controller:
    """Return the controller a parameter file configures for ``joint``."""
    return read_joint_settings(path, joint).build(joint)
