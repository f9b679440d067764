"""report.md's first table: every claim across all the evidence (pipeline/analysis/: evidence.py,
verdicts.py, verdict_table.py): the verdict rule on hand-made cases, a missing study as an empty
column with its reason, the posterior column from hand-made inference.json documents (its cells,
its interval in the verdict, a missing, unreadable or claimless file as empty cells with
reasons), and the committed table's numbers equal to the claims.json values it cites."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from stsmc.pipeline.analysis.claims import Verdict
from stsmc.pipeline.analysis.definitions import claim_named, wording
from stsmc.pipeline.analysis.evidence import (
    STUDIES,
    STUDY_TITLES,
    VERDICT_RULE,
    Fixed,
    Posterior,
    Share,
    Tuned,
    decide,
)
from stsmc.pipeline.analysis.verdict_table import forest_plot, verdict_table_markdown
from stsmc.pipeline.analysis.verdicts import ANCHORS, evidence_rows

REPO = Path(__file__).resolve().parents[1]


def share(low: float, high: float) -> Share:
    return Share(5, 10, (low, high), link="#x")


def tuned(kind: str, text: str = "…") -> Tuned:
    """A tuned cell whose verdict over the budgets is `kind`."""
    return Tuned({"curve": [{"percentile": 50, "k": 5, "n": 10, "share": 0.5,
                             "ci95": [0.2, 0.8]}],
                  "verdict": {"kind": kind, "text": text},
                  "rule_designed": {"k": 1, "n": 27}}, link="#t")


NONE = Share(reason="missing")
FACTOR = ("depends most on hostsmc_rule, a design factor (PAWN median 0.21 > noise floor 0.05, "
          "max 0.21): holds in 88 % (225/256) with hostsmc_rule = moreno_osorio vs 45 % "
          "(115/256) with hostsmc_rule = eq27; next: esmc_gain_margin (0.15)")


@pytest.mark.parametrize(("shares", "expected"), [
    ([share(0.6, 0.9), tuned("holds"), share(0.51, 0.8), NONE], "reproduced"),
    ([share(0.0, 0.3), tuned("fails"), share(0.1, 0.49), NONE], "refuted"),
    ([share(0.6, 0.9), NONE, NONE, Posterior(0.8, (0.71, 0.87), 96.0)], "reproduced"),
    ([NONE, NONE, NONE, Posterior(0.1, (0.05, 0.19), 96.0)], "refuted"),
    ([NONE, NONE, NONE, NONE], "open (no study decides it)"),
    # the sweep's rules and the tuned gains disagree: the tuning decides
    ([share(0.0, 0.3), tuned("holds", "holds over the whole range"), NONE, NONE],
     "depends on the tuning: fails with the paper's gain rules (5/10 = 50 % of the sweep, the "
     "tune's rule-designed points 1/27); tuned, holds over the whole range"),
    # the tuned claim is a trade-off and the sweep says nothing: the budget decides
    ([share(0.3, 0.7), tuned("trade-off", "a trade-off: holds for … below X"), NONE, NONE],
     "depends on the budget: tuned, a trade-off: holds for … below X"),
    # the sweep above, the posterior below, a factor above its noise floor: the factor
    ([Share(5, 10, (0.6, 0.9), link="#x", decided_by=FACTOR), NONE, NONE,
      Posterior(0.1, (0.05, 0.19), 96.0)],
     "depends on hostsmc_rule (a design factor, above the noise floor: holds in 88 % (225/256) "
     "with hostsmc_rule = moreno_osorio vs 45 % (115/256) with hostsmc_rule = eq27); above ½ "
     "over the sweep (5/10 = 50 %), below ½ given the tables (P = 10 %)"),
    # … without a factor that stands out: the setup
    ([share(0.6, 0.9), NONE, NONE, Posterior(0.1, (0.05, 0.19), 96.0)],
     "depends on the setup: over the sweep 5/10 = 50 %, given the tables P = 10 %"),
    # every interval contains ½: open, with the sample size that would decide it (the share
    # 0.6: 1.96² · 0.24 / 0.01 = 92.2 → 93)
    ([Share(6, 10, (0.26, 0.88), link="#x"), NONE, NONE, NONE],
     "open: every interval contains ½; ≈ 93 setups would decide a share of 60 %"),
])
def test_the_verdict_rule(shares, expected) -> None:
    assert decide(None, shares) == expected


def test_a_column_fixed_by_the_tables_does_not_enter_the_verdict(tmp_path: Path) -> None:
    """(a) and (b) read only the 12 cells of Tables 1–2, which satisfy both: near the paper
    and given the tables they are "fixed by the tables", shown with the paper's own outcome,
    and the verdict is the other columns'; (c) reads chattering, which the tables do not hold."""
    write_claims(tmp_path / "sweep", {name: {"k": 1, "n": 10, "ci95": [0.0, 0.45]}
                                      for name in ("paper/error_ranking", "paper/chattering_ranking")})
    near = {name: {"k": 9, "n": 10, "ci95": [0.55, 1.0]}
            for name in ("paper/error_ranking", "paper/chattering_ranking")}
    (tmp_path / "calibration").mkdir()
    (tmp_path / "calibration" / "claims.json").write_text(json.dumps({"near_paper": {"claims": near}}))
    rows = evidence_rows(tmp_path, verdicts(), [], [])
    a, b, c = rows[:3]
    assert isinstance(a.shares["near"], Fixed) and a.shares["near"].outcome is True
    assert isinstance(b.shares["posterior"], Fixed) and b.shares["posterior"].outcome is True
    assert a.shares["near"].measured.k == 9  # kept for the record, not used
    assert a.verdict == "refuted"  # the sweep alone: the near set's 9/10 does not count
    assert not isinstance(c.shares["near"], Fixed) and c.verdict.startswith("depends on the setup")
    text = "\n".join(verdict_table_markdown(rows, None))
    assert "fixed by the tables (the paper's own cells: holds; measured 9/10 = 90 %" in text


def test_readme_block_is_the_reports_first_table() -> None:
    """README.md's results block is report.md's first table as `readme_block` makes it from
    the committed report.md (the one code, `stsmc report --readme`): it fails on a README whose
    copy is stale or was edited by hand."""
    from stsmc.pipeline.analysis.verdict_table import README_END, README_START, readme_block

    readme = (REPO / "README.md").read_text(encoding="utf-8")
    report = (REPO / "results" / "report.md").read_text(encoding="utf-8")
    assert readme.count(README_START) == 1 and readme.count(README_END) == 1
    block = README_START + readme.split(README_START, 1)[1].split(README_END, 1)[0] + README_END
    assert block == readme_block(report)
    assert "(results/report.md#tuned-with-the-same-budget)" in block
    assert "](#" not in block  # every anchor made relative to the repository's top


def test_readme_block_is_written_between_its_markers(tmp_path: Path) -> None:
    from stsmc.pipeline.analysis.verdict_table import readme_block, write_readme_block

    report = "# r\n\n## Every claim across all the evidence\n\n| a |\n|---|\n| [x](#s) |\n\n## Next\n"
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- verdicts:start -->\nstale\n<!-- verdicts:end -->\nrest\n")
    assert write_readme_block(readme, report) is True
    assert readme.read_text() == ("intro\n" + readme_block(report) + "\nrest\n")
    assert "| [x](results/report.md#s) |" in readme.read_text()
    assert write_readme_block(readme, report) is False  # unchanged the second time
    readme.write_text("no markers\n")
    with pytest.raises(ValueError, match="no <!-- verdicts:start -->"):
        write_readme_block(readme, report)


def verdicts() -> list[Verdict]:
    words = [wording(claim_named(f"paper/{name}"))
             for name in ("error_ranking", "hostsmc_insensitivity", "chattering_ranking")]
    return [Verdict(words[0], "not reproduced", ""), Verdict(words[1], "reproduced", ""),
            Verdict(words[2], "reproduced", "")]


def posterior_of(row) -> Posterior:
    """The posterior cell, or what a column fixed by the tables measured."""
    cell = row.shares["posterior"]
    return cell.measured if isinstance(cell, Fixed) else cell


def write_claims(folder: Path, claims: dict) -> None:
    folder.mkdir(parents=True)
    (folder / "claims.json").write_text(json.dumps({"claims": claims}))


def test_a_missing_study_is_an_empty_column_with_its_reason(tmp_path: Path) -> None:
    write_claims(tmp_path / "sweep", {"paper/error_ranking": {"k": 3, "n": 10, "ci95": [0.07, 0.65]}})
    rows = evidence_rows(tmp_path, verdicts(), [], [])
    first = rows[0]
    assert first.shares["sweep"].k == 3 and first.shares["sweep"].ci95 == (0.07, 0.65)
    assert first.shares["tuned"].reason == "no tune/claims.json"
    assert first.shares["near"].measured.reason == "no calibration/claims.json"  # fixed (a)
    assert posterior_of(first).reason == "no inference/inference.json"
    assert rows[2].shares["near"].reason == "no calibration/claims.json"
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
            if isinstance(entry, Fixed):
                assert "fixed by the tables" in line
                continue
            if isinstance(entry, Tuned):
                if entry.entry is None:
                    continue
                cited_claim = documents[study]["claims"][entry.key]
                if "curve" in cited_claim:
                    assert cited_claim["verdict"]["text"] in line, (row.claim, study)
                    for p in (cited_claim["curve"][0], cited_claim["curve"][4],
                              cited_claim["curve"][-1]):
                        assert f"p{p['percentile']} {p['k']}/{p['n']}" in line, (row.claim, p)
                else:
                    low, high = cited_claim["ci95"]
                    assert (f"[{cited_claim['k']}/{cited_claim['n']} [{100 * low:.0f}, "
                            f"{100 * high:.0f}] %]") in line
                cited += 1
                continue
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
        assert f"**{row.verdict}**" in line
    assert cited >= 12


# --------------------------------------------------------------------------------- the posterior


def entry(probability: float | None, low: float, high: float, n_eff: float) -> dict:
    """One claim of inference.json as `infer.claims.claims_probabilities` writes it."""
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
        "paper/error_ranking": entry(0.1, 0.0512, 0.1849, 96.4),  # (a): fixed by the tables
        "paper/hostsmc_insensitivity": entry(None, 0, 0, 0.0),  # decided on no particle
        "paper/chattering_ranking": entry(0.8, 0.7123, 0.8789, 96.4),  # (c) holds: reproduced
        f"versus/{BASELINE}/errors": entry(0.45, 0.3521, 0.5517, 96.4),  # straddles ½: open
        # versus/…/chattering missing: not in its claims
    }})
    rows = evidence_rows(tmp_path, verdicts(), [], [BASELINE])
    a, b, c, chain, errors, chattering, dominates, dominated = rows
    # the probability, its interval and n_eff as whole percents (rounded: .0f), linked to the
    # inference's section; the values themselves are inference.json's floats as they are
    assert isinstance(a.shares["posterior"], Fixed)  # read, shown, not used
    assert posterior_of(a).ci95 == (0.0512, 0.1849) and posterior_of(a).n_eff == 96.4
    assert posterior_of(a).key == "paper/error_ranking"
    assert c.shares["posterior"].text().startswith(
        "[P = 80 % [71, 88] %, n_eff 96](#what-the-papers-tables-imply)")
    assert ANCHORS["posterior"] == "#what-the-papers-tables-imply"  # "## What the paper's tables imply"
    assert a.verdict == "open (no study decides it)"  # its posterior is the tables'
    assert c.verdict == "reproduced"  # the only interval is the posterior's
    assert posterior_of(b).reason == "decided on no particle"
    assert errors.shares["posterior"].key == f"versus/{BASELINE}/errors"
    assert errors.verdict.startswith("open: every interval contains ½")
    assert chattering.shares["posterior"].reason == "not in its claims"
    assert dominates.shares["posterior"].reason == dominated.shares["posterior"].reason == "a tuned claim"
    assert chain.shares["sweep"].reason == "no sweep/claims.json"  # no study here
    text = "\n".join(verdict_table_markdown(rows, None))
    header = text.splitlines()[2]
    assert f"| near the paper | {STUDY_TITLES['posterior']} | verdict |" in header
    assert STUDY_TITLES["posterior"] == "given the paper's tables (posterior)"
    line = next(line for line in text.splitlines() if line.startswith("| (c) HOSTSMC"))
    assert line.endswith("| **reproduced** |")
    assert "[P = 80 % [71, 88] %, n_eff 96](#what-the-papers-tables-imply)" in line
    assert "— (decided on no particle)" not in text  # (b)'s posterior is fixed by the tables
    assert "— (a tuned claim)" in text
    assert "Wilson 95 % interval" in text and VERDICT_RULE in text
    forest_plot(rows, tmp_path / "verdicts.png")  # the posterior's markers among the others
    assert (tmp_path / "verdicts.png").stat().st_size > 0


def test_the_posterior_joins_the_other_studies_intervals(tmp_path: Path) -> None:
    # (c) holds in the single run and over the sweep, but its posterior straddles ½: open
    write_claims(tmp_path / "sweep", {"paper/chattering_ranking": {"k": 90, "n": 128,
                                                                   "ci95": [0.62, 0.78]}})
    write_inference(tmp_path, {"claims": {"paper/chattering_ranking": entry(0.5, 0.4, 0.6, 96.0)}})
    verdict = evidence_rows(tmp_path, verdicts(), [], [])[2].verdict
    assert verdict == ("reproduced where decided (over the sweep 90/128 = 70 %); given the "
                       "tables: interval contains ½")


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
    for row in [r for r in rows if r.definition.relation != "front_dominance"]:
        assert posterior_of(row).probability is None
        assert posterior_of(row).reason == reason
    assert f"— ({reason})" in "\n".join(verdict_table_markdown(rows, None))
    forest_plot(rows, tmp_path / "verdicts.png")


def test_a_malformed_claim_entry_is_an_empty_cell(tmp_path: Path) -> None:
    write_inference(tmp_path, {"claims": {"paper/error_ranking": {"probability": 0.7},  # no ci95
                                          "paper/chattering_ranking": "0.7"}})
    rows = evidence_rows(tmp_path, verdicts(), [], [])
    assert posterior_of(rows[0]).reason == "its entry in inference.json unreadable"
    assert rows[2].shares["posterior"].reason == "its entry in inference.json unreadable"


def test_the_posterior_column_reads_what_the_inference_writes(tmp_path: Path) -> None:
    # the claim names the rows ask for are those claims_probabilities decides (the sweep's
    # catalogue), and claim_probability's entry is read as it is written
    from stsmc.pipeline.studies.infer.claims import claim_probability
    from stsmc.pipeline.studies.sweep.claims import claim_catalogue

    weights = {1: 0.5, 2: 0.3, 3: 0.15, 4: 0.05}
    made = claim_probability({1: True, 2: True, 3: False, 4: None}, weights)
    names = [c.name for c in claim_catalogue([BASELINE])]
    write_inference(tmp_path, {"claims": {name: made for name in names}})
    rows = evidence_rows(tmp_path, verdicts(), [], [BASELINE])
    asked = [posterior_of(row).key for row in rows if posterior_of(row).key]
    assert asked == ["paper/error_ranking", "paper/hostsmc_insensitivity", "paper/chattering_ranking",
                     f"versus/{BASELINE}/errors", f"versus/{BASELINE}/chattering"]
    assert set(asked) <= set(names)
    cell = posterior_of(rows[0])
    # 0.8 / 0.95 of the decided weight; JSON round-trips the floats exactly, the share to 1e-12
    assert cell.probability == pytest.approx(0.8 / 0.95, abs=1e-12)
    assert cell.ci95 == tuple(made["ci95"]) and cell.n_eff == made["n_eff"]
    assert cell.ci95[0] < cell.probability < cell.ci95[1]


def test_report_readme_option_refuses_a_missing_file_in_one_line(tmp_path: Path) -> None:
    import subprocess
    import sys

    stsmc = Path(sys.executable).with_name("stsmc")
    done = subprocess.run([str(stsmc), "report", "--out", str(tmp_path / "out"), "--readme",
                           str(tmp_path / "nothing.md")], capture_output=True, text=True,
                          cwd=REPO, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip() == f"error: {tmp_path / 'nothing.md'}: --readme must be an existing file"
    assert not (tmp_path / "out").exists()


def test_a_factor_that_does_not_turn_the_claim_decides_nothing() -> None:
    # its best bin below ½ as well (48 % vs 9 %): the claim fails in both, the factor only
    # moves how often; the verdict is the evidence's, not "depends on" it
    weak = FACTOR.replace("holds in 88 %", "holds in 48 %")
    rows = [Share(147, 512, (0.25, 0.33), link="#x", decided_by=weak), NONE, NONE,
            Posterior(0.37, (0.29, 0.47), 100.0)]
    assert decide(None, rows) == "refuted"
