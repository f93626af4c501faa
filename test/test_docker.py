"""What can be checked of the Pi image without a container engine."""

from pathlib import Path
import re
import shlex

import yaml

WORKSPACE = Path(__file__).resolve().parents[1]
DOCKER = WORKSPACE / 'docker'


def dockerfile_instructions():
    text = (DOCKER / 'Dockerfile').read_text().replace('\\\n', ' ')
    return [line.strip().split(None, 1) for line in text.splitlines()
            if line.strip() and not line.strip().startswith('#')]


def test_image_is_built_on_the_official_jazzy_base():
    base = [args for op, args in dockerfile_instructions() if op == 'FROM']
    assert base and re.match(r'ros:jazzy(-[a-z-]+)?$', base[0]), base


def test_every_file_the_image_copies_exists():
    copies = [shlex.split(args)[:-1] for op, args in dockerfile_instructions() if op == 'COPY']
    assert copies
    for sources in copies:
        for source in sources:
            assert (WORKSPACE / source).exists(), f'Dockerfile copies missing {source}'


def test_the_image_builds_with_the_readme_setup_command():
    runs = ' '.join(args for op, args in dockerfile_instructions() if op == 'RUN')
    assert 'tools/setup.sh' in runs
    assert (WORKSPACE / 'tools' / 'setup.sh').is_file()


def test_dependencies_apt_provides_come_from_rosdep():
    runs = ' '.join(args for op, args in dockerfile_instructions() if op == 'RUN')
    assert 'rosdep install --from-paths src -y --ignore-src' in runs
    assert runs.index('rosdep install') < runs.index('tools/setup.sh')


def test_compose_runs_the_robot_launch_file_with_the_servo_port_and_host_network():
    compose = yaml.safe_load((DOCKER / 'compose.yaml').read_text())
    service = compose['services']['gripper']
    assert service['network_mode'] == 'host'
    assert any('/dev/ttyUSB0' in d for d in service['devices'])
    command = service['command']
    assert command[:4] == ['ros2', 'launch', 'spot_gripper_ros', 'robot.launch.py']
    launch = WORKSPACE / 'src' / 'spot_gripper_ros' / 'launch' / command[3]
    assert launch.is_file()
    assert 'activate:=${ACTIVATE:-false}' in command  # torque off until an operator says so
    readme = (WORKSPACE / 'README.md').read_text()
    assert 'docker compose -f docker/compose.yaml' in readme


def test_compose_sets_an_explicit_domain_and_discovery_range_for_the_robot():
    service = yaml.safe_load((DOCKER / 'compose.yaml').read_text())['services']['gripper']
    environment = dict(item.split('=', 1) for item in service['environment'])
    domain = re.fullmatch(r'\$\{\w+:-(\d+)\}', environment['ROS_DOMAIN_ID'])
    assert domain and int(domain.group(1)) not in (0,), environment['ROS_DOMAIN_ID']
    assert re.fullmatch(r'\$\{\w+:-(SUBNET|LOCALHOST)\}',
                        environment['ROS_AUTOMATIC_DISCOVERY_RANGE'])


def test_entrypoint_sources_jazzy_then_the_workspace():
    commands = [line for line in (DOCKER / 'entrypoint.sh').read_text().splitlines()
                if line.strip() and not line.lstrip().startswith('#')]
    sourced = [line.split()[1] for line in commands if line.startswith('source ')]
    assert sourced == ['/opt/ros/jazzy/setup.bash', '/ws/tools/env.sh']
    assert commands[-1] == 'exec "$@"'
