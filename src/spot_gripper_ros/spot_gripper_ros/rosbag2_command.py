"""Recording with rosbag2: the ``ros2 bag record`` command of the experiment topics.

Standard library and :mod:`spot_gripper.topics` only (the launch files run in the Pi's system
Python). Where ``ros2 bag`` is missing the project's ``recorder`` node records the same topics.
"""

import importlib.util
import shutil

from spot_gripper.topics import RECORDED_TOPICS

#: ``config/recorder.yaml``'s ``storage``, for ``ros2 bag record -s``.
RECORDER_STORAGE = 'mcap'


def rosbag2_installed() -> bool:
    """Return whether ``ros2 bag`` (ros2cli with the rosbag2 verb) is installed here."""
    return shutil.which('ros2') is not None and importlib.util.find_spec('ros2bag') is not None


def ros2_bag_record(output: str, case: str = '', use_sim_time: bool = False) -> list[str]:
    """Return the ``ros2 bag record`` command of the experiment topics (recorder.yaml's)."""
    command = ['ros2', 'bag', 'record', '--output', str(output), '--storage', RECORDER_STORAGE]
    if use_sim_time:
        command.append('--use-sim-time')
    if case:
        command += ['--custom-data', f'case={case}']
    return command + ['--topics', *RECORDED_TOPICS]

