#!/usr/bin/env bash
# Set up the workspace (tools/setup.sh), then run the main job on the mock hardware: the
# paper's hold maneuver on the left proximal joint, straight arm, once per controller, with
# every node as its own process, and print the metrics table.
# Extra arguments go to the demo (`tools/demo.sh --help`).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$root/tools/setup.sh"
set +u
# shellcheck disable=SC1091
source "$root/tools/env.sh"
set -u
# The demo's processes talk over loopback only, in a domain of their own.
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( (RANDOM % 80) + 10 ))}
exec python -m spot_gripper_ros.demo "$@"
