"""Every claim across all the evidence, on report.md's first screen: one table and one forest
plot (`results/figures/verdicts.png`).

Rows: the paper's three claims, then HOSTSMC against each controller beside the paper's three
(the SPEC §11 baselines, plugins) on errors and on chattering, and whose tuned front dominates
whose, in both directions. Tuned, the error claims are at a matched chattering budget and the
chattering claims at a matched RMS budget (`studies.tuned`). Columns: the single run at the
default (the report's own verdicts), the sweep's share over the scenario space, the tuned share
with an equal budget, the share near the paper (the calibration's near set), each k/n with its
exact 95 % interval, the posterior probability given the paper's tables (the inference's
weighted share of its particles, `studies.inferred.claim_probability`) with its Wilson 95 %
interval at n_eff, and a verdict by `VERDICT_RULE`.

The study columns are read from the committed files alone (the claims.json of `results/sweep/`,
`results/tune/`, `results/calibration/`, and `results/inference/inference.json`); a study that
is not there, or a claim it does not make, is an empty cell with the reason, never an error.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stsmc.pipeline.report.claims import Verdict
from stsmc.pipeline.report.common import CONTROLLER_LABELS, escape_cell

HALF = 0.5
VERDICT_RULE = (
    "**reproduced** where the single run holds and every study's 95 % interval (the posterior's "
    "Wilson interval at n_eff among them) lies above ½; **refuted** where the single run fails "
    "and every interval lies below ½; **open** otherwise (an empty cell is left out).")
STUDIES = ("sweep", "tuned", "near", "posterior")
STUDY_TITLES = {"sweep": "over the sweep", "tuned": "tuned, equal budget",
                "near": "near the paper", "posterior": "given the paper's tables (posterior)"}
# the report's sections each column's cells link to (GitHub's anchors of their headings)
ANCHORS = {"single": "#verdicts-on-the-papers-claims", "sweep": "#over-the-scenario-space",
           "tuned": "#tuned-with-the-same-budget", "near": "#nearest-the-paper",
           "posterior": "#what-the-papers-tables-imply",
           "baselines": "#against-the-textbook-baselines"}
# each study's folder beside report.md (install.py's *_LINK) and the file its column reads
FOLDERS = {"sweep": "sweep", "tuned": "tune", "near": "calibration", "posterior": "inference"}
FILES = {"sweep": "claims.json", "tuned": "claims.json", "near": "claims.json",
         "posterior": "inference.json"}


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

    @property
    def share(self) -> float | None:
        return None if not self.n else self.k / self.n

    def text(self) -> str:
        if self.n is None:
            return f"— ({self.reason})" if self.reason else "—"
        low, high = self.ci95
        return f"[{self.k}/{self.n} [{100 * low:.0f}, {100 * high:.0f}] %]({self.link})"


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

    @property
    def share(self) -> float | None:
        return self.probability

    def text(self) -> str:
        if self.probability is None:
            return f"— ({self.reason})" if self.reason else "—"
        low, high = self.ci95
        return (f"[P = {100 * self.probability:.0f} % [{100 * low:.0f}, {100 * high:.0f}] %, "
                f"n_eff {self.n_eff:.0f}]({self.link})")


@dataclass(frozen=True)
class Evidence:
    claim: str  # in words
    single: str | None  # the single run's outcome ("reproduced", …) or None (not a single-run claim)
    single_link: str
    shares: Mapping[str, Share | Posterior]  # by STUDIES

    @property
    def verdict(self) -> str:
        return decide(self.single, [self.shares[s] for s in STUDIES])


def decide(single: str | None, shares: Sequence[Share | Posterior]) -> str:
    """VERDICT_RULE on one row: the single run's outcome and the studies' shares (the
    posterior's interval like the others')."""
    intervals = [s.ci95 for s in shares if s.ci95 is not None]
    if single is None and not intervals:
        return "open"
    holds = single in (None, "reproduced")
    fails = single in (None, "not reproduced")
    if intervals and holds and all(low > HALF for low, _ in intervals):
        return "reproduced"
    if intervals and fails and all(high < HALF for _, high in intervals):
        return "refuted"
    return "open"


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
           absent: str = "") -> Share:
    entry, why = _entry(claims, reason, key, absent)
    if entry is None:
        return Share(reason=why)
    if not isinstance(entry, Mapping) or entry.get("n") in (None, 0):
        return Share(reason=absent or "not in its claims")
    ci = entry.get("ci95") or [math.nan, math.nan]
    return Share(int(entry["k"]), int(entry["n"]), (float(ci[0]), float(ci[1])),
                 link=ANCHORS[study], key=key)


def _posterior(claims: Mapping[str, Any] | None, reason: str, key: str | None,
               absent: str = "") -> Posterior:
    """One claim's cell of inference.json's claims (`studies.inferred.claim_probability`)."""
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
    return Posterior(probability, (low, high), n_eff, link=ANCHORS["posterior"], key=key)


def _single(verdicts: Sequence[Verdict], prefix: str) -> str | None:
    found = [v for v in verdicts if not v.steady_state and v.claim.startswith(prefix)]
    return found[0].outcome if found else "not evaluated"


def evidence_rows(results: Path, verdicts: Sequence[Verdict], versus: Sequence[Verdict],
                  added: Sequence[str]) -> list[Evidence]:
    """Every row of the table, from the committed claims.json files and inference.json under
    `results`. The posterior's claims are named as the sweep's (`studies.inferred.
    claims_probabilities`: the sweep's catalogue)."""
    read = {s: read_claims(results / FOLDERS[s] / FILES[s], s) for s in STUDIES}

    def shares(sweep: str | None, tuned: str | None, near: str | None, *, no_tuned: str = "",
               no_near: str = "", no_sweep: str = "", posterior: str | None = None,
               no_posterior: str = "") -> dict[str, Share | Posterior]:
        return {"sweep": _share(*read["sweep"], sweep, "sweep", no_sweep),
                "tuned": _share(*read["tuned"], tuned, "tuned", no_tuned),
                "near": _share(*read["near"], near, "near", no_near),
                "posterior": _posterior(*read["posterior"], posterior, no_posterior)}

    rows = [
        Evidence("(a) ranking HOSTSMC < ESMC < TSMC, RMS and average error, both conditions",
                 _single(verdicts, "(a)"), ANCHORS["single"],
                 shares("paper/error_ranking", "tuned/ranking/rms_error_m/matched_tv",
                        "paper/error_ranking", posterior="paper/error_ranking")),
        Evidence("(b) HOSTSMC nearly insensitive (±5 %), RMS and average error",
                 _single(verdicts, "(b)"), ANCHORS["single"],
                 shares("paper/hostsmc_insensitivity", "tuned/insensitivity/hostsmc/rms_error_m",
                        "paper/hostsmc_insensitivity", posterior="paper/hostsmc_insensitivity")),
        Evidence("(c) chattering ranking HOSTSMC < ESMC < TSMC, both measures, both conditions",
                 _single(verdicts, "(c)"), ANCHORS["single"],
                 shares("paper/chattering_ranking",
                        "tuned/ranking/torque_total_variation_nm_per_s/matched_rms",
                        "paper/chattering_ranking", posterior="paper/chattering_ranking")),
    ]
    no_near = "the calibration runs the paper's three"
    for other in added:
        name = CONTROLLER_LABELS[other]
        rows += [
            Evidence(f"HOSTSMC < {name}: RMS and average error, both conditions",
                     _single(versus, f"HOSTSMC < {name}: RMS"), ANCHORS["baselines"],
                     shares(f"versus/{other}/errors", f"tuned/versus/hostsmc<{other}/rms_error_m/"
                            "matched_tv", None, no_near=no_near,
                            posterior=f"versus/{other}/errors")),
            Evidence(f"HOSTSMC < {name}: chattering, both measures, both conditions",
                     _single(versus, f"HOSTSMC < {name}: torque"), ANCHORS["baselines"],
                     shares(f"versus/{other}/chattering",
                            f"tuned/versus/hostsmc<{other}/torque_total_variation_nm_per_s/"
                            "matched_rms", None, no_near=no_near,
                            posterior=f"versus/{other}/chattering")),
            Evidence(f"HOSTSMC's tuned front dominates {name}'s", None, "",
                     shares(None, f"tuned/versus/hostsmc>{other}/dominates", None,
                            no_sweep="a tuned claim", no_near=no_near,
                            no_posterior="a tuned claim")),
            Evidence(f"{name}'s tuned front dominates HOSTSMC's", None, "",
                     shares(None, f"tuned/versus/{other}>hostsmc/dominates", None,
                            no_sweep="a tuned claim", no_near=no_near,
                            no_posterior="a tuned claim")),
        ]
    return rows


def verdict_table_markdown(rows: Sequence[Evidence], figure: str | None) -> list[str]:
    """The table (and the forest plot under it) as report.md's first section."""
    header = ["claim", "single run (default)", *(STUDY_TITLES[s] for s in STUDIES), "verdict"]
    lines = ["## Every claim across all the evidence", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        single = "—" if row.single is None else f"[{row.single}]({row.single_link})"
        cells = [escape_cell(row.claim), single,
                 *(row.shares[s].text() for s in STUDIES), f"**{row.verdict}**"]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", f"Verdict: {VERDICT_RULE} Shares are k/n of the scenarios (sweep) or setups "
              "(tuned, near the paper: every evaluated setup within the calibration's distance) "
              "where the claim holds, with the exact (Clopper–Pearson) 95 % interval. The "
              "posterior's P is the weighted share of the inference's posterior setups (its "
              "particles, all within ε of Tables 1–2) where the claim holds, among those where "
              "it is decided, with the Wilson 95 % interval at their effective sample size "
              "n_eff.", ""]
    if figure is not None:
        lines += [f"![Every claim across all the evidence: shares and posterior probabilities "
                  f"with 95 % intervals]({figure})",
                  ""]
    return lines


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
        axis.text(1.02, y, row.verdict, transform=axis.get_yaxis_transform(), va="center",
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
    figure.subplots_adjust(left=0.33, right=0.9, top=1 - 1.05 / height, bottom=0.75 / height)
    save_figure(figure, path)
