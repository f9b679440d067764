"""Every claim across all the evidence, read into rows (`evidence_rows`): report.md's first
table, drawn by `analysis.verdict_table`; the cells and the verdict rule: `analysis.evidence`.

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
from stsmc.pipeline.analysis.evidence import (
    STUDIES,
    TESTS,
    Evidence,
    Fixed,
    Posterior,
    Share,
    Tuned,
)

# the report's sections each column's cells link to (GitHub's anchors of their headings)
ANCHORS = {"single": "#verdicts-on-the-papers-claims", "sweep": "#over-the-scenario-space",
           "tuned": "#tuned-with-the-same-budget", "near": "#nearest-the-paper",
           "posterior": "#what-the-papers-tables-imply",
           "baselines": "#against-the-textbook-baselines"}
# each study's folder beside report.md (install.py's *_LINK) and the file its column reads
FOLDERS = {"sweep": "sweep", "tuned": "tune", "near": "calibration", "posterior": "inference"}
FILES = {"sweep": "claims.json", "tuned": "claims.json", "near": "claims.json",
         "posterior": "inference.json"}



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
