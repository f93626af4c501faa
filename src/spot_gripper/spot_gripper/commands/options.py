"""The checked option types of the ``spot-gripper`` subcommands, and their failures.

Every numeric option takes its value through :func:`whole` or :func:`number`, so a bad value
(not a number, NaN, infinite, out of its range) is refused by argparse before the command
does any work: one line on stderr naming the option, exit status 2. What only the command
can check (a ``--duration`` that ends before its maneuver switches on, two options that
contradict each other) it raises as :class:`OptionError`, which :func:`spot_gripper.cli.main`
reports the same way. A failure at run time (a file that cannot be read or written) is a
:class:`CommandError`: one line, exit status 1.
"""

import argparse
from collections.abc import Callable
import math
import signal
from typing import Any


class OptionError(ValueError):
    """The command line is wrong whatever the files say: one line, exit status 2."""


class CommandError(RuntimeError):
    """The command failed at run time (a file, the file system): one line, exit status 1."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM while a command runs, with what it had written by then.

    :func:`spot_gripper.cli.main` reports it as one line and exits with 128 + the signal's
    number (130 for Ctrl-C, 143 for SIGTERM).
    """

    def __init__(self, signum: int = signal.SIGINT, note: str = 'nothing written') -> None:
        super().__init__(signum, note)
        self.signum = int(signum)
        self.note = note


def _range_text(low: float | None, high: float | None, above: float | None) -> str:
    def shown(value: float) -> str:
        return str(value) if isinstance(value, int) else f'{value:g}'

    if above is not None:
        lower = f'> {shown(above)}'
    elif low is not None:
        lower = f'>= {shown(low)}'
    else:
        lower = ''
    if high is None:
        return lower
    return f'{lower} and <= {shown(high)}' if lower else f'<= {shown(high)}'


def whole(low: int | None = None, high: int | None = None) -> Callable[[str], int]:
    """Return an argparse type: a whole number in ``[low, high]`` (either bound optional)."""
    bounds = _range_text(low, high, None)

    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'expected a whole number{" " + bounds if bounds else ""}, got {text!r}'
            ) from None
        if (low is not None and value < low) or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f'must be {bounds}, got {text}')
        return value

    parse.__name__ = 'whole number'
    return parse


def number(low: float | None = None, high: float | None = None, *,
           above: float | None = None) -> Callable[[str], float]:
    """Return an argparse type: a finite number ``>= low`` (or ``> above``) and ``<= high``.

    NaN and infinity are refused whatever the bounds: no option means "forever" by infinity
    (each says which value, if any, means "until Ctrl-C").
    """
    bounds = _range_text(low, high, above)

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(
                f'expected a finite number{" " + bounds if bounds else ""}, got {text!r}')
        if ((above is not None and not value > above) or (low is not None and value < low)
                or (high is not None and value > high)):
            raise argparse.ArgumentTypeError(f'must be {bounds}, got {text}')
        return value

    parse.__name__ = 'number'
    return parse


#: A probability per frame or per sample.
probability = number(0.0, 1.0)

#: A seed of numpy's generators: a whole number >= 0 (they refuse negative ones).
SEED = whole(0, 2 ** 32 - 1)

#: The longest simulated run, in samples (20 000 s at the paper's 50 Hz): one run's signals
#: stay within about 100 MB, so a bad ``--duration`` or ``--dt`` cannot eat the machine.
MAX_RUN_SAMPLES = 1_000_000


def check_run_length(option: str, duration_s: float, dt: float, *, start_s: float,
                     settle_s: float) -> None:
    """Raise :class:`OptionError` unless a run of ``duration_s`` can be scored and held.

    A run is scored from ``settle_s`` after the controller switches on at ``start_s``, so it
    must last longer than that; and it has at most :data:`MAX_RUN_SAMPLES` samples of ``dt``.
    """
    if not duration_s > start_s + settle_s:
        raise OptionError(f'{option} {duration_s:g}: a run is scored from {settle_s:g} s after '
                          f'the switch-on at {start_s:g} s, so it must last more than '
                          f'{start_s + settle_s:g} s')
    samples = duration_s / dt
    if samples > MAX_RUN_SAMPLES:
        raise OptionError(f'{option} {duration_s:g}: {samples:.3g} samples of {dt:g} s, and '
                          f'a run has at most {MAX_RUN_SAMPLES:,} (at {dt:g} s: '
                          f'{MAX_RUN_SAMPLES * dt:g} s)')


def checked(parse: Callable[[str], Any], name: str) -> Callable[[str], Any]:
    """Return ``parse`` as an argparse type: its ``ValueError`` becomes the option's one line."""
    def wrapped(text: str) -> Any:
        try:
            return parse(text)
        except ValueError as error:
            raise argparse.ArgumentTypeError(str(error)) from None

    wrapped.__name__ = name
    return wrapped
