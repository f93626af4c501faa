"""How a launch ends: the launch files' OnProcessExit handlers of the maneuver and the recording.

Standard library only (the launch files run in the Pi's system Python).
"""

from typing import Any


class LaunchFailedError(RuntimeError):
    """A launch's process ended in a way that fails the launch (raised in its event handler).

    ``ros2 launch`` logs an exception of an event handler as one error line, shuts every
    process down and exits 1.
    """


def recording_ended(event: Any, context: Any) -> None:
    """Fail the launch when its recording ends on its own (the launch files' OnProcessExit).

    At the launch's shutdown (the maneuver done, Ctrl-C: ``context.is_shutdown``) the recording
    was stopped and closed its bag: nothing to do. Before it the recording died (it could not
    open or keep writing its bag, ``ros2 bag`` is missing): raises :class:`LaunchFailedError`
    saying so, and the launch stops the maneuver (the controller holds its last reference) and
    exits 1, since a trial that is not recorded is a trial lost.
    """
    if not context.is_shutdown:
        raise LaunchFailedError(f'the recording ({event.process_name}) exited with '
                                f'{event.returncode} before the maneuver was done: the trial '
                                'is not recorded; stopping the maneuver')


def maneuver_ended(event: Any, context: Any) -> str:
    """Return why a launch shuts down when its maneuver exits (the launch files' OnProcessExit).

    A maneuver that exits 0 is complete; one that exits otherwise (it refused to run beside
    another source of the reference, or failed) raises :class:`LaunchFailedError`, so the
    launch exits 1. At the launch's own shutdown (Ctrl-C) the reason is that.
    """
    if context.is_shutdown:
        return 'shutdown requested'
    if event.returncode != 0:
        raise LaunchFailedError(f'the maneuver ({event.process_name}) exited with '
                                f'{event.returncode} (its error is above): stopping')
    return 'the maneuver is complete'


