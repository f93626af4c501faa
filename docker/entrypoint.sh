#!/usr/bin/env bash
# Container entry: ROS 2 Jazzy, then the workspace (tools/env.sh), then the command.
set -e
set +u
# shellcheck disable=SC1091
source /opt/ros/jazzy/setup.bash
# shellcheck disable=SC1091
source /ws/tools/env.sh
exec "$@"
