"""A node's parameters, declared from its schema: the one place that reads what rclpy was given.

Every node describes its parameters once, as a :class:`spot_gripper.schema.NodeSchema` in the
core; :class:`DeclaredParameters` declares them from it. At start-up it validates what the
node was given (``--params-file`` and ``-p``) as a whole with the schema: an unknown key (a
typo, which rclpy would silently ignore) or a bad value stops the node naming the key, a whole
number is accepted for a float parameter (YAML writes ``1`` for ``1.0``), and the defaults
are the schema's. At run time it coerces, validates and applies ``ros2 param set`` the same
way, refusing read-only keys. :func:`check_parameter_files_applied` checks that a parameter
file given at start-up applied at all, and that no ``-p`` value was hidden by a file's value
of another type (:func:`check_command_line_applied`); :func:`load_parameter_files` reads the
files first, as the project's tools read them (``spot_gripper.config.load_yaml``).

rclpy keeps the parameters given at start-up only in a private attribute
(``Node._parameter_overrides``; it has no public accessor), read here and nowhere else.
"""

from collections.abc import Callable, Mapping, Sequence, Set
from dataclasses import dataclass
import sys
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from spot_gripper.config import ConfigError, load_yaml, parameter_sections, parse_yaml
from spot_gripper.schema import NodeSchema, ParamSpec


def _plain(value: Any) -> Any:
    """Return a parameter value with arrays as lists."""
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        return list(value)
    return value


def _overrides(node: Node) -> dict[str, Parameter]:
    # rclpy's only record of the start-up parameters (Node._parameter_overrides)
    return getattr(node, '_parameter_overrides', {})


def start_up_values(node: Node) -> dict[str, Any]:
    """Return ``{dotted name: value}`` of the parameters given at start-up.

    ``qos_overrides.*`` (rclpy's own) are left out; arrays come back as lists.
    """
    return {name: _plain(parameter.value) for name, parameter in _overrides(node).items()
            if not name.startswith('qos_overrides.')}


_ROS_TYPES = {
    float: ParameterType.PARAMETER_DOUBLE,
    int: ParameterType.PARAMETER_INTEGER,
    bool: ParameterType.PARAMETER_BOOL,
    str: ParameterType.PARAMETER_STRING,
    'float3': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'floats': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'ints': ParameterType.PARAMETER_INTEGER_ARRAY,
    'strings': ParameterType.PARAMETER_STRING_ARRAY,
}


def descriptor_of(spec: ParamSpec, name: str) -> ParameterDescriptor:
    """Return the ROS descriptor of a spec: type, description with its range, read-only.

    ROS ranges are closed and hold one bound pair: open bounds and element ranges of lists
    are enforced by the schema's validation, which runs first.
    """
    descriptor = ParameterDescriptor(name=name, type=_ROS_TYPES[spec.kind],
                                     description=spec.described(), read_only=spec.read_only)
    if spec.kind is float and (spec.minimum is not None or spec.maximum is not None):
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=spec.minimum if spec.minimum is not None else -sys.float_info.max,
            to_value=spec.maximum if spec.maximum is not None else sys.float_info.max,
            step=0.0)]
    elif spec.kind is int and spec.minimum is not None and spec.maximum is not None:
        descriptor.integer_range = [IntegerRange(from_value=int(spec.minimum),
                                                 to_value=int(spec.maximum), step=1)]
    return descriptor


class DeclaredParameters:
    """A node's parameters declared from its schema, validated at start-up and on every set.

    ``validate(values)`` (optional) checks relations between keys on the complete values and
    raises :class:`ConfigError`; ``apply(changed, values)`` (optional) is called after an
    accepted run-time change with the names that changed. Raises :class:`ConfigError` naming
    the key at start-up.
    """

    def __init__(self, node: Node, schema: NodeSchema,
                 validate: Callable[[dict[str, Any]], None] | None = None,
                 apply: Callable[[set[str], dict[str, Any]], None] | None = None) -> None:
        self.schema = schema
        self._node = node
        self._validate = validate
        self._apply = apply
        self._pending: dict[str, Any] | None = None
        self.values = schema.check(start_up_values(node), node.get_name())
        if validate is not None:
            validate(self.values)
        for name, value in self.values.items():
            self._declare(name, value)
        if any(not schema.spec(name).read_only for name in self.values):
            node.add_pre_set_parameters_callback(self._coerce)
            node.add_on_set_parameters_callback(self._on_set)
            node.add_post_set_parameters_callback(self._after_set)

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def _declare(self, name: str, value: Any) -> None:
        descriptor = descriptor_of(self.schema.spec(name), name)
        # an empty list has no type of its own: declare the type, leave the value unset
        initial = Parameter.Type(descriptor.type) if value == [] else value
        try:
            self._node.declare_parameter(name, initial, descriptor, ignore_override=True)
        except (ParameterException, TypeError, ValueError) as error:
            raise ConfigError(f'{self._node.get_name()}: parameter {name!r}: {error}') from error

    def _coerce(self, parameters: list[Parameter]) -> list[Parameter]:
        """Accept ``ros2 param set ... kp 1`` for a float parameter (convert to 1.0)."""
        coerced = []
        for parameter in parameters:
            spec = self.schema.spec_of(parameter.name)
            if spec is not None and spec.is_float:
                if parameter.type_ == Parameter.Type.INTEGER:
                    parameter = Parameter(parameter.name, Parameter.Type.DOUBLE,
                                          float(parameter.value))
                elif parameter.type_ == Parameter.Type.INTEGER_ARRAY:
                    parameter = Parameter(parameter.name, Parameter.Type.DOUBLE_ARRAY,
                                          [float(v) for v in parameter.value])
            coerced.append(parameter)
        return coerced

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        changes = {p.name: _plain(p.value) for p in parameters}
        try:
            updated = self.schema.check_change(self.values, changes)
            if self._validate is not None:
                self._validate(updated)
        except ConfigError as error:
            self._node.get_logger().warning(f'rejected parameter change: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        self._pending = updated
        return SetParametersResult(successful=True)

    def _after_set(self, parameters: list[Parameter]) -> None:
        updated, self._pending = self._pending, None
        if updated is None:
            return
        changed = {name for name in updated if updated[name] != self.values.get(name)}
        self.values = updated
        if changed and self._apply is not None:
            self._apply(changed, updated)


@dataclass(frozen=True)
class CommandLineParameter:
    """One ``-p [node:]name:=value`` of the command line: the node it names, the value text."""

    node: str
    value: str


def ros_argument_sources(argv: Sequence[str]
                         ) -> tuple[list[str], dict[str, CommandLineParameter]]:
    """Return the ``--params-file`` paths and the ``-p`` parameters in ``argv``.

    The parameters are ``{name: CommandLineParameter}``, the last ``-p`` of a name counting.
    Only the ``--ros-args`` part counts (up to ``--`` or the next ``--ros-args``).
    """
    files: list[str] = []
    parameters: dict[str, CommandLineParameter] = {}
    in_ros_args = False
    items = list(argv)
    for i, item in enumerate(items):
        if item == '--ros-args':
            in_ros_args = True
        elif item == '--':
            in_ros_args = False
        elif in_ros_args and i + 1 < len(items):
            if item == '--params-file':
                files.append(items[i + 1])
            elif item in ('-p', '--param'):
                rule, _, value = items[i + 1].partition(':=')
                node, _, name = rule.rpartition(':')
                parameters[name] = CommandLineParameter(node, value)
    return files, parameters


def load_parameter_files(files: Sequence[str]) -> dict[str, set[str]]:
    """Return ``{file: its parameter names}``; raise :class:`ConfigError` naming a bad file.

    Checked before rclpy reads them, so a missing file, one that is not a YAML mapping of
    ``ros__parameters`` sections, or one rcl would read otherwise than the project's tools
    (``config.load_yaml``: an alias, a key twice, an oversized file) is one line naming the
    file, not an RCLError traceback or a node on other values than the tools.
    """
    return {path: {name for _, params in parameter_sections(load_yaml(path), path)
                   for name in params}
            for path in files}


def _type_name(value: Any) -> str:
    """Return the ROS parameter type of a value in words (``integer``, ``string array``)."""
    if isinstance(value, list):
        return f'{_type_name(value[0])} array' if value else 'empty array'
    return {bool: 'boolean', int: 'integer', float: 'double', str: 'string'}.get(
        type(value), type(value).__name__)


def _names_node(prefix: str, node: Node) -> bool:
    """Return whether the ``node:`` prefix of a ``-p`` names ``node`` (its name or FQN)."""
    return prefix.lstrip('/') in (node.get_name(), node.get_fully_qualified_name().lstrip('/'))


def check_command_line_applied(node: Node,
                               command_line: Mapping[str, CommandLineParameter]) -> None:
    """Raise :class:`ConfigError` naming a ``-p`` value that a parameter file's value hid.

    rcl keeps one value per type for a parameter, and rclpy takes the first type it finds
    (boolean, integer, double, string, then the arrays): ``--params-file`` with ``udp.port:
    5000`` and ``-p udp.port:=abc`` starts the node on 5000 without a word. A ``-p`` that
    reached the node must have reached it with its own type.
    """
    received = start_up_values(node)
    for name, given in command_line.items():
        if name not in received or (given.node and not _names_node(given.node, node)):
            continue
        try:
            wanted = parse_yaml(given.value, f'-p {name}:={given.value}')
        except ConfigError:
            continue  # rcl refused it already, or took it as text
        if wanted == [] or _type_name(wanted) == _type_name(received[name]):
            continue
        raise ConfigError(
            f'parameter {name!r}: -p {name}:={given.value} (type {_type_name(wanted)}) did not '
            f'apply: a parameter file gives it {received[name]!r} (type '
            f'{_type_name(received[name])}), and rcl keeps that value when the types differ; '
            'give both the same type')


def check_parameter_files_applied(node: Node, file_keys: Mapping[str, set[str]],
                                  command_line: Mapping[str, CommandLineParameter]
                                  | Set[str] = frozenset()) -> None:
    """Raise :class:`ConfigError` naming a parameter file or a ``-p`` that did not apply.

    A file keyed for another node name or namespace (or with a typo in the key) is ignored by
    rcl without a word; the node would run on its defaults. ``command_line`` are the ``-p``
    parameters (:func:`ros_argument_sources`), which do not count as coming from the file and
    must have kept their type (:func:`check_command_line_applied`).
    """
    if isinstance(command_line, Mapping):
        check_command_line_applied(node, command_line)
    received = set(start_up_values(node)) - set(command_line)
    for path, names in file_keys.items():
        if names and not names & received:
            raise ConfigError(
                f'parameter file {path} does not apply to {node.get_fully_qualified_name()}: '
                'none of its keys reached the node (key its section /**: so it applies under '
                'any name and namespace)')
