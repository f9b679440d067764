"""A checked Drake run beside the twin's: when and whether the two trajectories separate
(|Δq| > TRAJECTORY_ATOL) and where sgn S first differs (`twin_agreement`), the chaos floor's
ensemble — TWIN_PRIME_RUNS twin′ runs, the twin under a one-ulp perturbation after every RK3 step
(`twin_prime_runs`, kept in a check row's TWIN_PRIME_COLUMN) — and a study's checked runs
summed up (`trajectory_summary`)."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

TWIN_AGREEMENT_COLUMNS = ("twin_position_difference_rad", "twin_first_sign_difference_s",
                          "twin_separation_s")
# round-off alone keeps the twin's q within this of Drake's until the trajectories separate
# (tests/test_twin.py); a run whose q leaves it has separated from Drake's trajectory
TRAJECTORY_ATOL = 1e-9  # rad
TWIN_PRIME_COLUMN = "twin_prime"  # a check row's twin′ ensemble (JSON: `twin_prime_runs`)
# The chaos floor (docs/design/drake-check.md): each checked run is also run TWIN_PRIME_RUNS
# times on the twin with a round-off-level perturbation of the state after every RK3 step
# (Monte Carlo arithmetic, `twin.simulate_run_twin(perturbation=…)`), seeds 1 … TWIN_PRIME_RUNS.
TWIN_PRIME_RUNS = 6  # -, the ensemble's size per checked run
TWIN_PRIME_EPSILON = 2.0 ** -52  # -, relative: a change of at most about one ulp a step


def twin_agreement(drake_outcome: Any, run: Mapping[str, Any],
                   metrics_of: Callable[[Any], Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """The Drake run `drake_outcome` (of `simulate_run(**run)`) beside the twin's of the same
    run: the largest |q_twin − q_drake| [rad] before the first sample where sgn S of some joint
    differs, that sample's time [s] (+∞: none in the run), and the first sample's time where
    |Δq| > TRAJECTORY_ATOL on some joint (+∞: they stay together); and, when `metrics_of`
    (a log → the row's metrics, as the study scores its runs) is given, the chaos floor's
    ensemble in TWIN_PRIME_COLUMN (`twin_prime_runs`). NaN for a run the twin refuses."""
    from stsmc.pipeline.sim.twin import TwinUnsupported, simulate_run_twin

    try:
        twin = simulate_run_twin(**run)
    except TwinUnsupported:
        return dict.fromkeys(TWIN_AGREEMENT_COLUMNS, math.nan)
    gap, first = trajectory_agreement(drake_outcome.log, twin.log)
    row: dict[str, Any] = dict(zip(TWIN_AGREEMENT_COLUMNS,
                                   (gap, first, separation_time(drake_outcome.log, twin.log)),
                                   strict=True))
    if metrics_of is not None:
        row[TWIN_PRIME_COLUMN] = json.dumps(twin_prime_runs(run, twin, metrics_of))
    return row


def twin_prime_runs(run: Mapping[str, Any], twin: Any, metrics_of: Callable[[Any], Mapping[str, Any]],
                    count: int = TWIN_PRIME_RUNS) -> list[dict[str, Any]]:
    """`count` twin′ runs of `run` (seeds 1 … count, TWIN_PRIME_EPSILON): each one's status,
    its separation from the twin's trajectory `twin` (`separation_time`, +∞: none), its first
    sign difference of S from it and its metrics (`metrics_of(log)`, {} for a run without)."""
    from stsmc.pipeline.sim.twin import simulate_run_twin

    ensemble = []
    for seed in range(1, count + 1):
        prime = simulate_run_twin(**run, perturbation=TWIN_PRIME_EPSILON, perturbation_seed=seed)
        metrics = dict(metrics_of(prime.log)) if len(prime.log.t) >= 2 else {}
        ensemble.append({"status": prime.status,
                         "separation_s": separation_time(twin.log, prime.log),
                         "first_sign_difference_s": trajectory_agreement(twin.log, prime.log)[1],
                         "metrics": {k: _number(v) for k, v in metrics.items()}})
    return ensemble


def _number(value: Any) -> Any:
    value = value.item() if isinstance(value, np.generic) else value
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else value


def separation_time(reference: Any, candidate: Any) -> float:
    """The first sample's time [s] where |q_candidate − q_reference| > TRAJECTORY_ATOL on some
    joint, over their common samples (+∞: never; a run that stopped earlier on one side
    separates where it stopped)."""
    samples = min(len(reference.t), len(candidate.t))
    apart = np.any(np.abs(reference.q[:samples] - candidate.q[:samples]) > TRAJECTORY_ATOL, axis=1)
    if apart.any():
        return float(reference.t[int(np.argmax(apart))])
    if len(reference.t) != len(candidate.t) and samples:
        return float(reference.t[samples - 1])
    return math.inf


def separated_rows(rows: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> set[str]:
    """The `compare_rows` labels of the Drake rows whose run left the twin's trajectory."""
    from stsmc.pipeline.studies.values import plain_value

    found = set()
    for row in rows:
        value = row.get(TWIN_AGREEMENT_COLUMNS[2])
        if value is not None and not math.isnan(float(value)) and math.isfinite(float(value)):
            found.add("/".join(str(plain_value(row.get(k))) for k in keys))
    return found


def trajectory_agreement(reference: Any, candidate: Any) -> tuple[float, float]:
    """(max |Δq| [rad] before the first sample where sgn S differs, that sample's time [s], +∞
    if none) of two RunLogs over their common samples."""
    samples = min(len(reference.t), len(candidate.t))
    differs = np.any(np.sign(reference.sliding[:samples]) != np.sign(candidate.sliding[:samples]),
                     axis=1)
    first = int(np.argmax(differs)) if differs.any() else samples
    gap = float(np.abs(reference.q[:first] - candidate.q[:first]).max()) if first else 0.0
    return gap, (float(reference.t[first]) if first < samples else math.inf)


def float_or_nan(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def twin_prime_ensemble(row: Mapping[str, Any]) -> list[dict[str, Any]] | None:
    text = row.get(TWIN_PRIME_COLUMN)
    return json.loads(text) if isinstance(text, str) and text else None


def trajectory_summary(rows: Sequence[Mapping[str, Any]],
                       names: Sequence[str] | None = None) -> dict[str, Any]:
    """Over a study's checked runs (`names`: each run in words, default its scenario,
    controller and condition): how many, how many follow the twin's trajectory and how many
    left it (how early), the largest |Δq| before the first sign difference of S and in which
    run, how many runs have one and the earliest; NaN columns (runs the twin refuses) apart."""
    if names is None:
        names = [" ".join(str(r[k]) for k in ("scenario", "controller", "condition") if k in r)
                 for r in rows]
    measured = [(n, r) for n, r in zip(names, rows, strict=True)
                if not math.isnan(float_or_nan(r.get(TWIN_AGREEMENT_COLUMNS[0], math.nan)))]
    firsts = [float_or_nan(r.get(TWIN_AGREEMENT_COLUMNS[1], math.inf)) for _, r in measured]
    flipped = [t for t in firsts if math.isfinite(t)]
    largest = max(measured, key=lambda e: float(e[1][TWIN_AGREEMENT_COLUMNS[0]]), default=None)
    separations = [float_or_nan(r.get(TWIN_AGREEMENT_COLUMNS[2], math.inf)) for _, r in measured]
    apart = [t for t in separations if math.isfinite(t)]
    return {"runs": len(measured), "not_on_the_twin": len(rows) - len(measured),
            "following": len(measured) - len(apart),
            "separated": len(apart),
            "separated_without_a_sign_difference": sum(
                math.isfinite(t) and not math.isfinite(f) for t, f in zip(separations, firsts)),
            "earliest_separation_s": min(apart, default=None),
            "median_separation_s": float(np.median(apart)) if apart else None,
            "largest_position_difference_before_first_sign_difference_rad":
                None if largest is None else float(largest[1][TWIN_AGREEMENT_COLUMNS[0]]),
            "largest_in": None if largest is None else largest[0],
            "runs_with_a_sign_difference": len(flipped),
            "earliest_first_sign_difference_s": min(flipped, default=None),
            "median_first_sign_difference_s": float(np.median(flipped)) if flipped else None}
