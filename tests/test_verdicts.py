"""report.md's first table: every claim across all the evidence (pipeline/report/verdicts.py):
the verdict rule on hand-made cases, a missing study as an empty column with its reason, the
posterior column from hand-made inference.json documents (its cells, its interval in the
verdict, a missing, unreadable or claimless file as empty cells with reasons), and the
committed table's numbers equal to the claims.json values it cites."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from stsmc.pipeline.report.claims import Verdict
from stsmc.pipeline.report.verdicts import (
    ANCHORS,
    STUDIES,
    STUDY_TITLES,
    VERDICT_RULE,
    Posterior,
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
    # the posterior's Wilson interval counts as the studies' intervals do
    ("reproduced", [share(0.6, 0.9), Posterior(0.8, (0.71, 0.87), 96.0)], "reproduced"),
    ("reproduced", [share(0.6, 0.9), Posterior(0.45, (0.35, 0.55), 96.0)], "open"),
    ("not reproduced", [Posterior(0.1, (0.05, 0.19), 96.0)], "refuted"),
    ("reproduced", [share(0.6, 0.9), Posterior(reason="no inference/inference.json")], "reproduced"),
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
    assert first.shares["posterior"].reason == "no inference/inference.json"
    assert rows[1].shares["sweep"].reason == "not in its claims"
    text = "\n".join(verdict_table_markdown(rows, None))
    assert "— (no tune/claims.json)" in text and "[3/10 [7, 65] %](#over-the-scenario-space)" in text
    assert "— (no inference/inference.json)" in text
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
    inference = REPO / "results/inference/inference.json"  # once the inference is committed
    if inference.is_file():
        documents["posterior"] = json.loads(inference.read_text())
    rows = evidence_rows(REPO / "results", verdicts(), [], ["computed_torque", "boundary_layer"])
    table = report.split("## Every claim across all the evidence")[1].split("\n\n")[1]
    cited = 0
    for row in rows:
        line = next(line for line in table.splitlines() if line.startswith(f"| {row.claim} |"))
        for study in STUDIES:
            entry = row.shares[study]
            if entry.ci95 is None:
                continue
            if study == "posterior":
                cited_claim = documents[study]["claims"][entry.key]
                low, high = cited_claim["ci95"]
                text = (f"[P = {100 * cited_claim['probability']:.0f} % [{100 * low:.0f}, "
                        f"{100 * high:.0f}] %, n_eff {cited_claim['n_eff']:.0f}]({entry.link})")
                assert text in line, (row.claim, study, text)
                continue
            cited_claim = documents[study]["claims"][entry.key]
            low, high = cited_claim["ci95"]
            text = (f"[{cited_claim['k']}/{cited_claim['n']} [{100 * low:.0f}, {100 * high:.0f}] %]"
                    f"({entry.link})")
            assert text in line, (row.claim, study, text)
            cited += 1
    assert cited >= 12


# --------------------------------------------------------------------------------- the posterior


def entry(probability: float | None, low: float, high: float, n_eff: float) -> dict:
    """One claim of inference.json as `studies.inferred.claims_probabilities` writes it."""
    return {"text": "…", "steady_state": False, "probability": probability,
            "standard_error": None if probability is None else 0.04,
            "ci95": None if probability is None else [low, high], "n_eff": n_eff,
            "particles": 100, "undecided_weight": 0.0}


def write_inference(results: Path, document: object) -> None:
    folder = results / "inference"
    folder.mkdir(parents=True)
    text = document if isinstance(document, str) else json.dumps(document)
    (folder / "inference.json").write_text(text)


BASELINE = "computed_torque"


def test_posterior_cells_their_interval_in_the_verdict_and_their_reasons(tmp_path: Path) -> None:
    write_inference(tmp_path, {"posterior": {"n_eff": 96.4}, "claims": {
        "paper/error_ranking": entry(0.1, 0.0512, 0.1849, 96.4),  # (a) fails alone: refuted
        "paper/hostsmc_insensitivity": entry(None, 0, 0, 0.0),  # decided on no particle
        "paper/chattering_ranking": entry(0.8, 0.7123, 0.8789, 96.4),  # (c) holds: reproduced
        f"versus/{BASELINE}/errors": entry(0.45, 0.3521, 0.5517, 96.4),  # straddles ½: open
        # versus/…/chattering missing: not in its claims
    }})
    rows = evidence_rows(tmp_path, verdicts(), [], [BASELINE])
    posterior = {row.claim: row.shares["posterior"] for row in rows}
    a, b, c, errors, chattering, dominates, dominated = rows
    # the probability, its interval and n_eff as whole percents (rounded: .0f), linked to the
    # inference's section; the values themselves are inference.json's floats as they are
    assert a.shares["posterior"].ci95 == (0.0512, 0.1849) and a.shares["posterior"].n_eff == 96.4
    assert a.shares["posterior"].key == "paper/error_ranking"
    assert c.shares["posterior"].text() == "[P = 80 % [71, 88] %, n_eff 96](#what-the-papers-tables-imply)"
    assert ANCHORS["posterior"] == "#what-the-papers-tables-imply"  # "## What the paper's tables imply"
    assert a.verdict == "refuted" and c.verdict == "reproduced"  # the only interval is the posterior's
    assert b.verdict == "open" and b.shares["posterior"].reason == "decided on no particle"
    assert errors.shares["posterior"].key == f"versus/{BASELINE}/errors"
    assert errors.verdict == "open"
    assert chattering.shares["posterior"].reason == "not in its claims"
    assert dominates.shares["posterior"].reason == dominated.shares["posterior"].reason == "a tuned claim"
    assert len(posterior) == 7
    text = "\n".join(verdict_table_markdown(rows, None))
    header = text.splitlines()[2]
    assert f"| near the paper | {STUDY_TITLES['posterior']} | verdict |" in header
    assert STUDY_TITLES["posterior"] == "given the paper's tables (posterior)"
    line = next(line for line in text.splitlines() if line.startswith("| (c) chattering"))
    assert line.endswith("| [P = 80 % [71, 88] %, n_eff 96](#what-the-papers-tables-imply) | **reproduced** |")
    assert "— (decided on no particle)" in text and "— (a tuned claim)" in text
    assert "Wilson interval at n_eff" in VERDICT_RULE and VERDICT_RULE in text
    forest_plot(rows, tmp_path / "verdicts.png")  # the posterior's markers among the others
    assert (tmp_path / "verdicts.png").stat().st_size > 0


def test_the_posterior_joins_the_other_studies_intervals(tmp_path: Path) -> None:
    # (c) holds in the single run and over the sweep, but its posterior straddles ½: open
    write_claims(tmp_path / "sweep", {"paper/chattering_ranking": {"k": 90, "n": 128,
                                                                   "ci95": [0.62, 0.78]}})
    write_inference(tmp_path, {"claims": {"paper/chattering_ranking": entry(0.5, 0.4, 0.6, 96.0)}})
    assert evidence_rows(tmp_path, verdicts(), [], [])[2].verdict == "open"


@pytest.mark.parametrize(("document", "reason"), [
    (None, "no inference/inference.json"),
    ("{not json", "inference/inference.json unreadable (JSONDecodeError)"),
    ({"posterior": {"n_eff": 96.0}}, "inference/inference.json has no claims"),
    ({"claims": ["paper/error_ranking"]}, "inference/inference.json has no claims"),
    ([1, 2], "inference/inference.json has no claims"),
])
def test_a_missing_or_unreadable_inference_is_an_empty_column(tmp_path: Path, document, reason) -> None:
    if document is not None:
        write_inference(tmp_path, document)
    rows = evidence_rows(tmp_path, verdicts(), [], [BASELINE])
    for row in rows[:5]:  # the paper's three and HOSTSMC against the baseline
        assert row.shares["posterior"].probability is None
        assert row.shares["posterior"].reason == reason
    assert f"— ({reason})" in "\n".join(verdict_table_markdown(rows, None))
    forest_plot(rows, tmp_path / "verdicts.png")


def test_a_malformed_claim_entry_is_an_empty_cell(tmp_path: Path) -> None:
    write_inference(tmp_path, {"claims": {"paper/error_ranking": {"probability": 0.7},  # no ci95
                                          "paper/chattering_ranking": "0.7"}})
    rows = evidence_rows(tmp_path, verdicts(), [], [])
    assert rows[0].shares["posterior"].reason == "its entry in inference.json unreadable"
    assert rows[2].shares["posterior"].reason == "its entry in inference.json unreadable"


def test_the_posterior_column_reads_what_the_inference_writes(tmp_path: Path) -> None:
    # the claim names the rows ask for are those claims_probabilities decides (the sweep's
    # catalogue), and claim_probability's entry is read as it is written
    from stsmc.pipeline.studies.claims import claim_catalogue
    from stsmc.pipeline.studies.inferred import claim_probability

    weights = {1: 0.5, 2: 0.3, 3: 0.15, 4: 0.05}
    made = claim_probability({1: True, 2: True, 3: False, 4: None}, weights)
    names = [c.name for c in claim_catalogue([BASELINE])]
    write_inference(tmp_path, {"claims": {name: made for name in names}})
    rows = evidence_rows(tmp_path, verdicts(), [], [BASELINE])
    asked = [row.shares["posterior"].key for row in rows if row.shares["posterior"].key]
    assert asked == ["paper/error_ranking", "paper/hostsmc_insensitivity", "paper/chattering_ranking",
                     f"versus/{BASELINE}/errors", f"versus/{BASELINE}/chattering"]
    assert set(asked) <= set(names)
    cell = rows[0].shares["posterior"]
    # 0.8 / 0.95 of the decided weight; JSON round-trips the floats exactly, the share to 1e-12
    assert cell.probability == pytest.approx(0.8 / 0.95, abs=1e-12)
    assert cell.ci95 == tuple(made["ci95"]) and cell.n_eff == made["n_eff"]
    assert cell.ci95[0] < cell.probability < cell.ci95[1]
