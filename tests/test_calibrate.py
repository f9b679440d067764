"""`stsmc calibrate` (method §10): a tiny calibration (8 setups × 1 s, 2 of them warm-started
from the committed sweep, 2 sampled round the best) on real Dask worker processes — the same
trials.parquet and runs.parquet bytes with 1 or 2 workers and after SIGINT and --resume, for
TPE and CMA-ES; best.yaml reruns the best setup's cells through `stsmc run`; the distance
against a hand computation; bad input is one line, exit 2, nothing written."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from stsmc.pipeline.analysis import paper
from stsmc.pipeline.studies.calibrate.run import (
    BEST_FILE,
    RUNS_FILE,
    SUMMARY_FILE,
    TRIALS_FILE,
    evaluated,
    read_calibration_table,
)
from tests.conftest import stsmc_in_process
from tests.process_control import interrupt_then_resume

REPO = Path(__file__).resolve().parents[1]
STSMC = Path(sys.executable).with_name("stsmc")
SWEEP = REPO / "results" / "sweep" / "runs.parquet"
# the sweep's space: its warm start from the committed sweep (the inference's space has none)
TINY = {"trials": 8, "batch": 4, "duration": 1.0, "warm_start": 2, "around": 2, "space": "sweep"}


def tiny_params(folder: Path, **changes) -> Path:
    data = yaml.safe_load((REPO / "params.yaml").read_text(encoding="utf-8"))
    data["calibrate"].update({**TINY, **changes})
    path = folder / "params.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def calibrate_args(params: Path, out: Path, *extra: str | Path) -> list[str]:
    return [str(STSMC), "calibrate", "-p", str(params), "--sweep", str(SWEEP), "--out", str(out),
            "-q", *[str(x) for x in extra]]


def run_cli(*args: str | Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, cwd="/",
                          timeout=timeout, check=False)


def parts(out: Path) -> list[Path]:
    return sorted((out / "parts").glob("trial-*.parquet")) if (out / "parts").is_dir() else []


@pytest.fixture(scope="module")
def study(tmp_path_factory, shared_cluster) -> tuple[Path, Path]:
    """(params, out) of the uninterrupted tiny TPE calibration on 2 worker processes (the
    session's shared cluster)."""
    folder = tmp_path_factory.mktemp("calibrate")
    params = tiny_params(folder)
    out = folder / "two-workers"
    done = run_cli(*calibrate_args(params, out, *shared_cluster))
    assert done.returncode == 0, done.stderr
    return params, out


def same_tables(a: Path, b: Path) -> None:
    for name in (TRIALS_FILE, RUNS_FILE):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


@pytest.mark.slow
def test_tiny_calibration_writes_every_setup_and_its_summary(study) -> None:
    _, out = study
    trials, metadata = read_calibration_table(out / TRIALS_FILE)
    runs, _ = read_calibration_table(out / RUNS_FILE)
    assert list(trials.trial) == list(range(TINY["trials"] + TINY["around"]))
    assert list(trials.origin) == ["warm_start"] * 2 + ["search"] * 6 + ["around"] * 2
    # six paired runs per setup, in the sweep's columns, keyed by the trial number
    assert len(runs) == 6 * len(trials) and not runs.duplicated(["scenario", "controller",
                                                                  "condition"]).any()
    from stsmc.pipeline.studies.sweep.paper_distance import paper_distances
    from stsmc.pipeline.studies.sweep.table import read_sweep_table, scenario_runs

    nearest = paper_distances(scenario_runs(read_sweep_table(SWEEP)))[:2]
    assert metadata["warm_start"] == [{"scenario": d.scenario, "sweep_distance": d.distance}
                                      for d in nearest]  # the committed sweep's nearest two
    summary = json.loads((out / SUMMARY_FILE).read_text())
    search = trials[trials.origin != "around"]
    assert summary["best"]["distance"] == pytest.approx(search.distance.min(), rel=0, abs=0)
    assert summary["trials_used"] == TINY["trials"]
    assert summary["best_so_far"][-1] == summary["best"]["distance"]
    # the cells are the trial's, with the paper's beside them
    row = trials[trials.trial == summary["best"]["trial"]].iloc[0]
    cell = summary["best"]["cells"]["rms_error_m/hostsmc/uncertain"]
    assert cell["ours"] == row["rms_error_m_hostsmc_uncertain"]
    assert cell["paper"] == paper.PAPER_RMS_ERROR_M["hostsmc"]["uncertain"]
    claims = json.loads((out / "claims.json").read_text())
    assert claims["around_best"]["trials"] == [8, 9]
    assert "paper/error_ranking" in claims["around_best"]["claims"]
    assert sorted(p.name for p in (out / "figures").iterdir()) == [
        "distance_by_trial.png", "position_error_certain.png", "position_error_uncertain.png"]
    assert (out / "tables" / "table1_rms_error_calibrated.md").is_file()
    assert not (out / "parts").exists()


@pytest.mark.slow
def test_one_worker_sigint_then_resume_gives_the_same_bytes(study, tmp_path) -> None:
    """On 1 worker process, interrupted inside the first search batch and resumed (on 1 worker
    again), without figures: the tables of the uninterrupted run on 2 workers, with figures —
    what a worker count, a resume and --no-figures leave the same, in one calibration."""
    params, reference = study
    out = tmp_path / "interrupted"

    def stopped(stderr: str) -> None:
        assert not (out / TRIALS_FILE).exists()

    # past the warm start, inside the first search batch
    interrupt_then_resume(calibrate_args(params, out, "--workers", "1", "--no-figures"),
                          lambda: run_cli(*calibrate_args(params, out, "--workers", "1", "--resume",
                                                          "--no-figures")),
                          lambda: len(parts(out)), 4, "4 finished setups", stopped=stopped)
    same_tables(out, reference)
    assert (reference / "figures").is_dir() and not (out / "figures").exists()


@pytest.mark.slow
def test_cmaes_is_the_same_for_one_and_two_workers(tmp_path, shared_cluster) -> None:
    # 1: a local cluster of one worker process; 2: the session's shared cluster of two
    params = tiny_params(tmp_path, sampler="cmaes", duration=0.5)
    for workers, where in (("1", ("--workers", "1")), ("2", shared_cluster)):
        done = run_cli(*calibrate_args(params, tmp_path / workers, *where, "--no-figures"))
        assert done.returncode == 0, done.stderr
    same_tables(tmp_path / "1", tmp_path / "2")
    trials, _ = read_calibration_table(tmp_path / "1" / TRIALS_FILE)
    searched = trials[trials.origin == "search"].filter(like="u_").to_numpy()
    assert len(np.unique(searched, axis=0)) == len(searched)  # CMA-ES proposed distinct setups


@pytest.mark.slow
def test_best_yaml_reruns_its_cells_through_stsmc_run(study, tmp_path) -> None:
    from stsmc.pipeline.analysis.metrics import run_metrics
    from stsmc.pipeline.io.logs import read_run_logs

    _, out = study
    summary = json.loads((out / SUMMARY_FILE).read_text())
    logs = tmp_path / "logs"
    done = run_cli(STSMC, "run", "--params", out / BEST_FILE, "--out", logs, "-q")
    assert done.returncode == 0, done.stderr
    params = yaml.safe_load((out / BEST_FILE).read_text())
    found = 0
    for log in read_run_logs(logs):
        metrics = run_metrics(log, chattering_cutoff_hz=params["report"]["chattering_cutoff_hz"],
                              reaching_band=params["report"]["reaching_band"],
                              steady_state_from_s=params["report"]["steady_state_from_s"])
        controller, condition = log.metadata["controller"], log.metadata["condition"]
        for metric in ("rms_error_m", "average_error_m"):
            cell = summary["best"]["cells"][f"{metric}/{controller}/{condition}"]
            # the same runs (logged as JSON floats, read back exactly): equal to round-off
            assert metrics[metric] == pytest.approx(cell["ours"], rel=1e-12, abs=0)
            found += 1
    assert found == 12


def test_distance_against_a_hand_computation() -> None:
    """Made-up cells: every cell ×2 of the paper's but HOSTSMC certain RMS ×0.5 → distance
    ln 2 (all |ln ratio| = ln 2); one run diverged → +∞ and the trial's status."""
    rows = []
    for controller in ("tsmc", "esmc", "hostsmc"):
        for condition in ("certain", "uncertain"):
            factor = 0.5 if (controller, condition) == ("hostsmc", "certain") else 2.0
            rows.append({
                "scenario": 7, "controller": controller, "condition": condition, "status": "ok",
                "message": None,
                "rms_error_m": factor * paper.PAPER_RMS_ERROR_M[controller][condition],
                "average_error_m": 2.0 * paper.PAPER_AVERAGE_ERROR_M[controller][condition],
            })
    found = evaluated(7, "search", {}, rows)
    assert found.status == "ok"
    assert found.distance == pytest.approx(math.log(2.0), rel=1e-15)  # round-off of 12 logs
    assert found.worst_factor == pytest.approx(2.0, rel=1e-15)
    # a tighter case: ln ratios (ln 3, 0 × 11) → sqrt(ln² 3 / 12)
    rows_b = [dict(r) for r in rows]
    for row in rows_b:
        row["rms_error_m"] = paper.PAPER_RMS_ERROR_M[row["controller"]][row["condition"]]
        row["average_error_m"] = paper.PAPER_AVERAGE_ERROR_M[row["controller"]][row["condition"]]
    rows_b[0]["rms_error_m"] *= 3.0
    assert evaluated(7, "search", {}, rows_b).distance == pytest.approx(
        math.sqrt(math.log(3.0) ** 2 / 12), rel=1e-14)
    rows_b[3]["status"], rows_b[3]["message"] = "diverged", "|q − q_d| > 3 rad at t = 0.4 s"
    unusable = evaluated(7, "search", {}, rows_b)
    assert unusable.status == "diverged" and math.isinf(unusable.distance)
    assert unusable.message.startswith("|q − q_d|")


@pytest.mark.parametrize(
    ("changes", "extra", "message"),
    [
        ({}, ("--trials", "0"), "--trials must be a positive"),
        ({}, ("--fix", "alpha=3"), "calibrate.fixed.alpha: unknown factor"),
        ({"fixed": {"control_period": 0.003}}, (), "is not one of 0.0005, 0.001, 0.002"),
        ({}, ("--fix", "payload_mass=9"), "is not a number in [0, 5]"),
        ({}, ("--sampler", "nsga"), "calibrate.sampler must be one of: tpe, cmaes"),
        ({}, ("--sweep", "/nonexistent/runs.parquet"), "no sweep table for the warm start"),
    ],
    ids=["trials-0", "unknown-factor", "fixed-not-a-choice", "fixed-out-of-range",
         "unknown-sampler", "no-sweep-table"],
)
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, changes, extra, message) -> None:
    params = tiny_params(tmp_path, **changes)
    out = tmp_path / "out"
    done = stsmc_in_process(*calibrate_args(params, out, *extra)[1:])
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and message in done.stderr, done.stderr
    assert not out.exists()


@pytest.mark.slow
def test_report_has_nearest_the_paper_from_the_calibration(study, short_logs, tmp_path) -> None:
    params, out = study
    report = tmp_path / "report"
    done = run_cli(STSMC, "report", "-p", params, "--logs", short_logs, "--out", report,
                   "--calibration", out / SUMMARY_FILE, "--no-figures")  # report.md is read
    assert done.returncode == 0, done.stderr
    text = (report / "report.md").read_text()
    section = text[text.index("## Nearest the paper"):]
    summary = json.loads((out / SUMMARY_FILE).read_text())
    assert f"**{summary['best']['distance']:.3f}**" in section
    assert "| TSMC (SMC) | certain | 0.07653 |" in section  # the paper's cell beside ours
    assert "(a) HOSTSMC < ESMC < TSMC: RMS and average error" in section
    # made with other parameters (here: another calibrate seed): one line, exit 2
    other = tiny_params(tmp_path, seed=7)
    refused = run_cli(STSMC, "report", "-p", other, "--logs", short_logs, "--out",
                      tmp_path / "other", "--calibration", out / SUMMARY_FILE)
    assert refused.returncode == 2 and "a calibration of other parameters" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1


def test_the_setup_in_words_names_the_mechanisms_when_the_setup_has_them() -> None:
    """A setup without the mechanisms' factors (the committed calibration's) reads as before; one
    with them (the inference's) names the run's length, the delay, the lag and each α."""
    from stsmc.pipeline.studies.calibrate.analysis import setup_text

    row = {**{f"initial_error_j{j}": 0.1 for j in range(1, 7)}, "initial_error": 0.1,
           "reference_family": "sinusoid", "amplitude_scale": 1.0, "reference_frequency": 0.25,
           "noise_std": 0.0, "torque_limit": "none", "sliding_slope": 2.0, "gamma_margin": 1.5,
           "rate_margin": 1.5, "tsmc_gain_margin": 2.0, "esmc_gain_margin": 2.0,
           "hostsmc_gain_margin": 2.0, "hostsmc_rule": "eq27", "observer_accuracy": 2.0,
           "control_period": 0.001, "payload_mass": 1.0, "payload_radius": 0.05,
           "link_mass_scale": 1.0, "friction_scale": 1.0, "coulomb_smoothing_velocity": 0.01,
           "disturbance_scale": 1.0, "quantization": "none"}
    plain = setup_text({**row, "duration": math.nan, "actuator_lag": None})  # absent factors
    assert plain == setup_text(row) and "α = 2 1/s" in plain and "runs" not in plain
    text = setup_text({**row, "duration": 2.5, "computation_delay": 2, "actuator_lag": 0.005,
                       "tsmc_sliding_slope": 0.3, "esmc_sliding_slope": 0.5,
                       "hostsmc_sliding_slope": 0.7})
    assert "Ts = 1 ms; 2.5 s runs; computation delay 2 samples; actuator lag 5 ms;" in text
    assert "α = TSMC 0.3, ESMC 0.5, HOSTSMC 0.7 1/s (the baselines' 2)" in text
    assert "no actuator lag" in setup_text({**row, "actuator_lag": 5e-5})  # below 1e-4 s: none


@pytest.fixture(scope="module")
def separating_setup():
    """A setup whose runs leave the twin's trajectory on Drake: scenario 121 of the default
    sweep at 8 s (three certain runs' q part from the twin's at 5.7–6.2 s, through a switching
    decision taken the other way; the cells then differ by ≈ 4e-5 relative, beyond
    REPRODUCE_RTOL), and its six runs' cells on the twin."""
    from stsmc.pipeline.config import load_params, with_duration
    from stsmc.pipeline.studies.calibrate.rerun import rerun
    from stsmc.pipeline.studies.scenarios import scenario

    params = load_params(Path(__file__).resolve().parents[1] / "params.yaml")
    setup = with_duration(scenario(params, 121).params, 8.0)
    return params, setup, rerun(setup, params.report, engine="compiled")["cells"]


@pytest.mark.slow
def test_best_yaml_check_of_a_twin_study_reports_runs_that_leave_the_trajectory(separating_setup) -> None:
    """A twin study's best setup whose Drake runs separate is reproduced on the twin exactly
    and, on Drake, judged by the Drake check's rule: the separated runs' cells are reported,
    not judged (the old rule — every Drake cell within 1e-6 of the twin's — failed here)."""
    from stsmc.pipeline.studies.calibrate.rerun import (
        REPRODUCE_RTOL,
        rerun_and_check,
        rerun_text,
    )

    params, setup, twin_cells = separating_setup
    again = rerun_and_check(twin_cells, setup, params.report, engine="compiled",
                            study="calibration", unit="trial")
    check = again["check"]
    assert check["largest_relative_difference"] == 0.0  # the same runs on the same engine
    assert "hostsmc/certain" in check["separated_runs"]
    assert all(5.0 < t < 8.0 for t in check["separated_runs"].values())
    assert check["drake_largest_relative_difference"] > REPRODUCE_RTOL  # what the old rule refused
    # both cells of every separated run, and no other, are reported with Drake's values
    assert {"/".join(c.split("/")[1:]) for c in check["drake_cells_of_separated_runs"]} == set(
        check["separated_runs"])
    assert len(check["drake_cells_of_separated_runs"]) == 2 * len(check["separated_runs"])
    # the cells returned are Drake's (what `stsmc run --params best.yaml` gives)
    for cell, value in again["cells"].items():
        run = f"{cell[1]}/{cell[2]}"
        if run not in check["separated_runs"]:
            assert math.isclose(value, twin_cells[cell], rel_tol=REPRODUCE_RTOL, abs_tol=0.0)
    assert "left the twin's trajectory" in rerun_text(check)


@pytest.mark.slow
def test_best_yaml_check_fails_in_one_line_when_the_study_engine_does_not_reproduce(
        separating_setup) -> None:
    """A stored cell 1e-5 away from what its own engine gives again is a StudyError naming the
    cell: REPRODUCE_RTOL (1e-6) is ten times tighter than the change."""
    from stsmc.pipeline.studies.calibrate.rerun import rerun_and_check
    from stsmc.pipeline.studies.parts import StudyError

    params, setup, twin_cells = separating_setup
    cell = ("rms_error_m", "esmc", "uncertain")
    stored = {**twin_cells, cell: twin_cells[cell] * (1 + 1e-5)}
    with pytest.raises(StudyError, match=r"on the study's engine \(compiled\) gives "
                                         r"rms_error_m/esmc/uncertain = .*: not reproduced"):
        rerun_and_check(stored, setup, params.report, engine="compiled", study="calibration",
                        unit="trial")


@pytest.mark.slow
def test_the_tables_are_stamped_with_the_code_they_ran_not_a_commit_made_meanwhile(
        monkeypatch, tmp_path, shared_cluster) -> None:
    """The source revision is read when the calibration starts (as the tune's): a source commit
    made while its setups run (here: the revision changes once the first is done) must not
    stamp its tables."""
    from stsmc.pipeline.config import load_params
    from stsmc.pipeline.io import provenance
    from stsmc.pipeline.studies.calibrate.run import run_calibration

    current = {"revision": "the-code-it-ran"}
    monkeypatch.setattr(provenance, "source_revision", lambda: current["revision"])

    def progress(done: int, total: int) -> None:
        current["revision"] = "committed-meanwhile"

    params = load_params(tiny_params(tmp_path, trials=4, warm_start=0, around=0))
    run_calibration(params, out=tmp_path / "calibration", sweep_runs=SWEEP,
                    scheduler=shared_cluster[1], progress=progress, drake_check=2)
    assert current["revision"] == "committed-meanwhile"  # the setups did report progress
    for name in (TRIALS_FILE, RUNS_FILE):
        _, metadata = read_calibration_table(tmp_path / "calibration" / name)
        assert metadata["git_revision"] == "the-code-it-ran", name
