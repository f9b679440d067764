"""The paper's claims over a sweep's scenarios (method §7), from runs.parquet alone.

Every claim is decided per scenario by `claims.decide_claim` — the very rule behind the
single-run verdicts — on that scenario's rows arranged as an all_metrics() dict. The paper's
three claims (`ERROR_RANKING`, `HOSTSMC_INSENSITIVITY`, `CHATTERING_RANKING`) are decided whole,
and in parts narrowed with `Claim.on_metric`, `in_condition` and `between`: the ranking on one
metric in one condition, each pair of controllers of it, HOSTSMC's insensitivity on one error;
each again on t ≥ T₀ (`Claim.over_steady_state`).

Over the N scenarios a claim is k of n usable ones, with an exact (Clopper–Pearson) 95 %
interval. A scenario is not usable for a claim when a run the claim needs did not finish
(status "diverged" or "error": its metrics cover a truncated run), is not in the table, or
lacks a finite value; such scenarios are counted per reason (`Share.excluded`), never
dropped silently.

The table and its runs per scenario: `sweep.table`; the effect sizes: `sweep.ratios`; the
setups nearest the paper: `sweep.paper_distance`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from itertools import combinations

from stsmc.pipeline.analysis.claims import (
    METRIC_LABELS,
    RANKING_ORDER,
    Claim,
    decide_claim,
)
from stsmc.pipeline.report.common import (
    CONTROLLER_LABELS,
    STEADY_METRIC_OF,
)
from stsmc.pipeline.studies.sweep.table import ScenarioRuns

CONFIDENCE_LEVEL = 0.95  # of every interval below
# Why a scenario is not usable for a claim, in the order they are attributed (first match).
EXCLUSION_REASONS = ("error", "diverged", "missing_run", "no_finite_value")
PAIRS = tuple(combinations(RANKING_ORDER, 2))  # (hostsmc, esmc), (hostsmc, tsmc), (esmc, tsmc)


STEADY_METRICS = frozenset(STEADY_METRIC_OF.values())


def metric_label(metric: str) -> str:
    """E.g. "RMS error" or "RMS error (t ≥ T₀)"."""
    label = METRIC_LABELS[metric]
    return f"{label} (t ≥ T₀)" if metric in STEADY_METRICS else label


# --------------------------------------------------------------------------------- claims


@dataclass(frozen=True)
class SweepClaim:
    name: str  # e.g. "ranking/rms_error_m/certain": family/metric(s)/condition
    claim: Claim
    text: str  # the claim in words
    steady_state: bool  # on the t ≥ T₀ metrics


def _paper_claims() -> dict[str, tuple[Claim, str]]:
    from stsmc.pipeline.analysis.definitions import expanded, wording

    return {d.name: (d.engine_claim(), wording(d)) for d in expanded()
            if d.paper and d.relation != "front_dominance"}


PAPER_CLAIMS = _paper_claims()  # name → (claim, words): claims.yaml's, the single-run verdicts'


def _order_text(order: Sequence[str]) -> str:
    return " < ".join(CONTROLLER_LABELS[c] for c in order)


VERSUS_PREFIX = "versus/"  # the claims of HOSTSMC against an added controller (method §11)
PROPOSED = "hostsmc"


def added_controllers(controllers: Sequence[str]) -> list[str]:
    """The controllers beside the paper's three among `controllers` — the method §11 baselines and
    any plugin — in the registry's order."""
    from stsmc.pipeline.control.registry import controller_names

    present = set(controllers)
    known = [c for c in controller_names() if c in present]
    unknown = sorted(present - set(known))  # a table of a plugin not installed here
    return [c for c in known + unknown if c not in RANKING_ORDER]


def versus_claims(added: Sequence[str]) -> list[SweepClaim]:
    """The claims of claims.yaml about the added controllers (method §11: HOSTSMC < each on the
    errors and on chattering, both conditions), and each of those on one metric in one
    condition; whole run then t ≥ T₀."""
    from stsmc.pipeline.analysis.definitions import defined_claims, wording

    result = []
    for steady in (False, True):
        suffix = "/steady" if steady else ""
        for other in added:
            for definition in defined_claims():
                if not definition.template or definition.relation == "front_dominance":
                    continue
                made = definition.for_added(other)
                claim = made.engine_claim()
                claim = claim.over_steady_state() if steady else claim
                window = " (t ≥ T₀)" if steady else ""
                words = wording(made)
                result.append(SweepClaim(f"{made.name}{suffix}", claim, f"{words}{window}", steady))
                head = " < ".join(CONTROLLER_LABELS[c] for c in made.controllers)
                for metric in claim.metrics:
                    for condition in claim.conditions:
                        result.append(SweepClaim(
                            f"{made.name.rsplit('/', 1)[0]}/{metric}/{condition}",
                            claim.on_metric(metric).in_condition(condition),
                            f"{head}: {metric_label(metric)}, {condition}", steady))
    return result


def claim_catalogue(added: Sequence[str] = ()) -> list[SweepClaim]:
    """Every claim decided over the sweep, whole run then t ≥ T₀, in report order; then, for
    each controller `added` beside the paper's three, HOSTSMC against it (`versus_claims`)."""
    return paper_claim_catalogue() + versus_claims(added)


def paper_claim_catalogue() -> list[SweepClaim]:
    """The claims of claims.yaml that are not about an added controller, and their parts
    (a ranking on one metric in one condition and each pair of it; a change on one metric),
    whole run then t ≥ T₀."""
    from stsmc.pipeline.analysis.definitions import expanded

    definitions = [d for d in expanded() if d.relation != "front_dominance"]
    result = []
    for steady in (False, True):
        suffix = "/steady" if steady else ""

        def window(claim: Claim, steady: bool = steady) -> Claim:
            return claim.over_steady_state() if steady else claim

        for d in definitions:
            result.append(SweepClaim(d.name + suffix, window(d.engine_claim()), _words(d),
                                     steady))
        for d in (d for d in definitions if d.relation == "ranking"):
            base = window(d.engine_claim())
            prefix = "ranking" if base.order == RANKING_ORDER else d.name
            for metric in base.metrics:
                for condition in base.conditions:
                    ranking = base.on_metric(metric).in_condition(condition)
                    label = f"{metric_label(metric)}, {condition}"
                    result.append(SweepClaim(f"{prefix}/{metric}/{condition}", ranking,
                                             f"{_order_text(base.order)}: {label}", steady))
                    if len(base.order) < 3:
                        continue
                    for pair in combinations(base.order, 2):
                        name = f"pairwise/{pair[0]}<{pair[1]}/{metric}/{condition}"
                        if prefix != "ranking":
                            name = f"{d.name}/pairwise/{pair[0]}<{pair[1]}/{metric}/{condition}"
                        result.append(SweepClaim(name, ranking.between(*pair),
                                                 f"{_order_text(pair)}: {label}", steady))
        for d in (d for d in definitions if d.relation == "change_within"):
            base = window(d.engine_claim())
            prefix = ("insensitivity/hostsmc" if d.name == "paper/hostsmc_insensitivity"
                      else d.name)
            for metric in base.metrics:
                text = (f"{CONTROLLER_LABELS[base.order[0]]} nearly insensitive "
                        f"(±{base.within_pct:g} %): {metric_label(metric)}")
                result.append(SweepClaim(f"{prefix}/{metric}", base.on_metric(metric), text,
                                         steady))
    return result


def _words(definition) -> str:
    from stsmc.pipeline.analysis.definitions import wording

    return wording(definition)


@cache
def clopper_pearson(k: int, n: int, confidence: float = CONFIDENCE_LEVEL) -> tuple[float, float]:
    """Exact (Clopper–Pearson) interval of a binomial share k/n (n ≥ 1). Cached: a sweep's
    figures ask for the same few (k, n) thousands of times, and scipy's exact interval costs
    ≈ 0.3 ms."""
    from scipy.stats import binomtest

    interval = binomtest(k, n).proportion_ci(confidence_level=confidence, method="exact")
    return float(interval.low), float(interval.high)


@dataclass(frozen=True)
class Share:
    """A claim over the sweep: it holds in k of n usable scenarios."""

    k: int
    n: int
    share: float | None  # k/n; None when n = 0
    ci95: tuple[float, float] | None  # Clopper–Pearson; None when n = 0
    excluded: dict[str, int]  # scenarios not usable, per EXCLUSION_REASONS

    @property
    def scenarios(self) -> int:
        return self.n + sum(self.excluded.values())


def share_of(decisions: Mapping[int, bool | None], excluded: Mapping[str, int]) -> Share:
    """The share of True among the decided scenarios (`None`s are the excluded ones)."""
    decided = [d for d in decisions.values() if d is not None]
    k, n = sum(decided), len(decided)
    if n == 0:
        return Share(0, 0, None, None, dict(excluded))
    return Share(k, n, k / n, clopper_pearson(k, n), dict(excluded))


def _exclusion(claim: Claim, runs: ScenarioRuns) -> str:
    """Why `claim` was not decided on `runs`: the first of EXCLUSION_REASONS that applies."""
    statuses = [runs.status.get(key) for key in claim.runs()]
    for reason in ("error", "diverged"):
        if reason in statuses:
            return reason
    return "missing_run" if None in statuses else "no_finite_value"


@dataclass(frozen=True)
class ClaimResult:
    claim: SweepClaim
    decisions: dict[int, bool | None]  # scenario → holds (None: not usable)
    share: Share


def decide_over_sweep(
    runs_by_scenario: Mapping[int, ScenarioRuns], claims: Sequence[SweepClaim]
) -> list[ClaimResult]:
    """Each claim decided in each scenario, and its share over the sweep."""
    results = []
    for sweep_claim in claims:
        decisions: dict[int, bool | None] = {}
        excluded = dict.fromkeys(EXCLUSION_REASONS, 0)
        for index, runs in runs_by_scenario.items():
            decision = decide_claim(sweep_claim.claim, runs.metrics, unavailable=runs.unavailable)
            decisions[index] = decision
            if decision is None:
                excluded[_exclusion(sweep_claim.claim, runs)] += 1
        results.append(ClaimResult(sweep_claim, decisions, share_of(decisions, excluded)))
    return results
