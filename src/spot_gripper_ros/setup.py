from glob import glob

from setuptools import find_packages, setup

package_name = 'spot_gripper_ros'
# Every executable is `ros2 run spot_gripper_ros NAME`; each module has a main(). The nodes
# and composed start through spot_gripper_ros.entry, which takes SIGINT and SIGTERM before
# anything heavy is imported; the launchers install their own handlers.
nodes = [
    'phasespace_bridge',
    'joint_estimator',
    'joint_controller',
    'actuator_bank',
    'mock_hardware',
    'maneuver',
    'recorder',
    'composed',
]
launchers = [
    'bringup',
    'experiment',
]

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='spot_gripper maintainers',
    maintainer_email='spot-gripper@example.org',
    description='ROS 2 nodes of the SPOT tendon-driven gripper.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [f'{name} = {package_name}.entry:{name}' for name in nodes]
        + [f'{name} = {package_name}.{name}:main' for name in launchers],
    },
)
