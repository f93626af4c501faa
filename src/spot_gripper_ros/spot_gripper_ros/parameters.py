"""Start-up parameters of a node: the one place that reads what rclpy was given.

rclpy keeps the parameters given at start-up (``--params-file`` and ``-p``) only in a private
attribute, and silently ignores one the node never declares, so a typo in a parameter file
would run on the default. Nodes use these helpers to validate them as a whole, accept whole
numbers for float parameters (YAML writes ``1`` for ``1.0``) and refuse what they do not
declare, naming the key.
"""

from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter

from spot_gripper.config import ConfigError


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
