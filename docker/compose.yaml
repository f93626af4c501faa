# The gripper suite on the platform's Pi. Host networking so DDS reaches the rest of the
# platform; the servo bank's FTDI adapter passed through (install the udev rule in
# config/udev/ on the host first: the 1 ms latency timer is a host setting); parameter files
# mounted read-only, so editing config/ on the host needs no rebuild.
#
#   CONTROLLER=l1 docker compose -f docker/compose.yaml up
services:
  gripper:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: spot_gripper:jazzy
    network_mode: host
    ipc: host
    devices:
      - "${SERVO_PORT:-/dev/ttyUSB0}:/dev/ttyUSB0"
    volumes:
      - ../config:/ws/config:ro
      - ../bags:/ws/bags
    environment:
      - ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}
    command:
      - ros2
      - launch
      - spot_gripper_ros
      - gripper.launch.py
      - use_mock_hardware:=false
      - controller:=${CONTROLLER:-pid}
    stop_signal: SIGINT
    stop_grace_period: 15s
