"""Exact early rejection of a setup (method §13's cost): stop its runs once the distance to the
paper's tables is certain to exceed ε_t.

The distance is √(Σ of the 12 cells' ln(ours/paper)² / 12) (`sweep.paper_distance`), so the
sum over the cells of the runs finished so far is a lower bound of the whole sum, and a setup
whose partial sum exceeds 12 ε_t² cannot be accepted: its remaining runs are skipped. Within a
run (on the compiled twin), after k of its N samples, RMS e_p ≥ √(Σ_{i<k} e_i² / N) and the
average e_p ≥ Σ_{i<k} e_i / N; a cell's ln² is bounded below by ln(bound/paper)² once the bound
exceeds the paper's value (0 before), so a run stops as soon as the finished runs' sum and its
own two cells' bounds exceed 12 ε_t². A diverged or failed run makes the distance +∞: the rest
is skipped too. The accepted set (and so pyabc's weights and ε schedule, which read the
accepted particles alone) is exactly the one of full evaluations; a rejected setup's recorded
distance is its lower bound (`BOUND_STATUSES` in its rows say so).

Round-off: the bound is summed in another order than the full distance, so a setup is stopped
only when the partial sum exceeds 12 ε_t² by a relative MARGIN (far above the 1e-16 of a sum's
reordering): what it stops is then > ε_t in any order of summation.

The order of a setup's runs (RUN_ORDER): HOSTSMC's first, then ESMC's, then TSMC's, each
certain then uncertain. The runs cost about the same (the same duration and Ts), so the order
that stops soonest puts first the cells that carry most of the squared log ratio: in the
committed inference's final population HOSTSMC's cells carry 40 % of it, ESMC's 33 %, TSMC's
27 % (results/inference/runs.parquet).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from stsmc.pipeline.studies.values import column_records

MARGIN = 1e-9  # relative: stop only when the partial sum exceeds 12 ε² (1 + MARGIN)
RUN_ORDER = (("hostsmc", "certain"), ("hostsmc", "uncertain"), ("esmc", "certain"),
             ("esmc", "uncertain"), ("tsmc", "certain"), ("tsmc", "uncertain"))
STOPPED, SKIPPED = "stopped", "skipped"  # a run stopped within, a run never started
BOUND_STATUSES = (STOPPED, SKIPPED)
BOUND_COLUMNS = {"rms_error_m": "bound_rms_error_m", "average_error_m": "bound_average_error_m"}
SIMULATED_COLUMN = "simulated_s"  # a stopped run's simulated time
LENGTH_COLUMN = "length_s"  # a stopped or skipped run's full length (simulation.duration)
CELLS = 12  # the paper's cells the distance averages over


def threshold(epsilon: float) -> float:
    """The partial sum of ln² beyond which a setup cannot be within ε: 12 ε² (1 + MARGIN);
    +∞ for generation 0's ε (the largest float: every finite distance accepted)."""
    if not math.isfinite(epsilon) or epsilon > 1e150:
        return math.inf
    return CELLS * epsilon * epsilon * (1.0 + MARGIN)


def ordered(runs: Sequence[tuple[str, str]]) -> list[tuple[str, str]]:
    """`runs` (controller, condition) in RUN_ORDER, any others after them in their order."""
    rank = {run: i for i, run in enumerate(RUN_ORDER)}
    return sorted(runs, key=lambda run: rank.get(run, len(rank)))


def _paper(metric: str, controller: str, condition: str) -> float | None:
    from stsmc.pipeline.analysis import paper

    return paper.PAPER_TABLES.get(metric, {}).get(controller, {}).get(condition)


def cell_square(metric: str, controller: str, condition: str, value: float) -> float:
    """A finished run's cell: ln(value/paper)²; +∞ for a value that gives no distance."""
    reference = _paper(metric, controller, condition)
    if reference is None:
        return 0.0
    if not (math.isfinite(value) and value > 0.0):
        return math.inf
    return math.log(value / reference) ** 2


def bound_square(metric: str, controller: str, condition: str, bound: float) -> float:
    """A lower bound of a cell's ln² from a lower bound of its value: ln(bound/paper)² once the
    bound exceeds the paper's value, else 0."""
    reference = _paper(metric, controller, condition)
    if reference is None or not bound > reference:
        return 0.0
    return math.log(bound / reference) ** 2


@dataclass
class EarlyRejection:
    """One setup's partial sum of ln² over its finished runs, against `limit` (`threshold`)."""

    limit: float
    partial: float = 0.0
    cells: dict[tuple[str, str, str], float] = field(default_factory=dict)
    stopped: bool = False  # a run was stopped within: its bounds exceeded the limit

    @property
    def rejected(self) -> bool:
        return self.stopped or self.partial == math.inf or self.partial > self.limit

    def add_run(self, controller: str, condition: str, status: str,
                metrics: Mapping[str, float]) -> None:
        """A finished run: its two cells (+∞ unless it finished with positive metrics)."""
        for metric in BOUND_COLUMNS:
            value = float(metrics.get(metric, math.nan)) if status == "ok" else math.nan
            square = cell_square(metric, controller, condition, value)
            self.cells[(metric, controller, condition)] = square
            self.partial += square

    def run_bound(self, controller: str, condition: str) -> RunBound | None:
        """The next run's bound within it (None when nothing can stop it: generation 0)."""
        if self.limit == math.inf:
            return None
        return RunBound(self.limit - self.partial, controller, condition)


@dataclass
class RunBound:
    """Within one run: whether its cells' lower bounds exceed what is left of the limit."""

    left: float  # the limit less the finished runs' partial sum
    controller: str
    condition: str
    bounds: dict[str, float] = field(default_factory=dict)

    def exceeded(self, sum_square: float, sum_error: float, samples: int) -> bool:
        """After samples of the run's N = `samples` so far summing e² to `sum_square` and e to
        `sum_error` (this run's e_p [m]): whether the run's two cells already exceed the rest."""
        self.bounds = {"rms_error_m": math.sqrt(sum_square / samples),
                       "average_error_m": sum_error / samples}
        total = sum(bound_square(m, self.controller, self.condition, b)
                    for m, b in self.bounds.items())
        return total > self.left


def distance_bound(frame: Any) -> tuple[float, bool]:
    """(distance, whether it is a lower bound) of a setup's rows: the exact distance's terms of
    its finished runs and the bounds of a stopped one (`BOUND_COLUMNS`), the skipped runs 0;
    (+∞, False) if a run did not finish. Only for rows with a run in BOUND_STATUSES."""
    total, bound = 0.0, False
    read = ["controller", "condition", "status", *BOUND_COLUMNS, *BOUND_COLUMNS.values()]
    for row in column_records(frame, read):
        controller, condition, status = row["controller"], row["condition"], row["status"]
        if status == SKIPPED:
            bound = True
            continue
        for metric, column in BOUND_COLUMNS.items():
            if status == STOPPED:
                total += bound_square(metric, controller, condition, float(row[column]))
                bound = True
            elif status == "ok":
                total += cell_square(metric, controller, condition, float(row.get(metric, math.nan)))
            else:
                return math.inf, False
    return (math.inf, False) if total == math.inf else (math.sqrt(total / CELLS), bound)


def costs(frame: Any) -> dict[str, float]:
    """A setup's runs: finished, stopped within, skipped, and the simulated seconds run and
    saved (a stopped or skipped run's length: `length_s`; a finished one's: the `duration`
    factor, else its logged span)."""
    runs = {"runs": 0, "runs_stopped": 0, "runs_skipped": 0, "simulated_s": 0.0,
            "saved_s": 0.0}
    read = ["status", LENGTH_COLUMN, SIMULATED_COLUMN, "duration", "duration_s"]
    for row in column_records(frame, read):
        status = row["status"]
        if status == SKIPPED:
            runs["runs_skipped"] += 1
            runs["saved_s"] += float(row[LENGTH_COLUMN])
        elif status == STOPPED:
            runs["runs_stopped"] += 1
            ran = float(row[SIMULATED_COLUMN])
            runs["simulated_s"] += ran
            runs["saved_s"] += max(float(row[LENGTH_COLUMN]) - ran, 0.0)
        else:
            runs["runs"] += 1
            length = float(row.get("duration", math.nan))
            if status != "ok" or not math.isfinite(length):
                length = float(row.get("duration_s", math.nan))
            runs["simulated_s"] += length if math.isfinite(length) else 0.0
    return runs
