"""The shipped tuned presets: loaded like the paper's, checked on seeds the tuner never saw.

Each loads like the paper's file and records how it was found; each meets the paper's
figures on unseen seeds, none oscillates on any of 20 seeds, and the PID preset (the
reference as feedforward) lags the static arms by at most 50 ms.
"""

import math
import re

import pytest
import yaml

from spot_gripper.batch import file_params
from spot_gripper.commands.campaign import PAPER_FIGURES
from spot_gripper.config import config_path, load_yaml
from spot_gripper.controllers import read_controller_file
from spot_gripper.plant import ARM_CONFIGURATIONS
from spot_gripper.plant_parameters import load_plant_parameters
from spot_gripper.presets import TUNED_LAWS, tuned_path
from spot_gripper.tuning import MAX_LIMIT_SAMPLES, MAX_RIPPLE_DEG, SEARCH_SPACES, validate

UNSEEN = range(2000, 2020)


def load_yaml_value(text):
    return yaml.safe_load(text)  # neither the tuner's search (100..) nor its validation (1000..)


@pytest.mark.parametrize('kind', TUNED_LAWS)
def test_a_tuned_preset_loads_like_the_paper_file_and_records_its_command(kind):
    paper_file = config_path(f'controllers/{kind}.yaml')
    tuned_file = tuned_path(kind)
    assert list(load_yaml(tuned_file)) == list(load_yaml(paper_file))  # the same node key
    paper = read_controller_file(paper_file).settings['left_proximal']
    tuned = read_controller_file(tuned_file).settings['left_proximal']
    assert tuned.type == kind and tuned.limits == paper.limits
    searched = {key.name for key in SEARCH_SPACES[kind]}
    assert any(tuned.laws[kind][k] != paper.laws[kind][k] for k in searched)
    text = tuned_file.read_text()
    command = re.search(rf'spot-gripper tune --controller {kind} .*', text)
    assert command and 'sha256' in text
    # every key but the searched ones is the paper file's, or what the command --set
    settings = dict(re.findall(r'--set (\w+)=(\S+)', command.group(0)))
    assert all(tuned.laws[kind][k] == v for k, v in paper.laws[kind].items()
               if k not in searched and k not in settings)
    assert all(load_yaml_value(v) == tuned.laws[kind][k] for k, v in settings.items())
    assert 'starting point for the hardware, found on a model' in text


def test_no_tuned_preset_oscillates_and_each_meets_the_papers_figures_on_unseen_seeds():
    plant = load_plant_parameters()
    for kind in TUNED_LAWS:
        law, bypass = file_params(kind, tuned_path(kind))
        cases = validate(kind, {'tuned': law}, bypass, plant, UNSEEN)['tuned']  # 500 s
        for arm in ARM_CONFIGURATIONS:
            case = cases[arm]
            where = f'{kind} {arm}'
            assert case['worst_ripple_deg'] < MAX_RIPPLE_DEG, where
            assert case['limit_samples'] <= MAX_LIMIT_SAMPLES, where
            figure = PAPER_FIGURES[(arm, kind)]
            mean = case['mean_trajectory']   # the paper's reading: the trials' mean
            if figure.max_abs_error_deg is not None:
                assert mean['max_abs_error_deg'] <= figure.max_abs_error_deg, where
            if figure.phase_lag_s is not None:
                assert math.isfinite(mean['phase_lag_s'])
                assert abs(mean['phase_lag_s']) <= figure.phase_lag_s, where
            # a law with the reference as feedforward keeps the static arms' lag within 50 ms
            if law.get('feedforward') and arm != 'moving':
                assert abs(mean['phase_lag_s']) <= 0.05, where
