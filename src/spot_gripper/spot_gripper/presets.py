"""The tuned presets beside the paper's gains: where they are, and how they compare offline.

``config/controllers/<law>.yaml`` hold the paper's gains; ``config/controllers/tuned/<law>.yaml``
the sets ``spot-gripper tune`` found on the simulated plant (each file's header records the
command that wrote it). :func:`compare` runs both on the paper's three arm cases as one batch
per law (:mod:`spot_gripper.batch`), the numbers the demo's second table and the shipped
presets' checks use. Tuned gains are a starting point for the hardware, found on a model.
"""

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from spot_gripper.batch import file_params
from spot_gripper.commands.campaign import PAPER_FIGURES, PaperFigure
from spot_gripper.config import config_path
from spot_gripper.plant import ARM_CONFIGURATIONS
from spot_gripper.plant_parameters import PlantParameters, load_plant_parameters
from spot_gripper.tuning import validate

TUNED_LAWS: tuple[str, ...] = ('pid', 'indirect', 'l1')

def tuned_path(kind: str) -> Path:
    """Return the shipped tuned preset of law ``kind``."""
    return config_path(f'controllers/tuned/{kind}.yaml')


def compare(kinds: Sequence[str] = TUNED_LAWS, seeds: Sequence[int] = range(5),
            duration_s: float | None = None, plant: PlantParameters | None = None
            ) -> dict[str, dict[str, dict[str, dict[str, Any]]]]:
    """Run the paper's gains and the tuned preset of each law on the three arm cases.

    Returns ``{law: {'paper' | 'tuned': {arm: summary}}}`` with the summaries of
    :func:`spot_gripper.tuning.validate` (per-trial mean and std, the mean trajectory's
    metrics, the worst trial, the ripple, the limited samples).
    """
    plant = plant if plant is not None else load_plant_parameters()
    out = {}
    for kind in kinds:
        paper, bypass = file_params(kind)
        tuned, _ = file_params(kind, tuned_path(kind))
        out[kind] = validate(kind, {'paper': paper, 'tuned': tuned}, bypass, plant,
                             list(seeds), duration_s)
    return out


def comparison_rows(results: dict[str, dict[str, dict[str, dict[str, Any]]]]
                    ) -> list[dict[str, Any]]:
    """Return one row per (law, arm): both sets' figures and the paper's published ones."""
    rows = []
    for kind, sets in results.items():
        for arm in ARM_CONFIGURATIONS:
            figure = PAPER_FIGURES.get((arm, kind), PaperFigure())
            row: dict[str, Any] = {'law': kind, 'arm': arm,
                                   'published': (figure.max_abs_error_deg, figure.phase_lag_s),
                                   'published_note': figure.note}
            for name in ('paper', 'tuned'):
                s = sets[name][arm]
                row[name] = {
                    'max_abs_error_deg': s['mean_trajectory']['max_abs_error_deg'],
                    'max_abs_error_deg_trial_std':
                        s['per_trial']['max_abs_error_deg']['std'],
                    'worst_trial_max_abs_error_deg': s['worst_max_abs_error_deg'],
                    'phase_lag_s': s['mean_trajectory']['phase_lag_s'],
                    'rms_error_deg': s['mean_trajectory']['rms_error_deg'],
                    'ripple_deg': s['worst_ripple_deg'],
                }
            rows.append(row)
    return rows
