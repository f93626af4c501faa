"""One joint's control loop: the only sequencer of the laws (no ROS here).

A :class:`JointLoop` owns the joint's law and a pass-through used while the joint is switched
off, and turns one sample into at most one command. The ``joint_controller`` node and the
offline closed loop (:func:`spot_gripper.simulation.run_closed_loop`) both drive it the same
way: one :meth:`JointLoop.step` per measurement, with ``dt`` from consecutive measurement
times (``None`` for the first), the global ON/OFF switch and, when known, the command the
actuator reports holding.

The rules of one sample, in order (a tool that reproduces the loop must apply them so):

1. **Reference clip.** A finite reference outside the joint's limits ``[command_min,
   command_max]`` (the active law's ``limits``) is clipped to them and counted
   (:attr:`JointLoop.reference_clipped`). A non-finite reference is left as it is: rule 2
   or the law's hold (rule 4) handles it.
2. **Start and stale-stamp hold.** Before the loop has a command in force (a fresh loop: the
   node's start or restart) the command is the *start command*: the position the actuator
   reports holding (``holding``, e.g. the servo position of ``actuator_bank/state``) if it is
   finite, else the measured position if it is finite, limited to ``[command_min,
   command_max]``; with neither there is no command (``None``: the actuator keeps its goal)
   and the loop stays fresh. With a command in force, a sample without an interval (``dt``
   ``None`` or <= 0: a stamp that does not advance) holds it (counted,
   :attr:`JointLoop.stale_samples`).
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
6. **Rate limit.** With ``command_rate_max > 0`` the command moves at most
   ``command_rate_max * dt`` from the command in force; since every path starts from the
   command in force, this holds for every command, the first after a start or a switch
   included.

:meth:`JointLoop.apply` takes new settings: a change of type builds the new law; other changes
reconfigure the law in place, keeping its estimates.
"""

import math

from spot_gripper.controllers.base import Controller
from spot_gripper.controllers.factory import JointSettings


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
        self.switches = 0
        self.stale_samples = 0
        self.reference_clipped = 0
        self._on = False
        self._law_fresh = True     # initialise the law from the command in force when it runs
        self._bypass_fresh = True

    @property
    def kind(self) -> str:
        """Return the type of the active law."""
        return self.law.kind

    def step(self, reference: float, measurement: float, dt: float | None,
             enabled: bool = True, holding: float | None = None) -> float | None:
        """Return the command for one sample (rad), or None before the loop can start.

        ``enabled`` is the global ON/OFF switch; ``holding`` the command the actuator reports
        holding (joint-equivalent rad), used only to start a fresh loop. The rules are those
        of the module's docstring, in its order.
        """
        reference = self._clip_reference(float(reference))
        on = enabled and self.enabled_here
        if self.last_command is None:
            command = self._start(measurement, holding)
            if command is None:
                return None
        elif dt is None or not dt > 0.0:
            self.stale_samples += 1
            command = self.last_command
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
                self.law.initialize(reference, measurement, self.last_command)
                self._law_fresh = False
            command = self.law.update(reference, measurement, dt)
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

    def _clip_reference(self, reference: float) -> float:
        low, high = self.law.params['command_min'], self.law.params['command_max']
        if math.isfinite(reference) and not low <= reference <= high:
            self.reference_clipped += 1
            return low if reference < low else high
        return reference

    def _start(self, measurement: float, holding: float | None) -> float | None:
        """Return the start command: where the actuator holds, else where the joint is."""
        start = next((float(v) for v in (holding, measurement)
                      if v is not None and math.isfinite(v)), None)
        if start is None:
            return None
        self._law_fresh = self._bypass_fresh = True
        return min(max(start, self.law.params['command_min']), self.law.params['command_max'])

    def _startable(self, reference: float, measurement: float) -> bool:
        return math.isfinite(reference) and (math.isfinite(measurement)
                                             or not self.law.uses_measurement)

    def apply(self, settings: JointSettings) -> None:
        """Take new (validated) settings; switch law bumplessly if the type changed."""
        if settings.type != self.law.kind:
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
