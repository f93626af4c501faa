"""Declaring a node's parameters from its schema: start-up and run-time checks on a real node."""

import pytest
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

from spot_gripper.config import ConfigError
from spot_gripper.schema import NodeSchema, ParamSpec
from spot_gripper_ros.parameters import DeclaredParameters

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
