"""The joint_controller's schema and the shipped controller files written against it.

A gain is written in one place: each file of ``config/controllers/`` carries only its own
law's section, and every other law takes the schema's defaults (the laws' own specs). Every
file, the tuned ones too, carries the supervisor's section with the schema's defaults.
"""

import json

import pytest

from spot_gripper import cli
from spot_gripper.commands.tune import _only_law_section
from spot_gripper.config import (
    ConfigError,
    config_dir,
    config_path,
    flatten,
    load_yaml,
    node_parameters,
)
from spot_gripper.controllers import LAWS, SAFETY_SPECS, read_controller_file
from spot_gripper.controllers.base import LIMIT_SPECS
from spot_gripper.controllers.factory import (
    CONTROLLER_SCHEMA,
    NODE_NAME,
    parse_controller_parameters,
)
from spot_gripper.controllers.supervisor import SUPERVISOR_SPECS
from spot_gripper.presets import TUNED_LAWS, tuned_path

JOINT = 'left_proximal'
SHIPPED_LIMITS = {'command_min': -1.75, 'command_max': 0.5, 'command_rate_max': 5.0,
                  'max_dt': 0.5, 'state_timeout_s': 0.25, 'lag_max': 0.3,
                  'lag_time_s': 0.5}


def law_defaults(kind: str) -> dict:
    """Return law ``kind``'s parameters as the schema fills them in."""
    return {key: spec.check(spec.default, key) for key, spec in LAWS[kind].SPECS.items()}


def file_keys(path) -> set[str]:
    return set(flatten(node_parameters(load_yaml(path), NODE_NAME, str(path))))


@pytest.mark.parametrize('kind', LAWS)
def test_a_shipped_file_selects_its_law_with_the_schemas_defaults_for_every_law(kind):
    parsed = read_controller_file(config_path(f'controllers/{kind}.yaml'))
    assert parsed.joints == [JOINT]
    assert parsed.node == {'enabled': True, 'debug': False, 'diagnostics_period': 1.0}
    settings = parsed.settings[JOINT]
    assert (settings.type, settings.enabled) == (kind, True)
    assert settings.limits == SHIPPED_LIMITS
    assert settings.supervisor == {key: spec.default for key, spec in SUPERVISOR_SPECS.items()}
    for law in LAWS:  # its own law written out, the others switched to at run time
        assert settings.laws[law] == law_defaults(law), law
        assert settings.build(JOINT, law).params == {**law_defaults(law), **SHIPPED_LIMITS}


@pytest.mark.parametrize('kind', LAWS)
def test_a_shipped_file_carries_only_its_own_laws_section(kind):
    keys = file_keys(config_path(f'controllers/{kind}.yaml'))
    sections = {name.split('.')[1] for name in keys if name.startswith(JOINT + '.')}
    assert sections == {'type', 'enabled', 'limits', 'supervisor', kind}
    # the supervisor is on, every key written out (with the reason in a comment)
    assert {f'{JOINT}.supervisor.{key}' for key in SUPERVISOR_SPECS} <= keys
    assert {f'{JOINT}.{kind}.{key}' for key in LAWS[kind].SPECS} - keys <= {
        f'{JOINT}.l1.control_period'}


def test_every_law_key_is_written_in_exactly_one_file_of_config_controllers():
    files = sorted((config_dir() / 'controllers').glob('*.yaml'))
    assert [f.stem for f in files] == sorted(LAWS)
    keys = {f.name: file_keys(f) for f in files}
    for kind, law in LAWS.items():
        for key in law.SPECS:
            name = f'{JOINT}.{kind}.{key}'
            holders = [f for f, names in keys.items() if name in names]
            assert len(holders) <= 1, (name, holders)
            if key != 'control_period':  # the sampling period is the loop's, not a gain
                assert holders == [f'{kind}.yaml'], name


@pytest.mark.parametrize('kind', TUNED_LAWS)
def test_a_tuned_preset_carries_only_the_tuned_laws_section(kind):
    keys = file_keys(tuned_path(kind))
    sections = {name.split('.')[1] for name in keys if name.startswith(JOINT + '.')}
    assert sections == {'type', 'enabled', 'limits', 'supervisor', kind}
    tuned = read_controller_file(tuned_path(kind)).settings[JOINT]
    assert tuned.supervisor == {key: spec.default for key, spec in SUPERVISOR_SPECS.items()}
    for law in set(LAWS) - {kind}:
        assert tuned.laws[law] == law_defaults(law)


def test_the_tune_writer_drops_the_other_laws_sections_of_a_file_that_has_them(tmp_path):
    # a file written out in full, as the shipped files were
    full = {'joints': [JOINT], JOINT: {'type': 'pid', 'limits': SHIPPED_LIMITS,
                                       **{kind: law_defaults(kind) for kind in LAWS}}}
    text = '/**:\n  ros__parameters:\n' + ''.join(
        f'    {line}\n' for line in _yaml_lines(full))
    written = tmp_path / 'written.yaml'
    written.write_text(_only_law_section(text, 'pid'))
    keys = file_keys(written)
    assert {name.split('.')[1] for name in keys if name.startswith(JOINT + '.')} == {
        'type', 'limits', 'pid'}
    source = tmp_path / 'full.yaml'
    source.write_text(text)
    assert read_controller_file(written).settings == read_controller_file(source).settings


def _yaml_lines(mapping: dict, indent: int = 0) -> list[str]:
    lines = []
    for key, value in mapping.items():
        if isinstance(value, dict):
            lines.append(' ' * indent + f'{key}:')
            lines += _yaml_lines(value, indent + 2)
        else:
            lines.append(' ' * indent + f'{key}: {json.dumps(value)}')
    return lines


def test_the_schema_takes_every_per_joint_spec_from_the_laws_and_the_safety_layer():
    for kind, law in LAWS.items():
        for key, spec in law.SPECS.items():
            assert CONTROLLER_SCHEMA.spec_of(f'right_distal.{kind}.{key}') is spec
    assert set(LIMIT_SPECS) == set(SAFETY_SPECS)
    for key, spec in LIMIT_SPECS.items():
        assert CONTROLLER_SCHEMA.spec_of(f'{JOINT}.limits.{key}') is spec
    for key, spec in SUPERVISOR_SPECS.items():
        assert CONTROLLER_SCHEMA.spec_of(f'{JOINT}.supervisor.{key}') is spec
    read_only = {name for name, spec in CONTROLLER_SCHEMA.expanded([JOINT]).items()
                 if spec.read_only}
    assert read_only == {'joints', 'diagnostics_period'}


@pytest.mark.parametrize('params, named', [
    ({'joints': []}, 'joints'),
    ({'joints': [JOINT, JOINT]}, 'joints'),
    ({'joints': ['left_pinky']}, 'left_pinky'),
    ({JOINT: {'pid': {'kp': 0.5, 'kpp': 1.0}}}, 'left_proximal.pid.kpp'),
    ({'right_distal': {'limits': {'max_dt': 0.0}}}, 'right_distal.limits.max_dt'),
    ({'right_distal': {'limits': {'command_min': 1.0, 'command_max': 0.0}}},
     'right_distal.none.command_min'),
])
def test_a_bad_key_is_named_also_in_a_section_of_a_joint_not_driven(params, named):
    with pytest.raises(ConfigError, match=named.replace('.', r'\.')):
        parse_controller_parameters(params, 'file.yaml')


def test_l1_check_reads_a_file_without_an_l1_section_with_the_l1_defaults(capsys):
    assert cli.main(['l1-check', '--json', str(config_path('controllers/pid.yaml'))]) == 0
    joint = json.loads(capsys.readouterr().out)['joints'][JOINT]
    assert joint['type'] == 'pid'
    defaults = law_defaults('l1')
    assert (joint['k'], joint['input_gain_max'], joint['control_period']) == (
        defaults['k'], defaults['input_gain_max'], defaults['control_period'])
