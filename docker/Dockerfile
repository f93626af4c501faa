# spot_gripper on the official ROS 2 Jazzy base (multi-arch: arm64 for the Pi, amd64).
#   docker compose -f docker/compose.yaml build
#   docker compose -f docker/compose.yaml up
FROM ros:jazzy-ros-base

RUN apt-get update \
    && apt-get install -y --no-install-recommends python3-venv python3-pip \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /ws
COPY tools/ tools/
COPY src/ src/
COPY config/ config/
COPY colcon.meta README.md ./
# What apt provides comes from the package.xml files through rosdep (numpy, scipy, yaml,
# matplotlib, serial, dynamixel_sdk, launch_ros, ros2 lifecycle, rosbag2 ...). The one pip key,
# rosbags, is left to tools/setup.sh, which puts it in the workspace's virtual environment
# instead of the system Python.
RUN apt-get update \
    && rosdep update --rosdistro jazzy \
    && rosdep install --from-paths src -y --ignore-src --rosdistro jazzy \
        --skip-keys python3-rosbags-pip \
    && rm -rf /var/lib/apt/lists/*
# tools/setup.sh sees the sourced Jazzy and adds only the project's Python dependencies.
RUN bash -c 'source /opt/ros/jazzy/setup.bash && tools/setup.sh'

COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "launch", "spot_gripper_ros", "robot.launch.py"]
