# The gripper suite on the platform's Pi. Host networking so DDS reaches the rest of the
# platform; the servo bank's FTDI adapter passed through (install the udev rule in
# config/udev/ on the host first: the 1 ms latency timer is a host setting); parameter files
# mounted read-only, so editing config/ on the host needs no rebuild.
#
#   CONTROLLER=l1 docker compose -f docker/compose.yaml up        # bank configured, torque off
#   docker compose -f docker/compose.yaml exec gripper ros2 lifecycle set /actuator_bank activate
#   docker compose -f docker/compose.yaml exec gripper ros2 launch spot_gripper_ros \
#       experiment.launch.py output:=/ws/bags/pid_1 case:=pid_straight_hold
#
# The robot's DDS domain and discovery range are explicit: a mock suite on a laptop of the lab
# LAN (tools/env.sh: LOCALHOST, its own domain) never reaches it. Give every machine that must
# see the robot (the ground station) the same ROS_DOMAIN_ID, and the Pi's address in
# ROS_STATIC_PEERS when multicast does not cross the lab network.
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
      - ROS_DOMAIN_ID=${SPOT_GRIPPER_DOMAIN_ID:-42}
      - ROS_AUTOMATIC_DISCOVERY_RANGE=${SPOT_GRIPPER_DISCOVERY_RANGE:-SUBNET}
      - ROS_STATIC_PEERS=${SPOT_GRIPPER_STATIC_PEERS:-}
    command:
      - ros2
      - launch
      - spot_gripper_ros
      - robot.launch.py
      - controller:=${CONTROLLER:-pid}
      - activate:=${ACTIVATE:-false}
    stop_signal: SIGINT
    stop_grace_period: 15s
