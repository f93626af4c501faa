"""The simulated robot's frame sequencing, without ROS: free-running or in lockstep.

:class:`FrameStepper` owns the simulated time t_k = k * ``frame_period_ns`` and calls three
hooks the mock node gives it: ``publish_clock(t_ns)`` (``/clock``), ``publish_frame()`` (the
markers and servo state of t_k, stamped t_k) and ``step_plant(dt_s)`` (hold the last command
over one frame).

- Free-running (real and sim time): a timer calls :meth:`FrameStepper.tick` once per frame.
- Lockstep (as fast as the nodes answer): for frame k the stepper publishes ``/clock`` = t_k,
  waits for the reference stamped t_k when one is expected (a maneuver publishes), publishes
  the markers of t_k, waits for the command stamped t_k (the controller copies the
  measurement's stamp), then steps the plant to t_k+1. A wait longer than ``timeout_s`` of
  wall time is a miss, counted: a missed reference publishes the frame anyway, a missed
  command steps on holding the last command, so a dead controller leaves the robot holding
  still. Stepping starts once the node says the graph is ready, or after
  ``startup_timeout_s``. A periodic :meth:`FrameStepper.watchdog` call drives the waits.

Wall time is read from ``clock`` (``time.monotonic`` by default), so a test drives it by hand.

:class:`RateGate` thins a per-frame stream to a set rate on the frames' own time base (the
slow topics: servo state, base pose, published at a parameter's rate rather than every frame).
"""

from collections.abc import Callable
from dataclasses import dataclass
import time

START = 'start'
REFERENCE = 'reference'
COMMAND = 'command'

NANOSECONDS_PER_SECOND = 1_000_000_000


@dataclass(frozen=True)
class LockstepNotice:
    """Something the node should log: ``kind`` ``unready_start`` or ``miss``, and the text."""

    kind: str
    message: str


class FrameStepper:
    """Simulated time and the order of clock, reference, markers and command per frame.

    Parameters
    ----------
    frame_period_ns
        Simulated time per frame (ns, > 0).
    publish_clock, publish_frame, step_plant
        The hooks (see the module docstring).
    reference_expected
        Lockstep: whether to wait for the reference of each step (a maneuver publishes and
        the node is told to wait for it); asked at the start of every step.
    timeout_s, startup_timeout_s
        Lockstep: wall time (s) to wait for an answer, and for the graph to be ready.
    clock
        Wall time (s, monotonic).

    """

    def __init__(self, frame_period_ns: int, publish_clock: Callable[[int], None],
                 publish_frame: Callable[[], None], step_plant: Callable[[float], None],
                 reference_expected: Callable[[], bool] = lambda: False,
                 timeout_s: float = 0.5, startup_timeout_s: float = 30.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not (isinstance(frame_period_ns, int) and frame_period_ns > 0):
            raise ValueError(f'frame_period_ns must be an integer > 0, got {frame_period_ns!r}')
        self.frame_period_ns = frame_period_ns
        self._publish_clock = publish_clock
        self._publish_frame = publish_frame
        self._step_plant = step_plant
        self._reference_expected = reference_expected
        self.timeout_s = timeout_s
        self.startup_timeout_s = startup_timeout_s
        self._clock = clock
        self.step_ns = 0                 # simulated time of the current frame
        self.misses = 0                  # lockstep waits that timed out
        self.phase = START               # lockstep: start | reference | command
        self._phase_since = clock()
        self._reference_ns = -1          # the latest reference stamp heard
        self._ticks = 0

    # --- free-running ---------------------------------------------------------------------

    def tick(self) -> None:
        """Real and sim time: hold the last command over one frame, then publish the next."""
        if self._ticks > 0:
            self._advance_plant()
        self._ticks += 1
        self._publish_clock(self.step_ns)
        self._publish_frame()

    # --- lockstep -------------------------------------------------------------------------

    def on_reference(self, stamp_ns: int) -> None:
        """Take a reference stamped ``stamp_ns``; publish the frame if it was awaited."""
        self._reference_ns = max(self._reference_ns, stamp_ns)
        if self.phase == REFERENCE and self._reference_ns >= self.step_ns:
            self._publish_frame()
            self._enter(COMMAND)

    def on_command(self, stamp_ns: int) -> None:
        """Take a command stamped ``stamp_ns``; the one stamped t_k ends frame k."""
        if self.phase == COMMAND and stamp_ns == self.step_ns:
            self._advance()

    def watchdog(self, ready: Callable[[], bool]) -> LockstepNotice | None:
        """Start stepping once ``ready()`` (or on the start-up timeout); count missed waits.

        Returns what to log, if anything.
        """
        waited = self._clock() - self._phase_since
        if self.phase == START:
            is_ready = ready()
            if not (is_ready or waited > self.startup_timeout_s):
                return None
            self._begin_step()
            if is_ready:
                return None
            return LockstepNotice('unready_start', 'lockstep: starting without an estimator, '
                                  'a controller and a maneuver')
        if waited <= self.timeout_s:
            return None
        self.misses += 1
        notice = LockstepNotice('miss', f'lockstep: no {self.phase} for t = '
                                f'{self.step_ns * 1e-9:.2f} s within {self.timeout_s:g} s; '
                                'holding the last command')
        if self.phase == REFERENCE:
            self._publish_frame()
            self._enter(COMMAND)
        else:
            self._advance()
        return notice

    def _enter(self, phase: str) -> None:
        self.phase = phase
        self._phase_since = self._clock()

    def _begin_step(self) -> None:
        self._publish_clock(self.step_ns)
        if self._reference_expected() and self._reference_ns < self.step_ns:
            self._enter(REFERENCE)
        else:
            self._publish_frame()
            self._enter(COMMAND)

    def _advance(self) -> None:
        self._advance_plant()
        self._begin_step()

    def _advance_plant(self) -> None:
        self._step_plant(self.frame_period_ns * 1e-9)
        self.step_ns += self.frame_period_ns


class RateGate:
    """Let through at most ``rate_hz`` events per second of the events' own time (ns).

    :meth:`due` answers, per event (a frame, a cycle), whether to publish it. ``rate_hz`` 0
    lets every event through. Over a long run the rate passed is ``rate_hz`` exactly when the
    events come faster (due times advance by one period, not from the last event), and every
    event when they come at ``rate_hz`` or slower: an event up to half a period early is
    taken, so jitter of the event times around a period drops none. (So the second event
    passed may come half a period after the first; the others come within one event of a
    period apart.) A time that steps back
    (a new time base) or jumps more than a period ahead restarts the schedule there.
    """

    def __init__(self, rate_hz: float) -> None:
        if not (rate_hz >= 0.0 and rate_hz != float('inf')):
            raise ValueError(f'a rate must be a finite number >= 0 Hz, got {rate_hz!r}')
        self.rate_hz = float(rate_hz)
        self._period_ns = round(NANOSECONDS_PER_SECOND / rate_hz) if rate_hz > 0 else 0
        self._next_ns: int | None = None  # the next event's due time
        self._last_ns: int | None = None

    def due(self, time_ns: int) -> bool:
        """Return whether the event at ``time_ns`` is to be published (and count it so)."""
        if self._period_ns == 0:
            return True
        period, last = self._period_ns, self._last_ns
        self._last_ns = time_ns
        if (self._next_ns is None or last is None or time_ns < last
                or time_ns - self._next_ns >= period):
            self._next_ns = time_ns + period
            return True
        if time_ns < self._next_ns - period // 2:
            return False
        self._next_ns += period
        return True
