"""The README's first command: the node suite on the mock hardware (not built yet)."""

import sys

from spot_gripper_ros.node_main import not_built


def main(argv: list[str] | None = None) -> int:
    """Say that the demo is not built yet."""
    return not_built('demo', 'mock hardware suite')


if __name__ == '__main__':
    sys.exit(main())
