"""The ``composed`` executable: every node of the suite in one process, on one executor.

The nodes are those of :func:`spot_gripper_ros.bringup.bringup_nodes` for the same choices
(the command line is the bring-up launcher's, :func:`spot_gripper_ros.bringup.add_arguments`),
but instead of one process per node they are built in this process, in one rclpy context, and
spun by one executor: the suite's executor by default (:mod:`spot_gripper_ros.executors`:
rclpy's events executor, or ``single``, rclpy's default executor, by ``--executor`` or
``$SPOT_GRIPPER_EXECUTOR``), a :class:`~rclpy.executors.MultiThreadedExecutor` with
``--executor multi``. On a small computer
(the platform's Raspberry Pi) this saves one Python interpreter, one DDS participant and one
discovery round per node.

    composed [--controller C] [--arm A] [--maneuver M] [--time-mode T] [--duration S] ...
             [--executor events|single|multi] [--threads N] [--ros-args ...]

Parameters reach each node exactly as in the multi-process bring-up: a node is built with its
:class:`~spot_gripper_ros.bringup.NodeSpec`'s own ``--ros-args`` (``--params-file`` for each
parameter file, ``-p name:=value`` for each parameter) as node-local arguments (the
``cli_args`` of :class:`rclpy.node.Node`), so rcl parses them with the same parser and the same
rules (node-name and ``/**`` sections, later over earlier, YAML typing) as it does for a node
process. The ``--params-file`` and ``-p`` arguments given to ``composed`` itself after
``--ros-args`` are the user's: they are appended to every node's own arguments, after its
files, so a key they set wins over what a node's own file sets, as a file given last does with
``ros2 run``. A ``-p name:=value`` there reaches every node (and a node that does not declare
it refuses to start), so set one node's parameter with a ``--params-file`` whose section names
that node, e.g. ``composed --use-mock-hardware false --ros-args --params-file lab.yaml`` with
``actuator_bank: {ros__parameters: {port: /dev/spot_gripper_servos}}``. The rest of
``--ros-args`` (remappings, ``--log-level``, ``--enclave``) applies to the whole process as
global arguments.

Prefer the events executor (about half the CPU per frame of ``single``, ``bench/suite.py``),
or ``single``, to ``multi``: in rclpy 7.1 the multi-threaded one busy-loops
(its spin thread keeps handing tasks for callbacks whose node is still busy to the thread pool),
and composed on the mock in real time it held the suite to about 6 frames/s at a full core,
where one thread keeps 50 and 240 Hz (``bench/suite.py``). The GIL lets one
Python thread run at a time anyway; processes are what use several cores.

Messages between the nodes still go through the RMW (DDS, on the loopback): rclpy has no
intra-process communication (rclcpp's ``use_intra_process_comms`` has no rclpy counterpart in
Jazzy), so composing saves processes and context switches, not serialization.

Shutdown: Ctrl-C or SIGTERM (once or twice) ends the spin between two callbacks, as in a node
process (:class:`~spot_gripper_ros.stop_signals.StopSignals`); every node is then destroyed (its
``destroy_node()`` releases what it owns), the hardware owners last, and the process exits 0.
A ``maneuver`` node with ``exit_when_done`` shuts the shared context down when the experiment
ends (``context.try_shutdown()``); in one process that ends the spin of every node, so the
composed suite stops with the maneuver, destroys every node and exits 0, as the bring-up
launcher stops the whole suite when its maneuver completes; a maneuver that refuses to run
(another publisher of the reference) ends it the same way with exit status 1. With
``--maneuver none`` the suite runs until Ctrl-C. A node that cannot be built
(a ``ValueError``, e.g. a bad parameter file) fails the start-up with its reason and exit
status 1, after the nodes already built are destroyed.
"""

import argparse
from collections.abc import Callable, Sequence
import importlib
import inspect
import sys

import rclpy
from rclpy.context import Context
from rclpy.executors import (
    Executor,
    ExternalShutdownException,
    MultiThreadedExecutor,
)
from rclpy.lifecycle import LifecycleNode
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from spot_gripper_ros.bringup import NodeSpec, add_arguments, bringup_nodes
from spot_gripper_ros.executors import (
    EXECUTOR_KINDS,
    executor_kind,
    make_executor,
    spin_until_stopped,
)
from spot_gripper_ros.parameters import check_command_line_applied, ros_argument_sources
from spot_gripper_ros.stop_signals import PROCESS_STOP, StopSignals

EXECUTORS = (*EXECUTOR_KINDS, 'multi')

#: executable -> (module, Node subclass): what runs in place of each node process.
NODE_CLASSES: dict[str, tuple[str, str]] = {
    'mock_hardware': ('spot_gripper_ros.mock_hardware', 'MockHardware'),
    'phasespace_bridge': ('spot_gripper_ros.phasespace_bridge', 'PhaseSpaceBridge'),
    'actuator_bank': ('spot_gripper_ros.actuator_bank', 'ActuatorBankNode'),
    'joint_estimator': ('spot_gripper_ros.joint_estimator', 'JointEstimator'),
    'joint_controller': ('spot_gripper_ros.joint_controller', 'JointController'),
    'maneuver': ('spot_gripper_ros.maneuver', 'ManeuverNode'),
    'recorder': ('spot_gripper_ros.recorder', 'Recorder'),
}


def node_class(executable: str) -> Callable[..., Node]:
    """Return the Node subclass that the executable ``executable`` runs.

    Raises
    ------
    ValueError
        For an executable that is not a node of the suite, or whose node class cannot take
        node options (``cli_args``, ``context``) and so cannot share a process.

    """
    if executable not in NODE_CLASSES:
        raise ValueError(f'{executable!r} is not a node of the suite; known: '
                         f'{", ".join(NODE_CLASSES)}')
    module_name, class_name = NODE_CLASSES[executable]
    cls = getattr(importlib.import_module(module_name), class_name)
    takes_options = any(p.kind is inspect.Parameter.VAR_KEYWORD
                        for p in inspect.signature(cls.__init__).parameters.values())
    if not takes_options:
        raise ValueError(f'{executable}: {class_name}() takes no node options (**kwargs for '
                         'rclpy Node), so it cannot run composed; run the multi-process '
                         'bring-up instead')
    return cls


def build_node(spec: NodeSpec, context: Context | None = None,
               user_arguments: Sequence[str] = ()) -> Node:
    """Build the node of ``spec`` in ``context`` with the spec's own ``--ros-args``.

    ``user_arguments`` (``--ros-args`` of :func:`user_parameter_arguments`) follow the spec's
    own, so what they set wins.
    """
    arguments = [*spec.arguments(), *user_arguments]
    node = node_class(spec.executable)(context=context, cli_args=arguments)
    try:  # a -p value a parameter file's value of another type hid stops the start
        check_command_line_applied(node, ros_argument_sources(arguments)[1])
    except ValueError:
        node.destroy_node()
        raise
    return node


#: The ``--ros-args`` flags that give parameters, each followed by its value.
_PARAMETER_FLAGS = ('--params-file', '-p', '--param')


def user_parameter_arguments(argv: Sequence[str]) -> list[str]:
    """Return the parameter arguments of the ``--ros-args`` sections of ``argv``.

    The ``--params-file FILE`` and ``-p name:=value`` pairs, in the order given, as one
    ``--ros-args`` list (empty when there are none); a flag without its value is left to rcl,
    which reports it.
    """
    picked: list[str] = []
    inside = False
    tokens = iter(argv)
    for token in tokens:
        if token == '--ros-args':
            inside = True
        elif token == '--':
            inside = False
        elif inside and token in _PARAMETER_FLAGS:
            value = next(tokens, None)
            if value is None:
                break
            picked += [token, value]
    return ['--ros-args', *picked] if picked else []


class DrainingMultiThreadedExecutor(MultiThreadedExecutor):
    """A :class:`~rclpy.executors.MultiThreadedExecutor` whose shutdown waits for its pool.

    In rclpy 7.1 ``Executor.shutdown()`` does not wait for the callbacks already handed to
    the thread pool, so destroying the nodes right after it races with callbacks still
    running on them; this shutdown joins the pool first.
    """

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        """Stop executing callbacks, wait for the running ones; return whether all finished."""
        finished = super().shutdown(timeout_sec)
        self._executor.shutdown(wait=True)
        return finished


class ComposedSuite:
    """The nodes of a bring-up in one process: one context, one executor.

    Parameters
    ----------
    specs
        The nodes, as :func:`~spot_gripper_ros.bringup.bringup_nodes` returns them; they are
        built in this order (hardware first) and destroyed in the reverse order.
    context
        An initialised rclpy context; default the global one.
    executor
        ``events`` or ``single`` (:func:`~spot_gripper_ros.executors.make_executor`; None: the
        suite's default) or ``multi`` (:class:`DrainingMultiThreadedExecutor`).
    threads
        Worker threads of the multi-threaded executor (default: the CPUs this process may
        use).
    user_arguments
        ``--ros-args`` appended to every node's own (:func:`user_parameter_arguments`).

    Raises
    ------
    ValueError
        When a node cannot be built (the nodes built before it are destroyed first).

    """

    def __init__(self, specs: Sequence[NodeSpec], context: Context | None = None,
                 executor: str | None = None, threads: int | None = None,
                 user_arguments: Sequence[str] = ()) -> None:
        if executor not in (*EXECUTORS, None):
            raise ValueError(f'executor must be one of {EXECUTORS}, got {executor!r}')
        self.executor_kind = 'multi' if executor == 'multi' else executor_kind(executor)
        self.context = context if context is not None else rclpy.get_default_context()
        self.nodes: list[Node] = []
        try:
            for spec in specs:
                self.nodes.append(build_node(spec, self.context, user_arguments))
        except BaseException:
            self.destroy()
            raise
        self.executor: Executor = (
            DrainingMultiThreadedExecutor(num_threads=threads, context=self.context)
            if executor == 'multi' else make_executor(executor, self.context))
        for node in self.nodes:
            self.executor.add_node(node)
        # As the robot launch does: a lifecycle node that does not start itself (the actuator
        # bank with autostart false) is configured now and activated only when asked.
        for spec, node in zip(specs, self.nodes, strict=True):
            if isinstance(node, LifecycleNode) and spec.parameters.get('autostart') is False:
                node.trigger_configure()

    def node(self, name: str) -> Node:
        """Return the node called ``name``."""
        for node in self.nodes:
            if node.get_name() == name:
                return node
        raise KeyError(f'no node {name!r} in the composed suite')

    @property
    def maneuver_done(self) -> bool:
        """Return whether a ``maneuver`` node has reached the end of its experiment."""
        return any(getattr(node, 'done', False) for node in self.nodes
                   if node.get_name() == 'maneuver')

    def spin(self, stop: StopSignals | None = None) -> None:
        """Spin every node until a stop request or the context's shutdown (maneuver done).

        ``stop``: the process's :class:`StopSignals` (Ctrl-C, SIGTERM); without it, only the
        context's shutdown ends the spin.
        """
        try:
            if stop is None:
                self.executor.spin()
            else:
                spin_until_stopped(self.executor, stop)
        except ExternalShutdownException:
            pass
        except RuntimeError:
            # rclpy's signal handler shuts the context down from another thread: a callback
            # that was publishing at that moment fails ("context is invalid"). That is the
            # shutdown, not a fault; any other error is one.
            if self.context.ok():
                raise

    def destroy(self, timeout_s: float = 5.0) -> None:
        """Stop the executor (waiting for running callbacks) and destroy every node.

        The nodes are destroyed in the reverse order of construction, hardware owners last;
        one that fails to destroy does not keep the others from it (its error is raised
        after them).
        """
        executor = getattr(self, 'executor', None)
        if executor is not None:
            executor.shutdown(timeout_sec=timeout_s)
        nodes, self.nodes = self.nodes, []
        self._destroy_each(list(reversed(nodes)))

    @staticmethod
    def _destroy_each(nodes: list[Node]) -> None:
        if not nodes:
            return
        try:
            nodes[0].destroy_node()
        finally:
            ComposedSuite._destroy_each(nodes[1:])

    def __enter__(self) -> 'ComposedSuite':
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.destroy()


def run_composed(specs: Sequence[NodeSpec], executor: str | None = None,
                 threads: int | None = None, args: list[str] | None = None) -> int:
    """Initialise rclpy with ``args``, run ``specs`` composed; return the exit status.

    The parameter arguments of ``args``' ``--ros-args`` go to every node after its own
    (:func:`user_parameter_arguments`). 0 after Ctrl-C, SIGTERM or the maneuver's end; 1 when
    a node cannot be built.
    """
    stop = PROCESS_STOP.install()  # as a node process: see spot_gripper_ros.executors
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        try:
            suite = ComposedSuite(specs, executor=executor, threads=threads,
                                  user_arguments=user_parameter_arguments(args or []))
        except ValueError as error:
            print(f'composed: cannot start: {error}', file=sys.stderr, flush=True)
            rclpy.try_shutdown()
            return 1
        try:
            names = ', '.join(node.get_name() for node in suite.nodes)
            print(f'composed: {len(suite.nodes)} nodes on one {suite.executor_kind} executor: '
                  f'{names}; Ctrl-C stops', flush=True)
            suite.spin(stop)
        finally:
            done = suite.maneuver_done
            count = len(suite.nodes)
            # a node that ended itself on a failure (the maneuver refusing a second source)
            status = max((getattr(node, 'exit_status', 0) for node in suite.nodes), default=0)
            suite.destroy()
            reason = ('a node failed' if status else 'the maneuver is complete' if done
                      else 'shutdown requested')
            print(f'composed: {reason}; {count} nodes destroyed', flush=True)
            rclpy.try_shutdown()
        return status
    finally:
        StopSignals.ignore()


def composed_parser() -> argparse.ArgumentParser:
    """Return the command line of ``composed``: the bring-up's choices and the executor's."""
    parser = argparse.ArgumentParser(
        prog='composed', description=__doc__.splitlines()[0],
        epilog='After --ros-args: --params-file FILE and -p name:=value go to every node, '
        'after its own parameter files (a key set there wins); the rest applies to the '
        'whole process.')
    add_arguments(parser)
    parser.add_argument('--executor', choices=EXECUTORS, default=None,
                        help="events (default, or $SPOT_GRIPPER_EXECUTOR), single (rclpy's "
                        'default executor), or a thread pool (slower: rclpy 7.1 busy-loops it)')
    parser.add_argument('--threads', type=int, default=None, metavar='N',
                        help='worker threads of the multi-threaded executor (default: the '
                        'CPUs this process may use)')
    return parser


def main(args: list[str] | None = None) -> None:
    """Run the suite composed in one process; exit with :func:`run_composed`'s status."""
    argv = list(sys.argv if args is None else ['composed', *args])
    parser = composed_parser()
    options = parser.parse_args(remove_ros_args(argv)[1:])
    if options.threads is not None and options.threads < 1:
        parser.error('--threads must be at least 1')
    try:
        specs = bringup_nodes(options.controller, options.arm, options.maneuver,
                              options.use_mock_hardware == 'true', options.time_mode,
                              options.real_time_factor, options.seed, options.duration,
                              options.record, mock_mode=options.mock_mode,
                              plant=options.plant)
    except ValueError as error:
        parser.error(str(error))
    sys.exit(run_composed(specs, options.executor, options.threads, argv))


if __name__ == '__main__':
    main()
