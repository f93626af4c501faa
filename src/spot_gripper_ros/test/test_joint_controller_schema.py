"""The joint_controller declared from its schema: a law left out of the file runs its defaults."""

import pytest
from rclpy.parameter import Parameter

from spot_gripper.config import config_path, flatten, load_yaml, node_parameters
from spot_gripper.controllers import LAWS
from spot_gripper.controllers.factory import CONTROLLER_SCHEMA
from spot_gripper_ros.joint_controller import JointController
from spot_gripper_ros.testing import Probe

JOINT = 'left_proximal'


def file_parameters(kind: str) -> list[Parameter]:
    params = node_parameters(load_yaml(config_path(f'controllers/{kind}.yaml')),
                             'joint_controller')
    return [Parameter(name, value=value) for name, value in flatten(params).items()]


@pytest.fixture
def node():
    probe = Probe('controller_schema_probe')
    try:
        yield probe.host(JointController, parameter_overrides=file_parameters('pid'))
    finally:
        probe.close()


def test_every_laws_keys_are_declared_with_the_schemas_defaults(node):
    assert node.SCHEMA is CONTROLLER_SCHEMA
    for kind, law in LAWS.items():
        for key, spec in law.SPECS.items():
            name = f'{JOINT}.{kind}.{key}'
            value = node.get_parameter(name).value
            expected = spec.check(spec.default, name)
            assert (list(value) if isinstance(expected, list) else value) == expected, name
            descriptor = node.describe_parameter(name)
            assert descriptor.description == spec.described()
            assert not descriptor.read_only
    assert node.describe_parameter('joints').read_only
    assert node.describe_parameter('diagnostics_period').read_only


@pytest.mark.parametrize('kind', ['indirect', 'l1', 'none'])
def test_a_switch_to_a_law_the_file_leaves_out_runs_its_defaults(node, kind):
    (result,) = node.set_parameters([Parameter(f'{JOINT}.type', value=kind)])
    assert result.successful, result.reason
    law = node._loops[JOINT].law
    assert law.kind == kind
    defaults = {k: s.check(s.default, k) for k, s in LAWS[kind].SPECS.items()}
    assert {k: law.params[k] for k in defaults} == defaults
    assert (law.params['command_min'], law.params['command_max']) == (-1.75, 0.5)


def test_a_change_to_one_law_leaves_the_running_law_and_refuses_a_bad_relation(node):
    law = node._loops[JOINT].law
    (result,) = node.set_parameters([Parameter(f'{JOINT}.indirect.chi_min', value=30.0)])
    assert not result.successful and 'chi_m' in result.reason
    (result,) = node.set_parameters([Parameter(f'{JOINT}.indirect.k1', value=3)])
    assert result.successful, result.reason
    assert node._loops[JOINT].law is law and law.kind == 'pid'
    (result,) = node.set_parameters([Parameter(f'{JOINT}.type', value='indirect')])
    assert result.successful, result.reason
    assert node._loops[JOINT].law.params['k1'] == 3.0
