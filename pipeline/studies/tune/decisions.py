"""Each tuned claim decided in one setup: each controller's search (its tuned trials on the
uncertain condition, +∞ where a trial did not finish, their certain re-runs and the
rule-designed points: `Search`), a matched claim's budgets from its pool (`POOL_RULE`, at
`PERCENTILES`), each controller's matched trial at a budget and the claim decided on them
(`decide_matched`; UNREACHED where some controller has no trial within it), the claim on the
rule-designed points (`decide_rules`) and front dominance (`decide_dominance`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from stsmc.pipeline.analysis.definitions import ClaimDef
from stsmc.pipeline.studies.tune.fronts import front_dominates, front_mask, objectives
from stsmc.pipeline.studies.tune.run import OBJECTIVES, RULE_TRIAL
from stsmc.pipeline.studies.values import column_records

PERCENTILES = (10, 20, 30, 40, 50, 60, 70, 80, 90)  # the budgets of every matched claim
POOL_RULE = ("a matched claim's budgets in a setup are the 10th, 20th, …, 90th percentiles "
             "(linear interpolation) of its pool: the finite values of its budget objective over "
             "the uncertain-condition tuned trials (rule-designed points excluded) of the claim's "
             "own controllers")


def search_points(frame, controller: str) -> tuple[np.ndarray, Any]:
    """A controller's tuned trials on the uncertain condition (its rule-designed point left
    out), in trial order: their objectives (+∞ where a trial did not finish) and their rows."""
    rows = frame[(frame.controller == controller) & (frame.condition == "uncertain")
                 & (frame.trial != RULE_TRIAL)].sort_values("trial")
    finished = (rows.status == "ok").to_numpy()
    values = rows[list(OBJECTIVES)].to_numpy(dtype=float, copy=True) if len(rows) else np.zeros((0, 2))
    values[~finished] = math.inf  # a diverged or failed trial: +∞
    return objectives(values), rows


def _metrics(record: Mapping[str, Any]) -> dict[str, float]:
    return {k: float(v) for k, v in record.items()
            if isinstance(v, int | float | np.floating) and not isinstance(v, bool)}


@dataclass
class Search:
    """One controller's trials on one setup."""

    points: np.ndarray  # (n, 2) objectives by trial order, +∞ where not finished
    trials: np.ndarray  # the trial numbers
    uncertain: list[dict[str, Any]]  # the rows, in the same order
    certain: dict[int, dict[str, Any]]  # trial → its certain re-run's row
    rule: dict[str, dict[str, Any]]  # condition → the rule-designed point's row


RECORD_COLUMNS = ("trial", "condition", "status")  # what a decision reads of a row, but metrics


def setup_searches(rows, controllers: Sequence[str],
                   metrics: Sequence[str] | None = None) -> dict[str, Search]:
    """Each controller's search (`Search`) over one setup's rows; its rows with every column,
    or only RECORD_COLUMNS and `metrics` (those its claims are decided on: a trials table is
    wide, and rows made of all of its columns were most of an analysis' time)."""
    def records(frame) -> list[dict[str, Any]]:
        if metrics is None:
            return frame.to_dict("records")
        return column_records(frame, [*RECORD_COLUMNS, *metrics])

    result = {}
    for c in controllers:
        points, uncertain = search_points(rows, c)
        mine = rows[rows.controller == c]
        certain = {int(r["trial"]): r for r in records(mine[mine.condition == "certain"])}
        rule = {r["condition"]: r for r in records(mine[mine.trial == RULE_TRIAL])}
        result[c] = Search(points, uncertain.trial.to_numpy(dtype=int), records(uncertain),
                           certain, rule)
    return result


def _run_entry(record: Mapping[str, Any] | None, condition: str, controller: str,
               metrics: dict, unavailable: dict) -> None:
    if record is None:
        return  # missing: the engine leaves the claim not evaluated
    if record.get("status") != "ok":
        unavailable[(controller, condition)] = f"status {record.get('status')!r}"
    metrics.setdefault(controller, {})[condition] = _metrics(record)


def pool_budgets(searches: Mapping[str, Search], claim: ClaimDef, cap: int | None = None
                 ) -> list[float] | None:
    """The claim's budgets in one setup (`POOL_RULE`), with each search's first `cap` trials;
    None when the pool has no finite value."""
    column = OBJECTIVES.index(claim.matched_budget)
    pool = np.concatenate([searches[c].points[:cap, column] for c in claim.controllers])
    pool = pool[np.isfinite(pool)]
    if not pool.size:
        return None
    return [float(np.percentile(pool, p)) for p in PERCENTILES]


def matched_trial(search: Search, claim: ClaimDef, budget: float,
                  cap: int | None = None) -> int | None:
    """The index (in trial order) of the controller's matched trial at `budget`, or None when
    no trial of its first `cap` is within it."""
    column = OBJECTIVES.index(claim.matched_budget)
    points = search.points[:cap]
    inside = np.flatnonzero(points[:, column] <= budget)
    if not inside.size:
        return None
    other = 1 - column
    order = np.lexsort((inside, points[inside, column], points[inside, other]))
    return int(inside[order[0]])


UNREACHED = "unreached"


def decide_matched(searches: Mapping[str, Search], claim: ClaimDef, budget: float,
                   cap: int | None = None) -> bool | str | None:
    """The claim at one budget in one setup: True/False, None (a run it needs is missing) or
    UNREACHED (some controller has no trial within the budget)."""
    from stsmc.pipeline.analysis.claims import decide_claim

    metrics: dict = {}
    unavailable: dict = {}
    for c in claim.controllers:
        index = matched_trial(searches[c], claim, budget, cap)
        if index is None:
            return UNREACHED
        row = searches[c].uncertain[index]
        _run_entry(row, "uncertain", c, metrics, unavailable)
        _run_entry(searches[c].certain.get(int(row["trial"])), "certain", c, metrics, unavailable)
    return decide_claim(claim.engine_claim(), metrics, unavailable=unavailable)


def decide_rules(searches: Mapping[str, Search], claim: ClaimDef) -> bool | None:
    """The claim on the rule-designed points (the parameter file's own margins)."""
    from stsmc.pipeline.analysis.claims import decide_claim

    metrics: dict = {}
    unavailable: dict = {}
    for c in claim.controllers:
        for condition in ("uncertain", "certain"):
            _run_entry(searches[c].rule.get(condition), condition, c, metrics, unavailable)
    return decide_claim(claim.engine_claim(), metrics, unavailable=unavailable)


def decide_dominance(searches: Mapping[str, Search], chain: Sequence[str],
                     cap: int | None = None) -> bool:
    """Each controller's front (of its first `cap` trials) dominates the next's."""
    fronts = {}
    for c in chain:
        points = searches[c].points[:cap]
        fronts[c] = points[front_mask(points)] if len(points) else points
    return all(front_dominates(fronts[a], fronts[b]) for a, b in zip(chain, chain[1:]))
