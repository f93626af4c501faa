"""One joint's control loop as the ``joint_controller`` node runs it (no ROS here).

A :class:`JointLoop` owns the joint's law and a pass-through used while the joint is switched
off, and turns one measurement into exactly one command:

- The first measurement (no interval yet) and a measurement whose stamp does not advance
  (``dt`` of ``None`` or <= 0) hold the last command; the very first command is the reference
  if there is one, else the measurement (the actuator is assumed to sit where the joint is),
  else 0.
- Enabled: the law runs. Disabled (the paper's "OFF" switch): the reference is passed through
  (with the pass-through's bumpless fade).
- Bumpless switching: whenever a path starts (switch-on, switch-off, a new law, new gains of
  a law with an integrator), it is initialised at the first sample it runs, from the command
  in force and with that sample's reference and measurement; a reference step arriving with
  the switch-on is therefore taken up by the law's integrator, exactly as the offline
  simulation's switch-on does.
- :meth:`apply` takes new settings: a change of type builds the new law; other changes
  reconfigure the law in place, keeping its estimates.
"""

import math

from spot_gripper.controllers.base import Controller
from spot_gripper.controllers.factory import JointSettings, make_controller
from spot_gripper.controllers.passthrough import PassThrough


class JointLoop:
    """The control loop of one joint: law, OFF-switch pass-through, bumpless switching."""

    def __init__(self, joint: str, settings: JointSettings) -> None:
        self.joint = joint
        self.settings = settings
        self.law: Controller = make_controller(settings.type, settings.params(),
                                               f'{joint}.{settings.type}')
        self.bypass = PassThrough(settings.params('none'), f'{joint}.none')
        self.enabled_here = settings.enabled
        self.last_command: float | None = None
        self.last_reference = math.nan
        self.last_measurement = math.nan
        self.switches = 0
        self.stale_samples = 0
        self._on = False
        self._law_fresh = True     # initialise the law from the command in force when it runs
        self._bypass_fresh = True

    @property
    def kind(self) -> str:
        """Return the type of the active law."""
        return self.law.kind

    def step(self, reference: float, measurement: float, dt: float | None,
             enabled: bool = True) -> float:
        """Return the command for one measurement; ``enabled`` is the global switch."""
        on = enabled and self.enabled_here
        if dt is None or not dt > 0.0 or self.last_command is None:
            command = self._hold(reference, measurement)
        elif on and self._law_fresh and not self._startable(reference, measurement):
            # the law cannot start from a NaN sample: hold until a valid one arrives
            self.law.counters.held += 1
            command = self.last_command
        elif on:
            if self._law_fresh:
                # switched on (or a new law, or new gains) at this sample: start the law from
                # the command in force, with this sample's reference and measurement, as
                # the offline simulation does at its switch-on. Initialising from the previous
                # OFF sample would miss a reference step taken at the switch (the paper's
                # maneuvers at 20 s): the indirect law then starts with a huge error and no
                # integral to balance it, saturates and rings (RMS 6.3 deg instead of 0.3 deg
                # on the mock).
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

    def _startable(self, reference: float, measurement: float) -> bool:
        return math.isfinite(reference) and (math.isfinite(measurement)
                                             or not self.law.uses_measurement)

    def _hold(self, reference: float, measurement: float) -> float:
        if self.last_command is None:
            start = next((v for v in (reference, measurement) if math.isfinite(v)), 0.0)
            first = min(max(start, self.law.params['command_min']),
                        self.law.params['command_max'])
            self._law_fresh = self._bypass_fresh = True
            return first
        self.stale_samples += 1
        return self.last_command

    def apply(self, settings: JointSettings) -> None:
        """Take new (validated) settings; switch law bumplessly if the type changed."""
        if settings.type != self.law.kind:
            law = make_controller(settings.type, settings.params(),
                                  f'{self.joint}.{settings.type}')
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
