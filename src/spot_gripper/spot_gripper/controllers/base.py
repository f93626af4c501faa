"""The controller interface shared by every law, its safety layer and its parameter specs.

Every law subclasses :class:`Controller` and implements three small hooks (``_step``,
``_commit`` and ``_initialize``); :meth:`Controller.update` wraps them with the safety rules
that hold for every law, implemented here once:

- ``dt`` must be > 0 (:class:`ValueError` otherwise).
- A non-finite reference or measurement, or a measurement older than ``max_dt`` since the
  previous one (a stale sample after a gap), *holds*: the last command is returned again and
  the law is not stepped at all, so integrators, filters and adaptive estimates are frozen.
  The first good sample after a hold re-primes the law's differences (no derivative or
  prediction-error kick across the gap).
- The law's raw command is limited to ``[command_min, command_max]`` and, when
  ``command_rate_max > 0`` (always on a ``joint_controller``: :data:`LIMIT_SPECS`), to that
  slew rate (rad/s) from the last command; the first command
  of a law never started (:meth:`Controller.initialize`) slews from the measured position,
  where the actuator is assumed to sit. The law is told the limited value (``_commit``) so it
  can stop its integrators (anti-windup).
- A non-finite raw command (which a correct law never produces) is treated as a hold as well
  and counted; no NaN ever leaves a controller.

After each :meth:`Controller.update` the law says what happened, for the loop's supervisor
(:mod:`.supervisor`): ``stepped`` (the law ran; False for a hold), ``limited`` (the limits or
the rate limit cut its command), ``invalid`` (its raw command was not finite), and
:meth:`Controller.pinned` (an estimate or integrator sits at its bound).

Every law has a *vectorised twin* beside it in its module, a :class:`BatchLaw` that steps
many trials at once as numpy columns (the batch simulator, :mod:`spot_gripper.batch`), marked
by :func:`twin_of`; the limits around both are the same functions
(:mod:`spot_gripper.controllers.rules`), and the parity test holds every law to its twin.

Commands and measurements are radians: the command is the CSTM input as a joint-equivalent
angle, the measurement the joint angle.
"""

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
import math
from typing import Any, ClassVar, TypeVar

import numpy as np

from spot_gripper.config import ConfigError
from spot_gripper.controllers.rules import NO_RATE_LIMIT, limit_command, rate_step
from spot_gripper.schema import ParamSpec, check_params

#: A joint-equivalent angle beyond one turn either way is no command for a gripper joint
#: (an MX-28 turns once over its 4096 ticks): the bound of the command limits.
COMMAND_BOUND = 2.0 * math.pi
#: The fastest command slew a limit may allow (rad/s): above the MX-28's own no-load speed
#: (about 6 rad/s), so a larger limit would limit nothing.
RATE_BOUND = 10.0

#: The safety keys every law accepts (in a parameter file: ``<joint>.limits``). The
#: ``state_timeout_s`` and ``lag_*`` keys are the loop's (rule 2d of
#: :mod:`spot_gripper.controllers.loop`); the law carries them with its limits.
#: ``command_rate_max: 0`` (no rate limit) is for a law built in code (analysis); a
#: ``joint_controller`` refuses it (:data:`LIMIT_SPECS`).
SAFETY_SPECS: dict[str, ParamSpec] = {
    'command_min': ParamSpec(float, -math.pi, 'lowest command sent to the actuator (rad, '
                             'joint-equivalent CSTM input); within one turn either way',
                             minimum=-COMMAND_BOUND, maximum=COMMAND_BOUND),
    'command_max': ParamSpec(float, math.pi, 'highest command sent to the actuator (rad); '
                             'within one turn either way', minimum=-COMMAND_BOUND,
                             maximum=COMMAND_BOUND),
    'command_rate_max': ParamSpec(float, 5.0, 'largest command slew rate (rad/s); at most '
                                  'the bound, above the servo\'s own speed; 0 (no rate limit) '
                                  'only for a law built in code', minimum=0.0,
                                  maximum=RATE_BOUND),
    'max_dt': ParamSpec(float, 0.5, 'a measurement arriving more than this after the previous '
                        'one is stale: the last command is held and the law frozen (s); at '
                        'most 5 s, so a law never integrates across a long gap',
                        minimum=0.0, min_open=True, maximum=5.0),
    'state_timeout_s': ParamSpec(float, 0.25, 'the actuator\'s reported state stamped more '
                                 'than this (s) before the measurement means the commands are '
                                 'not followed: the loop stops and restarts where the actuator '
                                 'reports holding once it reports again; longer than the '
                                 'state\'s period (actuator_bank state_rate), at most 5 s',
                                 minimum=0.0, min_open=True, maximum=5.0),
    'lag_max': ParamSpec(float, 0.3, 'the actuator farther than this (rad) from the command '
                         'for lag_time_s means the commands are not followed (a servo '
                         'stopped, stalled or unpowered); above the lag of a servo slewing '
                         'at command_rate_max; at most one turn', minimum=0.0, min_open=True,
                         maximum=COMMAND_BOUND),
    'lag_time_s': ParamSpec(float, 0.5, 'how long (s) the actuator may stay farther than '
                            'lag_max from the command; at most 5 s: the law integrates '
                            'against a stopped servo at most this long', minimum=0.0,
                            min_open=True, maximum=5.0),
}
#: The limits of a ``joint_controller``'s joints: :data:`SAFETY_SPECS`, but a rate limit
#: always (``command_rate_max`` > 0): a running robot never runs without one.
LIMIT_SPECS: dict[str, ParamSpec] = {
    **SAFETY_SPECS,
    'command_rate_max': replace(SAFETY_SPECS['command_rate_max'], min_open=True,
                                description='largest command slew rate (rad/s); every command, '
                                'the first included, moves at most this fast; at most the '
                                'bound, above the servo\'s own speed'),
}


@dataclass
class SafetyCounters:
    """How often the safety layer acted (for diagnostics)."""

    updates: int = 0
    saturated: int = 0
    rate_limited: int = 0
    held: int = 0
    invalid_output: int = 0
    extra: dict[str, int] = field(default_factory=dict)


class Controller(ABC):
    """One joint's control law: ``update(reference, measurement, dt) -> command``.

    Subclasses set :attr:`kind` and :attr:`SPECS` and implement :meth:`_step` (advance the
    law tentatively and return the raw command), :meth:`_commit` (accept the tentative step,
    knowing the command actually sent), :meth:`_reset_law` and :meth:`_initialize`.

    Parameters
    ----------
    params
        The law's keys (see the subclass's ``SPECS``) plus the safety keys of
        :data:`SAFETY_SPECS`; missing keys take their defaults.
    where
        Prefix for error messages (e.g. ``'left_proximal.pid'``).

    """

    kind: str = ''
    SPECS: dict[str, ParamSpec] = {}
    #: False for a law whose command does not depend on the measurement (``none``): a NaN
    #: measurement then does not hold it.
    uses_measurement: bool = True
    #: True for a law whose integrator can absorb a change of gains (PID, indirect): the node
    #: re-initialises it from the last command after a change so the command does not jump.
    retune_bumpless: bool = False
    #: The law's vectorised twin (set by :func:`twin_of`); None: the law has none.
    twin: ClassVar['type[BatchLaw] | None'] = None

    def __init__(self, params: Mapping[str, Any] | None = None, where: str = '') -> None:
        self.params: dict[str, Any] = {}
        self.counters = SafetyCounters()
        self._last_command: float | None = None
        self._primed = False
        #: what the last update did (see the module's docstring)
        self.stepped = self.limited = self.invalid = False
        self.configure(params, where)
        self.reset()

    # --- parameters ---------------------------------------------------------------------

    @classmethod
    def all_specs(cls) -> dict[str, ParamSpec]:
        """Return the law's parameter specs and the shared safety specs."""
        return {**cls.SPECS, **SAFETY_SPECS}

    def configure(self, params: Mapping[str, Any] | None, where: str = '') -> None:
        """Validate and apply new parameters, keeping the law's state (gains change live).

        Raises :class:`ConfigError` (nothing is changed then).
        """
        checked = check_params(self.all_specs(), params, where or self.kind)
        if checked['command_min'] >= checked['command_max']:
            name = f'{where or self.kind}.command_min'
            raise ConfigError(f'key {name!r} must be below command_max '
                              f'({checked["command_min"]} >= {checked["command_max"]})')
        self._validate(checked, where or self.kind)
        had_params = bool(self.params)
        self.params = checked
        self._configure(checked, had_params)

    def _validate(self, params: dict[str, Any], where: str) -> None:
        """Check relations between a law's parameters (raise :class:`ConfigError`)."""
        return None

    def _configure(self, params: dict[str, Any], keep_state: bool) -> None:
        """Derive the law's working constants from validated ``params``."""
        return None

    # --- the interface ------------------------------------------------------------------

    def update(self, reference: float, measurement: float, dt: float) -> float:
        """Return the command for this sample (rad); ``dt`` (s) since the previous one."""
        if not (isinstance(dt, (int, float)) and dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f'dt must be a finite number > 0, got {dt!r}')
        self.counters.updates += 1
        self.stepped = self.limited = self.invalid = False
        reference = float(reference)
        measurement = float(measurement)
        stale = dt > self.params['max_dt']
        bad_measurement = self.uses_measurement and not math.isfinite(measurement)
        if not math.isfinite(reference) or bad_measurement or stale:
            return self.hold(reference, measurement)
        raw = self._step(reference, measurement, dt, not self._primed)
        if not math.isfinite(raw):
            self.counters.invalid_output += 1
            self.invalid = True
            return self.hold(reference, measurement)
        command = self._limit(raw, dt, measurement)
        self._commit(command, raw)
        self._primed = True
        self._last_command = command
        self.stepped = True
        return command

    def hold(self, reference: float = math.nan, measurement: float = math.nan) -> float:
        """Return the last command again without stepping the law (counted as held).

        Before any command exists, the measured position is held (limited) if it is finite
        (the actuator is assumed to sit where the joint is), else the reference, else 0. The
        next good sample re-primes the law.
        """
        self.counters.held += 1
        self._primed = False
        if self._last_command is None:
            start = next((v for v in (measurement, reference) if math.isfinite(v)), 0.0)
            self._last_command = self._clip(start)
        return self._last_command

    def reset(self) -> None:
        """Forget all state: integrators, filters, estimates, the last command, counters."""
        self._last_command = None
        self._primed = False
        self.counters = SafetyCounters()
        self._reset_law()

    def initialize(self, reference: float, measurement: float, command: float) -> None:
        """Prepare a bumpless start: the next update continues from ``command``.

        Used when a law takes over from another one (or from pass-through). Non-finite
        ``reference``/``measurement`` leave the law unprimed; ``command`` must be finite.
        """
        command = float(command)
        if not math.isfinite(command):
            raise ValueError(f'initialize: command must be finite, got {command!r}')
        command = self._clip(command)
        self._last_command = command
        if math.isfinite(reference) and (math.isfinite(measurement)
                                         or not self.uses_measurement):
            self._initialize(float(reference), float(measurement), command)
            self._primed = True
        else:
            self._primed = False

    @property
    def last_command(self) -> float | None:
        """Return the last command returned (rad), or None before the first one."""
        return self._last_command

    def state(self) -> dict[str, float]:
        """Return the internal state for introspection (floats; NaN where not yet known)."""
        last = self._last_command
        common = {
            'command': math.nan if last is None else last,
            'updates': float(self.counters.updates),
            'saturated': float(self.counters.saturated),
            'rate_limited': float(self.counters.rate_limited),
            'held': float(self.counters.held),
        }
        return {**self._law_state(), **common}

    # --- hooks for the laws -------------------------------------------------------------

    @abstractmethod
    def _step(self, reference: float, measurement: float, dt: float, prime: bool) -> float:
        """Advance the law tentatively; return the raw command. ``prime``: first after a gap."""

    def _commit(self, command: float, raw: float) -> None:
        """Accept the tentative step; ``command`` is what was sent after the limits."""
        return None

    @abstractmethod
    def _reset_law(self) -> None:
        """Return the law's own state to its initial values."""

    @abstractmethod
    def _initialize(self, reference: float, measurement: float, command: float) -> None:
        """Set the law's state so that its next command continues from ``command``."""

    def _law_state(self) -> dict[str, float]:
        return {}

    def pinned(self) -> bool:
        """Return whether an estimate (or an integrator) sits at its bound (the supervisor's)."""
        return False

    # --- limits -------------------------------------------------------------------------

    def _clip(self, value: float) -> float:
        return min(max(value, self.params['command_min']), self.params['command_max'])

    def _limit(self, raw: float, dt: float, measurement: float) -> float:
        """Return ``raw`` after rules 5 and 6 of the loop (:func:`.rules.limit_command`)."""
        previous = self._last_command
        if previous is None and math.isfinite(measurement):
            previous = self._clip(measurement)  # never started: the actuator is where it is
        if previous is None:
            previous, step = 0.0, NO_RATE_LIMIT
        else:
            step = rate_step(self.params['command_rate_max'], dt)
        clipped, command = limit_command(raw, previous, self.params['command_min'],
                                         self.params['command_max'], step)
        if clipped != raw:
            self.counters.saturated += 1
        if command != clipped:
            self.counters.rate_limited += 1
        self.limited = command != raw
        return command


def saturated_against(command: float, raw: float, push: float) -> bool:
    """Return whether the limits cut ``raw`` and ``push`` points further into the cut.

    Used for conditional integration: an integrator whose increment ``push`` has the sign of
    ``raw - command`` would wind up, so it is not integrated.
    """
    cut = raw - command
    return cut != 0.0 and push * cut > 0.0


class BatchLaw:
    """A law's vectorised twin: many trials of one law at once, one numpy column a trial.

    Built from the trials' real controllers (so validated, and with the law's own derived
    constants), it follows the same equations in the same order as the scalar law between
    the same limits, so a column matches the scalar law sample for sample (to rounding).
    The batch loop calls :meth:`initialize` (or :meth:`initialize_where`) from the command
    in force, then per sample :meth:`step` (the raw commands), the limits
    (:func:`.rules.limit_command`) and :meth:`commit`. ``STATE`` names the attributes that
    hold the law's state (what :meth:`initialize_where` keeps in the other columns).
    """

    STATE: ClassVar[tuple[str, ...]] = ()

    def __init__(self, controllers: Sequence[Controller], dt: float) -> None:
        self.controllers = controllers
        self.dt = dt

    def column(self, key: str, index: int | None = None) -> np.ndarray:
        """Return one parameter of every trial (element ``index`` of a list parameter)."""
        if index is None:
            return np.array([float(c.params[key]) for c in self.controllers])
        return np.array([float(c.params[key][index]) for c in self.controllers])

    def initialize(self, r: np.ndarray, y: np.ndarray, command: np.ndarray) -> None:
        """Start from the command in force, with this sample's reference and measurement."""
        raise NotImplementedError

    def initialize_where(self, start: np.ndarray, r: np.ndarray, y: np.ndarray,
                         command: np.ndarray) -> None:
        """Do :meth:`initialize` in the columns where ``start`` is True, keep the others."""
        before = {name: getattr(self, name) for name in self.STATE if hasattr(self, name)}
        before = {name: np.array(value, copy=True) for name, value in before.items()}
        self.initialize(r, y, command)
        for name, old in before.items():
            new = getattr(self, name)
            setattr(self, name, np.where(start, new, old))

    def step(self, r: np.ndarray, y: np.ndarray, dt: float) -> np.ndarray:
        """Return every trial's raw command for this sample (taken in only by commit)."""
        raise NotImplementedError

    def commit(self, command: np.ndarray, raw: np.ndarray) -> None:
        """Take in the command sent (limited) and the raw one it came from."""
        raise NotImplementedError

    def pinned(self) -> np.ndarray:
        """Return which trials have an estimate (or integrator) at its bound."""
        return np.zeros(len(self.controllers), dtype=bool)


_Twin = TypeVar('_Twin', bound=type[BatchLaw])


def twin_of(law: type[Controller]) -> Callable[[_Twin], _Twin]:
    """Mark a :class:`BatchLaw` as the vectorised twin of ``law`` (class decorator)."""
    def mark(twin: _Twin) -> _Twin:
        law.twin = twin
        return twin
    return mark
