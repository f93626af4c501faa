"""The LED check: which PhaseSpace LEDs arrive, on which body, and which are wrong.

``config/geometry.yaml`` puts every LED id on a point of the kinematic model; the points
group into rigid bodies whose shape the file gives (:func:`rigid_bodies`): the platform's
base LEDs (their positions in the base frame), the forearm (elbow LED p2 to forearm LED p3:
``forearm_mm``), each finger's distal link (distal joint LED p7 / p10 to fingertip LED p8 /
p11: ``distal_link_mm``); the palm LED (p5) stands alone. Over a few seconds of frames
(:class:`LedTally`) the check gives each LED's visibility and each body's residual on the
median positions: the base's rigid 2-D fit (:func:`spot_gripper.kinematics.fit_base_pose`),
a link's length against the file's. Then (:func:`analyse`) it names:

- an LED that is **missing** (seen in fewer than ``min_visibility`` of the frames);
- an id that arrives but is **not in the geometry**;
- two LEDs **swapped** (exchanging their positions brings every body within tolerance; of
  several such exchanges, the one that fits best). Two LEDs of one link exchanged keep its
  length and are not seen here: the estimator's angle of that joint is then about 180 deg
  off, which the preflight's agreement check and the calibration catch; nor are the same
  LEDs of the two fingers exchanged (p7 with p10, p8 with p11), whose lengths are equal;
- an LED **off its body** (its body fails and no swap mends it: a loose LED, one on the
  wrong body, or a length in the file that was never measured).

Positions are metres on the bridge's axes (x-y the table plane). Nothing here reads a
socket or a clock.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import itertools
import math

import numpy as np

from spot_gripper.geometry import Geometry
from spot_gripper.kinematics import fit_base_pose

BASE = 'base'


@dataclass(frozen=True)
class Body:
    """A rigid body of LEDs: ``kind`` ``base`` (fitted), ``link`` (a length) or ``single``."""

    name: str
    kind: str
    leds: tuple[int, ...]
    length_m: float = math.nan


def rigid_bodies(geometry: Geometry) -> list[Body]:
    """Return the bodies of ``geometry``'s LEDs."""
    led = geometry.marker_of_point
    return [Body(BASE, 'base', geometry.base_marker_ids),
            Body('forearm', 'link', (led[2], led[3]), geometry.forearm),
            Body('palm', 'single', (led[5],)),
            Body('left distal link', 'link', (led[7], led[8]), geometry.distal_link),
            Body('right distal link', 'link', (led[10], led[11]), geometry.distal_link)]


@dataclass
class LedTally:
    """Frames of one check: per LED the frames it was tracked in and its positions."""

    frames: int = 0
    positions: dict[int, list[np.ndarray]] = field(default_factory=dict)

    def add(self, ids: Sequence[int], cond: Sequence[float], xyz_m: np.ndarray) -> None:
        """Count one frame (untracked LEDs: cond <= 0 or a position that is not finite)."""
        self.frames += 1
        for marker, quality, row in zip(ids, cond, np.asarray(xyz_m, dtype=float),
                                        strict=True):
            if quality > 0 and np.all(np.isfinite(row)):
                self.positions.setdefault(int(marker), []).append(row)

    def visibility(self, marker: int) -> float:
        """Return the fraction of frames ``marker`` was tracked in."""
        return len(self.positions.get(marker, ())) / self.frames if self.frames else 0.0

    def median(self) -> dict[int, np.ndarray]:
        """Return each tracked LED's median position."""
        return {m: np.median(np.array(rows), axis=0) for m, rows in self.positions.items()}


@dataclass(frozen=True)
class LedReport:
    """The check's result: per LED and per body what was found, and the problems named."""

    frames: int
    visibility: dict[int, float]
    body_of: dict[int, str]
    residual_m: dict[str, float]
    problems: list[str]
    extra: tuple[int, ...]

    @property
    def ok(self) -> bool:
        """Whether nothing is wrong."""
        return not self.problems


def body_residual(body: Body, positions: Mapping[int, np.ndarray],
                  geometry: Geometry) -> float:
    """Return a body's residual (m) on ``positions``; NaN when it cannot be checked.

    The base is fitted to the LEDs of it that are there (three at least, as the estimator
    fits it); a link needs both of its LEDs.
    """
    present = [m for m in body.leds if m in positions]
    if body.kind == 'base':
        if len(present) < 3:
            return math.nan
        return float(fit_base_pose({m: positions[m] for m in present}, geometry,
                                   min_markers=len(present)).rms_residual)
    if len(present) < len(body.leds):
        return math.nan
    if body.kind == 'link':
        a, b = (positions[m][:2] for m in body.leds)
        return abs(float(np.linalg.norm(a - b)) - body.length_m)
    return 0.0


def _residuals(bodies: Sequence[Body], positions: Mapping[int, np.ndarray],
               geometry: Geometry) -> dict[str, float]:
    return {b.name: body_residual(b, positions, geometry) for b in bodies}


def _failing(residuals: Mapping[str, float], tolerance_m: float) -> list[str]:
    return [name for name, r in residuals.items() if math.isfinite(r) and r > tolerance_m]


def analyse(tally: LedTally, geometry: Geometry, tolerance_m: float = 0.005,
            min_visibility: float = 0.9) -> LedReport:
    """Return what the frames say of the LEDs against ``geometry``."""
    bodies = rigid_bodies(geometry)
    body_of = {m: b.name for b in bodies for m in b.leds}
    configured = sorted(body_of)
    problems: list[str] = []
    visibility = {m: tally.visibility(m) for m in configured}
    for marker in configured:
        if visibility[marker] < min_visibility:
            seen = len(tally.positions.get(marker, ()))
            problems.append(f'LED {marker} ({body_of[marker]}) missing: tracked in {seen} of '
                            f'{tally.frames} frames ({100 * visibility[marker]:.0f} %, at least '
                            f'{100 * min_visibility:.0f} % wanted)')
    extra = tuple(sorted(set(tally.positions) - set(configured)))
    problems += [f'LED {m} arrives but is not in the geometry file' for m in extra]
    positions = {m: p for m, p in tally.median().items()
                 if m in body_of and visibility[m] >= min_visibility}
    residuals = _residuals(bodies, positions, geometry)
    failing = _failing(residuals, tolerance_m)
    if failing:
        problems += _explain(bodies, positions, geometry, residuals, failing, tolerance_m)
    return LedReport(tally.frames, visibility, body_of, residuals, problems, extra)


def _explain(bodies: Sequence[Body], positions: Mapping[int, np.ndarray], geometry: Geometry,
             residuals: Mapping[str, float], failing: Sequence[str],
             tolerance_m: float) -> list[str]:
    """Name the swap that mends every body best, else the LEDs off their bodies."""
    mending = []
    for a, b in itertools.combinations(sorted(positions), 2):
        swapped = dict(positions)
        swapped[a], swapped[b] = positions[b], positions[a]
        after = _residuals(bodies, swapped, geometry)
        if not _failing(after, tolerance_m):
            mending.append((sum(r for r in after.values() if math.isfinite(r)), a, b))
    if mending:
        _, a, b = min(mending)
        where = {m: next(x.name for x in bodies if m in x.leds) for m in (a, b)}
        return [f'LEDs {a} ({where[a]}) and {b} ({where[b]}) swapped: each sits where the '
                f'other belongs (every body fits within {1e3 * tolerance_m:g} mm once they '
                'are exchanged)']
    found = []
    for name in failing:
        body = next(b for b in bodies if b.name == name)
        which = _odd_one(body, positions, geometry, tolerance_m)
        found.append(f'{name} does not fit its shape: residual {1e3 * residuals[name]:.1f} mm '
                     f'(tolerance {1e3 * tolerance_m:g} mm){which}')
    return found


def _odd_one(body: Body, positions: Mapping[int, np.ndarray], geometry: Geometry,
             tolerance_m: float) -> str:
    """Name the base LED whose removal makes the base fit (a link cannot tell which end)."""
    if body.kind != 'base' or len(body.leds) < 4:
        return (f': LEDs {", ".join(map(str, body.leds))} are not '
                f'{1e3 * body.length_m:.1f} mm apart (one on the wrong body, loose, or the '
                'length in the file never measured)' if body.kind == 'link' else '')
    for marker in body.leds:
        rest = Body(body.name, body.kind, tuple(m for m in body.leds if m != marker))
        if body_residual(rest, positions, geometry) <= tolerance_m:
            return f': LED {marker} is off its place (the others fit without it)'
    return ''


def report_lines(report: LedReport) -> list[str]:
    """Return the report as lines: one per LED, one per body, then the problems."""
    lines = [f'{report.frames} frames']
    for marker, seen in report.visibility.items():
        lines.append(f'LED {marker:3d}  {report.body_of[marker]:18s}  tracked '
                     f'{100 * seen:5.1f} %')
    for name, residual in report.residual_m.items():
        shown = 'not checked (LEDs missing)' if not math.isfinite(residual) else \
            f'residual {1e3 * residual:.2f} mm'
        lines.append(f'body {name:18s}  {shown}')
    lines += [f'problem: {p}' for p in report.problems] or ['every LED arrives on its body']
    return lines

