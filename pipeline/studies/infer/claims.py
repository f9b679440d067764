"""The paper's claims over an inference's posterior: each one decided on every particle
(`claim_decisions`), its posterior probability (`claims_probabilities`), and those the tables do
not fix as the distance threshold tightens (`claims_as_epsilon_tightens`).

Each claim's posterior probability is the weighted share of the particles where it holds,
among those where it is decided (`claims.decide_over_sweep`: the sweep's rule, the single-run
verdicts' own): P = Σ_{holds} w / Σ_{decided} w. Its Monte Carlo error treats the weighted
sample as n_eff independent draws (n_eff over the decided particles): standard error
√(P(1 − P)/n_eff) and a Wilson 95 % interval at n = n_eff; the weight of the particles where
it is not decided (a run diverged) is reported beside it. The claims are the paper's three,
their parts, and HOSTSMC against each controller of infer.versus (`claims.claim_catalogue`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stsmc.pipeline.studies.infer.run import RUNS_FILE
from stsmc.pipeline.studies.infer.weighted import effective_size, weighted_quantiles, wilson


def claim_probability(decisions: Mapping[int, bool | None], weights: Mapping[int, float]) -> dict[str, Any]:
    """A claim's weighted share over the decided particles, with its Monte Carlo error."""
    decided = [(weights[k], bool(d)) for k, d in decisions.items() if d is not None]
    total = sum(weights.values())
    undecided = 1.0 - sum(w for w, _ in decided) / total if total else 1.0
    if not decided:
        return {"probability": None, "standard_error": None, "ci95": None, "n_eff": 0.0,
                "particles": 0, "undecided_weight": undecided}
    w = np.array([x for x, _ in decided])
    holds = np.array([d for _, d in decided])
    p = float(np.sum(w[holds]) / np.sum(w))
    n_eff = effective_size(w)
    return {"probability": p, "standard_error": math.sqrt(p * (1 - p) / n_eff),
            "ci95": list(wilson(p, n_eff)), "n_eff": n_eff, "particles": int(len(decided)),
            "undecided_weight": undecided}


def fixed_by_tables(claim: Any) -> bool:
    """Whether a claim (`report.claims.Claim`) is a function of the 12 cells the distance reads
    — its metrics the tables' (whole-run RMS and average e_p) and its runs the paper's three in
    the two conditions — so that its P tends to the paper's own verdict as ε → 0 whatever the
    model (method §13): its P at a finite ε measures ε, not the claim."""
    from stsmc.pipeline.studies.sweep.paper_distance import PAPER_CELLS

    metrics = {metric for metric, _, _ in PAPER_CELLS}
    runs = {(controller, condition) for _, controller, condition in PAPER_CELLS}
    return set(claim.metrics) <= metrics and set(claim.runs()) <= runs


def claim_decisions(runs, keys: Sequence[int], versus: Sequence[str]) -> list[Any]:
    """Every claim of `claims.claim_catalogue(versus)` decided on each particle `keys`."""
    from stsmc.pipeline.studies.sweep.claims import claim_catalogue, decide_over_sweep
    from stsmc.pipeline.studies.sweep.table import SweepTable, scenario_runs

    table = SweepTable(frame=runs[runs["scenario"].isin(list(keys))].reset_index(drop=True),
                       metadata={}, path=Path(RUNS_FILE))
    return decide_over_sweep(scenario_runs(table), claim_catalogue(list(versus)))


def claims_probabilities(results: Sequence[Any], weights: Mapping[int, float]) -> dict[str, Any]:
    """Each decided claim (`claim_decisions`) weighted over the particles."""
    return {r.claim.name: {"text": r.claim.text, "steady_state": r.claim.steady_state,
                           "fixed_by_tables": fixed_by_tables(r.claim.claim),
                           **claim_probability(r.decisions, weights)} for r in results}


THRESHOLD_QUANTILES = (0.75, 0.5, 0.25)  # the tighter thresholds: these weighted quantiles of
# the final population's distances (with its ε: four thresholds)


def claims_as_epsilon_tightens(results: Sequence[Any], posterior,
                               epsilon: float | None = None) -> dict[str, Any]:
    """The claims the tables do not fix (`fixed_by_tables`) at distance thresholds over the
    final population — its ε and the THRESHOLD_QUANTILES of its distances —, each P over the
    particles within the threshold (their weights renormalised) with its Wilson interval at
    their n_eff. Settled: every threshold's P inside the Wilson interval at ε (tightening moves
    it less than its Monte Carlo error)."""
    weights = dict(zip(posterior["key"].astype(int), posterior["weight"].astype(float), strict=True))
    distance = dict(zip(posterior["key"].astype(int), posterior["distance"].astype(float),
                        strict=True))
    w, d = posterior["weight"].to_numpy(), posterior["distance"].to_numpy()
    first = float(np.max(d)) if epsilon is None else float(epsilon)
    thresholds = [first] + [float(x) for x in weighted_quantiles(d, w, THRESHOLD_QUANTILES)]
    rows = {}
    for r in results:
        if fixed_by_tables(r.claim.claim):
            continue
        steps = []
        for limit in thresholds:
            kept = {k: v for k, v in weights.items() if distance[k] <= limit}
            entry = claim_probability({k: r.decisions.get(k) for k in kept}, kept)
            steps.append({"threshold": limit, "particles_within": len(kept), **entry})
        first = steps[0]
        settled = None
        if first["probability"] is not None and all(x["probability"] is not None for x in steps):
            low, high = first["ci95"]
            settled = all(low <= x["probability"] <= high for x in steps)
        rows[r.claim.name] = {"text": r.claim.text, "steady_state": r.claim.steady_state,
                              "thresholds": steps, "settled": settled}
    return {"thresholds": thresholds,
            "rule": "P over the final population's particles within each distance threshold "
                    "(its ε, then its weighted "
                    + ", ".join(f"{int(100 * q)} %" for q in THRESHOLD_QUANTILES)
                    + " quantiles); settled: every P inside the Wilson 95 % interval at the "
                      "first", "claims": rows}
