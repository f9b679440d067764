"""Exact early rejection in `stsmc infer` (`pipeline/studies/infer/early.py`, method §13's cost).

The bounds against the exact distance on committed setups; the checks of a tiny inference
(population 4, 2 generations and the resample-move, 1 s runs) with and without early
rejection: the same particles, weights, ε schedule and files, every recorded lower bound below
the exact distance of the same proposal and above its generation's ε, and runs saved. The two
inferences are tests/test_infer.py's (its reference run is one of them), which runs these checks."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from tests.test_infer import (
    POSTERIOR_FILES,
    stored_populations,
)

REPO = Path(__file__).resolve().parents[1]


def test_the_partial_sums_bound_the_distance_on_committed_setups() -> None:
    """Every prefix of RUN_ORDER's runs of the calibration's 300 setups: the partial distance
    √(partial/12) is at most the setup's distance (`sweep.paper_distance`), and all six give it
    to round-off (1e-12 relative: the same 12 terms summed in another order)."""
    from stsmc.pipeline.studies.calibrate.run import evaluated
    from stsmc.pipeline.studies.infer.early import RUN_ORDER, EarlyRejection

    frame = pd.read_parquet(REPO / "results/calibration/runs.parquet")
    frame = frame[frame.controller.isin(["tsmc", "esmc", "hostsmc"])]
    checked = 0
    for trial, rows in frame.groupby("scenario"):
        exact = evaluated(int(trial), "calibration", {}, rows).distance
        if not math.isfinite(exact):
            continue
        early = EarlyRejection(math.inf)
        for controller, condition in RUN_ORDER:
            row = rows[(rows.controller == controller) & (rows.condition == condition)].iloc[0]
            early.add_run(controller, condition, row.status, row.to_dict())
            assert math.sqrt(early.partial / 12) <= exact * (1 + 1e-12)
        assert math.isclose(math.sqrt(early.partial / 12), exact, rel_tol=1e-12)
        checked += 1
    assert checked > 250


def check_same_but_the_cost(early: Path, full: Path) -> None:
    """The same stored generations (particles, weights, distances, ε, pyabc's counts), the same
    evaluations recorded, the same bytes of every posterior file; each proposal's distance the
    same unless marked a bound, and then below the exact one (1e-12 relative: round-off of the
    same terms) and above its generation's ε (so rejected); some runs skipped and some stopped
    within (else the test tests nothing)."""
    from stsmc.pipeline.studies.infer.history import evaluation_records, generation_records

    assert stored_populations(early / "history.db") == stored_populations(full / "history.db")
    assert generation_records(early / "history.db") == generation_records(full / "history.db")
    for name in POSTERIOR_FILES:
        if "generations" not in name and name != "inference.json":  # they count the runs saved
            assert (early / name).read_bytes() == (full / name).read_bytes(), name
    import json

    def posterior_part(folder: Path) -> dict:
        document = json.loads((folder / "inference.json").read_text())
        return {k: document[k] for k in ("posterior", "best", "claims", "marginals")}

    assert posterior_part(early) == posterior_part(full)
    import pyabc

    from stsmc.pipeline.studies.infer.history import database_url

    epsilon = {int(r.t): float(r.epsilon) for r in pyabc.History(
        database_url(early / "history.db"), create=False).get_all_populations().itertuples()}
    exact = {e["key"]: e for e in evaluation_records(full / "history.db")}
    bounded = evaluation_records(early / "history.db")
    assert [e["key"] for e in bounded] == sorted(exact)
    assert not any(e["bound"] for e in exact.values())
    for entry in bounded:
        truth = exact[entry["key"]]["distance"]
        if entry["bound"]:
            assert entry["distance"] <= truth * (1 + 1e-12) and entry["distance"] > epsilon[entry["t"]]
        else:
            assert entry["distance"] == truth
    skipped = sum(e["costs"]["runs_skipped"] for e in bounded)
    stopped = sum(e["costs"]["runs_stopped"] for e in bounded)
    assert skipped > 0 and stopped > 0
    assert sum(e["costs"]["saved_s"] for e in bounded) > 0


def check_the_counts_and_the_tightening(early: Path) -> None:
    """inference.json's generations carry the history's recorded costs (the runs saved are the
    skipped ones; every run started is counted once), the claims the tables do not fix are at 4
    thresholds (the first the final ε, the others tighter), and the shared sliding_slope — read
    by no paper controller when each has its own α — is shown as one the distance cannot
    depend on, never identified."""
    import json

    from stsmc.pipeline.studies.infer.history import evaluation_records

    summary = json.loads((early / "inference.json").read_text())
    records = evaluation_records(early / "history.db")
    for row in summary["generations"]:
        mine = [e["costs"] for e in records if e["t"] == row["generation"]]
        assert row["runs_saved"] == sum(c["runs_skipped"] for c in mine)
        assert row["runs"] == sum(c["runs"] + c["runs_stopped"] for c in mine)
        assert row["runs"] + row["runs_saved"] == 6 * row["evaluated"]
        if row.get("move"):  # the resample-move: its proposals, those simulated of them
            assert row["evaluated_past_population"] == 0
            assert row["proposed"] == row["move"]["proposals"] >= row["evaluated"]
        else:
            assert row["evaluated_past_population"] == row["evaluated"] - row["proposed"] >= 0
        assert row["wall_s"] > 0  # from the session's start (recorded) or the last generation
    assert summary["runs_spent"] == sum(r["runs"] for r in summary["generations"])
    assert summary["runs_saved"] > 0
    tightening = summary["claims_as_epsilon_tightens"]
    limits = tightening["thresholds"]
    assert len(limits) == 4 and limits[0] == summary["posterior"]["epsilon"]
    assert all(b <= a for a, b in zip(limits, limits[1:], strict=False))
    fixed = {n for n, e in summary["claims"].items() if e["fixed_by_tables"]}
    assert "paper/error_ranking" in fixed and "paper/hostsmc_insensitivity" in fixed
    assert "paper/chattering_ranking" not in fixed and "paper/error_ranking/steady" not in fixed
    assert set(tightening["claims"]) == set(summary["claims"]) - fixed
    margins = summary["marginals"]
    assert margins["inert"] == ["sliding_slope"]
    assert not margins["factors"]["sliding_slope"]["identified"]
    assert (early / "figures" / "claims_as_epsilon_tightens.png").is_file()


def test_the_family_threshold_of_34_uninformative_dimensions() -> None:
    """Equal weights, n = 128, 34 continuous dimensions: the simulated 95th percentile of the
    largest KS distance against the asymptotic one, √(ln(2·34/0.05)/(2n)) = 0.168 (each D's tail
    2 exp(−2 n x²), the 34 nearly independent); within 5 % (the asymptotic tail's error at n =
    128 and the percentile's Monte Carlo error over 2 000 draws, ≈ 1–2 % each)."""
    import numpy as np

    from stsmc.pipeline.studies.infer.posterior import null_threshold

    expected = math.sqrt(math.log(2 * 34 / 0.05) / (2 * 128))
    assert math.isclose(null_threshold(np.ones(128), [None] * 34), expected, rel_tol=0.05)
    # a choice of 2 bins can be no farther from its prior than a continuous coordinate
    assert null_threshold(np.ones(128), [2] * 34) <= null_threshold(np.ones(128), [None] * 34)


def test_resume_across_code_takes_a_change_of_code_alone(tmp_path) -> None:
    from stsmc.pipeline.studies.infer.history import (
        code_history,
        open_history,
        read_identity,
        write_identity,
    )
    from stsmc.pipeline.studies.parts import StudyError

    path = tmp_path / "h.db"
    write_identity(path, {"source_hash": "a", "infer_hash": "x"})
    with pytest.raises(StudyError, match="source_hash"):
        open_history(path, {"source_hash": "b", "infer_hash": "x"}, resume=True)
    with pytest.raises(StudyError, match="infer_hash"):
        open_history(path, {"source_hash": "b", "infer_hash": "y"}, resume=True, across_code=True)
    assert open_history(path, {"source_hash": "b", "infer_hash": "x"}, resume=True,
                        across_code=True, check_only=True)
    assert read_identity(path)["source_hash"] == "a"  # check_only wrote nothing
    assert open_history(path, {"source_hash": "b", "infer_hash": "x"}, resume=True, across_code=True)
    assert read_identity(path) == {"source_hash": "b", "infer_hash": "x"}
    assert code_history(path) == ["a"]
    assert open_history(path, {"source_hash": "b", "infer_hash": "x"}, resume=True)


def test_parts_across_code_are_kept_only_when_the_code_alone_differs(tmp_path) -> None:
    """A part made by other code is another study's (refused on --resume) unless the store
    takes a change of code (`across_code`), and then only if nothing else differs."""
    from stsmc.pipeline.studies.parts import JsonFormat, PartStore, StudyError

    def store(identity):
        return PartStore(tmp_path, identity, format=JsonFormat(), task="setup", study="inference")

    store({"source_hash": "a", "infer_hash": "x"}).add(7, {"d": 1.5})
    with pytest.raises(StudyError, match="another inference"):
        store({"source_hash": "b", "infer_hash": "x"}).finished(resume=True)
    later = store({"source_hash": "b", "infer_hash": "x"})
    later.across_code = "source_hash"
    assert later.finished(resume=True) == {7: {"d": 1.5}}
    other = store({"source_hash": "b", "infer_hash": "y"})
    other.across_code = "source_hash"
    with pytest.raises(StudyError, match="another inference"):
        other.finished(resume=True)


def test_a_calibration_of_another_space_is_not_placed(tmp_path) -> None:
    """--calibration with a calibration of another space (`calibrate.space: sweep`: no
    coordinate of the inference's own factors) says so instead of failing the analysis."""
    from stsmc.pipeline.studies.infer.calibration import calibration_comparison

    trials = pd.read_parquet(REPO / "results/calibration/trials.parquet").drop(
        columns=["u_duration"])
    trials.to_parquet(tmp_path / "trials.parquet")
    found = calibration_comparison(None, None, {}, ["duration"], tmp_path / "trials.parquet", 0.5)
    assert found == {"not_comparable": "the calibration is not of this space (no u_duration)"}
