"""The geometry parameter file: Table 1 values, SI inside, errors that name the key."""

import math
import os
from pathlib import Path
import subprocess
import sys

import pytest
import yaml

from spot_gripper.config import ConfigError, config_path, flatten, load_yaml, node_parameters
from spot_gripper.geometry import (
    GEOMETRY_SPECS,
    MEASURED_POINTS,
    Geometry,
    default_geometry,
    geometry_from_parameters,
    geometry_parameters,
    load_geometry,
)


def shipped_section() -> dict:
    return node_parameters(load_yaml(config_path('geometry.yaml')), 'joint_estimator')[
        'geometry']


def write_geometry(tmp_path: Path, section: dict, node: str = 'joint_estimator') -> Path:
    path = tmp_path / 'geometry.yaml'
    path.write_text(yaml.safe_dump({node: {'ros__parameters': {'geometry': section}}}))
    return path


def test_shipped_geometry_holds_table_1_in_si_units():
    g = default_geometry()
    # Table 1 of the paper
    assert g.l0 == pytest.approx(0.2304)
    assert g.l1 == pytest.approx(0.03835)
    assert g.l2 == pytest.approx(0.03427)
    assert g.beta0 == pytest.approx(math.radians(68.3))
    assert g.beta1 == pytest.approx(math.radians(57.0))
    assert g.beta2 == pytest.approx(math.radians(10.0))


def test_shipped_geometry_maps_every_measured_point_and_four_base_leds_to_distinct_ids():
    g = default_geometry()
    assert sorted(g.marker_of_point) == sorted(MEASURED_POINTS)
    assert len(g.base_marker_ids) == 4
    ids = list(g.marker_ids)
    assert len(ids) == len(set(ids)) == 11
    assert {g.point_of_marker[m]: m for m in g.point_of_marker} == g.marker_of_point
    assert g.base_marker_xy.shape == (4, 2)


def test_every_length_the_forward_model_needs_is_positive_and_believable():
    g = default_geometry()
    for name in ('upper_arm', 'forearm', 'wrist_link', 'proximal_link', 'distal_link'):
        assert 0.01 < getattr(g, name) < 0.5, name


def test_loading_an_explicit_path_gives_the_same_geometry(tmp_path):
    path = write_geometry(tmp_path, shipped_section())
    assert load_geometry(path) == default_geometry()


def test_the_wildcard_section_form_is_accepted_like_params_file_does(tmp_path):
    path = write_geometry(tmp_path, shipped_section(), node='/**')
    assert load_geometry(path) == default_geometry()


def test_parameters_round_trip_through_the_yaml_form():
    g = default_geometry()
    again = geometry_from_parameters(geometry_parameters(g))
    for field in ('l0', 'l1', 'l2', 'beta0', 'beta1', 'beta2', 'upper_arm', 'forearm',
                  'wrist_link', 'proximal_link', 'distal_link'):
        assert getattr(again, field) == pytest.approx(getattr(g, field), rel=1e-12)
    assert again.point_marker_ids == g.point_marker_ids
    assert again.base_marker_ids == g.base_marker_ids


@pytest.mark.parametrize('key', ['l0_mm', 'beta2_deg', 'forearm_mm', 'base_marker_ids',
                                 'point_marker_ids'])
def test_a_missing_key_fails_naming_it(tmp_path, key):
    section = shipped_section()
    del section[key]
    with pytest.raises(ConfigError, match=key) as error:
        load_geometry(write_geometry(tmp_path, section))
    assert 'geometry.yaml' in str(error.value)


def test_a_missing_point_id_names_the_point(tmp_path):
    section = shipped_section()
    del section['point_marker_ids']['p10']
    with pytest.raises(ConfigError, match=r'point_marker_ids\.p10'):
        load_geometry(write_geometry(tmp_path, section))


@pytest.mark.parametrize(('key', 'value'), [
    ('l1_mm', 'long'), ('beta1_deg', True), ('base_marker_ids', 3), ('point_marker_ids', [4])])
def test_a_mistyped_key_fails_naming_it(tmp_path, key, value):
    section = shipped_section()
    section[key] = value
    with pytest.raises(ConfigError, match=key):
        load_geometry(write_geometry(tmp_path, section))


def test_a_mistyped_list_element_names_its_index(tmp_path):
    section = shipped_section()
    section['base_marker_x_mm'][2] = 'left'
    with pytest.raises(ConfigError, match=r'base_marker_x_mm\[2\]'):
        load_geometry(write_geometry(tmp_path, section))


def test_an_unknown_key_is_rejected_naming_it(tmp_path):
    section = shipped_section()
    section['l3_mm'] = 12.0
    with pytest.raises(ConfigError, match='l3_mm'):
        load_geometry(write_geometry(tmp_path, section))


@pytest.mark.parametrize(('key', 'value'), [('l2_mm', 0.0), ('upper_arm_mm', -5.0),
                                            ('beta0_deg', 400.0)])
def test_an_out_of_range_value_fails_naming_the_key(tmp_path, key, value):
    section = shipped_section()
    section[key] = value
    with pytest.raises(ConfigError, match=key):
        load_geometry(write_geometry(tmp_path, section))


def test_an_led_id_used_twice_is_rejected(tmp_path):
    section = shipped_section()
    section['point_marker_ids']['p11'] = section['base_marker_ids'][0]
    with pytest.raises(ConfigError, match='more than once'):
        load_geometry(write_geometry(tmp_path, section))


def test_base_led_lists_of_different_length_are_rejected(tmp_path):
    section = shipped_section()
    section['base_marker_y_mm'] = section['base_marker_y_mm'][:3]
    with pytest.raises(ConfigError, match='same length'):
        load_geometry(write_geometry(tmp_path, section))


def test_base_leds_on_one_line_cannot_give_a_yaw(tmp_path):
    section = shipped_section()
    section['base_marker_y_mm'] = [0.0, 0.0, 0.0, 0.0]
    with pytest.raises(ConfigError, match='one line'):
        load_geometry(write_geometry(tmp_path, section))


def test_a_file_without_the_geometry_section_says_so(tmp_path):
    path = tmp_path / 'geometry.yaml'
    path.write_text(yaml.safe_dump({'joint_estimator': {'ros__parameters': {'frame_id': 'x'}}}))
    with pytest.raises(ConfigError, match='geometry'):
        load_geometry(path)


def test_geometry_is_immutable():
    g = default_geometry()
    with pytest.raises(AttributeError):
        g.l0 = 1.0  # type: ignore[misc]
    assert isinstance(g, Geometry)


def test_every_parameter_key_has_a_description_and_the_shipped_file_sets_each():
    assert all(spec.description for spec in GEOMETRY_SPECS.values())
    assert set(flatten(shipped_section())) == set(GEOMETRY_SPECS)


def test_the_shipped_file_states_the_schemas_defaults():
    # config/geometry.yaml documents the geometry the estimator runs on without it
    defaults = {key: spec.default for key, spec in GEOMETRY_SPECS.items()}
    assert flatten(shipped_section()) == defaults
    assert geometry_from_parameters(shipped_section()) == default_geometry()


def test_the_spec_converts_the_files_units_to_si():
    # the file writes mm and degrees; the geometry holds metres and radians
    assert GEOMETRY_SPECS['l0_mm'].si(230.4) == pytest.approx(0.2304)
    assert GEOMETRY_SPECS['beta1_deg'].si(57.0) == pytest.approx(math.radians(57.0))
    assert GEOMETRY_SPECS['base_marker_x_mm'].si([150.0, -150.0]) == pytest.approx([0.15, -0.15])
    assert GEOMETRY_SPECS['point_marker_ids.p2'].si(4) == 4


def test_the_estimator_schema_reads_no_file_at_import():
    # the node's geometry defaults are the spec's: importing the schema with no config
    # folder at all works, and the defaults are Table 1's
    code = ('from spot_gripper.marker_estimator import JOINT_ESTIMATOR_SCHEMA as s; '
            "print(s.spec('geometry.l0_mm').default, s.spec('geometry.beta0_deg').default)")
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=60, env=dict(os.environ, SPOT_GRIPPER_CONFIG='/nonexistent'))
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ['230.4', '68.3']
