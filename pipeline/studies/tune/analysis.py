"""What the tuned controllers say (method §9, §14): the claims of claims.yaml over trials.parquet,
the fronts' and the budget curves' figures, report.md's "Tuned with the same budget".

Per setup, on the uncertain condition, each controller's T tuned trials give a Pareto front (RMS
e_p vs τ total variation, both minimised; `fronts.py`). Each claim of claims.yaml is tested as
it is worded, with the single run's engine (`report.claims.decide_claim`):

- a claim with a `matched_budget` (one tune objective): at a budget b, each of its controllers'
  matched trial is its trial with the lowest other objective among those whose budget objective
  is ≤ b (ties: the lower budget objective, then the earlier trial), a front point; the claim is
  decided on the matched trials' runs, uncertain and their re-runs certain (`tune.py` re-runs
  every front point certain), so (a) tests RMS and average error in both conditions. A setup
  where a controller has no trial within b is counted apart (`unreached`), never as +∞. The
  budgets: `POOL_RULE`, at `PERCENTILES`;
- a front_dominance claim: each controller's front dominates the next's (every point of the next
  weakly dominated by one of it, one strictly); its parts, each ordered pair of the paper's three,
  are `tuned/dominates/<a>><b>`.

Over the setups: k/n with exact (Clopper–Pearson) 95 % intervals over the sampled setups only
(`sampled_setups`: the sweep's Sobol scenarios 0 … m − 1); the chosen ones (the parameter file's
own, those picked near the paper) are points of their own. Each matched claim's verdict over its
range of budgets (`curve_verdict`), and its k/n with the first 16, 32, 48, 64 trials of every
search (`TRIAL_COUNTS`). One rule for runs that did not finish, the single run's and the sweep's:
a run that diverged is worse than any finished one (+∞); a run that is missing (a matched trial
of a shorter search that was not on the full search's front has no certain re-run) leaves the
setup not usable for that claim, counted.

The modules: `decisions` (a claim in one setup: the searches, the budgets, the matched trials),
this one (over the setups: `analyse`, the curves and their verdicts), `figures` (the fronts'
and the budget curves' PNGs), `markdown` (report.md's section and its claims' lines) and
`install` (claims.json and figures/ written, `write_tuned`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stsmc.pipeline.analysis.definitions import ClaimDef, expanded, wording
from stsmc.pipeline.studies.sweep.claims import Share, share_of
from stsmc.pipeline.studies.tune.decisions import (
    PERCENTILES,
    UNREACHED,
    Search,
    decide_dominance,
    decide_matched,
    decide_rules,
    matched_trial,
    pool_budgets,
    setup_searches,
)
from stsmc.pipeline.studies.tune.run import OBJECTIVES

ORDER = ("hostsmc", "esmc", "tsmc")  # the paper's ranking, best first
PAPER = ("tsmc", "esmc", "hostsmc")
TRIAL_COUNTS = (16, 32, 48, 64)  # the first T trials of every search: convergence in trials
HALF = 0.5
MOVES = 0.1  # "still moves": a share at some budget changes by more than this, 48 → 64 trials
MOVES_MINIMUM = 10  # … among the budgets decided on at least this many setups with both
METRIC_UNITS = {"rms_error_m": ("mm", 1e3), "torque_total_variation_nm_per_s": ("N·m/s", 1.0)}
OBJECTIVE_WORDS = {"rms_error_m": "RMS e_p", "torque_total_variation_nm_per_s": "τ total variation"}


class _Lookup(dict):
    def __init__(self, values, fallback):
        super().__init__(values)
        self.fallback = fallback

    def __missing__(self, name):
        return self.fallback(name)


def _label(name: str) -> str:
    from stsmc.pipeline.control.registry import label

    return label(name)


LABELS = _Lookup({"tsmc": "TSMC", "esmc": "ESMC", "hostsmc": "HOSTSMC"}, _label)
COLORS = _Lookup({"tsmc": "tab:red", "esmc": "tab:blue", "hostsmc": "tab:green",
                  "computed_torque": "tab:purple", "boundary_layer": "tab:orange"},
                 lambda name: "tab:gray")


def sampled_setups(setups: Sequence[str]) -> list[str]:
    """The setups that are a random sample of the scenario space: the sweep's Sobol scenarios
    0, 1, …, m − 1 (the longest such run of indices among `setups`). The others — the file's
    own setup, scenarios picked for being near the paper — are chosen, not sampled."""
    present = set(setups)
    m = 0
    while str(m) in present:
        m += 1
    return [str(i) for i in range(m)]


@dataclass
class BudgetPoint:
    """A matched claim at one percentile of its pool, over the sampled setups."""

    percentile: int
    share: Share  # k/n among the setups where every controller reaches the budget
    unreached: int  # sampled setups where some controller has no trial within it
    unreached_by: dict[str, int]  # controller → sampled setups where it reaches none
    budget_median: float | None  # the budget's median over the sampled setups [metric's unit]
    budget_range: tuple[float, float] | None


@dataclass
class TunedClaim:
    claim: ClaimDef
    text: str
    curve: list[BudgetPoint] | None  # matched claims
    share: Share | None  # front dominance (over the sampled setups)
    per_setup: dict[str, list[Any]]  # setup → outcome per percentile (or [outcome])
    rules: Share | None  # the claim on the rule-designed points, sampled setups
    verdict: dict[str, Any] = field(default_factory=dict)
    convergence: dict[int, list[tuple[int, int]]] = field(default_factory=dict)
    moves: bool = False


@dataclass
class TunedAnalysis:
    setups: list[str]
    sampled: list[str]
    controllers: list[str]
    claims: dict[str, TunedClaim]  # "tuned/<claim name>"
    parts: dict[str, Share]  # tuned/dominates/a>b over the sampled setups
    metadata: dict[str, Any]


def tuned_claims(controllers: Sequence[str]) -> list[ClaimDef]:
    """The claims of claims.yaml the tune tests: those with a matched budget, and front
    dominance, whose controllers it tuned."""
    from stsmc.pipeline.studies.sweep.claims import added_controllers

    present = set(controllers)
    return [d for d in expanded(added_controllers(controllers))
            if (d.matched_budget is not None or d.relation == "front_dominance")
            and set(d.controllers) <= present]


def _curve(outcomes: Mapping[str, list[Any]], budgets: Mapping[str, list[float] | None],
           sampled: Sequence[str], claim: ClaimDef,
           searches_of: Mapping[str, Mapping[str, Search]], cap: int | None) -> list[BudgetPoint]:
    curve = []
    for j, p in enumerate(PERCENTILES):
        decisions = {}
        unreached, by = 0, dict.fromkeys(claim.controllers, 0)
        missing = 0
        for s in sampled:
            outcome = outcomes[s][j]
            if outcome == UNREACHED:
                unreached += 1
                for c in claim.controllers:
                    if matched_trial(searches_of[s][c], claim, budgets[s][j], cap) is None:
                        by[c] += 1
                continue
            missing += outcome is None
            decisions[s] = outcome
        values = [budgets[s][j] for s in sampled if budgets[s] is not None]
        curve.append(BudgetPoint(
            p, share_of(decisions, {"missing_run": missing}), unreached, by,
            float(np.median(values)) if values else None,
            (float(min(values)), float(max(values))) if values else None))
    return curve


def _status(share: Share) -> str:
    if not share.n:
        return "none"
    low, high = share.ci95
    return "above" if low > HALF else "below" if high < HALF else "unclear"


def _needed(share: float) -> int | None:
    """≈ the setups a share this far from ½ needs for its 95 % interval to exclude ½ (normal
    approximation, 1.96² p(1 − p)/(p − ½)²); None at ½ itself."""
    if abs(share - HALF) < 1e-12:
        return None
    return math.ceil(1.96 ** 2 * share * (1 - share) / (share - HALF) ** 2)


def _budget_text(claim: ClaimDef, value: float | None) -> str:
    if value is None:
        return "—"
    unit, scale = METRIC_UNITS[claim.matched_budget]
    number = value * scale
    text = f"{number:,.0f}".replace(",", " ") if number >= 100 else f"{number:.3g}"
    return f"{text} {unit}"


def _crossing(claim: ClaimDef, curve: Sequence[BudgetPoint], per_setup_budget) -> dict[str, Any]:
    """Where the share crosses ½: the percentile, linear between the two budgets around it,
    and the median over the sampled setups of their budget at that percentile."""
    shares = [(b.percentile, b.share.share) for b in curve if b.share.n]
    for (p0, s0), (p1, s1) in zip(shares, shares[1:]):
        if (s0 - HALF) * (s1 - HALF) < 0 or (s1 == HALF and s0 != HALF):
            p = p0 + (HALF - s0) * (p1 - p0) / (s1 - s0)
            return {"percentile": float(p), "budget": per_setup_budget(p)}
    return {}


def curve_verdict(claim: ClaimDef, curve: Sequence[BudgetPoint], per_setup_budget) -> dict[str, Any]:
    """The tuned verdict over the budgets: "holds" over the whole range (the share above ½ at
    every budget, and no interval below it), "fails" over it (the mirror), a "trade-off"
    (one crossing of ½: holds for budgets below, or above, X), "mixed" (more than one crossing),
    or "open" (every interval contains ½, with the setups that would decide it)."""
    statuses = [_status(b.share) for b in curve]
    decided = [s for s in statuses if s in ("above", "below")]
    shares = [b.share.share for b in curve if b.share.n]
    where = {st: [b.percentile for b, s in zip(curve, statuses) if s == st]
             for st in ("above", "below", "unclear")}
    words = OBJECTIVE_WORDS[claim.matched_budget]
    result: dict[str, Any] = {"statuses": statuses}
    if not decided:
        # the budget decided on the most setups (then the share furthest from ½): its share's
        # sample size, not a small-n share's
        best = max((b for b in curve if b.share.n),
                   key=lambda b: (b.share.n, abs(b.share.share - HALF)), default=None)
        far = HALF if best is None else best.share.share
        needed = _needed(far)
        at = "" if best is None else f" at p{best.percentile}"
        result |= {"kind": "open", "needed": needed,
                   "text": "open: every budget's interval contains ½" + (
                       f"; ≈ {needed} sampled setups would decide the share {100 * far:.0f} %"
                       f"{at}" if needed else "")}
        return result
    if all(v > HALF for v in shares) and not where["below"]:
        result |= {"kind": "holds", "text": f"holds over the whole range of {words} budgets "
                   "(p10–p90)"}
        return result
    if all(v < HALF for v in shares) and not where["above"]:
        result |= {"kind": "fails", "text": f"fails over the whole range of {words} budgets "
                   "(p10–p90)"}
        return result
    signs = [v > HALF for v in shares]
    changes = sum(a != b for a, b in zip(signs, signs[1:]))
    cross = _crossing(claim, curve, per_setup_budget)
    if changes == 1 and cross:
        side = "below" if signs[0] else "above"
        x = cross["percentile"]
        result |= {"kind": "trade-off", "side": side, "crossing": cross,
                   "text": f"a trade-off: holds for {words} budgets {side} "
                           f"{_budget_text(claim, cross['budget'])} (p{x:.0f} of the pool)"}
        return result
    result |= {"kind": "mixed", "text": f"depends on the {words} budget, not monotonically: "
               f"holds at p{', p'.join(map(str, where['above'])) or ' none'}, fails at "
               f"p{', p'.join(map(str, where['below'])) or ' none'}"}
    return result


def analyse(frame, metadata: Mapping[str, Any]) -> TunedAnalysis:
    """Every tuned claim of claims.yaml over the setups of a trials table."""
    from stsmc.pipeline.studies.sweep.claims import added_controllers

    setups = list(metadata["setups"])
    sampled = sampled_setups(setups)
    present = set(frame.controller)
    controllers = [c for c in PAPER if c in present] + added_controllers(present)
    metrics = sorted({m for claim in tuned_claims(controllers) for m in claim.metrics})
    searches_of = {s: setup_searches(frame[frame.setup == s], controllers, metrics)
                   for s in setups}
    trials = int(metadata.get("trials") or max(len(x.points) for x in searches_of[setups[0]].values()))
    caps = [t for t in TRIAL_COUNTS if t < trials] + [trials]
    claims: dict[str, TunedClaim] = {}
    for claim in tuned_claims(controllers):
        key = f"tuned/{claim.name}"
        if claim.relation == "front_dominance":
            per = {s: decide_dominance(searches_of[s], claim.controllers) for s in setups}
            share = share_of({s: per[s] for s in sampled}, {})
            convergence = {}
            for cap in caps:
                part = share_of({s: decide_dominance(searches_of[s], claim.controllers, cap)
                                 for s in sampled}, {})
                convergence[cap] = [(part.k, part.n)]
            entry = TunedClaim(claim, wording(claim), None, share, {s: [per[s]] for s in setups},
                               None, convergence=convergence)
            counts = list(convergence.values())
            entry.moves = len(counts) > 1 and share.n >= MOVES_MINIMUM and abs(
                counts[-1][0][0] - counts[-2][0][0]) > MOVES * share.n
            entry.verdict = {"kind": _status(share)}
            claims[key] = entry
            continue
        curves: dict[int, list[BudgetPoint]] = {}
        per_setup: dict[str, list[Any]] = {}
        for cap in caps:
            budgets = {s: pool_budgets(searches_of[s], claim, cap) for s in setups}
            outcomes = {s: ([None] * len(PERCENTILES) if budgets[s] is None else
                            [decide_matched(searches_of[s], claim, b, cap) for b in budgets[s]])
                        for s in setups}
            curves[cap] = _curve(outcomes, budgets, sampled, claim, searches_of, cap)
            if cap == trials:
                per_setup, full_budgets = outcomes, budgets

        def at(p: float, claim: ClaimDef = claim) -> float | None:
            column = OBJECTIVES.index(claim.matched_budget)
            values = []
            for s in sampled:
                pool = np.concatenate([searches_of[s][c].points[:, column]
                                       for c in claim.controllers])
                pool = pool[np.isfinite(pool)]
                if pool.size:
                    values.append(float(np.percentile(pool, p)))
            return float(np.median(values)) if values else None

        curve = curves[trials]
        rules = share_of({s: decide_rules(searches_of[s], claim) for s in sampled}, {})
        entry = TunedClaim(claim, wording(claim), curve, None, per_setup, rules,
                           curve_verdict(claim, curve, at),
                           {cap: [(b.share.k, b.share.n) for b in curves[cap]] for cap in caps})
        entry.convergence_missing = {  # type: ignore[attr-defined]
            cap: [b.share.excluded.get("missing_run", 0) for b in curves[cap]] for cap in caps}
        entry.budgets = full_budgets  # type: ignore[attr-defined]
        if len(caps) > 1:  # front dominance: below
            entry.moves = any(
                x.share.n >= MOVES_MINIMUM and y.share.n >= MOVES_MINIMUM
                and abs(x.share.share - y.share.share) > MOVES
                for x, y in zip(curves[caps[-2]], curve))
        claims[key] = entry
    parts = {}
    paper = [c for c in controllers if c in PAPER]
    for a in paper:
        for b in paper:
            if a != b:
                parts[f"tuned/dominates/{a}>{b}"] = share_of(
                    {s: decide_dominance(searches_of[s], (a, b)) for s in sampled}, {})
    meta = dict(metadata)
    return TunedAnalysis(setups, sampled, controllers, claims, parts, meta)
