"""The ``composed`` executable: every node of the suite in one process (not built yet)."""

import sys

from spot_gripper_ros.node_main import not_built


def main(args: list[str] | None = None) -> None:
    """Say that this part is not built yet and exit non-zero."""
    sys.exit(not_built('composed', 'composed bring-up'))
