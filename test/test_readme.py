"""Every command in the README's code blocks is run on the mock, or checked: the README holds.

Each command line of ``README.md``'s ``bash`` blocks (continuation lines joined, comments
dropped) must match one rule of :func:`rule_of`, or the test fails: a command added to the
README needs a rule here. What is run and what is only checked, and why:

- **run on the mock**, in a scratch folder that has the checkout's ``config/``: the commands a
  lab engineer types before the robot, and the chain they form (``experiment`` makes the bags
  that ``analyze`` and ``identify`` read, ``identify --plant-out`` the plant file the rehearsal
  ``bringup mock --plant`` runs on). Shortened through their own options only: one trial,
  35 s of maneuver (``--trials``, ``--duration``), lockstep time where a bring-up would run in
  real time, and for the offline tools one trial per case; the experiments run side by side,
  each on its own DDS domain. A node (``ros2 run ... joint_controller``) is started, must come
  up, and is stopped with Ctrl-C. Each run must exit 0 (the node: after its SIGINT).
- **robot-only commands** (``experiment --robot``): the one whose bag a later command reads
  (the identification run) is run the same way without ``--robot``, as its rehearsal on the
  mock; the others are parsed, with ``--help`` (the first ``experiment`` runs that case).
- **parsed, with ``--help``**: ``tune`` (about 6 minutes), the demo (minutes; it is the
  README's first command, and CI runs it as ``tools/demo.sh`` elsewhere) and the
  commissioning tools of the Pi's checklist (``servo-scan``, ``servo-audit``, ``led-check``,
  ``calibrate``, ``preflight``: they need the servos and the markers; their own tests run them
  on the emulators): their own parser takes the README's arguments and ``--help`` exits 0; so
  is a command that reads what ``tune`` writes (its ``--out``: the rehearsal of tuned gains).
  ``tools/test.sh`` is this suite.
- **checked against the description** (ROS 2's command line is not installed here):
  ``ros2 launch`` (the launch file exists; every ``name:=value`` is one of its declared
  arguments, within its choices; ``test_launch_files.py`` loads the files),
  ``ros2 param set`` (the node's schema takes the value), ``ros2 service call`` (a node serves
  it, of that type), ``ros2 lifecycle set`` (a lifecycle node, a known transition).
- **machine set-up, not run**: ``sudo``, ``rosdep``, ``git clone``, ``cd``, ``source``,
  ``export`` and
  ``tools/setup.sh`` (which ``tools/test.sh`` runs before this test).
"""

from collections.abc import Callable
import importlib
import os
from pathlib import Path
import re
import shlex
import signal
import subprocess
import sys
import time

import pytest

from spot_gripper import cli
from spot_gripper_ros import experiment
from spot_gripper_ros import suite_description as suite
from spot_gripper_ros.lifecycle import TRANSITIONS
from spot_gripper_ros.processes import executable_path
from spot_gripper_ros.testing import isolated_domain, wait_for

WORKSPACE = Path(__file__).resolve().parents[1]
README = WORKSPACE / 'README.md'
LAUNCH_ARGUMENTS = suite.LAUNCH_FILES
SET_UP = ('sudo', 'rosdep', 'git', 'cd', 'source', 'export', 'tools/setup.sh')
INSTALLED = 'install/spot_gripper_ros/lib/spot_gripper_ros/'
#: how a command is shortened: option -> the value it gets (added when missing)
SHORTER = {'experiment': {'--trials': '1', '--duration': '35'},
           'bringup': {'--duration': '25', '--time-mode': 'lockstep'},
           'simulate': {'--trials': '1', '--duration': '60'},
           'campaign': {'--trials': '1', '--duration': '31', '--no-figures': None}}
#: the order the runs need (what one makes, the next reads); README order otherwise
NEEDS_FIRST = ('experiment', 'identify', 'analyze')
#: what a node started from the README logs once it is up
UP_LINES = {'joint_controller': 'controlling', 'recorder': 'recording',
            'phasespace_bridge': 'publishing', 'joint_estimator': 'estimating',
            'actuator_bank': 'MX-28 bank on'}
#: the commissioning tools, which need the servos and the markers: parsed, with --help
COMMISSIONING = ('servo-scan', 'servo-audit', 'led-check', 'calibrate', 'preflight')


def readme_commands() -> list[str]:
    """Return every command line of the README's bash blocks, continuations joined."""
    commands, block, inside = [], '', False
    for line in README.read_text(encoding='utf-8').splitlines():
        if line.startswith('```'):
            inside = line.strip() == '```bash'
            continue
        if not inside:
            continue
        block += line.rstrip()
        if block.endswith('\\'):
            block = block[:-1] + ' '
            continue
        text = ' '.join(shlex.split(block, comments=True))
        block = ''
        if text:
            commands.extend(part.strip() for part in re.split(r'\s(?:&&|;)\s', text))
    return commands


def program(words: list[str]) -> tuple[str, list[str]]:
    """Return the program a command runs (a node executable, ``spot-gripper X``) and its args."""
    if words[0].startswith(INSTALLED):
        return words[0][len(INSTALLED):], words[1:]
    if words[:2] == ['ros2', 'run']:
        return words[3], words[4:]
    if words[0] == 'spot-gripper':
        return f'spot-gripper {words[1]}', words[2:]
    return words[0], words[1:]


# --- checks without running --------------------------------------------------------------


def check_launch(words: list[str]) -> None:
    assert words[2] == suite.PACKAGE, words
    launch_file = words[3]
    assert (WORKSPACE / 'src' / suite.PACKAGE / 'launch' / launch_file).is_file(), launch_file
    declared = {a.name: a for a in LAUNCH_ARGUMENTS[launch_file]}
    for item in words[4:]:
        name, _, value = item.partition(':=')
        assert name in declared, f'{launch_file} declares no argument {name!r}'
        choices = declared[name].choices
        assert choices is None or value in choices, f'{name}:={value} not in {choices}'


def node_schema(executable: str):
    module = importlib.import_module(f'spot_gripper_ros.{executable}')
    return next(getattr(module, n).SCHEMA for n in dir(module)
                if getattr(getattr(module, n), 'SCHEMA', None) is not None
                and isinstance(getattr(module, n), type))


def check_param_set(words: list[str]) -> None:
    node, key, text = words[3].lstrip('/'), words[4], words[5]
    assert node in suite.NODES, node
    value: object = text
    if text in ('true', 'false'):   # ros2 param set reads its value as YAML
        value = text == 'true'
    else:
        try:
            value = float(text)
        except ValueError:
            pass
    node_schema(node).spec(key).check(value, key)  # raises naming the key or the value


def check_service_call(words: list[str]) -> None:
    name, kind = words[3].lstrip('/'), words[4]
    served = {f'{node}/{name.removeprefix("~/")}': service.type
              for node, interface in suite.NODES.items()
              for service in interface.services for name in service.names()}
    assert served.get(name) == kind, (name, kind)


def check_lifecycle(words: list[str]) -> None:
    node, transition = words[3].lstrip('/'), words[4]
    assert suite.NODES[node].lifecycle, node
    assert transition in TRANSITIONS, transition


def check_parses(words: list[str]) -> None:
    name, arguments = program(words)
    if name == 'tools/demo.sh':
        command = [sys.executable, '-m', 'spot_gripper_ros.demo']
        from spot_gripper_ros import demo
        with pytest.raises(SystemExit) as stop:  # the demo's own parser, then --help
            demo.main([*arguments, '--definitely-not-an-option'])
        assert stop.value.code == 2
    elif name == 'experiment':
        command = [str(executable_path('experiment'))]
        experiment.build_parser().parse_args(arguments)
    else:
        command = ['spot-gripper', name.split()[1]]
        cli.build_parser(name.split()[1]).parse_args([name.split()[1], *arguments])
    result = subprocess.run([*command, '--help'], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and 'usage' in result.stdout, result.stderr


# --- runs ----------------------------------------------------------------------------------


def shortened(name: str, arguments: list[str]) -> list[str]:
    """Return ``arguments`` with the shortening options of ``name`` (see SHORTER)."""
    arguments = [a for a in arguments if a != '--robot']  # the rehearsal on the mock
    for option, value in SHORTER.get(name.split()[-1] if name != 'bringup' else name,
                                     {}).items():
        if option in arguments:
            if value is not None:
                arguments[arguments.index(option) + 1] = value
        else:
            arguments += [option] if value is None else [option, value]
    return arguments


def command_line(name: str, arguments: list[str]) -> list[str]:
    if name.startswith('spot-gripper '):
        return ['spot-gripper', name.split()[1], *arguments]
    return [str(executable_path(name)), *arguments]


def run_to_the_end(commands: list[tuple[str, list[str]]], cwd: Path) -> None:
    """Run ``commands`` side by side, each on its own DDS domain; each must exit 0."""
    running = []
    for name, arguments in commands:
        env = dict(os.environ, **isolated_domain())
        running.append((name, subprocess.Popen(
            command_line(name, shortened(name, arguments)), cwd=cwd, env=env, text=True,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)))
    started = time.monotonic()
    for name, process in running:
        output, _ = process.communicate(timeout=600)
        assert process.returncode == 0, f'{name}: {output[-3000:]}'
        print(f'README: {name} done after {time.monotonic() - started:.0f} s')


def run_node_until_up(name: str, arguments: list[str], cwd: Path, up: str) -> None:
    """Start a node, wait for its start-up line, Ctrl-C it: it must come up and exit 0."""
    log = cwd / f'{name}.log'
    with log.open('w') as output:
        process = subprocess.Popen(command_line(name, arguments), cwd=cwd, stdout=output,
                                   stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                   env=dict(os.environ, **isolated_domain()))
    try:
        wait_for(lambda: up in log.read_text() or process.poll() is not None, 60,
                 f'{name} to start')
        assert process.poll() is None, log.read_text()
    finally:
        process.send_signal(signal.SIGINT)
        status = process.wait(60)
    assert status == 0, log.read_text()


def bag_is_read(arguments: list[str]) -> bool:
    """Return whether another README command names the first bag of this experiment."""
    options = experiment.build_parser().parse_args(arguments)
    bag = f'{options.controller}_{options.arm}_{options.maneuver}_trial1'
    return any(bag in command for command in readme_commands())


def tuned_files() -> set[str]:
    """Return the files the README's ``tune`` commands write (they are only parsed)."""
    found = set()
    for command in readme_commands():
        name, arguments = program(shlex.split(command))
        if name == 'spot-gripper tune' and '--out' in arguments[:-1]:
            found.add(arguments[arguments.index('--out') + 1])
    return found


def rule_of(command: str) -> tuple[str, Callable[[list[str]], None] | None]:
    """Return what the test does with ``command`` (see the module docstring)."""
    words = command.split()
    name, arguments = program(words)
    if words[0] in SET_UP:
        return 'set-up', None
    if words[0] == 'tools/test.sh':
        return 'this suite', None
    if words[:2] == ['ros2', 'launch']:
        return 'launch', check_launch
    if words[:3] == ['ros2', 'param', 'set']:
        return 'param', check_param_set
    if words[:3] == ['ros2', 'service', 'call']:
        return 'service', check_service_call
    if words[:3] == ['ros2', 'lifecycle', 'set']:
        return 'lifecycle', check_lifecycle
    if name in ('tools/demo.sh', 'spot-gripper tune') or \
            name in {f'spot-gripper {tool}' for tool in COMMISSIONING}:
        return 'parse', check_parses
    if name.startswith('spot-gripper ') and tuned_files() & set(arguments):
        return 'parse', check_parses
    if name == 'experiment' and '--robot' in arguments and not bag_is_read(arguments):
        return 'parse', check_parses
    if name in suite.NODES:
        return 'node', None
    if name.startswith('spot-gripper ') or name in ('bringup', 'experiment', 'composed'):
        return 'run', None
    raise AssertionError(f'the README command {command!r} has no rule in {__file__}')


def test_every_readme_command_runs_on_the_mock_or_is_checked(tmp_path):
    commands = readme_commands()
    assert len(commands) > 30, commands  # the blocks were found
    runs: list[tuple[str, list[str]]] = []
    nodes: list[tuple[str, list[str]]] = []
    for command in commands:
        kind, check = rule_of(command)
        if check is not None:
            check(shlex.split(command))
        elif kind == 'run':
            runs.append(program(shlex.split(command)))
        elif kind == 'node':
            nodes.append(program(shlex.split(command)))
    (tmp_path / 'config').symlink_to(WORKSPACE / 'config')
    stage = {name: [r for r in runs if r[0].endswith(name)] for name in NEEDS_FIRST}
    first = [r for r in runs if r not in sum(stage.values(), [])]
    # the experiments (the bags) and the commands that need nothing, side by side; then identify
    # (the plant file); then analyze and the rehearsal on the identified plant
    run_to_the_end(stage['experiment'] + [r for r in first if '--plant' not in r[1]], tmp_path)
    run_to_the_end(stage['identify'], tmp_path)
    run_to_the_end(stage['analyze'] + [r for r in first if '--plant' in r[1]], tmp_path)
    assert (tmp_path / 'report' / 'summary.json').is_file()
    assert (tmp_path / 'my_plant.yaml').is_file()
    recorder_dir = tmp_path / 'recording'  # beside bags/, which analyze reads whole
    recorder_dir.mkdir()
    for name, arguments in nodes:
        where = recorder_dir if name == 'recorder' else tmp_path
        run_node_until_up(name, arguments, where, UP_LINES[name])
    assert (recorder_dir / 'bags' / 'l1_bent_1' / 'metadata.yaml').is_file()
