"""Declaring a node's parameters from its schema: start-up and run-time checks on a real node.

And a parameter file as rcl gives it to a real node, beside what the project's tools read from
it (``spot_gripper.config``): the same values, with the same types and precedence.
"""

import math

import pytest
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

from spot_gripper.config import ConfigError, flatten, load_yaml, node_parameters
from spot_gripper.schema import NodeSchema, ParamSpec
from spot_gripper_ros.bringup import bringup_nodes
from spot_gripper_ros.composed import build_node
from spot_gripper_ros.parameters import DeclaredParameters, start_up_values

SCHEMA = NodeSchema('schema_node', {
    'joints': ParamSpec('strings', ['a'], 'joints', choices=('a', 'b'), read_only=True),
    'rate_hz': ParamSpec(float, 50.0, 'rate', minimum=1.0, maximum=1000.0),
    'gains': ParamSpec('float3', [1.0, 1.0, 1.0], 'gains'),
    'mode': ParamSpec(str, 'hold', 'mode', choices=('hold', 'off')),
    'markers': ParamSpec('ints', [], 'LED ids'),
}, per_joint={'ratio': ParamSpec(float, 1.0, 'ratio', read_only=True)})


class SchemaNode(Node):
    def __init__(self, **kwargs):
        super().__init__('schema_node', **kwargs)
        self.applied = []
        self.parameters = DeclaredParameters(self, SCHEMA, validate=self._validate,
                                             apply=lambda changed, values:
                                             self.applied.append((changed, values)))

    @staticmethod
    def _validate(values):
        if values['mode'] == 'off' and values['rate_hz'] > 100.0:
            raise ConfigError('mode off needs rate_hz <= 100')


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    ctx.try_shutdown()


def make(context, **values):
    overrides = [Parameter(k, value=v) for k, v in values.items()]
    return SchemaNode(context=context, parameter_overrides=overrides)


def test_start_up_values_are_checked_converted_and_declared_with_the_schema(context):
    node = make(context, rate_hz=100, joints=['a', 'b'], **{'b.ratio': -2})
    try:
        assert node.get_parameter('rate_hz').value == 100.0
        assert node.get_parameter('b.ratio').value == -2.0
        assert list(node.get_parameter('gains').value) == [1.0, 1.0, 1.0]
        assert node.parameters['a.ratio'] == 1.0
        descriptor = node.describe_parameter('rate_hz')
        assert 'rate' in descriptor.description and '>= 1' in descriptor.description
        assert descriptor.floating_point_range[0].to_value == 1000.0
        assert node.describe_parameter('a.ratio').read_only
    finally:
        node.destroy_node()


@pytest.mark.parametrize(('values', 'message'), [
    ({'rate_hx': 5.0}, 'rate_hx'),
    ({'rate_hz': 0.5}, "'rate_hz' = 0.5 is out of range"),
    ({'mode': 'torque'}, "'mode' must be one of"),
    ({'mode': 'off', 'rate_hz': 500.0}, 'mode off needs'),
    ({'c.ratio': 1.0}, 'c.ratio'),
])
def test_a_bad_start_up_value_stops_the_node_naming_the_key(context, values, message):
    with pytest.raises(ConfigError, match=message):
        make(context, **values)


def test_run_time_sets_are_coerced_checked_and_applied_once_accepted(context):
    node = make(context)
    try:
        result = node.set_parameters([Parameter('rate_hz', value=20)])[0]
        assert result.successful, result.reason
        assert node.get_parameter('rate_hz').value == 20.0
        assert node.applied[-1][0] == {'rate_hz'}
        assert node.parameters['rate_hz'] == 20.0
        for bad, reason in ((Parameter('rate_hz', value=0.0), 'out of range'),
                            (Parameter('a.ratio', value=3.0), 'read-only'),
                            (Parameter('mode', value='nope'), 'must be one of')):
            result = node.set_parameters([bad])[0]
            assert not result.successful and reason in result.reason
        result = node.set_parameters_atomically([Parameter('mode', value='off'),
                                                 Parameter('rate_hz', value=500.0)])
        assert not result.successful and 'mode off needs' in result.reason
        assert node.parameters['mode'] == 'hold' and node.parameters['rate_hz'] == 20.0
        assert len(node.applied) == 1
    finally:
        node.destroy_node()


def test_an_empty_list_is_declared_with_its_type(context):
    node = make(context)
    try:
        assert node.parameters['markers'] == []
        assert node.describe_parameter('markers').type == Parameter.Type.INTEGER_ARRAY.value
    finally:
        node.destroy_node()


# --- a parameter file as rcl reads it, and as the project's tools read it ---------------------

def rcl_values(context, path, name='maneuver', namespace=None):
    """Return what a real rcl node named ``name`` is given by the file ``path``."""
    node = Node(name, namespace=namespace, context=context, use_global_arguments=False,
                cli_args=['--ros-args', '--params-file', str(path)])
    try:
        return start_up_values(node)
    finally:
        node.destroy_node()


# Plain scalars where PyYAML's typing and rcl's differ, and what rcl gives for them.
SCALARS = [('1e-3', 0.001), ('5.', 5.0), ('08', 8.0), ('017', 15), ('0x1f', 31), ('y', True),
           ('Off', False), ('1_000', '1_000'), ('1:30', '1:30'), ('null', 'null'),
           ('1e999', '1e999'), ('99999999999999999999', 1e20), ("'5'", '5'), ('!!str 5', '5'),
           ('.inf', math.inf), ('-.Inf', -math.inf), ('Infinity', math.inf), ('abc', 'abc')]

# Files with several sections for one node, in every order: rcl applies them in the order their
# names first appear, so the tools must too.
LAYOUTS = {
    'own name above the wildcard': 'maneuver:\n  ros__parameters: {a: 1, b: 1}\n'
                                   '/**:\n  ros__parameters: {a: 2, c: {d: 2}}\n',
    'wildcard above the own name': '/**:\n  ros__parameters: {a: 2, c: {d: 2}}\n'
                                   'maneuver:\n  ros__parameters: {a: 1, b: 1}\n',
    'with and without the slash': '/maneuver:\n  ros__parameters: {a: 3}\n'
                                  'maneuver:\n  ros__parameters: {a: 1, b: 1}\n'
                                  '/**:\n  ros__parameters: {b: 2}\n',
    'nested and one-level wildcards': '/*:\n  ros__parameters: {a: 5, e: 5}\n'
                                      '/**:\n  maneuver:\n    ros__parameters: {a: 6}\n'
                                      'other:\n  ros__parameters: {a: 7}\n',
}


@pytest.mark.parametrize('layout', LAYOUTS)
def test_the_tools_read_a_file_with_the_precedence_a_real_node_applies(context, tmp_path,
                                                                       layout):
    path = tmp_path / 'sections.yaml'
    path.write_text(LAYOUTS[layout])
    node_values = rcl_values(context, path)
    assert flatten(node_parameters(load_yaml(path), 'maneuver')) == node_values


def test_scalars_are_typed_as_a_real_node_types_them(context, tmp_path):
    path = tmp_path / 'scalars.yaml'
    path.write_text('/**:\n  ros__parameters:\n' + ''.join(
        f'    k{i}: {text}\n' for i, (text, _) in enumerate(SCALARS)))
    node_values = rcl_values(context, path)
    tool_values = flatten(node_parameters(load_yaml(path), 'maneuver'))
    for i, (text, value) in enumerate(SCALARS):
        assert type(node_values[f'k{i}']) is type(tool_values[f'k{i}']) is type(value), text
        assert node_values[f'k{i}'] == tool_values[f'k{i}'] == value, text


def test_the_composed_suite_refuses_a_command_line_value_a_nodes_file_hides(context):
    # the maneuver's own file gives duration_s as a double; -p gives a string for every node
    (spec,) = [s for s in bringup_nodes('pid', time_mode='lockstep') if s.executable == 'maneuver']
    with pytest.raises(ConfigError, match=r"'duration_s': -p duration_s:=long \(type string\) "
                       'did not apply'):
        build_node(spec, context, ['--ros-args', '-p', 'duration_s:=long'])
    node = build_node(spec, context, ['--ros-args', '-p', 'duration_s:=42.0'])
    try:
        assert node.get_parameter('duration_s').value == 42.0
    finally:
        node.destroy_node()
