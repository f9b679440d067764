"""The setups nearest the paper: a scenario's distance to Tables 1–2, the RMS over their 12
cells of ln(ours/paper) (`paper_distance`), and the sweep's scenarios ranked by it
(`paper_distances`). The calibration's distance is this very function.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from stsmc.pipeline.analysis import paper
from stsmc.pipeline.analysis.claims import RANKING_ORDER
from stsmc.pipeline.interfaces import CONDITION_NAMES
from stsmc.pipeline.studies.sweep.table import ScenarioRuns, run_value

PAPER_CELLS = tuple(
    (metric, controller, condition)
    for metric in paper.PAPER_TABLES
    for controller in RANKING_ORDER
    for condition in CONDITION_NAMES
)  # the 12 numbers of the paper's Tables 1–2
WITHIN_FACTOR = 2.0  # "within a factor 2 of every cell": |ln(ours/paper)| ≤ ln 2 in all 12


# --------------------------------------------------------------------------------- the paper


@dataclass(frozen=True)
class PaperDistance:
    scenario: int
    distance: float  # sqrt(mean over the 12 cells of ln(ours/paper)²)
    worst_factor: float  # max over the cells of exp|ln(ours/paper)| (≥ 1)
    cells: dict[tuple[str, str, str], float]  # (metric, controller, condition) → ours [m]


def paper_distance(runs: ScenarioRuns, scenario: int = -1) -> PaperDistance | None:
    """The scenario's distance to Tables 1–2; None unless all 12 cells are finished runs with
    positive finite values."""
    cells = {}
    for metric, controller, condition in PAPER_CELLS:
        value = run_value(runs, (controller, condition), metric)
        if value is None or value <= 0.0:
            return None
        cells[(metric, controller, condition)] = value
    logs = np.array([math.log(cells[c] / paper.PAPER_TABLES[c[0]][c[1]][c[2]]) for c in cells])
    return PaperDistance(scenario, float(np.sqrt(np.mean(logs**2))),
                         float(np.exp(np.max(np.abs(logs)))), cells)


def paper_distances(runs_by_scenario: Mapping[int, ScenarioRuns]) -> list[PaperDistance]:
    """Every scenario with a distance, nearest first (ties by scenario index)."""
    found = [paper_distance(runs, index) for index, runs in runs_by_scenario.items()]
    return sorted((d for d in found if d is not None), key=lambda d: (d.distance, d.scenario))
