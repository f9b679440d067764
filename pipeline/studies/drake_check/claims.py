"""A sweep's claims decided on the Drake check's sample on both engines (`claim_flips`): how
many claims keep their k/n, each scenario whose verdict flips and how narrowly it was decided
(`claim_margin`), and beside them the flips between the twin and twin′ — the same runs on the
chaos floor (`twin_prime_frame_rows`) — with Fisher's exact test of the two counts."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from stsmc.pipeline.studies.drake_check.trajectories import TWIN_PRIME_COLUMN, twin_prime_ensemble


def claim_margin(claim: Any, metrics: Mapping[str, Any], unavailable: Mapping[Any, str]) -> float | None:
    """How narrowly `claim` was decided on one scenario's metrics: a ranking's smallest
    |ln(next/previous)| between neighbours over its checks, an insensitivity's smallest
    | |change| − threshold | [% points]; None if a value is missing."""
    from stsmc.pipeline.analysis.claims import NEARLY_INSENSITIVE_THRESHOLD_PCT, claim_checks

    margins = []
    for check in claim_checks(claim, metrics, unavailable=unavailable):
        values = check.values
        if check.holds is None or any(v is None for v in values):
            continue
        if check.condition is None:  # insensitivity: (certain, uncertain, change %)
            margins.append(abs(abs(values[2]) - NEARLY_INSENSITIVE_THRESHOLD_PCT))
        else:
            finite = [float(v) for v in values]
            margins += [abs(math.log(b / a)) if a > 0 and b > 0 and math.isfinite(a * b)
                        else math.inf for a, b in zip(finite, finite[1:])]
    return min(margins) if margins else None


def claim_flips(compiled_frame: Any, drake_frame: Any, metadata: Mapping[str, Any],
                added: Sequence[str], prime_frame: Any = None) -> dict[str, Any]:
    """Every sweep claim decided on the sample's scenarios on both engines: how many claims have
    the same k/n, and each scenario whose verdict differs, with both margins (`claim_margin`).
    With `prime_frame` (the same runs on the first twin′, `twin_prime_frame`): the verdicts that
    flip between twin and twin′ beside those that flip between the engines, and Fisher's exact
    test (one-sided: the engines flip more) of the two counts over the decisions."""
    from pathlib import Path

    from scipy.stats import fisher_exact

    from stsmc.pipeline.studies.sweep.claims import claim_catalogue, decide_over_sweep
    from stsmc.pipeline.studies.sweep.table import scenario_runs, sweep_table

    compiled = scenario_runs(sweep_table(compiled_frame, metadata, Path("compiled sample")))
    drake = scenario_runs(sweep_table(drake_frame, metadata, Path("drake sample")))
    catalogue = claim_catalogue(added)
    ours_all = decide_over_sweep(compiled, catalogue)
    on_both = zip(ours_all, decide_over_sweep(drake, catalogue), strict=True)
    same, flips, shares, decisions = 0, [], {}, 0
    for ours, theirs in on_both:
        claim, name = ours.claim.claim, ours.claim.name
        shares[name] = {"compiled": f"{ours.share.k}/{ours.share.n}",
                        "drake": f"{theirs.share.k}/{theirs.share.n}"}
        same += (ours.share.k, ours.share.n) == (theirs.share.k, theirs.share.n)
        decisions += len(ours.decisions)
        for index in sorted(ours.decisions):
            a, b = ours.decisions[index], theirs.decisions.get(index)
            if a != b:
                flips.append({
                    "claim": name, "scenario": int(index), "compiled": a, "drake": b,
                    "margin_compiled": claim_margin(claim, compiled[index].metrics,
                                                    compiled[index].unavailable),
                    "margin_drake": claim_margin(claim, drake[index].metrics,
                                                 drake[index].unavailable)})
    found = {"claims": len(catalogue), "same_share": same, "decisions": decisions,
             "flipped_decisions": len(flips), "flipped_scenarios": flips,
             "differing_shares": {name: share for name, share in shares.items()
                                  if share["compiled"] != share["drake"]}}
    if prime_frame is not None:
        prime = scenario_runs(sweep_table(prime_frame, metadata, Path("twin′ sample")))
        prime_flips = sum(ours.decisions[i] != theirs.decisions.get(i)
                          for ours, theirs in zip(ours_all, decide_over_sweep(prime, catalogue),
                                                  strict=True)
                          for i in ours.decisions)
        table = [[len(flips), decisions - len(flips)], [prime_flips, decisions - prime_flips]]
        found.update(flipped_decisions_twin_prime=int(prime_flips),
                     fisher_p=float(fisher_exact(table, alternative="greater").pvalue)
                     if decisions else 1.0)
    return found


def twin_prime_frame_rows(drake_rows: Sequence[Mapping[str, Any]], which: int = 0) -> list[dict[str, Any]]:
    """The check's Drake rows with their metrics replaced by twin′ number `which`'s (a row
    without an ensemble as it is): the same runs as a table on the chaos floor."""
    rows = []
    for row in drake_rows:
        ensemble = twin_prime_ensemble(row)
        base = {k: v for k, v in row.items() if k != TWIN_PRIME_COLUMN}
        if ensemble:
            base.update(ensemble[which]["metrics"], status=ensemble[which]["status"])
        rows.append(base)
    return rows
