"""One joint's control loop as the ``joint_controller`` node runs it (no ROS here).

A :class:`JointLoop` owns the joint's law and a pass-through used while the joint is switched
off, and turns one measurement into exactly one command:

- The first measurement (no interval yet) and a measurement whose stamp does not advance
  (``dt`` of ``None`` or <= 0) hold the last command; the very first command is the reference
  if there is one, else the measurement (the actuator is assumed to sit where the joint is),
  else 0.
- Enabled: the law runs. Disabled (the paper's "OFF" switch): the reference is passed through
  (with the pass-through's bumpless fade), and the law is re-initialised on every sample so
  that switching it on again does not move the command.
- :meth:`apply` takes new settings: a change of type builds the new law and initialises it
  from the last command (a bumpless switch); other changes reconfigure the law in place,
  keeping its estimates, and (for laws with an integrator that can absorb it) re-initialise
  it from the last command so that new gains do not make the command jump either.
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
        self._was_on = False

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
        elif on:
            if not self._was_on:
                # Switched ON: start the law from the command in force and the reference of
                # *this* sample. (Initialising from the previous OFF sample alone would miss
                # a reference step taken at the switch, as in the paper's maneuvers at 20 s;
                # the indirect law then starts with a huge error and no integral to balance
                # it, saturates and rings: RMS 6.3 deg instead of 0.3 deg on the mock.)
                self.law.initialize(reference, measurement, self.last_command)
            command = self.law.update(reference, measurement, dt)
            self.bypass.initialize(reference, measurement, command)
        else:
            command = self.bypass.update(reference, measurement, dt)
            self.law.initialize(reference, measurement, command)
        self._was_on = on
        self.last_command = command
        self.last_reference = reference
        self.last_measurement = measurement
        return command

    def _hold(self, reference: float, measurement: float) -> float:
        if self.last_command is None:
            start = next((v for v in (reference, measurement) if math.isfinite(v)), 0.0)
            first = min(max(start, self.law.params['command_min']),
                        self.law.params['command_max'])
            self.law.initialize(reference, measurement, first)
            self.bypass.initialize(reference, measurement, first)
            return first
        self.stale_samples += 1
        return self.last_command

    def apply(self, settings: JointSettings) -> None:
        """Take new (validated) settings; switch law bumplessly if the type changed."""
        if settings.type != self.law.kind:
            law = make_controller(settings.type, settings.params(),
                                  f'{self.joint}.{settings.type}')
            law.counters = self.law.counters  # the joint's counts carry on across laws
            if self.last_command is not None:
                law.initialize(self.last_reference, self.last_measurement, self.last_command)
            self.law = law
            self.switches += 1
        else:
            self.law.configure(settings.params(), f'{self.joint}.{settings.type}')
            if self.law.retune_bumpless and self.last_command is not None:
                # new gains would move the command at once (Kp e, k1 w...): let the
                # integrator absorb the difference instead
                self.law.initialize(self.last_reference, self.last_measurement,
                                    self.last_command)
        self.bypass.configure(settings.params('none'), f'{self.joint}.none')
        self.enabled_here = settings.enabled
        self.settings = settings
