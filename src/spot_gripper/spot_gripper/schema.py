"""Parameter schemas: every parameter of a node, its type, default, range and meaning, once.

A :class:`ParamSpec` describes one parameter; a :class:`NodeSchema` is a node's whole set, by
dotted name (``velocity.cutoff_hz``), plus the keys every joint has (``<joint>.id``) for the
joints the node is given in its ``joints`` parameter. The schema is the only place a default
lives; everything else asks it:

- :meth:`NodeSchema.check` validates a whole flat parameter set (a parameter file's keys, the
  start-up values of a node): unknown keys and bad values raise
  :class:`~spot_gripper.config.ConfigError` naming the key, whole numbers are accepted for
  float parameters (YAML writes ``1`` for ``1.0``), missing keys take their defaults and a
  key without a default must be given;
- :meth:`NodeSchema.check_change` validates a run-time change against the current values
  (read-only keys refused);
- :func:`section` and :func:`nest` turn the flat values into what a core constructor takes;
- :meth:`NodeSchema.help_lines` is the parameter list a node's ``--help`` prints.

The ROS side (``spot_gripper_ros.parameters``) declares a node's parameters from its schema,
so the description and range a user sees with ``ros2 param describe`` are these.
"""

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
import math
import textwrap
from typing import Any

from spot_gripper.config import ConfigError

#: List kinds and the kind of their elements.
LIST_KINDS: dict[str, Any] = {'float3': float, 'floats': float, 'ints': int, 'strings': str}
#: Units a parameter may be written in, and the factor to the SI unit its values are used in
#: (:meth:`ParamSpec.si`): millimetres to metres, degrees to radians.
UNITS: dict[str, float] = {'mm': 1e-3, 'deg': math.pi / 180.0, 'deg/s': math.pi / 180.0}
#: Parameters rclpy declares on every node; a schema neither declares nor refuses them.
ROS_KEYS = frozenset({'use_sim_time', 'start_type_description_service'})


def _is_ros_key(name: str) -> bool:
    return name in ROS_KEYS or name.startswith('qos_overrides.')


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: type, default, allowed values, what it means, and whether it may change.

    ``kind`` is ``float``, ``int``, ``bool`` or ``str``, or a list kind: ``'float3'`` (three
    floats, e.g. the paper's ``delta_1..3``; a single number is taken for all three),
    ``'floats'``, ``'ints'`` or ``'strings'``. Bounds and ``choices`` apply to every element;
    ``min_open``/``max_open`` make a bound exclusive. A ``default`` of None makes the key
    required. ``read_only`` parameters are fixed once the node has started. ``unit`` (one of
    :data:`UNITS`) is what the file's number is in; :meth:`si` converts a checked value to SI.
    """

    kind: Any
    default: Any
    description: str
    minimum: float | None = None
    maximum: float | None = None
    min_open: bool = False
    max_open: bool = False
    choices: tuple[Any, ...] = ()
    read_only: bool = False
    #: list kinds: refuse an empty list, or one naming an element twice
    non_empty: bool = False
    unique: bool = False
    unit: str = ''

    def __post_init__(self) -> None:
        if self.unit and self.unit not in UNITS:
            raise ValueError(f'unit {self.unit!r} is not one of {sorted(UNITS)}')

    def si(self, value: Any) -> Any:
        """Return checked ``value`` in SI (metres, radians): each element of a list."""
        if not self.unit:
            return value
        factor = UNITS[self.unit]
        if isinstance(value, list):
            return [v * factor for v in value]
        return value * factor

    @property
    def is_float(self) -> bool:
        """True for ``float`` and the float list kinds (where whole numbers are accepted)."""
        return self.kind is float or LIST_KINDS.get(self.kind) is float

    def check(self, value: Any, name: str) -> Any:
        """Return ``value`` converted to this spec's type; raise :class:`ConfigError` naming it."""
        if self.kind in LIST_KINDS:
            return self._check_list(value, name)
        return self._check_scalar(self.kind, value, name)

    def _check_list(self, value: Any, name: str) -> list[Any]:
        element = LIST_KINDS[self.kind]
        if self.kind == 'float3':
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                value = [value] * 3
            if not _is_list(value) or len(value) != 3:
                raise ConfigError(f'key {name!r} must be a list of 3 numbers, got {value!r}')
        elif not _is_list(value):
            raise ConfigError(f'key {name!r} must be a list, got {value!r}')
        items = [self._check_scalar(element, v, f'{name}[{i}]') for i, v in enumerate(value)]
        if self.non_empty and not items:
            raise ConfigError(f'key {name!r} must not be empty')
        if self.unique and len(set(items)) != len(items):
            raise ConfigError(f'key {name!r} names an element twice: {items!r}')
        return items

    def _check_scalar(self, kind: Any, value: Any, name: str) -> Any:
        if kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f'key {name!r} must be a number, got {value!r}')
            value = float(value)
            if not math.isfinite(value):
                raise ConfigError(f'key {name!r} must be finite, got {value!r}')
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f'key {name!r} must be an integer, got {value!r}')
        elif kind is bool:
            if not isinstance(value, bool):
                raise ConfigError(f'key {name!r} must be true or false, got {value!r}')
            return value
        elif not isinstance(value, str):
            raise ConfigError(f'key {name!r} must be a string, got {value!r}')
        if self.choices and value not in self.choices:
            raise ConfigError(f'key {name!r} must be one of {list(self.choices)}, got {value!r}')
        if kind is not str:
            self._range(value, name)
        return value

    def _range(self, value: float, name: str) -> None:
        low, high = self.minimum, self.maximum
        if low is not None and (value < low or (self.min_open and value == low)):
            raise ConfigError(f'key {name!r} = {value!r} is out of range: must be '
                              f'{">" if self.min_open else ">="} {low:g}')
        if high is not None and (value > high or (self.max_open and value == high)):
            raise ConfigError(f'key {name!r} = {value!r} is out of range: must be '
                              f'{"<" if self.max_open else "<="} {high:g}')

    def range_text(self) -> str:
        """Return the allowed values in words, for parameter descriptions."""
        if self.choices:
            return 'one of ' + ', '.join(str(c) for c in self.choices)
        parts = []
        if self.minimum is not None:
            parts.append(f'{">" if self.min_open else ">="} {self.minimum:g}')
        if self.maximum is not None:
            parts.append(f'{"<" if self.max_open else "<="} {self.maximum:g}')
        return ' and '.join(parts)

    def described(self) -> str:
        """Return the description with the allowed values appended, as ROS shows it."""
        allowed = self.range_text()
        return f'{self.description} ({allowed})' if allowed else self.description


def _is_list(value: Any) -> bool:
    return isinstance(value, Sequence) and not isinstance(value, str)


def check_params(specs: Mapping[str, ParamSpec], params: Mapping[str, Any] | None,
                 where: str = '') -> dict[str, Any]:
    """Validate ``params`` against ``specs``; return them complete (defaults filled in).

    Raises :class:`ConfigError` naming every unknown key, a missing required key, or the
    first bad value; names are prefixed by ``where`` (``left_proximal.pid.kp``).
    """
    params = dict(params or {})
    unknown = sorted(set(params) - set(specs))
    if unknown:
        names = ', '.join(_join(where, k) for k in unknown)
        raise ConfigError(f'unknown key(s) {names}; allowed: {sorted(specs)}')
    checked = {}
    for key, spec in specs.items():
        name = _join(where, key)
        if key not in params and spec.default is None:
            raise ConfigError(f'missing key {name!r} ({spec.description})')
        checked[key] = spec.check(params.get(key, spec.default), name)
    return checked


def required(specs: Mapping[str, ParamSpec]) -> dict[str, ParamSpec]:
    """Return ``specs`` with every default removed: a file that must give each key."""
    return {key: replace(spec, default=None) for key, spec in specs.items()}


def _join(prefix: str, key: str) -> str:
    return f'{prefix}.{key}' if prefix else key


@dataclass(frozen=True)
class NodeSchema:
    """Every parameter of one node: flat dotted names, plus per-joint keys.

    ``specs`` maps dotted names to specs. ``per_joint`` are the keys each joint named by the
    ``joints_key`` parameter has, as ``<joint>.<key>``; a parameter set may also hold sections
    for other joints among ``joints_key``'s choices (one file describing all four), which are
    validated and left out of the values.
    """

    node: str
    specs: Mapping[str, ParamSpec]
    per_joint: Mapping[str, ParamSpec] = field(default_factory=dict)
    joints_key: str = 'joints'

    def __post_init__(self) -> None:
        if self.per_joint and self.joints_key not in self.specs:
            raise ValueError(f'{self.node}: per-joint keys need a {self.joints_key!r} spec')

    # --- names ----------------------------------------------------------------------------

    def possible_joints(self) -> tuple[str, ...]:
        """Return the joints a parameter set may hold sections for."""
        if not self.per_joint:
            return ()
        return tuple(self.specs[self.joints_key].choices)

    def expanded(self, joints: Iterable[str] = ()) -> dict[str, ParamSpec]:
        """Return ``{dotted name: spec}`` for the node with ``joints``."""
        names = dict(self.specs)
        for joint in joints:
            for key, spec in self.per_joint.items():
                names[f'{joint}.{key}'] = spec
        return names

    def joints(self, values: Mapping[str, Any]) -> list[str]:
        """Return the checked ``joints_key`` of ``values`` (its default when absent)."""
        if not self.per_joint:
            return []
        spec = self.specs[self.joints_key]
        return spec.check(values.get(self.joints_key, spec.default), self.joints_key)

    def spec_of(self, name: str) -> ParamSpec | None:
        """Return the spec of dotted ``name`` (per-joint keys for any possible joint)."""
        if name in self.specs:
            return self.specs[name]
        joint, _, key = name.partition('.')
        if joint in self.possible_joints():
            return self.per_joint.get(key)
        return None

    def spec(self, name: str) -> ParamSpec:
        """Return the spec of dotted ``name``; raise :class:`ConfigError` for an unknown one."""
        spec = self.spec_of(name)
        if spec is None:
            raise ConfigError(f'unknown parameter {name!r} for {self.node}')
        return spec

    # --- validation -----------------------------------------------------------------------

    def check(self, values: Mapping[str, Any], where: str = '') -> dict[str, Any]:
        """Validate a whole flat parameter set; return it complete and converted.

        Raises :class:`ConfigError` naming every unknown key, a missing required key or the
        first bad value (prefixed by ``where``, e.g. a file or node name).
        """
        prefix = f'{where}: ' if where else ''
        try:
            return self._check(values)
        except ConfigError as error:
            raise ConfigError(f'{prefix}{error}') from error

    def _check(self, values: Mapping[str, Any]) -> dict[str, Any]:
        given = {k: v for k, v in values.items() if not _is_ros_key(k)}
        unknown = sorted(name for name in given if self.spec_of(name) is None)
        if unknown:
            raise ConfigError(f'unknown parameter(s) {", ".join(unknown)} for {self.node}; '
                              f'known: {self._known_text()}')
        specs = self.expanded(self.joints(given))
        checked = check_params(specs, {k: v for k, v in given.items() if k in specs})
        for name, value in given.items():
            if name not in checked:  # a section of a joint the node does not drive
                self.spec(name).check(value, name)
        return checked

    def check_change(self, current: Mapping[str, Any],
                     changes: Mapping[str, Any]) -> dict[str, Any]:
        """Return ``current`` with ``changes`` applied, each checked; refuse read-only keys.

        Raises :class:`ConfigError` naming the first refused key.
        """
        updated = dict(current)
        for name, value in changes.items():
            if _is_ros_key(name):
                continue
            if name not in current:
                raise ConfigError(f'unknown parameter {name!r} for {self.node}')
            spec = self.spec(name)
            if spec.read_only:
                raise ConfigError(f'parameter {name!r} is read-only')
            updated[name] = spec.check(value, name)
        return updated

    # --- text -----------------------------------------------------------------------------

    def _known_text(self) -> str:
        names = sorted(self.specs)
        if self.per_joint:
            names += [f'<joint>.{k}' for k in sorted(self.per_joint)]
        return ', '.join(names)

    def help_lines(self, width: int = 99) -> list[str]:
        """Return the parameters as ``name=default``, grouped by section and wrapped.

        For a node's ``--help``: one screen even for many keys (``ros2 param describe``
        gives the meaning and range of each). A required key shows ``=?``.
        """
        items = _grouped(self.specs)
        if self.per_joint:  # every joint's keys once: <joint>.{type=..., limits.{...}}
            items.append(f'<joint>.{{{", ".join(_grouped(self.per_joint))}}}')
        return textwrap.wrap(', '.join(items), width, initial_indent='  ',
                             subsequent_indent='  ', break_on_hyphens=False)


def _grouped(specs: Mapping[str, ParamSpec]) -> list[str]:
    """Return ``name=default`` items, the keys of one section as ``section.{a=1, b=2}``."""
    groups: dict[str, list[str]] = {}
    for name, spec in specs.items():
        group, _, key = name.rpartition('.')
        value = '?' if spec.default is None else _yaml_text(spec.default)
        groups.setdefault(group, []).append(f'{key}={value}')
    items = groups.pop('', [])
    return items + [f'{group}.{{{", ".join(keys)}}}' for group, keys in groups.items()]


def _yaml_text(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return repr(value) if value == '' else value
    if isinstance(value, float):
        return f'{value:g}'
    if isinstance(value, list):
        return '[' + ', '.join(_yaml_text(v) for v in value) + ']'
    return str(value)


def section(values: Mapping[str, Any], prefix: str) -> dict[str, Any]:
    """Return the keys of flat ``values`` under ``prefix.`` with the prefix removed."""
    start = prefix + '.'
    return {k[len(start):]: v for k, v in values.items() if k.startswith(start)}


def nest(values: Mapping[str, Any]) -> dict[str, Any]:
    """Return flat dotted ``values`` as nested mappings (the form of a parameter file)."""
    nested: dict[str, Any] = {}
    for name, value in values.items():
        parts = name.split('.')
        target = nested
        for part in parts[:-1]:
            child = target.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(f'parameter {name!r} conflicts with {part!r}')
            target = child
        if isinstance(target.get(parts[-1]), dict):
            raise ConfigError(f'parameter {name!r} conflicts with its own keys')
        target[parts[-1]] = value
    return nested
