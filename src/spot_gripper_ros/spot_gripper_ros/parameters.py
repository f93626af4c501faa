"""Start-up parameters of a node: the one place that reads what rclpy was given.

rclpy keeps the parameters given at start-up (``--params-file`` and ``-p``) only in a private
attribute, and silently ignores one the node never declares, so a typo in a parameter file
would run on the default. Nodes use these helpers to validate them as a whole, accept whole
numbers for float parameters (YAML writes ``1`` for ``1.0``) and refuse what they do not
declare, naming the key; and they check that a parameter file given at start-up applied at
all (:func:`check_parameter_files_applied`).
"""

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter

from spot_gripper.config import ConfigError, flatten, load_yaml


def _overrides(node: Node) -> dict[str, Parameter]:
    # rclpy's only record of the start-up parameters (Node._parameter_overrides)
    return getattr(node, '_parameter_overrides', {})


def start_up_values(node: Node) -> dict[str, Any]:
    """Return ``{dotted name: value}`` of the parameters given at start-up.

    ``qos_overrides.*`` (rclpy's own) are left out; arrays come back as lists.
    """
    values = {}
    for name, parameter in _overrides(node).items():
        if name.startswith('qos_overrides.'):
            continue
        value = parameter.value
        values[name] = list(value) if isinstance(value, (list, tuple)) or hasattr(
            value, 'tolist') else value
    return values


def accept_integers_for_floats(node: Node, is_float: Callable[[str], bool]) -> None:
    """Retype integer start-up values of float parameters so their declaration accepts them.

    Call before declaring; ``is_float(name)`` says which parameters are floats.
    """
    overrides = _overrides(node)
    for name, parameter in list(overrides.items()):
        if not is_float(name):
            continue
        if parameter.type_ == Parameter.Type.INTEGER:
            overrides[name] = Parameter(name, Parameter.Type.DOUBLE, float(parameter.value))
        elif parameter.type_ == Parameter.Type.INTEGER_ARRAY:
            overrides[name] = Parameter(name, Parameter.Type.DOUBLE_ARRAY,
                                        [float(v) for v in parameter.value])


def reject_undeclared(node: Node, prefix: str = '') -> None:
    """Raise :class:`ConfigError` naming start-up parameters (under ``prefix``) not declared.

    Call after declaring every parameter.
    """
    unknown = sorted(name for name in start_up_values(node)
                     if name.startswith(prefix) and not node.has_parameter(name))
    if unknown:
        declared = sorted(n for n in node.list_parameters([], 0).names if n.startswith(prefix))
        raise ConfigError(f'unknown parameter(s) {unknown} for {node.get_name()}; '
                          f'declared: {declared}')


def ros_argument_sources(argv: Sequence[str]) -> tuple[list[str], set[str]]:
    """Return the ``--params-file`` paths and the ``-p`` parameter names in ``argv``.

    Only the ``--ros-args`` part counts (up to ``--`` or the next ``--ros-args``).
    """
    files: list[str] = []
    names: set[str] = set()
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
                names.add(items[i + 1].split(':=', 1)[0].rsplit(':', 1)[-1])
    return files, names


def load_parameter_files(files: Sequence[str]) -> dict[str, set[str]]:
    """Return ``{file: its parameter names}``; raise :class:`ConfigError` naming a bad file.

    Checked before rclpy reads them, so a missing file or one that is not a YAML mapping of
    ``ros__parameters`` sections is one line naming the file, not an RCLError traceback.
    """
    keys = {}
    for path in files:
        document = load_yaml(path)
        names: set[str] = set()
        for key, section in document.items():
            if not isinstance(section, Mapping) or not isinstance(
                    section.get('ros__parameters'), Mapping):
                raise ConfigError(f'{path}: {key}: expected a "ros__parameters" mapping')
            names |= set(flatten(section['ros__parameters']))
        keys[path] = names
    return keys


def check_parameter_files_applied(node: Node, file_keys: Mapping[str, set[str]],
                                  command_line: set[str] = frozenset()) -> None:
    """Raise :class:`ConfigError` naming a parameter file none of whose keys reached ``node``.

    A file keyed for another node name or namespace (or with a typo in the key) is ignored by
    rcl without a word; the node would run on its defaults. ``command_line`` are the names
    given with ``-p``, which do not count as coming from the file.
    """
    received = set(start_up_values(node)) - set(command_line)
    for path, names in file_keys.items():
        if names and not names & received:
            raise ConfigError(
                f'parameter file {path} does not apply to {node.get_fully_qualified_name()}: '
                'none of its keys reached the node (key its section /**: so it applies under '
                'any name and namespace)')
