"""One definition for both loops: every law has a vectorised twin, every rule an array form.

The batch simulator steps each law as its twin (the ``BatchLaw`` beside it in its module)
between the loop's rules (``controllers.rules.RULES`` and the supervisor's monitors). Here
every law of ``LAWS`` and the supervisor's hold are driven sample by sample next to their
twins through the same references, measurements, switch-ons and limits, and every rule is
run on floats and on columns; a law or a rule without a twin, or twins that disagree,
fail. The closed loops with their plants are compared in ``test_batch.py``.
"""

import math

import numpy as np
import pytest

from spot_gripper.controllers import LAWS, Controller, PassThrough, make_controller
from spot_gripper.controllers.base import BatchLaw, twin_of
from spot_gripper.controllers.rules import ARRAYS, FLOATS, RULES, limit_command, rate_step
from spot_gripper.controllers.supervisor import (
    SUPERVISOR_SPECS,
    Hold,
    MonitorState,
    Thresholds,
    observe,
)

DT = 0.02
LIMITS = {'command_min': -1.75, 'command_max': 0.5, 'command_rate_max': 5.0}
#: Parameter sets of each law (with the limits): the paper's and others, in one batch.
SETS: dict[str, list[dict]] = {
    'none': [{}, {'transfer_time': 0.0}, {'transfer_time': 2.0}],
    'pid': [{}, {'kp': 1.2, 'ki': 4.0, 'kd': 0.3, 'derivative_tau': 0.0},
            {'derivative_on': 'measurement', 'feedforward': True, 'integral_limit': 0.2}],
    'indirect': [{}, {'k1': 0.46, 'k2': 0.34, 'alpha': 8.0, 'delta': [0.002] * 3},
                 {'eq24_leakage': 'chi1', 'chi_max': 1.2, 'disturbance_max': 0.05,
                  'delta': [0.5] * 3}],
    'l1': [{}, {'settling_time': 1.0}, {'gamma': 40.0, 'k': 8.0, 'sigma_max': 0.1}],
    'hold': [{}, {}],
}
#: Every law the loop can run: the four of LAWS and the supervisor's last fallback.
ALL_LAWS: dict[str, type[Controller]] = {**LAWS, 'hold': Hold}


def signals(samples: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Return references and measurements (rad): steps, a sine, noise, and far excursions.

    The steps and the far measurements drive the laws into their limits, their rate limit
    and their estimates' bounds.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(samples) * DT
    r = np.where(t < 1.0, 0.0, -1.2) + 0.2 * np.sin(0.7 * t) + np.where(t > 6.0, 1.5, 0.0)
    y = 0.9 * np.roll(r, 8) + 0.01 * rng.standard_normal(samples)
    y[int(3.0 / DT):int(4.0 / DT)] += 1.0   # the joint far from the reference a while
    return r, y


def check_twin(law: type[Controller], sets: list[dict], samples: int = 500) -> None:
    """Assert that ``law``'s own twin gives the commands of the scalar law, column by column.

    Each column is one of ``sets``; both start from the same command in force (the loop's
    switch-on), again halfway (a switch), and run between the same limits.
    """
    twin = vars(law).get('twin')
    assert twin is not None, f'the {law.kind} law has no vectorised twin'
    assert issubclass(twin, BatchLaw), twin
    scalars = [law({**params, **LIMITS}) for params in sets]
    columns = twin([law({**params, **LIMITS}) for params in sets], DT)
    n = len(sets)
    inputs = [signals(samples, seed) for seed in range(n)]
    r = np.array([each[0] for each in inputs]).T
    y = np.array([each[1] for each in inputs]).T
    low, high = np.full(n, LIMITS['command_min']), np.full(n, LIMITS['command_max'])
    step = rate_step(np.full(n, LIMITS['command_rate_max']), DT, ARRAYS)
    u = np.full(n, -0.1)
    for k in range(samples):
        if k in (0, samples // 2):
            for i, scalar in enumerate(scalars):
                scalar.initialize(r[k, i], y[k, i], u[i])
            columns.initialize(r[k], y[k], u)
        expected = np.array([s.update(r[k, i], y[k, i], DT) for i, s in enumerate(scalars)])
        raw = columns.step(r[k], y[k], DT)
        _, command = limit_command(raw, u, low, high, step, ARRAYS)
        columns.commit(command, raw)
        np.testing.assert_allclose(command, expected, rtol=0, atol=1e-9,
                                   err_msg=f'{law.kind} sample {k}')
        assert list(columns.pinned()) == [s.pinned() for s in scalars], (law.kind, k)
        u = command


@pytest.mark.parametrize('kind', ALL_LAWS)
def test_every_law_gives_the_commands_of_its_vectorised_twin(kind):
    check_twin(ALL_LAWS[kind], SETS[kind])


@pytest.mark.parametrize('kind', ['pid', 'indirect', 'l1'])
def test_the_comparison_takes_the_laws_into_their_limits_and_bounds(kind):
    # the comparison is worth something only if it goes where the laws differ most
    r, y = signals(500, 2)
    law = make_controller(kind, {**SETS[kind][2], **LIMITS})
    law.initialize(r[0], y[0], -0.1)
    pinned = [(law.update(r[k], y[k], DT), law.pinned())[1] for k in range(1, 500)]
    assert law.counters.saturated and law.counters.rate_limited and any(pinned)


def test_the_parity_check_fails_for_a_law_without_a_twin_or_with_one_that_disagrees():
    class Halved(PassThrough):
        """A law of its own (the reference halved) that nobody gave a twin."""

        kind = 'halved'

        def _step(self, reference, measurement, dt, prime):
            return 0.5 * super()._step(reference, measurement, dt, prime)

    with pytest.raises(AssertionError, match='halved law has no vectorised twin'):
        check_twin(Halved, [{}])

    @twin_of(Halved)
    class _WrongTwin(PassThrough.twin):  # the pass-through's twin: not halved
        pass

    with pytest.raises(AssertionError, match='halved sample'):
        check_twin(Halved, [{}])


def check_rule(name: str, rule, args: tuple) -> None:
    """Assert that ``rule`` runs on columns and gives each element what it gives its floats."""
    try:
        columns = rule(*args, ops=ARRAYS)
    except (TypeError, ValueError) as error:
        raise AssertionError(f'the rule {name} has no array form: {error}') from error
    for i in range(len(args[0])):
        one = rule(*(float(a[i]) if isinstance(a, np.ndarray) else a for a in args),
                   ops=FLOATS)
        np.testing.assert_array_equal(np.array(columns)[..., i], np.array(one),
                                      err_msg=f'{name} element {i}')


def rule_arguments(n: int = 64) -> dict[str, tuple]:
    """Return arguments of every rule of RULES: random values, NaN among them."""
    rng = np.random.default_rng(3)
    value, low, previous = rng.normal(0, 2, n), rng.normal(-1, 0.3, n), rng.normal(0, 1, n)
    high = low + rng.uniform(0.1, 2.0, n)
    rate = np.where(rng.random(n) < 0.2, 0.0, rng.uniform(0.5, 5, n))
    value[::9] = math.nan
    return {
        'clip': (value, low, high),
        'limit_command': (value, previous, low, high, rate_step(rate, DT, ARRAYS)),
        'rate_step': (rate, DT),
    }


def test_every_rule_gives_a_column_what_it_gives_each_float():
    arguments = rule_arguments()
    assert set(arguments) == set(RULES), 'a rule without a case here'
    for name, rule in RULES.items():
        check_rule(name, rule, arguments[name])


def test_the_parity_check_of_the_rules_fails_for_a_rule_written_for_floats_only():
    def clip_floats_only(value, low, high, ops=FLOATS):  # a branch: no array form
        return low if value < low else high if value > high else value

    with pytest.raises(AssertionError, match='clip has no array form'):
        check_rule('clip', clip_floats_only, rule_arguments()['clip'])


def test_the_supervisors_monitors_give_each_column_what_they_give_one_joint():
    rng = np.random.default_rng(5)
    n, samples = 12, 1500
    t = np.arange(samples) * DT
    # each column its own error: rings that die away or not, offsets, noise, far angles
    growth = rng.uniform(0.85, 1.02, n)
    frequency = rng.uniform(0.3, 1.5, n)
    error = (np.radians(rng.uniform(1.0, 30.0, n)) * growth ** (t[:, None] * frequency * 2)
             * np.sin(2 * math.pi * frequency * t[:, None])
             + np.radians(rng.uniform(-3, 3, n)) + 0.002 * rng.standard_normal((samples, n)))
    error[:, 7] = 0.5 + 0.002 * rng.standard_normal(samples)   # far off, steadily
    measurement = -0.8 + error + np.where((t[:, None] > 20) & (np.arange(n) % 4 == 0), 2.0, 0)
    cut = rng.random((samples, n)) < np.linspace(0.0, 1.0, n)
    pinned = rng.random((samples, n)) < np.linspace(1.0, 0.0, n)
    invalid = np.zeros((samples, n), dtype=bool)
    invalid[1200, 5] = True
    feedback = np.arange(n) != 3
    own_law = np.arange(n) % 3 != 1   # a third of them the fallback PID's
    settings = [{**{k: s.default for k, s in SUPERVISOR_SPECS.items()},
                 'error_time_s': float(rng.uniform(1, 8)),
                 'limited_time_s': float(rng.uniform(0.5, 3)),
                 'pinned_time_s': float(rng.uniform(0.5, 10))} for _ in range(n)]
    limits = [LIMITS] * n
    columns = MonitorState(ARRAYS, n)
    column_thresholds = Thresholds(settings, limits, ARRAYS)
    joints = [MonitorState(FLOATS) for _ in range(n)]
    joint_thresholds = [Thresholds([s], [lim], FLOATS)
                        for s, lim in zip(settings, limits, strict=True)]
    codes = set()
    for k in range(samples):
        now = (k + 1) * DT
        code = observe(columns, column_thresholds, ARRAYS, now, DT, error[k], measurement[k],
                       cut[k], pinned[k], invalid[k], feedback, True, own_law)
        code = np.zeros(n, dtype=int) if isinstance(code, int) else code
        for i in range(n):
            one = observe(joints[i], joint_thresholds[i], FLOATS, now, DT, float(error[k, i]),
                          float(measurement[k, i]), bool(cut[k, i]), bool(pinned[k, i]),
                          bool(invalid[k, i]), bool(feedback[i]), True, bool(own_law[i]))
            assert one == code[i], (k, i)
            for name in MonitorState.FIELDS:
                assert getattr(joints[i], name) == getattr(columns, name)[i], (name, k, i)
        codes.update(code[code > 0].tolist())
    assert codes == {1, 2, 3, 4, 5, 6}  # every monitor tripped somewhere
