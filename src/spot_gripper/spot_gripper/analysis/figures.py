"""The paper's figures (Figs. 11-21) and the identification plot, as PNG files.

One figure per case (an arm configuration, a maneuver and a controller over several trials),
laid out as the paper's:

- top left: the mean actual trajectory and the desired one (deg) against time;
- bottom left: the mean tracking error (deg) with its 3-sigma band across trials;
- right: the mean hysteresis loop of the transient phase, output against reference (deg),
  with the nominal line ``output = reference``.

Trials are put on one time grid first (:func:`align_trials`). Figures are drawn with
matplotlib's Agg canvas directly (no pyplot, no display, no global state).
"""

from collections.abc import Sequence
from dataclasses import dataclass
import math
import os
from pathlib import Path
import warnings

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np


@dataclass(frozen=True)
class CaseTraces:
    """The trials of one case on a common time grid (angles in rad).

    Attributes
    ----------
    name
        The case's label (used as the figure title).
    t
        The common time grid, s.
    reference, measured
        ``(trials, samples)`` arrays; NaN where a trial has no data.

    """

    name: str
    t: np.ndarray
    reference: np.ndarray
    measured: np.ndarray

    @property
    def trials(self) -> int:
        """Return the number of trials."""
        return int(self.measured.shape[0])

    def mean_reference(self) -> np.ndarray:
        """Return the mean reference over the trials, rad."""
        return _nanmean(self.reference)

    def mean_measured(self) -> np.ndarray:
        """Return the mean measured trajectory over the trials, rad."""
        return _nanmean(self.measured)

    def error_deg(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the mean error ``measured - reference`` (deg) and its std across trials."""
        error = np.degrees(self.measured - self.reference)
        ddof = 1 if self.trials > 1 else 0
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', RuntimeWarning)  # all-NaN columns give NaN
            return np.nanmean(error, axis=0), np.nanstd(error, axis=0, ddof=ddof)


def _nanmean(values: np.ndarray) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)  # all-NaN columns give NaN
        return np.nanmean(values, axis=0)


def _interp(grid: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    ok = np.isfinite(t) & np.isfinite(values)
    if ok.sum() < 2:
        return np.full(len(grid), np.nan)
    out = np.interp(grid, t[ok], values[ok], left=np.nan, right=np.nan)
    return out


def align_trials(name: str, trials: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
                 dt: float | None = None) -> CaseTraces:
    """Put trials ``(t, reference, measured)`` (s, rad) on one grid and return them.

    The grid runs from the latest start to the earliest end of the trials with step ``dt``
    (default: the median sample interval of the first trial). Gaps (NaN) are interpolated
    over; outside a trial's span the value is NaN.
    """
    if not trials:
        raise ValueError(f'case {name!r}: no trials')
    arrays = [tuple(np.asarray(a, dtype=np.float64) for a in trial) for trial in trials]
    for t, reference, measured in arrays:
        if not (len(t) == len(reference) == len(measured)) or len(t) < 2:
            raise ValueError(f'case {name!r}: a trial needs >= 2 samples of equal length')
    if dt is None:
        dt = float(np.median(np.diff(arrays[0][0])))
    if not dt > 0.0:
        raise ValueError(f'case {name!r}: the grid step must be > 0, got {dt!r}')
    start = max(float(np.nanmin(t)) for t, _, _ in arrays)
    end = min(float(np.nanmax(t)) for t, _, _ in arrays)
    if not end > start:
        raise ValueError(f'case {name!r}: the trials do not overlap in time')
    grid = start + dt * np.arange(int(math.floor((end - start) / dt + 1e-9)) + 1)
    reference = np.vstack([_interp(grid, t, r) for t, r, _ in arrays])
    measured = np.vstack([_interp(grid, t, y) for t, _, y in arrays])
    return CaseTraces(name, grid, reference, measured)


def tracking_figure(case: CaseTraces, path: str | os.PathLike,
                    transient: tuple[float, float] | None = None,
                    title: str | None = None, scored_from: float | None = None,
                    dpi: int = 110) -> Path:
    """Draw the paper's tracking figure of ``case`` into the PNG ``path``; return the path.

    ``transient`` is the ``(t_start, t_end)`` window of the hysteresis loop (default: the
    whole grid). From ``scored_from`` (s) on, the error axis is scaled to the error and the
    loop drawn, so the initial step to the transient phase does not swamp them.
    """
    t = case.t
    reference_deg = np.degrees(case.mean_reference())
    measured_deg = np.degrees(case.mean_measured())
    error_mean, error_std = case.error_deg()

    figure = Figure(figsize=(12.0, 6.0), layout='constrained')
    FigureCanvasAgg(figure)
    grid = figure.add_gridspec(2, 3)
    top = figure.add_subplot(grid[0, :2])
    bottom = figure.add_subplot(grid[1, :2], sharex=top)
    loop = figure.add_subplot(grid[:, 2])

    top.plot(t, reference_deg, 'k--', linewidth=1.0, label='desired')
    top.plot(t, measured_deg, color='tab:blue', linewidth=1.2,
             label=f'actual (mean of {case.trials})')
    top.set_ylabel('angle (deg)')
    top.legend(loc='best', fontsize='small')
    top.grid(True, alpha=0.3)

    band = 3.0 * np.nan_to_num(error_std)
    bottom.fill_between(t, error_mean - band, error_mean + band, color='tab:red', alpha=0.25,
                        linewidth=0.0, label='3σ across trials')
    bottom.plot(t, error_mean, color='tab:red', linewidth=1.0, label='mean error')
    bottom.axhline(0.0, color='k', linewidth=0.6)
    scored = t >= (scored_from if scored_from is not None else t[0])
    spread = np.abs(error_mean[scored]) + band[scored]
    if scored.any() and np.isfinite(spread).any():
        limit = 1.15 * float(np.nanmax(spread)) + 0.1
        bottom.set_ylim(-limit, limit)
    bottom.set_xlabel('time (s)')
    bottom.set_ylabel('error (deg)')
    bottom.legend(loc='best', fontsize='small')
    bottom.grid(True, alpha=0.3)

    start, end = transient if transient is not None else (t[0], t[-1])
    if scored_from is not None:
        start = max(start, scored_from)
    window = (t >= start) & (t <= end) & np.isfinite(reference_deg) & np.isfinite(measured_deg)
    if window.any():
        r, y = reference_deg[window], measured_deg[window]
        loop.plot(r, y, color='tab:blue', linewidth=1.0, label='mean loop')
        low, high = float(min(r.min(), y.min())), float(max(r.max(), y.max()))
        loop.plot([low, high], [low, high], 'k--', linewidth=0.8, label='nominal')
        loop.legend(loc='best', fontsize='small')
    loop.set_xlabel('reference (deg)')
    loop.set_ylabel('output (deg)')
    loop.set_title(f'transient phase {start:.0f}-{end:.0f} s', fontsize='medium')
    loop.set_aspect('equal', adjustable='datalim')
    loop.grid(True, alpha=0.3)

    figure.suptitle(title or case.name)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=dpi)
    return path


def identification_figure(t: np.ndarray, command_rad: np.ndarray, measured_rad: np.ndarray,
                          fitted_rad: np.ndarray, path: str | os.PathLike,
                          title: str = 'plant identification', dpi: int = 110) -> Path:
    """Plot measured and fitted hysteresis loops (angle vs command) and the time series."""
    t = np.asarray(t, dtype=np.float64)
    command = np.degrees(np.asarray(command_rad, dtype=np.float64))
    measured = np.degrees(np.asarray(measured_rad, dtype=np.float64))
    fitted = np.degrees(np.asarray(fitted_rad, dtype=np.float64))

    figure = Figure(figsize=(12.0, 5.5), layout='constrained')
    FigureCanvasAgg(figure)
    grid = figure.add_gridspec(2, 2)
    loop = figure.add_subplot(grid[:, 0])
    series = figure.add_subplot(grid[0, 1])
    residual = figure.add_subplot(grid[1, 1], sharex=series)

    loop.plot(command, measured, '.', markersize=1.5, color='tab:gray', label='measured')
    loop.plot(command, fitted, color='tab:orange', linewidth=1.0, label='fitted plant model')
    loop.set_xlabel('command u (deg, joint-equivalent)')
    loop.set_ylabel('joint angle (deg)')
    loop.legend(loc='best', fontsize='small')
    loop.grid(True, alpha=0.3)

    series.plot(t, measured, color='tab:gray', linewidth=0.8, label='measured')
    series.plot(t, fitted, color='tab:orange', linewidth=0.8, label='fitted')
    series.set_ylabel('angle (deg)')
    series.legend(loc='best', fontsize='small')
    series.grid(True, alpha=0.3)
    residual.plot(t, measured - fitted, color='tab:red', linewidth=0.8)
    residual.set_xlabel('time (s)')
    residual.set_ylabel('residual (deg)')
    residual.grid(True, alpha=0.3)

    figure.suptitle(title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=dpi)
    return path
