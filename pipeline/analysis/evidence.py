"""The evidence on one claim and the verdict drawn from it: each study's cell (`Share`: k of n
with its exact interval; `Posterior`: a probability given the paper's tables; `Tuned`: the
claim over the tune's budgets; `Fixed`: a column the paper's tables decide), a row of them
(`Evidence`), and `decide`, which applies `VERDICT_RULE`.

The types and the rule alone, on values already read: reading the studies' files into rows is
`analysis.verdicts`, the table, README block and forest plot `analysis.verdict_table`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from stsmc.pipeline.analysis.definitions import ClaimDef

HALF = 0.5
VERDICT_RULE = (
    "**reproduced** where every study's 95 % interval that decides the claim lies above ½ (the "
    "tuned claim: it holds over the whole range of budgets); **refuted** where every one lies "
    "below ½; otherwise **depends on …**, naming the evidence that decides it: *the tuning* "
    "(the sweep's paper gain rules and the tuned gains disagree), *the budget* (the tuned "
    "claim is a trade-off: it holds only on one side of a budget), or *a setup or design "
    "factor* (the sweep's strongest factor above its noise floor, with its best and worst bin, "
    "where the sweep and the near-paper or posterior evidence disagree); **open** only where "
    "every interval contains ½, with the sample size that would decide it. A column fixed by "
    "the tables and the single run (one chosen point) do not enter it.")
STUDIES = ("sweep", "tuned", "near", "posterior")
STUDY_TITLES = {"sweep": "over the sweep", "tuned": "tuned, equal budget",
                "near": "near the paper", "posterior": "given the paper's tables (posterior)"}
# what each column's cells test, under each cell
TESTS = {"single": "the default setup, the rule gains (one point)",
         "sweep": "as worded; the paper's gain rules, sampled margins",
         "tuned": "as worded at each controller's matched trial (both conditions), over the "
                  "budgets p10–p90; sampled setups",
         "dominance": "the tuned fronts (uncertain); sampled setups",
         "near": "as worded; the calibration's setups within its distance",
         "posterior": "as worded; the posterior's particles within ε"}


def _status(ci95: tuple[float, float] | None) -> str | None:
    if ci95 is None:
        return None
    low, high = ci95
    return "above" if low > HALF else "below" if high < HALF else "unclear"


@dataclass(frozen=True)
class Share:
    """One study's evidence on one claim: k of n scenarios (setups), the exact interval; or
    why there is none (`reason`)."""

    k: int | None = None
    n: int | None = None
    ci95: tuple[float, float] | None = None
    reason: str = ""
    link: str = ""
    key: str = ""  # the claim's name in its claims.json
    tests: str = ""  # what the cell tests
    decided_by: str = ""  # the sweep's: what decides the claim (its strongest factor)

    @property
    def share(self) -> float | None:
        return None if not self.n else self.k / self.n

    @property
    def status(self) -> str | None:
        return _status(self.ci95)

    def short(self) -> str:
        return f"{self.k}/{self.n} = {100 * self.share:.0f} %" if self.n else "—"

    def text(self) -> str:
        if self.n is None:
            return f"— ({self.reason})" if self.reason else "—"
        low, high = self.ci95
        return (f"[{self.k}/{self.n} [{100 * low:.0f}, {100 * high:.0f}] %]({self.link})"
                + tests_caption(self.tests))



def tests_caption(text: str) -> str:
    return f"<br><sub>{text}</sub>" if text else ""


@dataclass(frozen=True)
class Posterior:
    """The inference's evidence on one claim: its posterior probability given the paper's
    tables (the weighted share of the particles where it holds, among those where it is
    decided), the Wilson 95 % interval at the effective sample size n_eff; or why there is none
    (`reason`). Read by `decide` and `forest_plot` as a Share is (`share`, `ci95`)."""

    probability: float | None = None
    ci95: tuple[float, float] | None = None
    n_eff: float | None = None
    reason: str = ""
    link: str = ""
    key: str = ""  # the claim's name in inference.json's claims
    tests: str = ""

    @property
    def share(self) -> float | None:
        return self.probability

    @property
    def status(self) -> str | None:
        return _status(self.ci95)

    def short(self) -> str:
        return f"P = {100 * self.probability:.0f} %" if self.probability is not None else "—"

    def text(self) -> str:
        if self.probability is None:
            return f"— ({self.reason})" if self.reason else "—"
        low, high = self.ci95
        return (f"[P = {100 * self.probability:.0f} % [{100 * low:.0f}, {100 * high:.0f}] %, "
                f"n_eff {self.n_eff:.0f}]({self.link})" + tests_caption(self.tests))


@dataclass(frozen=True)
class Fixed:
    """A column the paper's tables decide for this claim (method §13): its share or P measures
    how near the setups are to the tables, not the claim; shown, not used."""

    outcome: bool | None  # the claim on the paper's own cells
    measured: Share | Posterior  # what the study measured, for the record
    ci95: None = None  # never enters a verdict nor the forest plot

    @property
    def share(self) -> None:
        return None

    @property
    def status(self) -> None:
        return None

    def short(self) -> str:
        return "fixed by the tables"

    def text(self) -> str:
        own = {True: "holds", False: "fails", None: "not decided"}[self.outcome]
        measured = self.measured.short()
        return (f"fixed by the tables (the paper's own cells: {own}; measured {measured}, "
                f"which measures the distance, not the claim)")


@dataclass(frozen=True)
class Tuned:
    """The tune's evidence on one claim: a matched claim's verdict over its budgets (`curve`:
    k/n at each percentile), or a front-dominance claim's k/n."""

    entry: Mapping[str, Any] | None = None
    reason: str = ""
    link: str = ""
    key: str = ""

    @property
    def curve(self) -> list[Mapping[str, Any]] | None:
        return None if self.entry is None else self.entry.get("curve")

    @property
    def ci95(self) -> tuple[float, float] | None:
        """The interval at the budget whose share is furthest from ½ (the forest plot's)."""
        point = self._extreme()
        return None if point is None or not point.get("ci95") else tuple(point["ci95"])

    @property
    def share(self) -> float | None:
        point = self._extreme()
        return None if point is None else point.get("share")

    def _extreme(self) -> Mapping[str, Any] | None:
        if self.entry is None:
            return None
        if self.curve is None:
            return self.entry if self.entry.get("n") else None
        decided = [p for p in self.curve if p.get("n")]
        return max(decided, key=lambda p: abs(p["share"] - HALF)) if decided else None

    @property
    def kind(self) -> str | None:
        """holds, fails, trade-off, mixed or open (a matched claim); above, below or unclear
        (front dominance, by its interval)."""
        if self.entry is None:
            return None
        if self.curve is None:
            return _status(tuple(self.entry["ci95"])) if self.entry.get("n") else None
        return self.entry.get("verdict", {}).get("kind")

    @property
    def status(self) -> str | None:
        return {"holds": "above", "fails": "below", "above": "above", "below": "below",
                "unclear": "unclear", "open": "unclear"}.get(self.kind or "", None) \
            if self.kind not in ("trade-off", "mixed") else "mixed"

    def short(self) -> str:
        if self.entry is None:
            return "—"
        if self.curve is None:
            return f"{self.entry['k']}/{self.entry['n']} = {100 * self.entry['share']:.0f} %"
        return self.entry["verdict"]["text"]

    def text(self) -> str:
        if self.entry is None:
            return f"— ({self.reason})" if self.reason else "—"
        if self.curve is None:
            low, high = self.entry["ci95"]
            return (f"[{self.entry['k']}/{self.entry['n']} [{100 * low:.0f}, {100 * high:.0f}] "
                    f"%]({self.link})" + tests_caption(TESTS["dominance"]))
        ends = [self.curve[0], self.curve[len(self.curve) // 2], self.curve[-1]]
        points = ", ".join(f"p{p['percentile']} {p['k']}/{p['n']}"
                           + (f" ({p['unreached']} unreached)" if p.get("unreached") else "")
                           for p in ends)
        return (f"[{self.entry['verdict']['text']}]({self.link}); {points}"
                + tests_caption(TESTS["tuned"]))


@dataclass(frozen=True)
class Evidence:
    claim: str  # in words
    single: str | None  # the single run's outcome ("reproduced", …) or None (not a single-run claim)
    single_link: str
    shares: Mapping[str, Any]  # by STUDIES: Share, Tuned, Posterior or Fixed
    definition: ClaimDef | None = None
    notes: dict[str, Any] = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        return decide(self.single, [self.shares[s] for s in STUDIES])


def _needed(share: float) -> int | None:
    if abs(share - HALF) < 1e-12:
        return None
    return math.ceil(1.96 ** 2 * share * (1 - share) / (share - HALF) ** 2)


def _factor(decided_by: str) -> str:
    """The sweep's "what decides it" as a verdict's clause, when its factor stands out above
    the noise floor, its best and worst bins are resolved and lie on either side of ½ (the
    factor turns the claim); else ""."""
    import re

    if not decided_by.startswith("depends most on") or "not resolved" in decided_by:
        return ""
    found = re.search(r"holds in ([0-9.]+) % .* vs ([0-9.]+) %", decided_by)
    if found is None or not (min(map(float, found.groups())) < 100 * HALF
                             < max(map(float, found.groups()))):
        return ""
    head = decided_by.removeprefix("depends most on ")
    name, rest = head.split(",", 1)
    kind = "a design factor" if "a design factor" in rest else "a setup factor"
    holds = rest.split("): ", 1)[1].split("; next:")[0] if "): " in rest else ""
    return f"{name} ({kind}, above the noise floor: {holds})"


NAMES = {"sweep": "over the sweep", "tuned": "tuned", "near": "near the paper",
         "posterior": "given the tables"}


def _listing(by: Mapping[str, Any], studies: Sequence[str]) -> str:
    return ", ".join(f"{NAMES[s]} {by[s].short()}" for s in studies)


def decide(single: str | None, shares: Sequence[Any]) -> str:
    """VERDICT_RULE on one row (the single run is a chosen point: reported, not decisive)."""
    by = dict(zip(STUDIES, shares))
    sweep, tuned = by["sweep"], by["tuned"]
    statuses = {s: getattr(by[s], "status", None) for s in STUDIES}
    decided = {s: st for s, st in statuses.items() if st is not None}
    if not decided:
        return "open (no study decides it)"
    values = set(decided.values())
    if values == {"above"}:
        return "reproduced"
    if values == {"below"}:
        return "refuted"
    tuned_kind = tuned.kind if isinstance(tuned, Tuned) else None
    sweep_status = statuses["sweep"]
    others = [s for s in ("near", "posterior") if decided.get(s) in ("above", "below")]
    rest = f"; {_listing(by, others)}" if others else ""
    if sweep_status in ("above", "below") and tuned_kind is not None and (
            (sweep_status == "below" and tuned_kind in ("holds", "above", "trade-off", "mixed"))
            or (sweep_status == "above" and tuned_kind in ("fails", "below", "trade-off", "mixed"))):
        side = "fails" if sweep_status == "below" else "holds"
        rules = (tuned.entry or {}).get("rule_designed") or {}
        at_rules = (f", the tune's rule-designed points {rules['k']}/{rules['n']}"
                    if rules.get("n") else "")
        return (f"depends on the tuning: {side} with the paper's gain rules ({sweep.short()} of "
                f"the sweep{at_rules}); tuned, {tuned.short()}{rest}")
    if tuned_kind in ("trade-off", "mixed"):
        return f"depends on the budget: tuned, {tuned.short()}{rest}"
    factor = _factor(getattr(sweep, "decided_by", "") or "")
    sides = [s for s, st in decided.items() if st in ("above", "below")]
    unclear = [s for s, st in decided.items() if st == "unclear"]
    if factor and (len(values) > 1 or values == {"unclear"}):
        said = "; ".join(x for x in (
            ", ".join(f"{'above' if decided[s] == 'above' else 'below'} ½ {NAMES[s]} "
                      f"({by[s].short()})" for s in sides),
            f"{' and '.join(NAMES[s] for s in unclear)}: interval contains ½" if unclear else "")
            if x)
        return f"depends on {factor}; {said}"
    if "above" in values and "below" in values:
        return f"depends on the setup: {_listing(by, sides)}"
    if values <= {"unclear"}:
        shares_ = [by[s].share for s in unclear if by[s].share is not None]
        far = max(shares_, key=lambda v: abs(v - HALF)) if shares_ else HALF
        needed = _needed(far)
        return ("open: every interval contains ½" + (
            f"; ≈ {needed} setups would decide a share of {100 * far:.0f} %" if needed else ""))
    side = "above" if "above" in values else "below"
    verdict = "reproduced" if side == "above" else "refuted"
    return (f"{verdict} where decided ({_listing(by, sides)}); "
            f"{' and '.join(NAMES[s] for s in unclear)}: interval contains ½")
