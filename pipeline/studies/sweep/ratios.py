"""Effect sizes over a sweep's scenarios: paired ratios per scenario (e.g. HOSTSMC/ESMC RMS
error, same scenario and condition), summarised by their median with a percentile-bootstrap 95 %
interval (`scipy.stats.bootstrap`, seeded from the sweep's seed: deterministic).

Beside the claims (`sweep.claims`): a claim says whether an order holds, a ratio how large the
difference is.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from stsmc.pipeline.interfaces import CONDITION_NAMES
from stsmc.pipeline.report.common import (
    CONTROLLER_LABELS,
    ERROR_METRICS,
    STEADY_METRIC_OF,
    RunKey,
)
from stsmc.pipeline.studies.sweep.claims import CONFIDENCE_LEVEL, PAIRS, PROPOSED, metric_label
from stsmc.pipeline.studies.sweep.table import ScenarioRuns, run_value

BOOTSTRAP_RESAMPLES = 9999  # scipy's default; the percentile interval's ends move < 1 % beyond it


# --------------------------------------------------------------------------------- effect sizes


def median_interval(
    values: Sequence[float], seed: int, *, resamples: int = BOOTSTRAP_RESAMPLES,
    confidence: float = CONFIDENCE_LEVEL,
) -> tuple[float, tuple[float, float] | None]:
    """The median of `values` and its percentile-bootstrap interval, resampled by a Generator
    seeded with `seed` (same values and seed → same interval). Percentile, not BCa: the
    median's jackknife, which BCa needs, is degenerate on the ties of small samples. One value
    has no interval (None)."""
    from scipy.stats import bootstrap

    data = np.asarray(values, dtype=float)
    median = float(np.median(data))
    if data.size < 2:
        return median, None
    if np.all(data == data[0]):  # every resample is the same: scipy warns, the answer is exact
        return median, (median, median)
    result = bootstrap((data,), np.median, n_resamples=resamples, confidence_level=confidence,
                       method="percentile", rng=np.random.default_rng(seed), vectorized=True)
    return median, (float(result.confidence_interval.low), float(result.confidence_interval.high))


@dataclass(frozen=True)
class Ratio:
    """A paired ratio numerator/denominator, one value per usable scenario."""

    name: str  # e.g. "hostsmc/esmc/rms_error_m/certain"
    metric: str
    numerator: RunKey
    denominator: RunKey
    values: dict[int, float] = field(repr=False)  # scenario → ratio
    median: float | None
    ci95: tuple[float, float] | None

    @property
    def text(self) -> str:
        (a, ka), (b, kb) = self.numerator, self.denominator
        label = metric_label(self.metric)
        if a == b:
            return f"{CONTROLLER_LABELS[a]} {ka}/{kb}: {label}"
        return f"{CONTROLLER_LABELS[a]}/{CONTROLLER_LABELS[b]}: {label}, {ka}"


def ratio_catalogue(added: Sequence[str] = ()) -> list[tuple[str, str, RunKey, RunKey]]:
    """(name, metric, numerator run, denominator run) of every paired ratio reported: the
    paper's three's, then HOSTSMC over each `added` controller."""
    result = []
    for other in added:
        for metric in (m for base in ERROR_METRICS for m in (base, STEADY_METRIC_OF[base])):
            for condition in CONDITION_NAMES:
                result.append((f"{PROPOSED}/{other}/{metric}/{condition}", metric,
                               (PROPOSED, condition), (other, condition)))
    return paper_ratio_catalogue() + result


def paper_ratio_catalogue() -> list[tuple[str, str, RunKey, RunKey]]:
    result = []
    for metric in (m for base in ERROR_METRICS for m in (base, STEADY_METRIC_OF[base])):
        for a, b in PAIRS:
            for condition in CONDITION_NAMES:
                result.append((f"{a}/{b}/{metric}/{condition}", metric, (a, condition),
                               (b, condition)))
        result.append((f"hostsmc/uncertain/certain/{metric}", metric, ("hostsmc", "uncertain"),
                       ("hostsmc", "certain")))
    return result



def paired_ratios(runs_by_scenario: Mapping[int, ScenarioRuns], seed: int,
                  added: Sequence[str] = ()) -> list[Ratio]:
    """Every ratio of `ratio_catalogue(added)` over the scenarios where both runs finished with
    finite values and a non-zero denominator; median and bootstrap interval (seed: the
    sweep's)."""
    ratios = []
    for name, metric, numerator, denominator in ratio_catalogue(added):
        values = {}
        for index, runs in runs_by_scenario.items():
            top, bottom = run_value(runs, numerator, metric), run_value(runs, denominator, metric)
            if top is not None and bottom is not None and bottom != 0.0:
                values[index] = top / bottom
        median, interval = (None, None)
        if values:
            median, interval = median_interval(list(values.values()), seed)
        ratios.append(Ratio(name, metric, numerator, denominator, values, median, interval))
    return ratios
