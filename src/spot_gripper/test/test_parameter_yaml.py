"""Parameter files are read as rcl reads them, within bounds: a bad file fails at once.

What rcl itself gives for the same files is checked against a real rcl node in
``src/spot_gripper_ros/test/test_parameters.py``; here the reader alone, and every tool that
reads a parameter file.
"""

import pytest

from spot_gripper.cli import main
from spot_gripper.config import (
    MAX_YAML_BYTES,
    MAX_YAML_DEPTH,
    MAX_YAML_VALUES,
    ConfigError,
    flatten,
    load_yaml,
    node_parameters,
    parse_yaml,
)


def alias_bomb(levels: int = 9, width: int = 10) -> str:
    """Return a parameter file whose aliased mappings expand to ``width ** levels`` values."""
    lines = ['/**:', '  ros__parameters:',
             '    l0: &l0 {' + ', '.join(f'k{i}: 1' for i in range(width)) + '}']
    for level in range(1, levels):
        lines.append(f'    l{level}: &l{level} {{'
                     + ', '.join(f'k{i}: *l{level - 1}' for i in range(width)) + '}')
    return '\n'.join(lines) + '\n'


def test_an_alias_bomb_is_refused_at_its_first_alias(tmp_path):
    path = tmp_path / 'bomb.yaml'
    path.write_text(alias_bomb())  # 10**9 values once expanded
    with pytest.raises(ConfigError, match=r'bomb.yaml, line 4: YAML aliases \(\*l0\) are '
                       'not read, as rcl does not read them'):
        load_yaml(path)


def test_a_file_larger_than_a_parameter_file_is_refused_unread(tmp_path):
    path = tmp_path / 'big.yaml'
    with path.open('w') as stream:
        stream.write('/**:\n  ros__parameters:\n')
        for i in range(MAX_YAML_BYTES // 10):
            stream.write(f'    k{i}: {i}\n')
    assert path.stat().st_size > MAX_YAML_BYTES
    with pytest.raises(ConfigError, match=f'more than the {MAX_YAML_BYTES} bytes read from such '
                       'a file'):
        load_yaml(path)


@pytest.mark.parametrize(('text', 'message'), [
    ('a: ' + '[' * (MAX_YAML_DEPTH + 1) + ']' * (MAX_YAML_DEPTH + 1),
     f'nested more than {MAX_YAML_DEPTH} deep'),
    ('a: [' + ', '.join(['1'] * MAX_YAML_VALUES) + ']', f'more than {MAX_YAML_VALUES} values'),
    ('/**:\n  ros__parameters:\n    kp: 1\n    kp: 2\n',
     r"line 4: key 'kp' is given twice in one mapping"),
    ('/**:\n  ros__parameters:\n    kp:\n', 'line 3: a key has no value'),
    ('a: !!float 1\n', 'tag tag:yaml.org,2002:float is not read'),
    ('a: 1\n---\nb: 2\n', 'one YAML document'),
    ('a: [1\n', 'is not valid YAML'),
    ('{[1]: 2}\n', 'a key must be a plain name'),
])
def test_what_rcl_does_not_read_is_refused_naming_the_line(text, message):
    with pytest.raises(ConfigError, match=message):
        parse_yaml(text, 'the file')


def test_the_tools_take_a_nodes_values_with_rcls_precedence_between_sections():
    document = parse_yaml('maneuver:\n  ros__parameters: {a: 1, b: 1}\n'
                          '/**:\n  ros__parameters: {a: 2, c: {d: 2}}\n'
                          '/maneuver:\n  ros__parameters: {c: {d: 3}}\n'
                          'other:\n  ros__parameters: {a: 4}\n')
    # in the order the names first appear: maneuver, /**, /maneuver (other does not apply)
    assert flatten(node_parameters(document, 'maneuver')) == {'a': 2, 'b': 1, 'c.d': 3}
    assert flatten(node_parameters(document, 'other')) == {'a': 4, 'c.d': 2}
    with pytest.raises(ConfigError, match="no section for node 'plain'"):
        node_parameters(parse_yaml('other:\n  ros__parameters: {a: 1}\n'), 'plain')


@pytest.mark.parametrize('command', [
    ['l1-check', '{file}'],
    ['simulate', '--params', '{file}'],
    ['simulate', '--plant', '{file}'],
    ['simulate', '--maneuver-file', '{file}'],
    ['tune', '--controller', 'pid', '--params', '{file}', '--out', '{out}'],
    ['tune', '--controller', 'pid', '--plant', '{file}', '--out', '{out}'],
    ['campaign', '--trials', '1', '--plant', '{file}', '--out', '{out}'],
])
def test_every_tool_refuses_an_alias_bomb_in_one_line(tmp_path, capsys, command):
    path = tmp_path / 'bomb.yaml'
    path.write_text(alias_bomb())
    out = tmp_path / 'out'
    status = main([part.format(file=path, out=out) for part in command])
    error = capsys.readouterr().err
    assert status != 0
    assert 'Traceback' not in error
    assert error.splitlines()[-1].startswith(f'spot-gripper {command[0]}: {path}, line 4: YAML '
                                             'aliases (*l0) are not read'), error
