"""Every claim across all the evidence, on report.md's first screen: one table and one forest
plot (`results/figures/verdicts.png`); README.md's results block is the same table
(`readme_block`).

Rows: the claims of claims.yaml (`report.definitions`) in its order, each template once per
controller beside the paper's three. Columns, each cell saying what it tests: the single run at
the default (a point), the sweep's share over the scenario space (the paper's gain rules with
sampled margins), the tuned claim over its whole range of budgets (`studies.tuned`, sampled
setups only), the share near the paper (the calibration's near set) and the posterior
probability given the paper's tables (`infer.claims.claim_probability`, Wilson 95 % at
n_eff). A claim whose outcome is a function of the 12 cells the distance to the paper reads
(`definitions.fixed_by_tables`) is "fixed by the tables" in those two columns, with the paper's
own outcome, and they do not enter its verdict. The verdict: `VERDICT_RULE`.

The study columns are read from the committed files alone (the claims.json of `results/sweep/`,
`results/tune/`, `results/calibration/`, and `results/inference/inference.json`); a study that
is not there, or a claim it does not make, is an empty cell with the reason, never an error.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stsmc.pipeline.analysis.claims import Verdict
from stsmc.pipeline.analysis.definitions import (
    ClaimDef,
    defined_claims,
    fixed_by_tables,
    paper_outcome,
    wording,
)
from stsmc.pipeline.report.common import escape_cell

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
# the report's sections each column's cells link to (GitHub's anchors of their headings)
ANCHORS = {"single": "#verdicts-on-the-papers-claims", "sweep": "#over-the-scenario-space",
           "tuned": "#tuned-with-the-same-budget", "near": "#nearest-the-paper",
           "posterior": "#what-the-papers-tables-imply",
           "baselines": "#against-the-textbook-baselines"}
# each study's folder beside report.md (install.py's *_LINK) and the file its column reads
FOLDERS = {"sweep": "sweep", "tuned": "tune", "near": "calibration", "posterior": "inference"}
FILES = {"sweep": "claims.json", "tuned": "claims.json", "near": "claims.json",
         "posterior": "inference.json"}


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
                + _tests(self.tests))


def _tests(text: str) -> str:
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
                f"n_eff {self.n_eff:.0f}]({self.link})" + _tests(self.tests))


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
                    f"%]({self.link})" + _tests(TESTS["dominance"]))
        ends = [self.curve[0], self.curve[len(self.curve) // 2], self.curve[-1]]
        points = ", ".join(f"p{p['percentile']} {p['k']}/{p['n']}"
                           + (f" ({p['unreached']} unreached)" if p.get("unreached") else "")
                           for p in ends)
        return (f"[{self.entry['verdict']['text']}]({self.link}); {points}"
                + _tests(TESTS["tuned"]))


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


def read_claims(path: Path, study: str) -> tuple[Mapping[str, Any] | None, str]:
    """(the claims of one committed claims.json, or inference.json's, or None with why)."""
    if not path.is_file():
        return None, f"no {path.parent.name}/{path.name}"
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        return None, f"{path.parent.name}/{path.name} unreadable ({type(exc).__name__})"
    if study == "near" and isinstance(document, Mapping):
        document = document.get("near_paper", {})
    claims = document.get("claims") if isinstance(document, Mapping) else None
    if not isinstance(claims, Mapping):
        return None, f"{path.parent.name}/{path.name} has no claims"
    return claims, ""


def _entry(claims: Mapping[str, Any] | None, reason: str, key: str | None,
           absent: str) -> tuple[Any, str]:
    """(a claim's entry in a study's claims, "") or (None, why there is none): the study is
    missing (`reason`), the row has no such claim (`absent`), or the study does not make it."""
    if claims is None:
        return None, reason
    if key is None:
        return None, absent
    entry = claims.get(key)
    return (entry, "") if entry is not None else (None, absent or "not in its claims")


def _share(claims: Mapping[str, Any] | None, reason: str, key: str | None, study: str,
           absent: str = "", tests: str = "") -> Share:
    entry, why = _entry(claims, reason, key, absent)
    if entry is None:
        return Share(reason=why)
    if not isinstance(entry, Mapping) or entry.get("n") in (None, 0):
        return Share(reason=absent or "not in its claims")
    ci = entry.get("ci95") or [math.nan, math.nan]
    return Share(int(entry["k"]), int(entry["n"]), (float(ci[0]), float(ci[1])),
                 link=ANCHORS[study], key=key, tests=tests,
                 decided_by=str(entry.get("decided_by") or ""))


def _posterior(claims: Mapping[str, Any] | None, reason: str, key: str | None,
               absent: str = "") -> Posterior:
    """One claim's cell of inference.json's claims (`infer.claims.claim_probability`)."""
    entry, why = _entry(claims, reason, key, absent)
    if entry is None:
        return Posterior(reason=why)
    if not isinstance(entry, Mapping):
        return Posterior(reason="its entry in inference.json unreadable")
    if entry.get("probability") is None:
        return Posterior(reason="decided on no particle")
    try:
        low, high = (float(x) for x in entry["ci95"])
        probability, n_eff = float(entry["probability"]), float(entry["n_eff"])
    except (KeyError, TypeError, ValueError):
        return Posterior(reason="its entry in inference.json unreadable")
    return Posterior(probability, (low, high), n_eff, link=ANCHORS["posterior"], key=key,
                     tests=TESTS["posterior"])


def _tuned(claims: Mapping[str, Any] | None, reason: str, key: str | None,
           absent: str = "") -> Tuned:
    entry, why = _entry(claims, reason, key, absent)
    if entry is None:
        return Tuned(reason=why)
    if not isinstance(entry, Mapping) or ("curve" not in entry and not entry.get("n")):
        return Tuned(reason="not decided on any setup")
    return Tuned(entry, link=ANCHORS["tuned"], key=key)


def _single(verdicts: Sequence[Verdict], text: str) -> str | None:
    found = [v for v in verdicts if not v.steady_state and v.claim.startswith(text)]
    return found[0].outcome if found else "not evaluated"


def row_claims(added: Sequence[str]) -> list[ClaimDef]:
    """The first table's rows: claims.yaml's claims in order, then its templates once per
    added controller (grouped by controller)."""
    rows = [c for c in defined_claims() if not c.template]
    for other in added:
        rows += [c.for_added(other) for c in defined_claims() if c.template]
    return rows


def evidence_rows(results: Path, verdicts: Sequence[Verdict], versus: Sequence[Verdict],
                  added: Sequence[str]) -> list[Evidence]:
    """Every row of the table, from the committed claims.json files and inference.json under
    `results`; the single-run column from `verdicts` (the paper's claims) and `versus`."""
    read = {s: read_claims(results / FOLDERS[s] / FILES[s], s) for s in STUDIES}
    rows = []
    for claim in row_claims(added):
        words = wording(claim)
        tuned_only = claim.relation == "front_dominance"
        no_near = ("the calibration runs the paper's three"
                   if not set(claim.controllers) <= {"tsmc", "esmc", "hostsmc"} else "")
        absent = "a tuned claim" if tuned_only else ""
        key = None if tuned_only else claim.name
        shares: dict[str, Any] = {
            "sweep": _share(*read["sweep"], key, "sweep", absent, TESTS["sweep"]),
            "tuned": _tuned(*read["tuned"], f"tuned/{claim.name}",
                            "" if claim.matched_budget or tuned_only else "not a tuned claim"),
            "near": _share(*read["near"], key, "near", absent or no_near, TESTS["near"]),
            "posterior": _posterior(*read["posterior"], key, absent),
        }
        if fixed_by_tables(claim):
            own = paper_outcome(claim)
            for study in ("near", "posterior"):
                shares[study] = Fixed(own, shares[study])
        if tuned_only:
            single, link = None, ""
        elif claim.paper:
            single, link = _single(verdicts, words), ANCHORS["single"]
        else:
            single, link = _single(versus, words), ANCHORS["baselines"]
        rows.append(Evidence(words, single, link, shares, claim))
    return rows


def verdict_table_markdown(rows: Sequence[Evidence], figure: str | None) -> list[str]:
    """The table (and the forest plot under it) as report.md's first section."""
    from stsmc.pipeline.studies.tune.decisions import POOL_RULE

    header = ["claim", "single run (default)", *(STUDY_TITLES[s] for s in STUDIES), "verdict"]
    lines = ["## Every claim across all the evidence", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    moving = []
    for row in rows:
        single = ("—" if row.single is None else
                  f"[{row.single}]({row.single_link})" + _tests(TESTS["single"]))
        cells = [escape_cell(row.claim), single,
                 *(row.shares[s].text() for s in STUDIES), f"**{row.verdict}**"]
        lines.append("| " + " | ".join(cells) + " |")
        tuned = row.shares["tuned"]
        if isinstance(tuned, Tuned) and tuned.entry is not None and tuned.entry.get("still_moves"):
            moving.append(f"{row.claim} ({_moved(tuned.entry)})")
    lines += ["", f"Verdict: {VERDICT_RULE} Shares are k/n of the scenarios (sweep) or setups "
              "(tuned: the sampled setups only; near the paper: every evaluated setup within the "
              "calibration's distance) where the claim holds, with the exact (Clopper–Pearson) "
              f"95 % interval. Tuned budgets: {POOL_RULE}; a setup where a controller reaches no "
              "trial within the budget is counted apart, and k/n is among the setups where all "
              "reach it. The posterior's P is the weighted share of the inference's posterior "
              "setups (its particles, all within ε of Tables 1–2) where the claim holds, among "
              "those where it is decided, with the Wilson 95 % interval at their effective sample "
              "size n_eff. *Fixed by the tables*: the claim's outcome is a function of the 12 "
              "cells the distance to the paper reads, so near the paper and given the tables its "
              "share measures the distance, not the claim (method §13).", ""]
    if moving:
        lines += ["Convergence in trials: from the first 48 to all 64 trials of every search, the "
                  "tuned share still moves by more than 0.1 at some budget decided on ≥ 10 setups "
                  "for " + "; ".join(moving) + ". A shorter search's matched trial off the full "
                  "search's front has no certain re-run, so its n is smaller (k/n with 16, 32, "
                  "48, 64 trials: [Tuned with the same budget](#tuned-with-the-same-budget)).", ""]
    if figure is not None:
        lines += [f"![Every claim across all the evidence: shares and posterior probabilities "
                  f"with 95 % intervals]({figure})",
                  ""]
    return lines


def _moved(entry: Mapping[str, Any]) -> str:
    """The budget whose share moved most from the last but one trial count to the last."""
    counts = sorted(entry["convergence"], key=int)
    before, after = entry["convergence"][counts[-2]], entry["convergence"][counts[-1]]
    pairs = [(b, a) for b, a in zip(before, after) if b["n"] >= 10 and a["n"] >= 10]
    if not pairs:
        return "—"
    b, a = max(pairs, key=lambda p: abs(p[0]["k"] / p[0]["n"] - p[1]["k"] / p[1]["n"]))
    return (f"p{a['percentile']}: {b['k']}/{b['n']} with {counts[-2]} trials, {a['k']}/{a['n']} "
            f"with {counts[-1]}")


README_START = "<!-- verdicts:start -->"
README_END = "<!-- verdicts:end -->"


def readme_block(report_text: str, report_path: str = "results/report.md",
                 results: str = "results") -> str:
    """README.md's results block: report.md's first section (the table, its note and figure)
    with its links made relative to the repository's top (`report_path`, `results`)."""
    import re

    lines = report_text.splitlines()
    start = lines.index("## Every claim across all the evidence")
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    body = "\n".join(lines[start + 1:end]).strip("\n")
    body = re.sub(r"\]\(#", f"]({report_path}#", body)
    body = re.sub(r"\]\((figures|tune|sweep|calibration|inference)/", rf"]({results}/\1/", body)
    return f"{README_START}\n{body}\n{README_END}"


def write_readme_block(readme: Path, report_text: str) -> bool:
    """Replace the block between README_START and README_END in `readme` by `readme_block`
    (atomically); False if unchanged. ValueError (one line) when the markers are missing."""
    from stsmc.pipeline.analysis.metrics import atomic_write_text

    text = readme.read_text(encoding="utf-8")
    if README_START not in text or README_END not in text:
        raise ValueError(f"{readme}: no {README_START} … {README_END} block to write the table into")
    before, rest = text.split(README_START, 1)
    _, after = rest.split(README_END, 1)
    new = before + readme_block(report_text) + after
    if new == text:
        return False
    atomic_write_text(readme, new)
    return True


def forest_plot(rows: Sequence[Evidence], path: Path) -> None:
    """Each claim a row, each kind of evidence a marker at its share (the posterior: its
    probability) with its interval, the single run at 1 (holds) or 0 (fails), a line at ½; the
    row's verdict on the right."""
    import textwrap

    from matplotlib.figure import Figure

    from stsmc.pipeline.report.figures import save_figure

    markers = {"sweep": ("o", "tab:blue"), "tuned": ("s", "tab:orange"), "near": ("D", "tab:green"),
               "posterior": ("^", "tab:purple")}
    height = 0.62 * len(rows) + 2.1
    figure = Figure(figsize=(11, height))
    axis = figure.subplots()
    offsets = {"single": -0.3, "sweep": -0.15, "tuned": 0.0, "near": 0.15, "posterior": 0.3}
    labelled: set[str] = set()
    for i, row in enumerate(rows):
        y = len(rows) - 1 - i
        if row.single in ("reproduced", "not reproduced"):
            x = 1.0 if row.single == "reproduced" else 0.0
            axis.plot([x], [y + offsets["single"]], "x", color="k", ms=7,
                      label=None if "single" in labelled else "single run (holds: 1, fails: 0)")
            labelled.add("single")
        for study in STUDIES:
            share = row.shares[study]
            if isinstance(share, Tuned) and share.curve:
                decided = [p for p in share.curve if p.get("n")]
                if not decided:
                    continue
                marker, colour = markers[study]
                values = [p["share"] for p in decided]
                y0 = y + offsets[study]
                axis.plot([min(values), max(values)], [y0, y0], "-", color=colour, lw=2.5,
                          alpha=0.6)
                axis.plot([decided[0]["share"]], [y0], "<", color=colour, ms=5)
                axis.plot([decided[-1]["share"]], [y0], ">", color=colour, ms=5,
                          label=None if study in labelled else
                          "tuned: share from the lowest (◀) to the highest (▶) budget")
                labelled.add(study)
                continue
            if share.ci95 is None:
                continue
            marker, colour = markers[study]
            low, high = share.ci95
            axis.errorbar([share.share], [y + offsets[study]],
                          xerr=[[max(0.0, share.share - low)], [max(0.0, high - share.share)]],
                          fmt=marker,
                          color=colour, ms=5, capsize=2, lw=1,
                          label=None if study in labelled else STUDY_TITLES[study])
            labelled.add(study)
        short = row.verdict.split(":")[0].split(";")[0].split(" (")[0]
        axis.text(1.02, y, textwrap.fill(short, 20),
                  transform=axis.get_yaxis_transform(), va="center",
                  fontsize=9, fontweight="bold")
    axis.axvline(HALF, color="grey", ls="--", lw=1)
    axis.set_yticks(range(len(rows)),
                    [textwrap.fill(r.claim, 44) for r in reversed(rows)], fontsize=8)
    axis.set_xlim(-0.05, 1.05)
    axis.set_ylim(-0.6, len(rows) - 0.4)
    axis.set_xlabel("share of scenarios / setups where the claim holds (posterior: its "
                    "probability), with its 95 % interval")
    axis.grid(True, axis="x", alpha=0.3)
    if labelled:  # no study and no single-run verdict: an empty plot says so in its rows
        axis.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, fontsize=8,
                    frameon=False)
    figure.suptitle("Every claim across all the evidence (verdict on the right)")
    # the legend's two rows (five kinds of evidence) and the title above the axes
    figure.subplots_adjust(left=0.3, right=0.83, top=1 - 1.05 / height, bottom=0.75 / height)
    save_figure(figure, path)
