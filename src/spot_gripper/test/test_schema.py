"""The parameter schema: one description of a node's parameters, checked as a whole."""

import pytest

from spot_gripper.config import ConfigError
from spot_gripper.schema import NodeSchema, ParamSpec, check_params, nest, section

JOINTS = ('left_proximal', 'left_distal', 'right_proximal')
SCHEMA = NodeSchema('demo_node', {
    'joints': ParamSpec('strings', ['left_proximal'], 'driven joints', choices=JOINTS,
                        unique=True, non_empty=True, read_only=True),
    'rate_hz': ParamSpec(float, 50.0, 'loop rate', minimum=0.0, min_open=True),
    'port': ParamSpec(str, None, 'serial device', read_only=True),
    'mode': ParamSpec(str, 'hold', 'what to do', choices=('hold', 'torque_off')),
    'gains': ParamSpec('float3', [1.0, 2.0, 3.0], 'three gains', minimum=0.0),
}, per_joint={
    'id': ParamSpec(int, None, 'servo id', minimum=0, maximum=252, read_only=True),
    'ratio': ParamSpec(float, 1.0, 'transmission ratio'),
})


def test_a_complete_set_takes_the_defaults_and_converts_whole_numbers():
    values = SCHEMA.check({'port': '/dev/ttyUSB0', 'left_proximal.id': 1, 'rate_hz': 100})
    assert values == {'joints': ['left_proximal'], 'rate_hz': 100.0, 'port': '/dev/ttyUSB0',
                      'mode': 'hold', 'gains': [1.0, 2.0, 3.0], 'left_proximal.id': 1,
                      'left_proximal.ratio': 1.0}
    assert isinstance(values['rate_hz'], float)


def test_per_joint_keys_follow_the_joints_given():
    values = SCHEMA.check({'port': 'p', 'joints': ['left_distal', 'right_proximal'],
                           'left_distal.id': 2, 'right_proximal.id': 3,
                           'right_proximal.ratio': -1.5})
    assert values['right_proximal.ratio'] == -1.5
    assert 'left_proximal.id' not in values


def test_a_section_of_another_known_joint_is_checked_and_left_out():
    values = SCHEMA.check({'port': 'p', 'left_proximal.id': 1, 'left_distal.id': 2})
    assert 'left_distal.id' not in values
    with pytest.raises(ConfigError, match='left_distal.id'):
        SCHEMA.check({'port': 'p', 'left_proximal.id': 1, 'left_distal.id': 999})


@pytest.mark.parametrize(('given', 'message'), [
    ({'left_proximal.id': 1}, "missing key 'port'"),
    ({'port': 'p'}, "missing key 'left_proximal.id'"),
    ({'port': 'p', 'left_proximal.id': 1, 'rate_hx': 5.0}, 'rate_hx'),
    ({'port': 'p', 'left_proximal.id': 1, 'elbow.id': 1}, 'elbow.id'),
    ({'port': 'p', 'left_proximal.id': 1, 'rate_hz': 0.0}, "'rate_hz' = 0.0 is out of range"),
    ({'port': 'p', 'left_proximal.id': 1, 'rate_hz': True}, "'rate_hz' must be a number"),
    ({'port': 'p', 'left_proximal.id': 1, 'rate_hz': float('nan')}, 'finite'),
    ({'port': 'p', 'left_proximal.id': 1.0}, "'left_proximal.id' must be an integer"),
    ({'port': 'p', 'left_proximal.id': 1, 'mode': 'off'}, "'mode' must be one of"),
    ({'port': 'p', 'left_proximal.id': 1, 'gains': [1.0, -1.0, 0.0]}, r'gains\[1\]'),
    ({'port': 'p', 'left_proximal.id': 1, 'gains': [1.0]}, 'list of 3 numbers'),
    ({'port': 'p', 'joints': ['knee']}, "'joints\\[0\\]' must be one of"),
    ({'port': 'p', 'joints': []}, 'must not be empty'),
    ({'port': 'p', 'joints': ['left_proximal', 'left_proximal']}, 'twice'),
])
def test_a_bad_set_fails_naming_the_key(given, message):
    with pytest.raises(ConfigError, match=message):
        SCHEMA.check(given, 'file.yaml')


def test_errors_name_where_the_values_came_from():
    with pytest.raises(ConfigError, match=r'^file\.yaml: '):
        SCHEMA.check({}, 'file.yaml')


def test_ros_own_parameters_are_neither_refused_nor_kept():
    values = SCHEMA.check({'port': 'p', 'left_proximal.id': 1, 'use_sim_time': True,
                           'qos_overrides./x.publisher.depth': 5})
    assert 'use_sim_time' not in values


def test_a_change_is_checked_and_read_only_keys_are_refused():
    current = SCHEMA.check({'port': 'p', 'left_proximal.id': 1})
    updated = SCHEMA.check_change(current, {'rate_hz': 20, 'left_proximal.ratio': 2})
    assert updated['rate_hz'] == 20.0 and updated['left_proximal.ratio'] == 2.0
    assert current['rate_hz'] == 50.0
    with pytest.raises(ConfigError, match="'port' is read-only"):
        SCHEMA.check_change(current, {'port': 'q'})
    with pytest.raises(ConfigError, match="'left_proximal.id' is read-only"):
        SCHEMA.check_change(current, {'left_proximal.id': 4})
    with pytest.raises(ConfigError, match='out of range'):
        SCHEMA.check_change(current, {'rate_hz': -1.0})
    with pytest.raises(ConfigError, match="unknown parameter 'left_distal.ratio'"):
        SCHEMA.check_change(current, {'left_distal.ratio': 1.0})


def test_help_lists_every_key_with_its_default_in_lines_of_the_width():
    lines = SCHEMA.help_lines(width=40)
    text = ' '.join(lines)
    assert max(len(line) for line in lines) <= 40
    assert 'rate_hz=50' in text and 'port=?' in text and 'gains=[1, 2, 3]' in text
    assert '<joint>.{id=?, ratio=1}' in ''.join(lines)


def test_section_and_nest_turn_flat_names_into_what_a_core_constructor_takes():
    flat = {'a.b': 1, 'a.c.d': 2, 'e': 3}
    assert section(flat, 'a') == {'b': 1, 'c.d': 2}
    assert nest(flat) == {'a': {'b': 1, 'c': {'d': 2}}, 'e': 3}
    with pytest.raises(ConfigError, match='conflicts'):
        nest({'a': 1, 'a.b': 2})


def test_check_params_fills_defaults_and_names_unknown_keys_with_their_prefix():
    specs = {'kp': ParamSpec(float, 0.5, 'gain', minimum=0.0)}
    assert check_params(specs, {}) == {'kp': 0.5}
    with pytest.raises(ConfigError, match='left_proximal.pid.kq'):
        check_params(specs, {'kq': 1.0}, 'left_proximal.pid')
