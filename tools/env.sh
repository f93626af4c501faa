# Source this file (`source tools/env.sh`) for a shell that can run the workspace:
# the virtual environment made by tools/setup.sh, then the colcon install space.
_spot_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ ! -f "$_spot_root/install/setup.bash" ]; then
    echo "env.sh: no build found; run tools/setup.sh first" >&2
    return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
source "$_spot_root/.venv/bin/activate"
# shellcheck disable=SC1091
source "$_spot_root/install/setup.bash"
export RMW_IMPLEMENTATION=${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}
# Mock runs, tests and the demo stay on this machine unless told otherwise: Jazzy discovers
# across the subnet by default, and a mock's actuator_bank/command must never reach a robot on
# the lab LAN. The robot sets its own range (docker/compose.yaml, README "On the Pi").
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
unset _spot_root
