"""Building controllers from a type name and parameters, and from ``joint_controller`` files.

A ``joint_controller`` parameter file (``config/controllers/*.yaml``)::

    joint_controller:
      ros__parameters:
        joints: [left_proximal]          # the joints that get a controller
        enabled: true                    # global ON/OFF (off: reference passed through)
        debug: false                     # per-joint state topics
        left_proximal:
          type: pid                      # none | pid | indirect | l1
          enabled: true                  # this joint's ON/OFF
          limits: {command_min: -1.75, command_max: 0.5, command_rate_max: 5.0, max_dt: 0.5,
                   state_timeout_s: 0.25, lag_max: 0.3, lag_time_s: 0.5}
          supervisor: {enabled: true, armed: true, fallback: pid, ...}   # the monitors
          pid: {kp: 0.5, ki: 0.9, kd: 0.15}

Every key is described once, in :data:`CONTROLLER_SCHEMA` (the node's keys and, per joint,
``type``, ``enabled``, ``limits.<key>`` of :data:`LIMIT_SPECS`, ``supervisor.<key>`` of
:data:`~.supervisor.SUPERVISOR_SPECS` and ``<law>.<key>`` of every law's ``SPECS``, which
hold the laws' defaults and ranges). A file need carry only its own
law's section: every other law takes its defaults (the paper's gains), so a switch at run time
to another type runs the paper's law. Every key present is validated, missing keys take their
defaults, and each law is built once (relations between its keys); the L1 stability
condition is enforced for the active type only: a switch to ``l1`` is refused when it fails
(unless ``l1.allow_unstable``). Sections for gripper joints not in ``joints`` are allowed (one
file may describe all four) and validated too.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
import os
from typing import Any

from spot_gripper.config import ConfigError, flatten, load_yaml, node_parameters
from spot_gripper.controllers.base import LIMIT_SPECS, BatchLaw, Controller
from spot_gripper.controllers.indirect import IndirectAdaptive
from spot_gripper.controllers.l1 import L1Adaptive
from spot_gripper.controllers.passthrough import PassThrough
from spot_gripper.controllers.pid import Pid
from spot_gripper.controllers.supervisor import SUPERVISOR_SPECS
from spot_gripper.joints import GRIPPER_JOINTS
from spot_gripper.schema import NodeSchema, ParamSpec, section
from spot_gripper.topics import CONTROLLERS as CONTROLLER_TYPES

LAWS: dict[str, type[Controller]] = {
    'none': PassThrough, 'pid': Pid, 'indirect': IndirectAdaptive, 'l1': L1Adaptive,
}
NODE_NAME = 'joint_controller'

#: Node-level keys of a ``joint_controller`` file (besides the joint sections).
NODE_SPECS: dict[str, ParamSpec] = {
    'joints': ParamSpec('strings', ['left_proximal'], 'gripper joints to control, in command '
                        'order', choices=GRIPPER_JOINTS, read_only=True, non_empty=True,
                        unique=True),
    'enabled': ParamSpec(bool, True, 'global ON/OFF switch; off passes the reference through'),
    'debug': ParamSpec(bool, False, 'publish each joint\'s controller state on '
                       '~/<joint>/state'),
    'diagnostics_period': ParamSpec(float, 1.0, 'period of /diagnostics (s)', minimum=0.0,
                                    min_open=True, read_only=True),
}
#: Joint-level keys besides the per-type sections and ``limits``.
JOINT_SPECS: dict[str, ParamSpec] = {
    'type': ParamSpec(str, 'none', 'control law: ' + ' | '.join(CONTROLLER_TYPES),
                      choices=CONTROLLER_TYPES),
    'enabled': ParamSpec(bool, True, 'this joint\'s ON/OFF switch (off: reference passed '
                         'through)'),
}

#: Every parameter of the ``joint_controller`` node; per joint: ``type``, ``enabled``,
#: ``limits.<key>``, ``supervisor.<key>`` and ``<law>.<key>`` for every law (all of them
#: change at run time).
CONTROLLER_SCHEMA = NodeSchema(NODE_NAME, NODE_SPECS, {
    **JOINT_SPECS,
    **{f'limits.{key}': spec for key, spec in LIMIT_SPECS.items()},
    **{f'supervisor.{key}': spec for key, spec in SUPERVISOR_SPECS.items()},
    **{f'{kind}.{key}': spec for kind in CONTROLLER_TYPES
       for key, spec in LAWS[kind].SPECS.items()},
})


def _law(kind: str, where: str = 'type') -> type[Controller]:
    if kind not in LAWS:
        raise ConfigError(f'key {where!r}: unknown controller type {kind!r}; expected one of '
                          f'{list(CONTROLLER_TYPES)}')
    return LAWS[kind]


def batch_groups(kinds: Sequence[str], controllers: Sequence[Controller], dt: float
                 ) -> list[tuple[slice, BatchLaw]]:
    """Return the vectorised twins of laws ordered by kind, as contiguous column groups.

    ``kinds`` and ``controllers`` give each column's law (ordered as :data:`LAWS`); a law
    without a twin raises :class:`ValueError`.
    """
    groups = []
    begin = 0
    for kind, law in LAWS.items():
        count = sum(1 for k in kinds if k == kind)
        if count:
            if law.twin is None:
                raise ValueError(f'the batch simulation has no vectorised twin of {kind}')
            sl = slice(begin, begin + count)
            groups.append((sl, law.twin(controllers[sl], dt)))
            begin += count
    if begin != len(kinds):
        raise ValueError('the columns of a batch must be ordered by law')
    return groups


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


def _supervisor_defaults() -> dict[str, Any]:
    return {key: spec.default for key, spec in SUPERVISOR_SPECS.items()}


@dataclass
class JointSettings:
    """One joint's section of a ``joint_controller`` file, validated and complete."""

    type: str
    enabled: bool
    limits: dict[str, Any]
    laws: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: the active law as the validation built it (:func:`controller_settings`), handed to
    #: the first :meth:`build` instead of being built a second time
    built: dict[str, Controller] = field(default_factory=dict, compare=False, repr=False)
    #: the monitors and the fallback (:mod:`.supervisor`)
    supervisor: dict[str, Any] = field(default_factory=_supervisor_defaults)

    def params(self, kind: str | None = None) -> dict[str, Any]:
        """Return the parameter dictionary of law ``kind`` (default: the active one)."""
        return {**self.laws[kind or self.type], **self.limits}

    def build(self, joint: str, kind: str | None = None) -> Controller:
        """Return law ``kind`` (default: the active one) of ``joint``: a law from a file.

        The one way a law is built from a parameter file; raises :class:`ConfigError` (e.g.
        for an ``l1`` section that fails the stability condition).
        """
        kind = kind or self.type
        if kind in self.built:
            return self.built.pop(kind)
        return make_controller(kind, self.params(kind), f'{joint}.{kind}')


@dataclass
class ControllerFile:
    """A validated ``joint_controller`` parameter set."""

    joints: list[str]
    node: dict[str, Any]
    settings: dict[str, JointSettings]


def joint_settings(values: Mapping[str, Any], joint: str) -> JointSettings:
    """Return ``joint``'s settings from checked flat values (``<joint>.pid.kp``...).

    The one place that knows how a joint's keys group into a law's parameters.
    """
    own = section(values, joint)
    return JointSettings(own['type'], own['enabled'], section(own, 'limits'),
                         {kind: section(own, kind) for kind in CONTROLLER_TYPES},
                         supervisor=section(own, 'supervisor'))


def controller_settings(values: Mapping[str, Any],
                        joints: list[str] | None = None) -> dict[str, JointSettings]:
    """Return the settings of ``joints`` (default ``values['joints']``), each law built once.

    ``values`` are checked by :data:`CONTROLLER_SCHEMA`; building every law checks the
    relations between its keys (``command_min < command_max``...). The L1 stability
    condition is checked for an active ``l1`` only: an inactive one is checked when the joint
    is switched to ``l1``, and ``spot-gripper l1-check`` reports it in any case. The active
    law of each joint is kept in its settings (``built``): the apply step takes it from
    there. Raises :class:`ConfigError`.
    """
    settings = {}
    for joint in values['joints'] if joints is None else joints:
        settings[joint] = joint_settings(values, joint)
        for kind in CONTROLLER_TYPES:
            params = settings[joint].params(kind)
            if kind == 'l1' and settings[joint].type != 'l1':
                params['allow_unstable'] = True
            law = make_controller(kind, params, f'{joint}.{kind}')
            if kind == settings[joint].type:
                settings[joint].built[kind] = law
    return settings


def parse_controller_parameters(params: Mapping[str, Any], source: str = '',
                                build: bool = True) -> ControllerFile:
    """Validate the ``ros__parameters`` of a ``joint_controller`` (nested mapping).

    Settings are returned for the ``joints`` and every other gripper joint the parameters
    have a section for. ``build=False`` checks the keys and values only (no law is built:
    relations and the L1 condition are not checked). Raises :class:`ConfigError` naming the
    key path of the first problem, prefixed by ``source``.
    """
    flat = flatten(params)
    prefix = f'{source}: ' if source else ''
    try:
        joints = CONTROLLER_SCHEMA.joints(flat)
    except ConfigError as error:
        raise ConfigError(f'{prefix}{error}') from error
    described = joints + [j for j in GRIPPER_JOINTS if j not in joints
                          and any(name.startswith(j + '.') for name in flat)]
    values = CONTROLLER_SCHEMA.check({**flat, 'joints': described}, source)
    try:
        settings = (controller_settings(values, described) if build
                    else {j: joint_settings(values, j) for j in described})
    except ConfigError as error:
        raise ConfigError(f'{prefix}{error}') from error
    node = {key: values[key] for key in NODE_SPECS if key != 'joints'}
    return ControllerFile(joints, node, settings)


def read_controller_file(path: str | os.PathLike, build: bool = True) -> ControllerFile:
    """Load and validate a ``joint_controller`` file (:func:`parse_controller_parameters`)."""
    document = load_yaml(path)
    params = node_parameters(document, NODE_NAME, str(path))
    return parse_controller_parameters(params, str(path), build)


def read_joint_settings(path: str | os.PathLike, joint: str,
                        kind: str | None = None) -> JointSettings:
    """Return the validated settings of ``joint`` in a ``joint_controller`` file.

    ``kind``, when given, replaces the file's ``type`` (so one file serves every law, as
    ``spot-gripper simulate --controller K --params FILE`` uses it: a law without a section
    in the file takes its defaults); the law it selects is built once here, so an ``l1``
    section failing the stability condition is refused. Raises :class:`ConfigError` naming
    the file and the problem.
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
