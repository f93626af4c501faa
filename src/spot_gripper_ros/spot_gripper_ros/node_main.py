"""The one way a node executable starts, spins and shuts down.

A node that cannot be built from its parameters (a :class:`ValueError`, which includes
:class:`spot_gripper.config.ConfigError`) fails at start-up with the reason and exit status 1;
it never keeps spinning half-built. Ctrl-C and SIGTERM end the spin; the node's
``destroy_node()`` then releases what it owns (and leaves hardware safe).
"""

from collections.abc import Callable
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


def run_node(factory: Callable[[], Node], args: list[str] | None = None,
             name: str = 'node') -> int:
    """Initialise rclpy, build the node with ``factory``, spin it; return the exit status."""
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = factory()
        except ValueError as error:
            print(f'[{name}] cannot start: {error}', file=sys.stderr, flush=True)
            return 1
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # Ctrl-C or SIGTERM shut the context down while a callback was running (rclpy then
        # raises RCLError from whatever call the callback was making): a clean shutdown.
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
