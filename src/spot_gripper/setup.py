import os

from setuptools import find_packages, setup

package_name = 'spot_gripper'
# The workspace's config/ is the single source of parameter files; it is installed here, in
# share/spot_gripper/config, where spot_gripper.config finds it.
config_root = os.path.join('..', '..', 'config')


def config_files():
    """Return data_files entries for every file under the workspace's config/."""
    entries = []
    for directory, _, files in os.walk(config_root):
        relative = os.path.relpath(directory, config_root)
        target = os.path.normpath(os.path.join('share', package_name, 'config', relative))
        paths = [os.path.join(directory, f) for f in sorted(files)]
        if paths:
            entries.append((target, paths))
    return entries


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        *config_files(),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='spot_gripper maintainers',
    maintainer_email='spot-gripper@example.org',
    description='Core of the SPOT tendon-driven gripper (no ROS imports).',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'spot-gripper = spot_gripper.cli:main',
        ],
    },
)
