"""package.xml describes the runtime: every module a package imports comes from one of its keys.

``rosdep install --from-paths src -y --ignore-src`` installs what the package.xml files name,
so a module imported by a package's code (or its launch files) must be provided by an
``exec_depend`` (or ``depend``) key of that package, and a module its tests import by a key of
any kind. The map below says which rosdep key provides which import; the standard library
(``sys.stdlib_module_names``) and the package itself need none.
"""

import ast
from pathlib import Path
import sys
import xml.etree.ElementTree as ElementTree

import pytest

WORKSPACE = Path(__file__).resolve().parents[1]
PACKAGES = ('spot_gripper', 'spot_gripper_ros')

#: rosdep key -> the top-level modules it provides
PROVIDES = {
    'python3-numpy': {'numpy'},
    'python3-scipy': {'scipy'},
    'python3-yaml': {'yaml'},
    'python3-matplotlib': {'matplotlib'},
    'python3-serial': {'serial'},
    'python3-rosbags-pip': {'rosbags'},
    'python3-pytest': {'pytest'},
    'python3-hypothesis': {'hypothesis'},
    'dynamixel_sdk': {'dynamixel_sdk'},
    'rclpy': {'rclpy'},
    'launch': {'launch'},
    'launch_ros': {'launch_ros'},
    'ament_index_python': {'ament_index_python'},
    'spot_gripper': {'spot_gripper'},
    **{name: {name} for name in (
        'builtin_interfaces', 'std_msgs', 'std_srvs', 'sensor_msgs', 'geometry_msgs',
        'diagnostic_msgs', 'rosgraph_msgs', 'lifecycle_msgs', 'rcl_interfaces')},
}
RUN_TAGS = ('depend', 'exec_depend')
TEST_TAGS = RUN_TAGS + ('test_depend',)


def keys(package: str, tags: tuple[str, ...]) -> set[str]:
    root = ElementTree.parse(WORKSPACE / 'src' / package / 'package.xml').getroot()
    return {element.text.strip() for tag in tags for element in root.iter(tag)}


def imported_modules(paths: list[Path]) -> dict[str, list[str]]:
    """Return ``{top-level module: [files importing it]}`` for absolute imports in ``paths``."""
    modules: dict[str, list[str]] = {}
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for name in names:
                modules.setdefault(name.split('.')[0], []).append(
                    str(path.relative_to(WORKSPACE) if path.is_relative_to(WORKSPACE)
                        else path))
    return modules


def missing(package: str, paths: list[Path], tags: tuple[str, ...]) -> list[str]:
    provided = set().union(*(PROVIDES.get(key, set()) for key in keys(package, tags)))
    problems = []
    for module, where in sorted(imported_modules(paths).items()):
        if module in sys.stdlib_module_names or module == package or module in provided:
            continue
        known = [key for key, modules in PROVIDES.items() if module in modules]
        hint = f'add <exec_depend>{known[0]}</exec_depend>' if known else (
            'add its rosdep key to package.xml and to PROVIDES here')
        problems.append(f'{module} (imported by {where[0]}): {hint}')
    return problems


@pytest.mark.parametrize('package', PACKAGES)
def test_every_module_the_code_imports_is_a_run_dependency(package):
    source = WORKSPACE / 'src' / package
    paths = sorted((source / package).rglob('*.py')) + sorted(source.glob('launch/*.py'))
    assert paths
    assert missing(package, paths, RUN_TAGS) == []


@pytest.mark.parametrize('package', PACKAGES)
def test_every_module_the_tests_import_is_a_dependency(package):
    paths = sorted((WORKSPACE / 'src' / package / 'test').rglob('*.py'))
    assert paths
    assert missing(package, paths, TEST_TAGS) == []


def test_the_check_finds_an_undeclared_import(tmp_path):
    code = tmp_path / 'uses_serial.py'
    code.write_text('import serial\nimport json\n')
    assert missing('spot_gripper_ros', [code], RUN_TAGS)[0].startswith('serial')
