"""The one way a node executable starts, spins and shuts down.

``--help`` (before ``--ros-args``) prints a one-screen summary of the node's topics and
parameters (from :mod:`spot_gripper_ros.interface` and the node's parameter schema,
its class attribute ``SCHEMA``) and exits 0 without starting anything. A ``--params-file``
that is missing or not a YAML mapping of ``ros__parameters`` sections, or ROS arguments rcl
refuses, end the start with one line naming the problem and exit status 1. A node that
cannot be built from its parameters (a :class:`ValueError`, which includes
:class:`spot_gripper.config.ConfigError`), or that was
given a parameter file none of whose keys reached it (keyed for another name or namespace),
fails at start-up with the reason and exit status 1; it never keeps spinning half-built or on
its defaults. The node spins on the suite's executor (:mod:`spot_gripper_ros.executors`:
the events executor unless ``$SPOT_GRIPPER_EXECUTOR`` says ``single``). Ctrl-C and SIGTERM,
once or twice (a terminal's and then the launcher's), end the spin between two callbacks
(:class:`~spot_gripper_ros.stop_signals.StopSignals`, not rclpy's handler); the node's
``destroy_node()`` then releases what it owns (and leaves hardware safe) while its context is
still up, the context is shut down, and the process exits 0 with no traceback. A node that
ends itself on a failure (the maneuver refusing a second source of its topic) sets
``exit_status`` before it shuts its context down; the process exits with it.
"""

from collections.abc import Callable, Sequence
import sys
import textwrap

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from spot_gripper.config import ConfigError
from spot_gripper.schema import NodeSchema
from spot_gripper_ros.executors import make_executor, spin_until_stopped
from spot_gripper_ros.interface import NODES, PACKAGE
from spot_gripper_ros.parameters import (
    check_parameter_files_applied,
    load_parameter_files,
    ros_argument_sources,
)
from spot_gripper_ros.stop_signals import PROCESS_STOP, StopSignals

#: The width of a ``--help`` line (one screen: at most 30 lines of at most 110 characters).
HELP_WIDTH = 108


def run_node(factory: Callable[[], Node], args: list[str] | None = None,
             name: str = 'node') -> int:
    """Initialise rclpy, build the node with ``factory``, spin it; return the exit status."""
    argv = list(sys.argv if args is None else args)
    if wants_help(argv):
        print(node_help(name, getattr(factory, 'SCHEMA', None)))
        return 0
    stop = PROCESS_STOP.install()  # already, when started through spot_gripper_ros.entry
    try:
        return _run(factory, argv, args, name, stop)
    finally:
        StopSignals.ignore()  # done: a late signal must not kill the exiting interpreter


def _run(factory: Callable[[], Node], argv: list[str], args: list[str] | None, name: str,
         stop: StopSignals) -> int:
    files, command_line = ros_argument_sources(argv)
    try:
        file_keys = load_parameter_files(files)
    except ConfigError as error:
        print(f'[{name}] cannot start: {" ".join(str(error).split())}', file=sys.stderr,
              flush=True)
        return 1
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except rclpy_implementation.RCLError as error:  # arguments rcl refuses, e.g. a bad remap
        reason = str(error).splitlines()[0].split(', at ')[0]
        print(f'[{name}] cannot start: {reason}', file=sys.stderr, flush=True)
        return 1
    node = None
    status = 0
    try:
        try:
            node = factory()
            check_parameter_files_applied(node, file_keys, command_line)
            executor = make_executor()  # $SPOT_GRIPPER_EXECUTOR: events (default) or single
        except ValueError as error:
            print(f'[{name}] cannot start: {error}', file=sys.stderr, flush=True)
            return 1
        executor.add_node(node)
        spin_until_stopped(executor, stop)  # a signal, or the node's own try_shutdown()
        status = getattr(node, 'exit_status', 0)
    except ExternalShutdownException:
        pass
    except Exception:
        if rclpy.ok():
            raise
        # the node shut its context down (the maneuver's end) while a callback was running
        # (rclpy then raises RCLError from whatever call the callback was making): a clean end
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


def wants_help(argv: Sequence[str]) -> bool:
    """Return whether ``-h`` or ``--help`` comes before any ``--ros-args``."""
    own = argv[:list(argv).index('--ros-args')] if '--ros-args' in argv else argv
    return any(item in ('-h', '--help') for item in own[1:])


def node_help(executable: str, schema: NodeSchema | None = None,
              width: int = HELP_WIDTH) -> str:
    """Return the one-screen summary of ``executable``: topics, services and parameters.

    With the node's ``schema`` (every node executable has one) each parameter is listed with
    its default.
    """
    interface = NODES.get(executable)
    if interface is None:
        return f'{executable}: no summary; see the module docstring'
    lines = [f'{executable}: {interface.summary}', '',
             f'usage: ros2 run {PACKAGE} {executable} [--ros-args [--params-file FILE]',
             '           [-p NAME:=VALUE] [-r __ns:=/NS] [-r __node:=NAME]]', '']
    lines += ['interfaces:', *topics_summary(executable), '']
    if schema is not None:
        files = ', '.join(f'config/{n}' for n in interface.parameter_files) or 'none shipped'
        lines += ['parameters and defaults (ros2 param describe: meaning, range)',
                  f'  files: {files}', *schema.help_lines(width)]
    lines += ['', f'more: python3 -m pydoc {PACKAGE}.{executable}']
    return '\n'.join(lines)


def topics_summary(executable: str) -> list[str]:
    """Return lines naming the topics and services of ``executable`` (for ``--help``)."""
    interface = NODES[executable]
    lines = []
    for label, topics in (('publishes', interface.publishes),
                          ('subscribes', interface.subscribes)):
        for topic in topics:
            when = '' if topic.when == 'always' else f' [{topic.when}]'
            line = f'{label:<11}{topic.name}  {topic.type}  ({topic.text(note=False)}){when}'
            lines += textwrap.wrap(line, HELP_WIDTH, initial_indent='  ',
                                   subsequent_indent=' ' * 13, break_on_hyphens=False)
    for label, services in (('serves', interface.services), ('calls', interface.clients)):
        # on one line (a {joint} service is one per gripper joint): --help stays one screen
        text = ', '.join(f'{service.name} {service.type}' for service in services)
        if text:
            lines += textwrap.wrap(f'{label:<11}{text}', HELP_WIDTH, initial_indent='  ',
                                   subsequent_indent=' ' * 13, break_on_hyphens=False)
    if interface.lifecycle:
        lines.append('  lifecycle  ~/change_state, ~/get_state ... (ros2 lifecycle set NODE '
                     'configure|activate|deactivate)')
    return lines
