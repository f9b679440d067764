"""report.md's first table: every claim across all the evidence (pipeline/report/verdicts.py):
the verdict rule on hand-made cases, a missing study as an empty column with its reason, and
the committed table's numbers equal to the claims.json values it cites."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from stsmc.pipeline.report.claims import Verdict
from stsmc.pipeline.report.verdicts import (
    STUDIES,
    Share,
    decide,
    evidence_rows,
    forest_plot,
    verdict_table_markdown,
)

REPO = Path(__file__).resolve().parents[1]


def share(low: float, high: float) -> Share:
    return Share(5, 10, (low, high), link="#x")


@pytest.mark.parametrize(("single", "shares", "expected"), [
    ("reproduced", [share(0.6, 0.9), share(0.55, 0.99), share(0.51, 0.8)], "reproduced"),
    ("not reproduced", [share(0.0, 0.3), share(0.1, 0.49)], "refuted"),
    ("reproduced", [share(0.6, 0.9), share(0.2, 0.7)], "open"),  # one interval straddles ½
    ("not reproduced", [share(0.6, 0.9), share(0.7, 0.8)], "open"),  # the single run disagrees
    ("reproduced", [share(0.6, 0.9), Share(reason="no sweep/claims.json")], "reproduced"),
    (None, [share(0.0, 0.46)], "refuted"),  # a tuned-only claim
    ("reproduced", [Share(reason="missing"), Share(reason="missing")], "open"),  # no interval
    (None, [], "open"),
])
def test_the_verdict_rule(single, shares, expected) -> None:
    assert decide(single, shares) == expected


def verdicts() -> list[Verdict]:
    return [Verdict("(a) Ranking …", "not reproduced", ""), Verdict("(b) HOSTSMC …", "reproduced", ""),
            Verdict("(c) Chattering …", "reproduced", "")]


def write_claims(folder: Path, claims: dict) -> None:
    folder.mkdir(parents=True)
    (folder / "claims.json").write_text(json.dumps({"claims": claims}))


def test_a_missing_study_is_an_empty_column_with_its_reason(tmp_path: Path) -> None:
    write_claims(tmp_path / "sweep", {"paper/error_ranking": {"k": 3, "n": 10, "ci95": [0.07, 0.65]}})
    rows = evidence_rows(tmp_path, verdicts(), [], [])
    first = rows[0]
    assert first.shares["sweep"].k == 3 and first.shares["sweep"].ci95 == (0.07, 0.65)
    assert first.shares["tuned"].reason == "no tune/claims.json"
    assert first.shares["near"].reason == "no calibration/claims.json"
    assert rows[1].shares["sweep"].reason == "not in its claims"
    text = "\n".join(verdict_table_markdown(rows, None))
    assert "— (no tune/claims.json)" in text and "[3/10 [7, 65] %](#over-the-scenario-space)" in text
    forest_plot(rows, tmp_path / "verdicts.png")  # draws with empty columns
    assert (tmp_path / "verdicts.png").stat().st_size > 0


def test_the_committed_table_cites_the_committed_claims() -> None:
    # every k/n [low, high] % in report.md's first table is the claims.json value it links to
    report = (REPO / "results" / "report.md").read_text(encoding="utf-8")
    assert report.index("## Every claim across all the evidence") < report.index(
        "## Verdicts on the paper's claims")
    assert "![Every claim across all the evidence" in report.split("## Verdicts on the paper's")[0]
    files = {"sweep": REPO / "results/sweep/claims.json", "tuned": REPO / "results/tune/claims.json",
             "near": REPO / "results/calibration/claims.json"}
    documents = {s: json.loads(p.read_text()) for s, p in files.items()}
    documents["near"] = documents["near"]["near_paper"]
    rows = evidence_rows(REPO / "results", verdicts(), [], ["computed_torque", "boundary_layer"])
    table = report.split("## Every claim across all the evidence")[1].split("\n\n")[1]
    cited = 0
    for row in rows:
        line = next(line for line in table.splitlines() if line.startswith(f"| {row.claim} |"))
        for study in STUDIES:
            entry = row.shares[study]
            if entry.n is None:
                continue
            cited_claim = documents[study]["claims"][entry.key]
            low, high = cited_claim["ci95"]
            text = (f"[{cited_claim['k']}/{cited_claim['n']} [{100 * low:.0f}, {100 * high:.0f}] %]"
                    f"({entry.link})")
            assert text in line, (row.claim, study, text)
            cited += 1
    assert cited >= 12
