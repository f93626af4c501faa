"""One joint's control loop: the only sequencer of the laws (no ROS here).

A :class:`JointLoop` owns the joint's law and a pass-through used while the joint is switched
off, and turns one sample into at most one command. The ``joint_controller`` node and the
offline closed loop (:func:`spot_gripper.simulation.run_closed_loop`) both drive it the same
way: one :meth:`JointLoop.step` per measurement, with ``dt`` from consecutive measurement
times (``None`` for the first, and for the first of a new time base), the global ON/OFF switch
and, when known, the position the actuator reports holding and how old that report is at
the measurement (the node: the measurement's stamp less the report's).

The rules of one sample, in order (a tool that reproduces the loop must apply them so):

1. **Reference clip.** A finite reference outside the joint's limits ``[command_min,
   command_max]`` (the active law's ``limits``) is clipped to them and counted
   (:attr:`JointLoop.reference_clipped`). A non-finite reference is left as it is: rule 2
   or the law's hold (rule 4) handles it.
2. **Start, holds and restarts.**

   a. *No command before a reference.* Until a finite reference has arrived there is no
      command (``None``: the joint is left out, its actuator keeps its goal), whatever the
      measurement says (:attr:`JointLoop.has_reference`).
   b. *Start.* Before the loop has a command in force (a fresh loop: the node's start or
      restart, or a restart of rule 2d or :meth:`JointLoop.restart`) the command is the *start
      command*: the position the actuator reports holding (``holding``, e.g. the servo
      position of ``actuator_bank/state``) if it is finite, else the measured position if it
      is finite, limited to ``[command_min, command_max]``; a holding report older than
      ``limits.state_timeout_s`` is not where the actuator holds, so it starts nothing; with
      no start command there is no command (``None``) and the loop stays fresh.
   c. *Stale-stamp hold.* With a command in force, a sample without an interval (``dt``
      ``None`` or <= 0: a stamp that does not advance) holds it (counted,
      :attr:`JointLoop.stale_samples`).
   d. *Not followed.* With a holding report (``holding`` not ``None``), the commands are not
      being followed when the report is older than ``limits.state_timeout_s`` (the actuator
      has gone quiet: a stopped driver, a lost port), or when the actuator has been more than
      ``limits.lag_max`` from the command in force for longer than
      ``limits.lag_time_s`` (a servo stopped by its Bus Watchdog, stalled or unpowered).
      The law is then not stepped any further (no integrating against a servo that does not
      move): the loop restarts (counted, :attr:`JointLoop.not_followed`, with
      :attr:`JointLoop.follow_state` saying why) and, by rule 2b, starts again from the
      actuator's reported position once that report is fresh, the joint left out of the
      command until then. Without a holding report (the offline run after its first sample)
      the rule does not apply.
3. **Switch-on.** The path that runs this sample (the law when ``enabled`` and the joint's
   own switch are both on, else the pass-through) is initialised, the first time it runs
   after a start, a switch (ON/OFF, a new law, new gains of a law with an integrator), from
   the command in force with this sample's reference and measurement
   (:meth:`Controller.initialize`); a reference step taken with the switch-on is therefore
   absorbed by the law's integrator. A law that would start on a sample it cannot use (NaN
   reference, or NaN measurement for a law that uses it) holds the command in force and
   starts at the next valid sample.
4. **Law.** ``Controller.update(reference, measurement, dt)``; a NaN measurement, a stale
   sample (``dt > max_dt``) or a non-finite result holds the last command with the law
   frozen (see :mod:`.base`).
5. **Limits.** The law's raw command is clipped to ``[command_min, command_max]``.
6. **Rate limit.** The command moves at most ``command_rate_max * dt`` from the command in
   force (a ``joint_controller``'s joints always have a rate limit; 0, none, is for a law
   built in code); since every path starts from the command in force, this holds for every
   command, the first after a start, a restart or a switch included. A start command (rule
   2b) is where the actuator holds, so it moves nothing, whatever the command before it.
7. **Supervisor.** Every sample the law ran (rule 4 stepped it, or its command was not
   finite) goes to the joint's monitors (:mod:`.supervisor`, the ``supervisor`` section);
   when one trips, the joint switches at the next sample to its fallback, bumplessly by rule
   3 (the fallback PID starts from the command in force; the hold starts where the actuator
   reports holding, if fresh, else at the command in force: like rule 2b, it moves
   nothing). The switch is latched: restarts, OFF/ON, new settings keep the fallback until
   :meth:`JointLoop.rearm` (an operator) starts the configured law again by rule 3. Each
   trip is kept (:attr:`JointLoop.trips`: monitor, time, figures).

Rules 1, 2b, 5, 6 and 7 are functions of :mod:`.rules` and :mod:`.supervisor` that the batch
simulator (:func:`spot_gripper.batch.run_batch`) calls on numpy columns, beside each law's
vectorised twin: one definition for both loops. Rules 2a, 2c and 2d concern messages (no
reference yet, a stamp that does not advance, a servo's reports), which an offline run never
has after its first sample.

:meth:`JointLoop.apply` takes new settings: a change of type builds the new law; other changes
reconfigure the law in place, keeping its estimates. While a joint is on its fallback, new
settings change the fallback's limits and gains and the law a re-arm builds.
"""

import math

from spot_gripper.controllers.base import SAFETY_SPECS, Controller
from spot_gripper.controllers.factory import JointSettings, make_controller
from spot_gripper.controllers.rules import clip
from spot_gripper.controllers.supervisor import (
    FALLBACK,
    HOLD,
    LAW,
    MONITORS,
    OPERATOR,
    Hold,
    Supervisor,
    Trip,
    next_stage,
)

#: :attr:`JointLoop.follow_state` values: followed, and the two ways of not being followed.
FOLLOWED, QUIET, FAR = 'followed', 'actuator state stale', 'actuator far from the command'


class JointLoop:
    """The control loop of one joint: law, OFF-switch pass-through, bumpless switching.

    Parameters
    ----------
    joint
        The gripper joint (for names in messages).
    settings
        The joint's validated section of a ``joint_controller`` file.
    law
        A ready law to run instead of the one ``settings`` describes (the offline run's
        ``controller`` argument); its own limits apply.

    """

    def __init__(self, joint: str, settings: JointSettings,
                 law: Controller | None = None) -> None:
        self.joint = joint
        self.settings = settings
        self.law: Controller = law if law is not None else settings.build(joint)
        self.bypass: Controller = settings.build(joint, 'none')
        self.enabled_here = settings.enabled
        self.last_command: float | None = None
        self.last_reference = math.nan
        self.last_measurement = math.nan
        self.has_reference = False
        self.switches = 0
        self.stale_samples = 0
        self.reference_clipped = 0
        self.restarts = 0
        self.not_followed = 0            # how often rule 2d restarted the loop
        self.not_followed_reason = ''    # why it last did (a follow_state)
        self.follow_state = FOLLOWED     # as of the last sample with a command in force
        self._far_s = 0.0          # how long the actuator has been far from the command (s)
        self._on = False
        self._law_fresh = True     # initialise the law from the command in force when it runs
        self._bypass_fresh = True
        # rule 7: the monitors, what runs the joint (LAW, FALLBACK, HOLD) and the trips
        self.supervisor = Supervisor(settings.supervisor, self.law.params)
        self.stage = LAW
        self.trip: Trip | None = None          # the latched trip (None while on the law)
        self.trips: list[Trip] = []            # every trip so far
        self.trip_counts = dict.fromkeys((*MONITORS, OPERATOR), 0)
        if not settings.supervisor['armed']:
            self._enter(next_stage(LAW, self.law.kind, settings.supervisor['fallback']))

    @property
    def kind(self) -> str:
        """Return the type of the law that runs the joint (the fallback's while tripped)."""
        return self.law.kind

    def step(self, reference: float, measurement: float, dt: float | None,
             enabled: bool = True, holding: float | None = None,
             holding_age_s: float = 0.0, time_s: float = math.nan) -> float | None:
        """Return the command for one sample (rad), or None when the joint is left out.

        ``enabled`` is the global ON/OFF switch; ``holding`` the position the actuator reports
        holding (joint-equivalent rad; None when no report is known) and ``holding_age_s``
        how old that report is at this measurement (s); ``time_s`` the sample's time, which a
        trip records (the node: the measurement's stamp). The rules are those of the
        module's docstring, in its order.
        """
        reference = self._clip_reference(float(reference))
        if not self.has_reference:
            if not math.isfinite(reference):
                return None  # rule 2a: nothing moves before a reference
            self.has_reference = True
        on = enabled and self.enabled_here
        fresh = holding is not None and holding_age_s <= self.law.params['state_timeout_s']
        if self.last_command is None:
            command = self._start(measurement, holding if fresh else None,
                                  holding is not None)
            if command is None:
                return None
            if fresh:
                self.follow_state = FOLLOWED  # the actuator reports again
        elif dt is None or not dt > 0.0:
            self.stale_samples += 1
            command = self.last_command
        elif holding is not None and not self._followed(holding, fresh, dt):
            # rule 2d: the actuator does not follow; the law is not stepped against it
            self.restart()
            self.not_followed += 1
            self.not_followed_reason = self.follow_state
            command = self._start(measurement, holding if fresh else None, True)
            if command is None:
                return None
        elif on and self._law_fresh and not self._startable(reference, measurement):
            # the law cannot start from a NaN sample: hold until a valid one arrives
            self.law.counters.held += 1
            command = self.last_command
        elif on:
            if self._law_fresh:
                # switched on (or a new law, or new gains) at this sample: start the law from
                # the command in force, with this sample's reference and measurement.
                # Initialising from the previous OFF sample would miss a reference step taken
                # at the switch (the paper's maneuvers at 20 s): the indirect law then starts
                # with a huge error and no integral to balance it, saturates and rings (RMS
                # 6.3 deg instead of 0.3 deg on the mock).
                start = self.last_command
                if self.stage == HOLD and fresh and holding is not None and math.isfinite(holding):
                    start = holding  # the hold: where the actuator reports (moves nothing)
                self.law.initialize(reference, measurement, start)
                self._law_fresh = False
                self.supervisor.reset()
            command = self.law.update(reference, measurement, dt)
            if self.stage != HOLD and self.supervisor.settings['enabled'] and (
                    self.law.stepped or self.law.invalid):
                self._watch(reference, measurement, dt, time_s)   # rule 7
        else:
            if self._bypass_fresh:
                self.bypass.initialize(reference, measurement, self.last_command)
                self._bypass_fresh = False
            command = self.bypass.update(reference, measurement, dt)
        if on != self._on:
            # the other path starts bumplessly when it next runs
            self._law_fresh = self._law_fresh or not on
            self._bypass_fresh = self._bypass_fresh or on
            self._on = on
        self.last_command = command
        self.last_reference = reference
        self.last_measurement = measurement
        return command

    def restart(self) -> None:
        """Make the loop fresh: the next command is a start command (rule 2b).

        For a new time base (the node's stamps went back for good) and rule 2d. The
        reference, the counts and the law's estimates are kept; the law and the
        pass-through are initialised again from the start command when they next run.
        """
        self.last_command = None
        self._law_fresh = self._bypass_fresh = True
        self._far_s = 0.0
        self.restarts += 1

    def _watch(self, reference: float, measurement: float, dt: float, time_s: float) -> None:
        """Rule 7: give the sample to the monitors; on a trip, switch to the fallback."""
        law = self.law
        error = measurement - reference
        monitor = self.supervisor.observe(error, measurement, dt, law.limited, law.pinned(),
                                          law.invalid, law.uses_measurement, self.stage == LAW)
        if monitor:
            self._trip(monitor, time_s, self.supervisor.figures(monitor, error, measurement))

    def _trip(self, monitor: str, time_s: float, figures: str) -> None:
        """Latch a trip: record it and switch to what runs the joint next."""
        stage = next_stage(self.stage, self.law.kind, self.supervisor.settings['fallback'])
        trip = Trip(monitor, time_s, self.law.kind, 'pid' if stage == FALLBACK else 'hold',
                    figures)
        self.trips.append(trip)
        self.trip_counts[monitor] += 1
        if self.trip is None:
            self.trip = trip
        self._enter(stage)

    def _enter(self, stage: str) -> None:
        """Run the joint on ``stage``'s path, started by rule 3 when it next runs."""
        limits = {key: self.law.params[key] for key in SAFETY_SPECS}
        if stage == FALLBACK:
            law = make_controller('pid', {**self.settings.laws['pid'], **limits},
                                  f'{self.joint}.pid')
        else:
            law = Hold(limits, f'{self.joint}.hold')
        law.counters = self.law.counters  # the joint's counts carry on
        self.law = law
        self.stage = stage
        self._law_fresh = True

    def rearm(self) -> bool:
        """Start the configured law again (an operator's re-arm); return False if not tripped.

        The law is built afresh from the settings (its estimates start again) and starts from
        the command in force (rule 3); the monitors start afresh.
        """
        if self.stage == LAW:
            return False
        law = self.settings.build(self.joint)
        law.counters = self.law.counters
        self.law = law
        self.stage = LAW
        self.trip = None
        self._law_fresh = True
        return True

    def _followed(self, holding: float, fresh: bool, dt: float) -> bool:
        """Return whether the actuator follows the command in force (rule 2d)."""
        if not fresh:
            self.follow_state = QUIET
            return False
        error = abs(holding - self.last_command) if self.last_command is not None else 0.0
        self._far_s = self._far_s + dt if error > self.law.params['lag_max'] else 0.0
        if self._far_s > self.law.params['lag_time_s']:
            self.follow_state = FAR
            return False
        self.follow_state = FOLLOWED
        return True

    def _clip_reference(self, reference: float) -> float:
        """Rule 1 (:func:`.rules.clip`), counted."""
        low, high = self.law.params['command_min'], self.law.params['command_max']
        if math.isfinite(reference) and not low <= reference <= high:
            self.reference_clipped += 1
            return clip(reference, low, high)
        return reference

    def _start(self, measurement: float, holding: float | None,
               reported: bool) -> float | None:
        """Return the start command: where the actuator holds, else where the joint is.

        ``reported``: the actuator has reported before; a report too old to start from
        (``holding`` None then) starts nothing, rather than falling back on the measurement.
        """
        if holding is not None and math.isfinite(holding):
            start = float(holding)
        elif not reported and math.isfinite(measurement):
            start = float(measurement)
        else:
            return None
        self._law_fresh = self._bypass_fresh = True
        return clip(start, self.law.params['command_min'], self.law.params['command_max'])

    def _startable(self, reference: float, measurement: float) -> bool:
        return math.isfinite(reference) and (math.isfinite(measurement)
                                             or not self.law.uses_measurement)

    def apply(self, settings: JointSettings) -> None:
        """Take new (validated) settings; switch law bumplessly if the type changed.

        On the fallback (tripped) the fallback runs on with the new limits (and the PID's new
        gains); the law of the new settings is what a re-arm builds. ``supervisor.armed``
        set to true re-arms a tripped joint, set to false sends an armed one to its fallback
        (an operator's trip); other changes never re-arm.
        """
        was_armed = self.settings.supervisor['armed']
        if self.stage != LAW:
            params = settings.params('pid') if self.stage == FALLBACK else dict(settings.limits)
            self.law.configure(params, f'{self.joint}.{self.law.kind}')
            self._law_fresh = self._law_fresh or self.law.retune_bumpless
        elif settings.type != self.law.kind:
            law = settings.build(self.joint)
            law.counters = self.law.counters  # the joint's counts carry on across laws
            self.law = law
            self._law_fresh = True
            self.switches += 1
        else:
            self.law.configure(settings.params(), f'{self.joint}.{settings.type}')
            # new gains would move the command at once (Kp e, k1 w...): a law whose
            # integrator can absorb the difference restarts from the command in force
            self._law_fresh = self._law_fresh or self.law.retune_bumpless
        self.bypass.configure(settings.params('none'), f'{self.joint}.none')
        self.enabled_here = settings.enabled
        self.settings = settings
        self.supervisor.configure(settings.supervisor, self.law.params)
        armed = settings.supervisor['armed']
        if armed and not was_armed:
            self.rearm()
        elif was_armed and not armed and self.stage == LAW:
            self._trip(OPERATOR, math.nan, self.supervisor.figures(OPERATOR, 0.0, 0.0))
