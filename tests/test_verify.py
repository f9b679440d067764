"""`stsmc verify`: the committed studies re-evaluated on a seeded sample with the current code;
the text numbers and figures that must not show last-bit differences between CPUs; the
committed files compared with git HEAD beyond the revision stamps."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from stsmc.cli.main import app
from stsmc.pipeline.analysis.metrics import (
    TEXT_SIGNIFICANT_DIGITS,
    metrics_json_text,
    round_significant,
)
from stsmc.pipeline.analysis.regression import load_tolerances
from stsmc.pipeline.config import load_params
from stsmc.pipeline.studies.verification.against_head import changes_beyond_stamps
from stsmc.pipeline.studies.verification.compare import Unit, compare_documents, compare_rows
from stsmc.pipeline.studies.verification.units import sample_indices, sweep_units

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "results"
TOLERANCES = load_tolerances(RESULTS / "tolerances.yaml")


def invoke(*args: str):
    return CliRunner().invoke(app, ["verify", "--params", str(REPO / "params.yaml"),
                                    "--results", str(RESULTS), "--tolerances",
                                    str(RESULTS / "tolerances.yaml"), *args])


# --------------------------------------------------------------------------------- the committed studies


@pytest.mark.slow
def test_the_committed_studies_hold_with_this_code(shared_cluster) -> None:
    # one unit of each study, evaluated on 2 workers (the session's shared cluster): the
    # staleness test.
    # A refactor passes it; a change that moves a number fails it (the next tests).
    # The inference (its DVC stage frozen, committed by `make infer`) is in it once committed;
    # a tiny one is verified in test_infer.py.
    inference = (RESULTS / "inference" / "runs.parquet").is_file()
    result = invoke("--sweep", "1", "--tune", "2", "--calibration", "1",
                    "--inference", "1" if inference else "0", *shared_cluster, "--quiet")
    assert result.exit_code == 0, result.output
    assert "verify passed" in result.output
    studies = ["sweep", "tune", "calibration", "tune analysis", "calibration analysis"]
    for study in studies + (["inference", "inference analysis"] if inference else []):
        assert f"{study} (computed at " in result.output, study


@pytest.fixture(scope="module")
def sweep_unit() -> Unit:
    params = load_params(REPO / "params.yaml")
    units, _ = sweep_units(params, RESULTS / "sweep" / "runs.parquet", 1, seed=0)
    return units[0]


def test_the_unit_as_committed_compares_bit_identical(sweep_unit: Unit) -> None:
    rows = sweep_unit.committed.to_dict("records")
    compared, identical, differences = compare_rows(sweep_unit, rows, TOLERANCES)
    assert compared > 1000 and identical == compared and differences == []


@pytest.mark.slow  # a committed sweep scenario simulated again
def test_a_changed_law_is_caught(sweep_unit: Unit, monkeypatch) -> None:
    # HOSTSMC's law with its root gain 1 % larger (everything else as committed): the scenario
    # evaluated in this process must differ beyond tolerance in HOSTSMC's rows, and only there
    import stsmc.pipeline.control.design as design

    resolve = design.resolve_gains

    def changed(params, *args, **kwargs):
        gains = resolve(params, *args, **kwargs)
        gains["hostsmc"]["root_gain"] = [1.01 * k for k in gains["hostsmc"]["root_gain"]]
        return gains

    monkeypatch.setattr(design, "resolve_gains", changed)
    fresh = sweep_unit.task.function(*sweep_unit.task.args)
    _, _, differences = compare_rows(sweep_unit, fresh, TOLERANCES)
    beyond = [d for d in differences if d.beyond]
    assert beyond, "a 1 % larger HOSTSMC gain went unnoticed"
    # the gain is a column of every row of the scenario; the runs' metrics move in HOSTSMC's
    assert {d.column for d in beyond if d.column.startswith("gain_")} == {
        f"gain_hostsmc_root_gain_j{j}" for j in range(1, 7)}
    assert {d.row.split("/")[1] for d in beyond if not d.column.startswith("gain_")} == {"hostsmc"}
    assert any(d.column == "rms_error_m" for d in beyond)
    assert "sweep scenario" in str(beyond[0])


def test_a_missing_value_and_a_changed_string_are_differences(sweep_unit: Unit) -> None:
    rows = sweep_unit.committed.to_dict("records")
    rows[0] = {**rows[0], "status": "diverged", "git_revision": "0123456789ab"}
    del rows[1]["rms_error_m"]
    _, _, differences = compare_rows(sweep_unit, rows, TOLERANCES)
    # the revision is a stamp, never compared; the status and the missing metric are
    assert sorted(d.column for d in differences) == ["rms_error_m", "status"]
    assert all(d.beyond for d in differences)


def test_a_switching_sensitive_metric_is_judged_only_on_the_same_trajectory(
        sweep_unit: Unit) -> None:
    # another CPU: the whole-run RMS differs in its last bits and the final error (one sample of
    # the chattering) by 60 % — reported as switching-sensitive, not a failure; the same final
    # error on a bit-identical trajectory is the code's doing — a failure
    rows = sweep_unit.committed.to_dict("records")
    first = rows[0]
    other_cpu = [{**first, "rms_error_m": first["rms_error_m"] * (1 + 1e-13),
                  "final_error_m": first["final_error_m"] * 1.6}, *rows[1:]]
    _, _, differences = compare_rows(sweep_unit, other_cpu, TOLERANCES)
    final = next(d for d in differences if d.column == "final_error_m")
    assert final.sensitive and not final.beyond
    assert not any(d.beyond for d in differences)
    same_trajectory = [{**first, "final_error_m": first["final_error_m"] * 1.6}, *rows[1:]]
    _, _, differences = compare_rows(sweep_unit, same_trajectory, TOLERANCES)
    assert [d.column for d in differences if d.beyond] == ["final_error_m"]
    # a whole-run metric beyond tolerance fails whatever the trajectory
    moved = [{**first, "rms_error_m": first["rms_error_m"] * 1.01}, *rows[1:]]
    _, _, differences = compare_rows(sweep_unit, moved, TOLERANCES)
    assert [d.column for d in differences if d.beyond] == ["rms_error_m"]


def test_the_sample_is_seeded_and_distinct() -> None:
    first = sample_indices(0, "sweep", 5, 128)
    assert first == sample_indices(0, "sweep", 5, 128)
    assert len(set(first)) == 5 and all(0 <= i < 128 for i in first)
    assert first != sample_indices(1, "sweep", 5, 128)
    assert sample_indices(0, "sweep", 10, 3) == [0, 1, 2]


def test_documents_compare_leaf_by_leaf_within_tolerance() -> None:
    committed = {"a": {"rms_error_m": 1.0, "k": 3}, "provenance": {"git_revision": "0123456789ab"}}
    close = {"a": {"rms_error_m": 1.0 + 1e-6, "k": 3}, "provenance": {"git_revision": "ba9876543210"}}
    compared, identical, differences = compare_documents("x", committed, close, TOLERANCES)
    assert (compared, identical) == (2, 1) and not any(d.beyond for d in differences)
    moved = {"a": {"rms_error_m": 1.01, "k": 3}}
    _, _, differences = compare_documents("x", committed, moved, TOLERANCES)
    assert [d.row for d in differences if d.beyond] == ["a/rms_error_m"]


def test_bad_input_is_one_line(tmp_path: Path) -> None:
    result = invoke("--sweep", "0", "--tune", "0", "--calibration", "0", "--inference", "0")
    assert result.exit_code == 2 and "nothing to verify" in result.output
    result = CliRunner().invoke(app, ["verify", "--params", str(REPO / "params.yaml"),
                                      "--results", str(tmp_path), "--tune", "0",
                                      "--calibration", "0", "--quiet"])
    assert result.exit_code == 1, result.output
    assert "the committed sweep is not there" in result.output
    assert "Traceback" not in result.output
    # a missing study is named like the others, however long it takes to make (the inference)
    result = CliRunner().invoke(app, ["verify", "--params", str(REPO / "params.yaml"),
                                      "--results", str(tmp_path), "--sweep", "0", "--tune", "0",
                                      "--calibration", "0", "--quiet"])
    assert result.exit_code == 1, result.output
    assert result.stderr.strip().splitlines() == [
        f"error: {tmp_path / 'inference'}: the committed inference is not there (nothing to "
        "verify; --inference 0 leaves it out)"]


# --------------------------------------------------------------------------------- text numbers and figures


@pytest.mark.parametrize(("value", "expected"), [
    (0.0037217030322092867, 0.0037217),
    (4.380516590660407e-05, 4.38052e-05),
    (123456789.0, 123457000.0),
    (-0.5, -0.5),
    (0.0, 0.0),
])
def test_round_significant(value: float, expected: float) -> None:
    assert round_significant(value, 6) == expected
    assert math.isinf(round_significant(math.inf, 6))


def test_rounded_metrics_hide_the_last_bits_between_cpus() -> None:
    # two values as two CPUs computed them (seen: up to 5.5e-9 relative) give the same text;
    # the rounding itself is ≤ 5e-6 relative, 200× inside the tightest tolerance (rtol 1e-3)
    a, b = 0.0033561899112021783, 0.0033561899112021735
    assert metrics_json_text({"x": a}, TEXT_SIGNIFICANT_DIGITS) == metrics_json_text(
        {"x": b}, TEXT_SIGNIFICANT_DIGITS)
    assert abs(round_significant(a, TEXT_SIGNIFICANT_DIGITS) - a) <= 5e-6 * abs(a)
    assert 5e-6 * 200 <= 1e-3


@pytest.mark.slow  # every figure rendered twice
@pytest.mark.parametrize("scale", [1e-12, 3e-12, 1e-11])
def test_figures_do_not_follow_the_last_bits_of_the_data(short_logs: Path, tmp_path: Path,
                                                         scale: float) -> None:
    # e_p(t) with every logged position perturbed by ~1e-12 relative (the size of the logs'
    # differences between CPUs): the autoscaled limits move in their last bits, and a spine
    # ending between two pixels is snapped by them; the PNG bytes must not change
    # (freeze_limits: without it, one of these scales changes the bytes)
    import dataclasses

    from stsmc.pipeline.io.logs import read_run_logs
    from stsmc.pipeline.report.figures import position_error_figure, runs_by_condition

    logs = runs_by_condition(read_run_logs(short_logs))["uncertain"]
    rng = np.random.default_rng(1)
    perturbed = {c: dataclasses.replace(log, p=log.p * (1 + scale * rng.standard_normal(log.p.shape)))
                 for c, log in logs.items()}
    position_error_figure(logs, "uncertain", tmp_path / "a.png")
    position_error_figure(perturbed, "uncertain", tmp_path / "b.png")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


# --------------------------------------------------------------------------------- committed files


def git(repo: Path, *args: str) -> bytes:
    return subprocess.run(["git", "-C", str(repo), *args], check=True,
                          capture_output=True).stdout


def test_changes_beyond_stamps(tmp_path: Path) -> None:
    repo = tmp_path / "repo"
    (repo / "results").mkdir(parents=True)
    metrics = repo / "results" / "metrics.json"
    metrics.write_text('{"git_revision": "0123456789ab", "rms_error_m": 0.0037217}\n')
    lock = {"stages": {"simulate@0": {"outs": [{"path": "results/logs/tsmc-certain.mcap",
                                                 "md5": "aa", "size": 1}]},
                       "report": {"outs": [{"path": "results/metrics.json", "md5": "bb"}]}}}
    (repo / "dvc.lock").write_text(yaml.safe_dump(lock))
    git(repo, "init", "-q")
    git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "add", ".")
    git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "init")
    assert changes_beyond_stamps(repo) == []
    # a new revision stamp and a log hashed on another CPU: nothing beyond the stamps
    metrics.write_text('{"git_revision": "ba9876543210+dirty", "rms_error_m": 0.0037217}\n')
    lock["stages"]["simulate@0"]["outs"][0].update(md5="cc", size=2)
    (repo / "dvc.lock").write_text(yaml.safe_dump(lock))
    assert changes_beyond_stamps(repo) == []
    # a number, a report's hash and a new file: each is a change
    metrics.write_text('{"git_revision": "ba9876543210", "rms_error_m": 0.0037218}\n')
    lock["stages"]["report"]["outs"][0]["md5"] = "dd"
    (repo / "dvc.lock").write_text(yaml.safe_dump(lock))
    (repo / "results" / "new.csv").write_text("x\n")
    assert changes_beyond_stamps(repo) == ["dvc.lock", "results/metrics.json",
                                                  "results/new.csv (??)"]


def test_a_study_table_computed_again_is_compared_by_its_values(tmp_path: Path) -> None:
    """A study's Parquet table computed again at another revision (`make results`) differs in
    its bytes but not its values: only the stamps (the git_revision column, the metadata's
    git_revision and source_hash) may change; a value, a NaN's place or a metadata entry may
    not."""
    import math

    import pandas as pd

    from stsmc.pipeline.studies.sweep.run import write_parquet

    repo = tmp_path / "repo"
    (repo / "results").mkdir(parents=True)
    table = repo / "results" / "runs.parquet"

    def write(revision: str, source: str, rms: float, seed: int = 2018) -> None:
        frame = pd.DataFrame({"scenario": [0, 1], "git_revision": [revision] * 2,
                              "rms_error_m": [0.0037217, rms]})
        with table.open("wb") as stream:
            write_parquet(frame, stream, {"git_revision": revision, "source_hash": source,
                                          "sweep": {"seed": seed},
                                          "drake_check": {"git_revision": revision}})

    write("0123456789ab", "aaaaaaaaaaaaaaaa", math.nan)
    git(repo, "init", "-q")
    git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "add", ".")
    git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "init")
    write("ba9876543210", "bbbbbbbbbbbbbbbb", math.nan)  # new stamps, the same values
    assert table.read_bytes() != git(repo, "show", "HEAD:results/runs.parquet")
    assert changes_beyond_stamps(repo) == []
    write("ba9876543210", "bbbbbbbbbbbbbbbb", 0.0041)  # a NaN became a number
    assert changes_beyond_stamps(repo) == ["results/runs.parquet"]
    write("ba9876543210", "bbbbbbbbbbbbbbbb", math.nan, seed=2019)  # the study's parameters
    assert changes_beyond_stamps(repo) == ["results/runs.parquet"]


def test_the_main_job_runs_what_dvc_simulates() -> None:
    # `stsmc reproduce` (params run.controllers × run.conditions) and dvc.yaml's simulate matrix
    # make the same committed single-run results only if they run the same runs
    params = load_params(REPO / "params.yaml")
    matrix = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]["simulate"]["matrix"]
    assert list(params.run.controllers) == matrix["controller"]
    assert list(params.run.conditions) == matrix["condition"]
