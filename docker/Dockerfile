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
# tools/setup.sh sees the sourced Jazzy and adds only the project's Python dependencies.
RUN bash -c 'source /opt/ros/jazzy/setup.bash && tools/setup.sh'

COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "launch", "spot_gripper_ros", "gripper.launch.py", "use_mock_hardware:=false"]
