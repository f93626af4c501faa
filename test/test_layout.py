"""The workspace layout a user relies on: `ros2 run` executables and the `spot-gripper` command."""

import argparse
import importlib
import os
from pathlib import Path
import shutil
import subprocess

import pytest

WORKSPACE = Path(__file__).resolve().parents[1]
EXECUTABLES = ['phasespace_bridge', 'joint_estimator', 'joint_controller', 'actuator_bank',
               'mock_hardware', 'maneuver', 'recorder', 'bringup', 'experiment', 'composed']
LAUNCH_FILES = ['robot.launch.py', 'experiment.launch.py', 'mock.launch.py']


def install_prefix(package: str) -> Path:
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix and Path(prefix).name == package:
            return Path(prefix)
    pytest.fail(f'{package} is not in AMENT_PREFIX_PATH: source install/setup.bash')


@pytest.mark.parametrize('name', EXECUTABLES)
def test_every_design_executable_is_where_ros2_run_looks(name):
    path = install_prefix('spot_gripper_ros') / 'lib' / 'spot_gripper_ros' / name
    assert path.is_file(), f'{path} missing'
    assert os.access(path, os.X_OK), f'{path} is not executable'


def test_spot_gripper_command_is_on_path_and_lists_the_design_subcommands():
    exe = shutil.which('spot-gripper')
    assert exe, 'spot-gripper is not on PATH after sourcing install/setup.bash'
    result = subprocess.run([exe, '--help'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    for sub in ('simulate', 'analyze', 'campaign', 'identify', 'l1-check'):
        assert sub in result.stdout


def test_parameter_files_are_installed_to_share():
    share = install_prefix('spot_gripper') / 'share' / 'spot_gripper' / 'config'
    sources = sorted(p.relative_to(WORKSPACE / 'config')
                     for p in (WORKSPACE / 'config').rglob('*.yaml'))
    assert sources, 'config/ holds no parameter files'
    for relative in sources:
        assert (share / relative).is_file(), f'{relative} not installed to {share}'


@pytest.mark.parametrize('name', LAUNCH_FILES)
def test_every_launch_file_is_where_ros2_launch_looks(name):
    path = install_prefix('spot_gripper_ros') / 'share' / 'spot_gripper_ros' / 'launch' / name
    assert path.is_file(), f'{path} missing'


def discovery_range_after_sourcing(**env: str) -> str:
    environment = {k: v for k, v in os.environ.items() if k != 'ROS_AUTOMATIC_DISCOVERY_RANGE'}
    environment.update(env)
    result = subprocess.run(
        ['bash', '-c', f'source {WORKSPACE / "tools" / "env.sh"} && '
         'echo "$ROS_AUTOMATIC_DISCOVERY_RANGE"'],
        capture_output=True, text=True, env=environment, timeout=60)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


def test_the_workspace_shell_keeps_dds_on_this_machine_unless_told_otherwise():
    assert discovery_range_after_sourcing() == 'LOCALHOST'
    assert discovery_range_after_sourcing(ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET') == 'SUBNET'


def parser_actions(parser: argparse.ArgumentParser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from parser_actions(sub)
        elif not isinstance(action, argparse._HelpAction):
            yield action


@pytest.mark.parametrize('module', ['bringup', 'experiment'])
def test_every_launcher_option_has_help_text(module):
    parser = importlib.import_module(f'spot_gripper_ros.{module}').build_parser()
    actions = list(parser_actions(parser))
    assert actions
    for action in actions:
        assert action.help and len(action.help) > 10, f'{module}: {action.option_strings}'
