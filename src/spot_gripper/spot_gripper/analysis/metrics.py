"""Tracking metrics of one joint: the same scoring for simulations and recorded bags.

Signals are angles in radians sampled at times ``t`` (seconds, increasing, not necessarily
uniform); NaN samples (a lost marker) are ignored. Results are in degrees and seconds. The
error is ``e = measured - reference`` (the paper's ``e_r = Phi - x_r``).

Windows (see :func:`tracking_metrics`):

- the *analysis window* starts ``settle_s`` after the controller is switched on (the initial
  step from 0 to the transient phase is not scored) and runs to the end;
- the *transient window* is the oscillating phase from the same start;
- the *steady window* is the hold maneuver's steady-state phase from ``settle_s`` after it
  begins.

Metrics:

``max_abs_error_deg``, ``rms_error_deg``, ``mean_error_deg``
    max ``|e|``, RMS of ``e`` and the signed mean of ``e`` over the analysis window.
``phase_lag_s``
    the lag that maximises the cross-correlation of the mean-removed reference and
    measurement over the transient window (positive: the measurement lags; of peaks nearly
    as high, the one nearest zero), refined to a fraction of a sample by a parabola.
``steady_state_error_deg``
    the mean ``|e|`` over the steady window (an offset and a steady oscillation both count);
    NaN when there is no steady phase (sine maneuver).
``overshoot_deg``
    how far the measurement goes beyond the range the reference spans in the analysis
    window (past -70 deg or past -45 deg in Table 2's maneuvers), 0 if never.
"""

from collections.abc import Mapping
import math

import numpy as np

METRIC_NAMES: tuple[str, ...] = ('max_abs_error_deg', 'rms_error_deg', 'mean_error_deg',
                                 'phase_lag_s', 'steady_state_error_deg', 'overshoot_deg')


def _window(t: np.ndarray, start: float, end: float) -> np.ndarray:
    return (t >= start) & (t <= end)


def _valid(*arrays: np.ndarray) -> np.ndarray:
    mask = np.ones(arrays[0].shape, dtype=bool)
    for array in arrays:
        mask &= np.isfinite(array)
    return mask


def _as_arrays(t, reference, measured) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    reference = np.asarray(reference, dtype=float)
    measured = np.asarray(measured, dtype=float)
    if not (t.shape == reference.shape == measured.shape and t.ndim == 1):
        raise ValueError('t, reference and measured must be 1-D arrays of the same length')
    return t, reference, measured


def error_deg(reference, measured) -> np.ndarray:
    """Return the tracking error ``measured - reference`` in degrees."""
    return np.degrees(np.asarray(measured, dtype=float) - np.asarray(reference, dtype=float))


def _windowed(t, reference, measured, start: float, end: float
              ) -> tuple[np.ndarray, np.ndarray]:
    """Return the valid (non-NaN) reference and measured samples with start <= t <= end."""
    t, reference, measured = _as_arrays(t, reference, measured)
    mask = _window(t, start, end) & _valid(reference, measured)
    return reference[mask], measured[mask]


def _windowed_error_deg(t, reference, measured, start: float, end: float) -> np.ndarray:
    """Return the error (deg) of the valid samples with start <= t <= end (maybe empty)."""
    return error_deg(*_windowed(t, reference, measured, start, end))


def max_abs_error_deg(t, reference, measured, start: float = -math.inf,
                      end: float = math.inf) -> float:
    """Return max ``|measured - reference|`` (deg) over ``start <= t <= end``."""
    e = _windowed_error_deg(t, reference, measured, start, end)
    return float(np.max(np.abs(e))) if e.size else math.nan


def rms_error_deg(t, reference, measured, start: float = -math.inf,
                  end: float = math.inf) -> float:
    """Return the RMS of ``measured - reference`` (deg) over ``start <= t <= end``."""
    e = _windowed_error_deg(t, reference, measured, start, end)
    return float(np.sqrt(np.mean(e ** 2))) if e.size else math.nan


def mean_error_deg(t, reference, measured, start: float = -math.inf,
                   end: float = math.inf) -> float:
    """Return the signed mean of ``measured - reference`` (deg) over ``start <= t <= end``."""
    e = _windowed_error_deg(t, reference, measured, start, end)
    return float(np.mean(e)) if e.size else math.nan


def mean_abs_error_deg(t, reference, measured, start: float = -math.inf,
                       end: float = math.inf) -> float:
    """Return the mean ``|measured - reference|`` (deg) over ``start <= t <= end``."""
    e = _windowed_error_deg(t, reference, measured, start, end)
    return float(np.mean(np.abs(e))) if e.size else math.nan


def overshoot_deg(t, reference, measured, start: float = -math.inf,
                  end: float = math.inf) -> float:
    """Return how far ``measured`` leaves the range of ``reference`` (deg), 0 if it never does."""
    r, y = _windowed(t, reference, measured, start, end)
    if not r.size:
        return math.nan
    beyond = max(float(np.min(r) - np.min(y)), float(np.max(y) - np.max(r)), 0.0)
    return math.degrees(beyond)


def _uniform(t: np.ndarray, *signals: np.ndarray) -> tuple[float, list[np.ndarray]]:
    """Resample ``signals`` onto a uniform grid at the median sample time; fill NaN gaps."""
    steps = np.diff(t)
    dt = float(np.median(steps)) if steps.size else math.nan
    if not (dt > 0.0):
        raise ValueError('t must be increasing')
    grid = np.arange(t[0], t[-1] + 0.5 * dt, dt)
    out = []
    for signal in signals:
        ok = np.isfinite(signal)
        out.append(np.interp(grid, t[ok], signal[ok]))
    return dt, out


def phase_lag_s(t, reference, measured, start: float = -math.inf, end: float = math.inf,
                max_lag_s: float = 10.0) -> float:
    """Return the lag (s) of ``measured`` behind ``reference`` by cross-correlation.

    The mean-removed signals in ``start <= t <= end`` are resampled onto a uniform grid. The
    reference, trimmed by ``max_lag_s`` at both ends, is correlated with the measurement
    shifted by every lag in ``[-max_lag_s, max_lag_s]`` (normalised by the energy of the
    overlapping measurement). Of the correlation peaks within 5 % of the highest, the one
    nearest zero lag wins (a periodic reference correlates as well one period off), refined by
    a parabola through the peak. Positive: the measurement lags. NaN if the window is too
    short or the reference constant.
    """
    t, reference, measured = _as_arrays(t, reference, measured)
    mask = _window(t, start, end) & _valid(reference, measured)
    if mask.sum() < 8:
        return math.nan
    dt, (r, y) = _uniform(t[mask], reference[mask], measured[mask])
    r = r - r.mean()
    y = y - y.mean()
    max_lag = min(int(round(max_lag_s / dt)), (r.size - 4) // 3)
    if max_lag < 1:
        return math.nan
    segment = r[max_lag:r.size - max_lag]
    if not np.any(np.abs(segment) > 1e-12):
        return math.nan
    # numerator[L + max_lag] = sum_i segment[i] * y[i + max_lag + L], L = -max_lag..max_lag
    numerator = _valid_correlation(y, segment)
    energy = np.concatenate(([0.0], np.cumsum(y * y)))
    window_energy = energy[segment.size:] - energy[:energy.size - segment.size]
    denominator = np.sqrt(np.maximum(window_energy, 0.0) * float(segment @ segment))
    scores = np.where(denominator > 0.0, numerator / np.where(denominator > 0.0,
                                                              denominator, 1.0), -np.inf)
    best = _nearest_peak(scores, max_lag, max(1, int(round(min(2.0, max_lag_s / 4.0) / dt))))
    shift = 0.0
    if 0 < best < scores.size - 1:
        left, mid, right = scores[best - 1], scores[best], scores[best + 1]
        curvature = left - 2.0 * mid + right
        if curvature < 0.0:
            shift = 0.5 * (left - right) / curvature
    return float((best - max_lag + shift) * dt)


def _valid_correlation(signal: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Return ``out[j] = sum_i kernel[i] * signal[i + j]`` for every full overlap, by FFT."""
    n = signal.size + kernel.size - 1
    size = 1 << (n - 1).bit_length()
    spectrum = np.fft.rfft(signal, size) * np.conj(np.fft.rfft(kernel, size))
    full = np.fft.irfft(spectrum, size)
    return full[:signal.size - kernel.size + 1]


def _nearest_peak(scores: np.ndarray, centre: int, neighbourhood: int,
                  tolerance: float = 0.05) -> int:
    """Return the index of the peak nearest ``centre`` scoring near the highest.

    A peak is the highest score within ``neighbourhood`` samples either side (so the wiggles
    of a noisy measurement are not peaks). For a periodic reference the lag one period less
    or more correlates as well (within ``tolerance``, relative); the smallest such lag is the
    meaningful one.
    """
    top = float(np.max(scores))
    padded = np.pad(scores, neighbourhood, mode='edge')
    local = np.lib.stride_tricks.sliding_window_view(padded, 2 * neighbourhood + 1).max(axis=1)
    peaks = np.flatnonzero((scores == local) & (scores >= top - tolerance * abs(top)))
    if peaks.size == 0:
        return int(np.argmax(scores))
    return int(peaks[np.argmin(np.abs(peaks - centre))])


def tracking_metrics(t, reference, measured, *, start_s: float, settle_s: float = 10.0,
                     transient: tuple[float, float] | None = None,
                     steady: tuple[float, float] | None = None,
                     max_lag_s: float = 10.0) -> dict[str, float]:
    """Return every metric of :data:`METRIC_NAMES` for one joint's run.

    Parameters
    ----------
    t, reference, measured
        Sample times (s) and angles (rad).
    start_s
        When the controller was switched on (20 s in the paper's maneuvers).
    settle_s
        Time after ``start_s`` (and after the start of the steady phase) left unscored.
    transient
        ``(t_start, t_end)`` of the oscillating phase (default: ``start_s`` to the end).
    steady
        ``(t_start, t_end)`` of the steady-state phase, or None.
    max_lag_s
        The largest lag searched by the cross-correlation.

    """
    t, reference, measured = _as_arrays(t, reference, measured)
    end = float(t[-1]) if t.size else math.nan
    begin = start_s + settle_s
    transient_start, transient_end = transient if transient is not None else (start_s, end)
    metrics = {
        'max_abs_error_deg': max_abs_error_deg(t, reference, measured, begin, end),
        'rms_error_deg': rms_error_deg(t, reference, measured, begin, end),
        'mean_error_deg': mean_error_deg(t, reference, measured, begin, end),
        'phase_lag_s': phase_lag_s(t, reference, measured,
                                   max(begin, transient_start + settle_s), transient_end,
                                   max_lag_s),
        'steady_state_error_deg': (
            mean_abs_error_deg(t, reference, measured, steady[0] + settle_s, steady[1])
            if steady is not None else math.nan),
        'overshoot_deg': overshoot_deg(t, reference, measured, begin, end),
    }
    return metrics


def summarize(trials: list[Mapping[str, float]]) -> dict[str, dict[str, float]]:
    """Return ``{metric: {'mean': ..., 'std': ...}}`` over trials (NaN-aware)."""
    summary = {}
    for name in METRIC_NAMES:
        values = np.array([trial.get(name, math.nan) for trial in trials], dtype=float)
        finite = values[np.isfinite(values)]
        summary[name] = {
            'mean': float(finite.mean()) if finite.size else math.nan,
            'std': float(finite.std(ddof=1)) if finite.size > 1 else (0.0 if finite.size
                                                                      else math.nan),
        }
    return summary


# ------------------------------------------------------------------- many runs at once
def batch_error_metrics(t: np.ndarray, reference: np.ndarray, measured: np.ndarray,
                        start: float, end: float, transient: tuple[float, float],
                        max_lag_s: float = 10.0, ripple_window_s: float = 1.0
                        ) -> dict[str, np.ndarray]:
    """Return the metrics of many runs on one uniform time base (one run a row).

    ``reference`` and ``measured`` are ``(runs, samples)`` arrays (rad) without NaN, sampled
    at the uniform times ``t``. Per row: ``max_abs_error_deg`` and ``rms_error_deg`` over
    ``start <= t <= end``, ``phase_lag_s`` over the transient window from ``start`` (as
    :func:`phase_lag_s`), and ``ripple_deg``: the RMS of the error about its own moving
    average over ``ripple_window_s`` (what a steady oscillation of the loop shows and a slow
    tracking error does not). A row with a non-finite sample gives NaN.
    """
    t = np.asarray(t, dtype=float)
    reference = np.atleast_2d(np.asarray(reference, dtype=float))
    measured = np.atleast_2d(np.asarray(measured, dtype=float))
    window = _window(t, start, end)
    error = np.degrees(measured[:, window] - reference[:, window])
    finite = np.all(np.isfinite(error), axis=1)
    error = np.where(finite[:, None], error, 0.0)
    dt = float(t[1] - t[0])
    width = max(1, int(round(ripple_window_s / dt)))
    sums = np.concatenate([np.zeros((error.shape[0], 1)), np.cumsum(error, axis=1)], axis=1)
    average = (sums[:, width:] - sums[:, :-width]) / width
    centred = error[:, width // 2:width // 2 + average.shape[1]] - average
    lag_window = _window(t, max(start, transient[0]), transient[1])
    metrics = {
        'max_abs_error_deg': np.max(np.abs(error), axis=1),
        'rms_error_deg': np.sqrt(np.mean(error ** 2, axis=1)),
        'phase_lag_s': _batch_phase_lags(reference[:, lag_window], measured[:, lag_window],
                                         dt, max_lag_s),
        'ripple_deg': np.sqrt(np.mean(centred ** 2, axis=1)),
    }
    return {name: np.where(finite, value, np.nan) for name, value in metrics.items()}


def _batch_phase_lags(reference: np.ndarray, measured: np.ndarray, dt: float,
                      max_lag_s: float) -> np.ndarray:
    """Return :func:`phase_lag_s` of every row (uniform samples, no NaN), one FFT for all."""
    runs, size = measured.shape
    reference = np.broadcast_to(reference, measured.shape)
    r = reference - reference.mean(axis=1, keepdims=True)
    y = measured - measured.mean(axis=1, keepdims=True)
    y = np.where(np.isfinite(y), y, 0.0)
    max_lag = min(int(round(max_lag_s / dt)), (size - 4) // 3)
    lags = np.full(runs, np.nan)
    if size < 8 or max_lag < 1:
        return lags
    segment = r[:, max_lag:size - max_lag]
    n = size + segment.shape[1] - 1
    fft_size = 1 << (n - 1).bit_length()
    spectrum = np.fft.rfft(y, fft_size, axis=1) * np.conj(np.fft.rfft(segment, fft_size, axis=1))
    numerator = np.fft.irfft(spectrum, fft_size, axis=1)[:, :size - segment.shape[1] + 1]
    energy = np.concatenate([np.zeros((runs, 1)), np.cumsum(y * y, axis=1)], axis=1)
    window_energy = energy[:, segment.shape[1]:] - energy[:, :energy.shape[1] - segment.shape[1]]
    power = np.sum(segment * segment, axis=1, keepdims=True)
    denominator = np.sqrt(np.maximum(window_energy, 0.0) * power)
    scores = np.where(denominator > 0.0,
                      numerator / np.where(denominator > 0.0, denominator, 1.0), -np.inf)
    neighbourhood = max(1, int(round(min(2.0, max_lag_s / 4.0) / dt)))
    for row in range(runs):
        if not np.any(np.abs(segment[row]) > 1e-12):
            continue
        best = _nearest_peak(scores[row], max_lag, neighbourhood)
        shift = 0.0
        if 0 < best < scores.shape[1] - 1:
            left, mid, right = scores[row, best - 1], scores[row, best], scores[row, best + 1]
            curvature = left - 2.0 * mid + right
            if curvature < 0.0:
                shift = 0.5 * (left - right) / curvature
        lags[row] = (best - max_lag + shift) * dt
    return lags
