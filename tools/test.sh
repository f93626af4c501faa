#!/usr/bin/env bash
# Run the whole test suite: core unit tests, node tests, system tests and linters.
# Extra arguments go to pytest (e.g. `tools/test.sh -k kinematics`).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
"$root/tools/setup.sh" >/dev/null
set +u
# shellcheck disable=SC1091
source "$root/tools/env.sh"
set -u
# Tests never reach beyond loopback, and each run gets its own DDS domain.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( (RANDOM % 80) + 10 ))}
export PYTHONDONTWRITEBYTECODE=1
set +e
python -m pytest --import-mode=importlib -p no:cacheprovider --timeout=600 -q \
    src/spot_gripper/test src/spot_gripper_ros/test test "$@"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
    echo "test.sh: pytest collected no tests; that is a failure" >&2
    exit 1
fi
exit "$rc"
