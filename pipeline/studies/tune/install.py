"""`write_tuned`: a tune study's claims.json (`claims_document`: every tuned claim, its curve,
verdict, convergence and chosen setups, the front-dominance parts, the methods, the
provenance) and figures/, staged and swapped in beside trials.parquet, which is left alone."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from stsmc.pipeline.studies.sweep.claims import Share
from stsmc.pipeline.studies.tune.analysis import (
    LABELS,
    MOVES,
    MOVES_MINIMUM,
    TRIAL_COUNTS,
    TunedAnalysis,
    analyse,
)
from stsmc.pipeline.studies.tune.decisions import PERCENTILES, POOL_RULE
from stsmc.pipeline.studies.tune.figures import write_budget_figures, write_front_figures
from stsmc.pipeline.studies.tune.run import OBJECTIVES


def _number(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


def _outcome(value: Any) -> str:
    return {True: "holds", False: "fails", None: "not usable"}.get(value, value) \
        if not isinstance(value, str) else value


def _share_entry(share: Share) -> dict[str, Any]:
    return {"k": share.k, "n": share.n, "share": share.share,
            "ci95": list(share.ci95) if share.ci95 else None, "not_usable": share.excluded}


def claims_document(analysis: TunedAnalysis) -> dict[str, Any]:
    claims = {}
    for key, entry in analysis.claims.items():
        document: dict[str, Any] = {"text": entry.text, "relation": entry.claim.relation,
                                    "controllers": list(entry.claim.controllers),
                                    "paper": entry.claim.paper}
        chosen = [s for s in analysis.setups if s not in analysis.sampled]
        if entry.curve is None:
            document |= _share_entry(entry.share)
            document["chosen"] = {s: _outcome(entry.per_setup[s][0]) for s in chosen}
            document["convergence"] = {str(cap): {"k": v[0][0], "n": v[0][1]}
                                       for cap, v in entry.convergence.items()}
        else:
            document["matched_budget"] = entry.claim.matched_budget
            document["selected_by"] = entry.claim.selected_by
            document["curve"] = [
                {"percentile": b.percentile, **_share_entry(b.share), "unreached": b.unreached,
                 "unreached_by": b.unreached_by, "budget_median": _number(b.budget_median),
                 "budget_range": None if b.budget_range is None else list(b.budget_range)}
                for b in entry.curve]
            document["verdict"] = entry.verdict
            document["rule_designed"] = _share_entry(entry.rules)
            document["chosen"] = {s: {"outcomes": [_outcome(v) for v in entry.per_setup[s]],
                                      "budgets": entry.budgets[s]}
                                  for s in chosen}
            document["convergence"] = {
                str(cap): [{"percentile": p, "k": k, "n": n, "no_certain_rerun": m}
                           for p, (k, n), m in zip(PERCENTILES, values,
                                                   entry.convergence_missing[cap])]
                for cap, values in entry.convergence.items()}
            document["still_moves"] = entry.moves
        claims[key] = document
    return {
        "claims": claims,
        "parts": {name: {"text": f"{LABELS[name.split('/')[2].split('>')[0]]}'s front dominates "
                                 f"{LABELS[name.split('>')[1]]}'s", **_share_entry(s)}
                  for name, s in analysis.parts.items()},
        "setups": {"sampled": analysis.sampled,
                   "chosen": [s for s in analysis.setups if s not in analysis.sampled],
                   "per_setup": {s: {key: [_outcome(v) for v in entry.per_setup[s]]
                                     for key, entry in analysis.claims.items()}
                                 for s in analysis.setups}},
        "methods": {"sampler": "Optuna TPE, multi-objective, multivariate, constant liar; "
                               "batch-synchronous ask-and-tell, seeded per setup, controller, batch",
                    "objectives": list(OBJECTIVES), "condition": "uncertain (the matched trials "
                    "also certain: their re-runs)",
                    "budgets": POOL_RULE, "percentiles": list(PERCENTILES),
                    "sample": "k/n over the sampled setups (the sweep's Sobol scenarios 0 … m − 1) "
                              "only; the chosen setups are points",
                    "unreached": "a setup where some controller has no trial within the budget is "
                                 "counted apart, not decided",
                    "interval": "Clopper–Pearson exact 95 %",
                    "convergence": f"the same with the first {', '.join(map(str, TRIAL_COUNTS))} "
                                   "trials of every search; still_moves: a share at some budget "
                                   f"decided on ≥ {MOVES_MINIMUM} setups with both moves by more "
                                   f"than {MOVES:g} between the last two",
                    "unusable_runs": "a diverged run is worse than any finished one (+∞)"},
        "provenance": analysis.metadata,
    }


TUNED_OWNED_ENTRIES = ("claims.json", "figures")


def write_tuned(trials_path: Path, out_dir: Path, *, figures: bool = True) -> dict[str, Any]:
    """claims.json and figures/ of a tune study into `out_dir` (staged, then swapped in; the
    trials table is left alone); returns claims.json's content. `figures` False: claims.json
    alone (what `stsmc verify` compares)."""
    from stsmc.pipeline.analysis.metrics import write_metrics_json
    from stsmc.pipeline.report.install import install_entries, owned, staging
    from stsmc.pipeline.studies.tune.run import read_trials

    frame, metadata = read_trials(trials_path)
    analysis = analyse(frame, metadata)
    document = claims_document(analysis)
    out_dir = Path(out_dir)
    with staging(out_dir) as folder:
        write_metrics_json(document, folder / "claims.json")
        if figures:
            write_front_figures(frame, analysis, folder / "figures")
            write_budget_figures(analysis, folder / "figures")
        install_entries(folder, out_dir, owned(TUNED_OWNED_ENTRIES, figures))
    return document
