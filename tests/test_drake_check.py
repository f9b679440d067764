"""The studies' engines (`pipeline/sim/engines.py`) and the Drake check of a study on the compiled
twin (`pipeline/studies/drake_check/`): the sample's size and seeding, the comparison rule,
the trajectory and claim summaries on hand-built cases, and end to end through `stsmc sweep`,
`stsmc tune` and `stsmc calibrate` (the check in each table's provenance, a check beyond
tolerance one line and exit 1 naming the unit, bad engine options one line and exit 2)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
import yaml

from stsmc.pipeline.config import ParamsError
from stsmc.pipeline.sim.engines import ENGINES, check_engine
from stsmc.pipeline.studies import drake_check as check
from stsmc.pipeline.studies.drake_check.claims import claim_margin
from stsmc.pipeline.studies.drake_check.sampling import KEY_OFFSET
from stsmc.pipeline.studies.drake_check.statistics import TEST_ALPHA, floor_summary, metric_tests
from stsmc.pipeline.studies.drake_check.trajectories import (
    TWIN_PRIME_RUNS,
    trajectory_agreement,
    trajectory_summary,
)
from stsmc.pipeline.studies.parts import Task
from tests.conftest import stsmc

TOLERANCES = {"default": {"rtol": 1e-3, "atol": 1e-12}, "metrics": {},
              "switching_sensitive": ["final_error_m*"]}


# --------------------------------------------------------------------------------- the sample


@pytest.mark.parametrize(("units", "least"), [(1, 1), (2, 2), (10, 2), (100, 2), (101, 3),
                                              (512, 11), (20_000, 400)])
def test_the_least_sample_is_two_percent_and_at_least_two(units, least) -> None:
    assert check.check_size(units) == least
    assert check.check_size(units, units + 5) == units  # never more than there are


def test_a_requested_sample_raises_the_least_never_lowers_it() -> None:
    assert check.check_size(512, 3) == 11 and check.check_size(512, 64) == 64
    with pytest.raises(ParamsError, match=r"^--drake-check must be at least 2 units, got 1$"):
        check.check_size(512, 1)


def test_the_sample_is_a_function_of_seed_study_and_size_alone() -> None:
    first = check.sample_positions(2018, "sweep", 11, 512)
    assert first == check.sample_positions(2018, "sweep", 11, 512)
    assert len(set(first)) == 11 and all(0 <= i < 512 for i in first) and first == sorted(first)
    assert first != check.sample_positions(2019, "sweep", 11, 512)
    assert first != check.sample_positions(2018, "tune", 11, 512)


def test_a_drake_task_is_the_same_call_on_drake_under_its_own_key() -> None:
    task = Task(7, print, ("data", "source", 7, {}, None, "compiled"))
    on_drake = check.drake_task(task, 5)
    assert on_drake.key == KEY_OFFSET + 7 and on_drake.function is print
    # the engine "drake", and the next argument, against_twin, True (appended when absent)
    assert on_drake.args == ("data", "source", 7, {}, None, "drake", True)
    longer = check.drake_task(Task(7, print, ("a", "compiled", False, None)), 1)
    assert longer.args == ("a", "drake", True, None)
    # a study whose own keys pass KEY_OFFSET (the inference's t·10⁷ + j) gives its own offset
    from stsmc.pipeline.studies.infer.abc_smc import KEY_STRIDE
    from stsmc.pipeline.studies.infer.run import DRAKE_CHECK_OFFSET, VERSUS_OFFSET

    proposal = 9 * KEY_STRIDE + 3
    apart = check.drake_task(Task(proposal, print, task.args), 5, DRAKE_CHECK_OFFSET)
    assert apart.key == DRAKE_CHECK_OFFSET + proposal
    assert apart.key > VERSUS_OFFSET + proposal and KEY_OFFSET + 3 == KEY_STRIDE + 3


@pytest.mark.parametrize("engine", ENGINES)
def test_known_engines_pass(engine) -> None:
    assert check_engine(engine) == engine


def test_an_unknown_engine_is_one_line() -> None:
    with pytest.raises(ParamsError, match=r"^unknown engine 'jax': choose one of compiled, drake$"):
        check_engine("jax")


# --------------------------------------------------------------------------------- hand-built cases


def _log(q, sliding, dt=0.001):
    q, sliding = np.asarray(q, dtype=float), np.asarray(sliding, dtype=float)
    return SimpleNamespace(t=np.arange(len(q)) * dt, q=q, sliding=sliding)


def test_trajectories_agree_up_to_the_first_sign_difference_of_s() -> None:
    """Known answer: the sign of S differs first at sample 3 (t = 3 ms); before it the largest
    |Δq| is 2e-12 (sample 2); the 1.0 rad difference after it is not counted."""
    reference = _log([[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.3, 0.3], [0.4, 0.4]],
                     [[1, 1], [1, -1], [1, -1], [-1, -1], [-1, -1]])
    candidate = _log([[0.0, 0.0], [0.1, 0.1 + 1e-12], [0.2 - 2e-12, 0.2], [1.3, 0.3], [0.4, 0.4]],
                     [[1, 1], [1, -1], [1, -1], [1, -1], [-1, -1]])
    gap, first = trajectory_agreement(reference, candidate)
    assert first == pytest.approx(0.003, abs=1e-15)  # exact sample time
    assert gap == pytest.approx(2e-12, rel=1e-3)  # 0.2 − 2e-12 in binary: ~1e-17 off
    same_gap, none = trajectory_agreement(reference, reference)
    assert same_gap == 0.0 and none == math.inf


def _unit(rows):
    return check.CheckUnit("scenario 4", Task(KEY_OFFSET + 4, print, ()), pd.DataFrame(rows),
                           ("controller", "condition"))


ROW = {"controller": "tsmc", "condition": "certain", "status": "ok", "engine": "compiled",
       "rms_error_m": 0.01, "final_error_m": 1e-4}


def test_a_value_beyond_tolerance_fails_the_study_naming_the_unit() -> None:
    unit = _unit([ROW])
    drake = {unit.task.key: [{**ROW, "engine": "drake", "rms_error_m": 0.0102}]}  # 2 %: > 0.1 %
    result = check.compare_units("sweep", [unit], drake, TOLERANCES)
    assert len(result.beyond) == 1 and result.failure is not None
    message = str(result.failure)
    assert "\n" not in message and "scenario 4" in message and "rms_error_m" in message
    assert "--engine drake" in message


def test_within_tolerance_passes_and_the_engine_column_is_not_compared() -> None:
    unit = _unit([ROW])
    drake = {unit.task.key: [{**ROW, "engine": "drake", "rms_error_m": 0.01 * (1 + 1e-9)}]}
    result = check.compare_units("sweep", [unit], drake, TOLERANCES)
    assert result.failure is None and not result.beyond
    assert result.largest.column == "rms_error_m"
    # status, rms_error_m, final_error_m: 3 values (engine is where it ran, not what it gave)
    assert result.values == 3 and result.identical == 2
    provenance = result.provenance()
    assert provenance["units"] == ["scenario 4"] and provenance["beyond_tolerance"] == 0
    assert provenance["largest_difference"]["share_of_allowed"] == pytest.approx(
        1e-11 / (1e-12 + 1e-5), rel=1e-3)


def _ensemble(*values, column="final_error_m", separation=math.inf):
    """A twin′ ensemble (TWIN_PRIME_COLUMN) whose runs give `column` these values."""
    import json

    return json.dumps([{"status": "ok", "separation_s": separation,
                        "first_sign_difference_s": math.inf, "metrics": {column: v}}
                       for v in values])


def test_a_switching_sensitive_value_is_judged_against_the_chaos_floor() -> None:
    """Known answer, on the twin's trajectory: final_error_m 1e-4 on the twin, 3e-4 on Drake
    (beyond its 0.1 %). Twin′ runs spread by 1e-4 allow 10 × 1e-4 = 1e-3 ≥ |Δ| 2e-4: it passes;
    spread by 1e-5 they allow 1e-4 < 2e-4: it fails, one line naming the unit, the run, the
    metric and the floor. In a separated run it is judged by the tests over the sample only."""
    unit = _unit([ROW])
    wide = {**ROW, "rms_error_m": 0.01 * (1 + 1e-9), "final_error_m": 3e-4,
            check.TWIN_PRIME_COLUMN: _ensemble(1e-4, 2e-4, 0.5e-4)}
    result = check.compare_units("sweep", [unit], {unit.task.key: [wide]}, TOLERANCES)
    assert result.failure is None and result.against_floor == 1
    assert result.largest.column == "final_error_m" and result.largest.basis == "floor"
    assert result.largest.allowed == pytest.approx(1e-3, rel=1e-12)  # 10 × 1e-4
    narrow = {**wide, check.TWIN_PRIME_COLUMN: _ensemble(1e-4, 1.1e-4, 0.9e-4)}
    message = str(check.compare_units("sweep", [unit], {unit.task.key: [narrow]},
                                      TOLERANCES).failure)
    assert "\n" not in message and "beyond the chaos floor in scenario 4, tsmc/certain, " \
        "final_error_m" in message and "10 × the spread 1e-05 of 6 twin′ runs" in message
    apart = {**narrow, "twin_separation_s": 2.0}
    result = check.compare_units("sweep", [unit], {unit.task.key: [apart]}, TOLERANCES)
    assert result.failure is None and result.over_sample == 1 and result.against_floor == 0
    # with no ensemble (a check made without one) nothing is allowed beyond the tolerance
    bare = {k: v for k, v in wide.items() if k != check.TWIN_PRIME_COLUMN}
    assert check.compare_units("sweep", [unit], {unit.task.key: [bare]}, TOLERANCES).failure


def test_a_run_that_left_the_twins_trajectory_is_judged_against_the_chaos_floor() -> None:
    """Once q is more than 1e-9 rad apart (an encoder count or a sign of S decided by a last
    bit), a run's metrics agree only statistically: beyond tolerance, they are judged against
    the spread of the twin′ runs — 2 % off passes where twin′ runs spread by 1 % (allowed
    10 %), fails where they spread by 0.1 % (allowed 1 %); on the twin's trajectory it fails."""
    unit = _unit([ROW])
    moved = {**ROW, "engine": "drake", "rms_error_m": 0.0102}  # 2 % off: beyond 0.1 %
    together = {unit.task.key: [{**moved, "twin_separation_s": math.inf}]}
    assert check.compare_units("sweep", [unit], together, TOLERANCES).failure is not None
    spread = _ensemble(0.0101, 0.0099, column="rms_error_m", separation=3.0)
    apart = {unit.task.key: [{**moved, "twin_separation_s": 4.2, "twin_position_difference_rad": 0.0,
                              check.TWIN_PRIME_COLUMN: spread}]}
    result = check.compare_units("sweep", [unit], apart, TOLERANCES)
    assert result.failure is None and not result.beyond and result.against_floor == 1
    assert result.trajectories["separated"] == 1 and result.floor["separated_some_twin_prime"] == 1
    # beyond the floor in one run: counted, not failed alone (twin′ left out: 0 of 2 beyond)
    narrow = _ensemble(0.01001, 0.01, column="rms_error_m", separation=3.0)
    apart = {unit.task.key: [{**moved, "twin_separation_s": 4.2, check.TWIN_PRIME_COLUMN: narrow}]}
    result = check.compare_units("sweep", [unit], apart, TOLERANCES)
    assert result.failure is None and result.floor["beyond_the_floor"] == 1
    assert result.floor["fisher_p"] == pytest.approx(1 / 3, rel=1e-9)  # [[1, 0], [0, 2]]
    # in ten runs of ten scenarios, against 0 of 20 twin′ left out: p = 1/C(30, 10) ≈ 3e-8
    units = [check.CheckUnit(f"scenario {i}", Task(KEY_OFFSET + i, print, ()),
                             pd.DataFrame([ROW]), ("controller", "condition")) for i in range(10)]
    drake = {u.task.key: [{**moved, "twin_separation_s": 4.2, check.TWIN_PRIME_COLUMN: narrow}]
             for u in units}
    result = check.compare_units("sweep", units, drake, TOLERANCES)
    assert result.floor["fisher_p"] == pytest.approx(1 / math.comb(30, 10), rel=1e-6)
    failure = str(result.failure)
    assert "beyond the chaos floor in 10 of 10 whole-run values of separated runs, twin′ left " \
        "out in 0 of 20" in failure and ", tsmc/certain, rms_error_m: twin 0.01" in failure


def test_the_tests_over_the_sample_reject_a_shifted_engine_and_keep_a_fair_one() -> None:
    """Known answers on 40 runs: Drake's values drawn like twin′'s (the same normal spread
    about the twin) are not rejected; Drake shifted by 3 spreads is, by both tests, and the
    failure names the metric, the run with the largest difference and the statistic."""
    rng = np.random.default_rng(7)
    twin = rng.normal(1.0, 0.1, 40)
    fair = {"rms_error_m": [(f"scenario {i}", t + rng.normal(0, 1e-3), t, t + rng.normal(0, 1e-3))
                            for i, t in enumerate(twin)]}
    summary, rejected = metric_tests(fair)
    assert not rejected and summary["tests"] == 2 and summary["smallest_p_holm"] > 0.01
    shifted = {"rms_error_m": [(n, d + 3e-3, t, p) for n, d, t, p in fair["rms_error_m"]]}
    summary, rejected = metric_tests(shifted)
    assert {r["test"] for r in rejected} == {"Mann–Whitney U", "Wilcoxon signed-rank W"}
    result = check.DrakeCheck("sweep", ("scenario 0",), 1, 0, None, 0, (), rejected=rejected)
    message = str(result.failure)
    assert "in rms_error_m over 40 runs (largest in scenario " in message and "p = " in message
    assert "\n" not in message
    # Holm: the adjusted p-values are the raw ones × (tests − rank), made monotone
    assert all(r["p_holm"] >= r["p"] for r in rejected)


def test_drake_leaving_the_twin_more_often_than_the_floor_fails_the_study() -> None:
    """Known answers: the trajectory summary of 5 runs, 4 separated; the floor: Drake separates
    in 8 of 10 runs that twin′₁ does not (p = 0.5⁸ ≈ 0.0039 < 0.01: the check fails), in 5 of
    10 with twin′₁ in the same 5 it is 1."""
    import dataclasses

    def rows(separations):
        return [{"scenario": 3, "controller": "esmc", "condition": "uncertain",
                 "twin_position_difference_rad": 1e-12, "twin_first_sign_difference_s": math.inf,
                 "twin_separation_s": t} for t in separations]

    summary = trajectory_summary(rows([0.5, 1.0, 2.0, 3.0, math.inf]))
    assert summary["runs"] == 5 and summary["following"] == 1 and summary["separated"] == 4
    assert summary["separated_without_a_sign_difference"] == 4
    assert summary["earliest_separation_s"] == 0.5 and summary["median_separation_s"] == 1.5
    assert summary["largest_in"] == "3 esmc uncertain"
    apart = floor_summary([(1.0, [math.inf] * 6)] * 8 + [(math.inf, [math.inf] * 6)] * 2)
    assert apart["separated_drake"] == 8 and apart["separated_twin_prime_1"] == 0
    assert apart["mcnemar_exact_p"] == pytest.approx(0.5 ** 8, rel=1e-12)
    passed = check.DrakeCheck("sweep", ("scenario 3",), 10, 10, None, 0, ())
    message = str(dataclasses.replace(passed, floor=apart).failure)
    assert "Drake in 8 of 10 runs, twin′₁ in 0 (McNemar's exact test" in message
    fair = floor_summary([(1.0, [2.0] * 6)] * 5 + [(math.inf, [math.inf] * 6)] * 5)
    assert fair["mcnemar_exact_p"] == 1.0 and fair["runs_floor_separates_no_later_than_drake"] == 0
    assert dataclasses.replace(passed, floor=fair).failure is None


def test_separation_is_the_first_sample_more_than_1e_9_rad_apart() -> None:
    reference = _log([[0.0], [0.1], [0.2], [0.3]], [[1], [1], [1], [1]])
    candidate = _log([[0.0], [0.1 + 5e-10], [0.2 + 3e-9], [0.3]], [[1], [1], [1], [1]])
    assert check.separation_time(reference, candidate) == pytest.approx(0.002, abs=1e-15)
    assert check.separation_time(reference, reference) == math.inf
    shorter = _log([[0.0], [0.1]], [[1], [1]])  # stopped (diverged) one sample in
    assert check.separation_time(reference, shorter) == pytest.approx(0.001, abs=1e-15)


def test_the_margin_of_a_ranking_is_its_closest_neighbours_log_ratio() -> None:
    from stsmc.pipeline.analysis.claims import Claim

    claim = Claim("ranking", ("rms_error_m",), conditions=("certain",))
    metrics = {"hostsmc": {"certain": {"rms_error_m": 1.0}},
               "esmc": {"certain": {"rms_error_m": 2.0}},
               "tsmc": {"certain": {"rms_error_m": 8.0}}}
    assert claim_margin(claim, metrics, {}) == pytest.approx(math.log(2.0), rel=1e-12)


def test_the_margin_of_insensitivity_is_its_distance_to_the_threshold() -> None:
    from stsmc.pipeline.analysis.claims import HOSTSMC_INSENSITIVITY

    claim = HOSTSMC_INSENSITIVITY.on_metric("rms_error_m")
    metrics = {"hostsmc": {"certain": {"rms_error_m": 1.0}, "uncertain": {"rms_error_m": 1.03}}}
    assert claim_margin(claim, metrics, {}) == pytest.approx(2.0, rel=1e-9)  # |3 − 5| %


# --------------------------------------------------------------------------------- end to end


def _tiny(write_params, **edits):
    return write_params({"sweep.scenarios": 3, "sweep.duration": 0.5, **edits})


@pytest.mark.slow  # a study on Dask with its Drake check
def test_a_sweep_on_the_twin_records_its_drake_check(write_params, tmp_path,
                                                      shared_cluster) -> None:
    """Three 0.5 s scenarios: two re-run on Drake (the least), every value within tolerance,
    the claims' k/n the same on both engines, the trajectories compared."""
    from stsmc.pipeline.studies.sweep.run import read_sweep_metadata

    out = tmp_path / "sweep"
    done = stsmc("sweep", "-p", _tiny(write_params), "-o", out, *shared_cluster, "-q",
                 timeout=600)
    assert done.returncode == 0, done.stderr
    assert "Drake check of 2 sweep units" in done.stdout
    metadata = read_sweep_metadata(out / "runs.parquet")
    assert metadata["engine"] == "compiled"
    drake = metadata["drake_check"]
    assert len(drake["units"]) == 2 and drake["beyond_tolerance"] == 0
    assert drake["claims"]["flipped_scenarios"] == [] or all(
        f["scenario"] in {int(u.split()[-1]) for u in drake["units"]}
        for f in drake["claims"]["flipped_scenarios"])
    trajectories = drake["trajectories"]
    assert trajectories["runs"] == 20 and trajectories["not_on_the_twin"] == 0
    assert trajectories["following"] + trajectories["separated"] == 20
    assert trajectories["following"] >= 5  # ≥ 25 %, or the check would have failed
    table = pd.read_parquet(out / "runs.parquet")
    assert set(table.engine) == {"compiled"}


@pytest.mark.slow  # a study on Dask with its Drake check
def test_a_drake_check_beyond_tolerance_is_one_line_exit_1_and_keeps_the_parts(
        write_params, tmp_path, shared_cluster) -> None:
    """Zero tolerances: the twin's last bits (another order of round-off than Drake's) are then
    beyond them, so the check must fail; the parts stay for --engine drake or --resume."""
    zero = tmp_path / "zero.yaml"
    zero.write_text(yaml.safe_dump({"default": {"rtol": 0.0, "atol": 0.0}}), encoding="utf-8")
    out = tmp_path / "sweep"
    done = stsmc("sweep", "-p", _tiny(write_params, **{"sweep.scenarios": 2}), "-o", out,
                 *shared_cluster, "-q", "--tolerances", zero, timeout=600)
    assert done.returncode == 1, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: sweep: the compiled twin differs "
                                                   "from Drake beyond tolerance in scenario ")
    assert ": twin " in lines[0] and ", Drake " in lines[0]  # the two values, named
    assert not (out / "runs.parquet").exists()
    assert len(list((out / "parts").glob("scenario-*.parquet"))) == 4  # 2 scenarios + 2 checks


@pytest.mark.parametrize(("args", "mentions"), [
    (("--engine", "jax"), "unknown engine 'jax': choose one of compiled, drake"),
    (("--drake-check", "1"), "--drake-check must be at least 2 units, got 1"),
])
@pytest.mark.parametrize("command", ["sweep", "tune", "calibrate"])
def test_bad_engine_options_are_one_line_and_exit_2(write_params, tmp_path, command, args,
                                                    mentions) -> None:
    extra = {"tune": ("--scenario", "default", "-t", "1"), "calibrate": ("-t", "1"),
             "sweep": ()}[command]
    done = stsmc(command, "-p", _tiny(write_params, **{"calibrate.warm_start": 0,
                                                       "calibrate.around": 2}),
                 "-o", tmp_path / "out", "-w", "1", "-q", "-d", "0.05", *extra, *args,
                 timeout=600)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip() == f"error: {mentions}"


@pytest.mark.slow  # a study on Dask with its Drake check
def test_a_study_on_drake_has_no_check(write_params, tmp_path, shared_cluster) -> None:
    from stsmc.pipeline.studies.sweep.run import read_sweep_metadata

    out = tmp_path / "sweep"
    done = stsmc("sweep", "-p", _tiny(write_params, **{"sweep.scenarios": 1}), "-o", out,
                 *shared_cluster, "-q", "--engine", "drake", "-d", "0.2", timeout=600)
    assert done.returncode == 0, done.stderr
    metadata = read_sweep_metadata(out / "runs.parquet")
    assert metadata["engine"] == "drake" and metadata["drake_check"] is None
    assert set(pd.read_parquet(out / "runs.parquet").engine) == {"drake"}


def test_the_committed_sweep_holds_on_drake_over_a_sample_that_covers_the_space() -> None:
    """The committed sweep (results/sweep, on the twin) re-ran 64 of its scenarios on Drake
    (issue 25's equivalence sample): every controller × condition, the three reference
    families, every Ts, noise, the encoder and the torque limit among them. The check's rule,
    as recorded: every value judged (by its tolerance on the twin's trajectory, against the
    chaos floor off it) and none beyond, no per-metric test rejected, Drake leaving the twin's
    trajectory no more often than twin′ does, every flipped verdict named with both margins."""
    from stsmc.pipeline.studies.sweep.run import read_sweep_metadata
    from tests.conftest import REPO

    path = REPO / "results" / "sweep" / "runs.parquet"
    metadata = read_sweep_metadata(path)
    assert metadata["engine"] == "compiled"
    drake = metadata["drake_check"]
    assert len(drake["units"]) >= 64 and drake["beyond_tolerance"] == 0
    scenarios = {int(name.split()[-1]) for name in drake["units"]}
    table = pd.read_parquet(path)
    sample = table[table.scenario.isin(scenarios)]
    assert len(sample) == 10 * len(scenarios)  # 5 controllers × 2 conditions each
    assert set(table.engine) == {"compiled"}
    assert set(sample.reference_family) == {"sinusoid", "van_script", "setpoint"}
    assert set(sample.control_period) == {0.0005, 0.001, 0.002}
    assert (sample.noise_std > 0).any() and set(sample.quantization) == {"none", "encoder"}
    assert set(sample.torque_limit) == {"none", "script_400"}
    trajectories = drake["trajectories"]
    assert trajectories["runs"] == len(sample)
    assert trajectories["following"] + trajectories["separated"] == trajectories["runs"]
    assert drake["runs_separated"] == trajectories["separated"] and drake["judged_against_the_floor"] > 0
    assert drake["floor"]["runs"] == len(sample)
    assert drake["floor"]["mcnemar_exact_p"] >= TEST_ALPHA
    assert drake["tests"]["tests"] > 0 and drake["tests"]["rejected"] == 0
    assert drake["claims"]["fisher_p"] >= TEST_ALPHA
    assert drake["largest_difference"]["unit"].startswith("scenario ")
    for flip in drake["claims"]["flipped_scenarios"]:
        assert flip["scenario"] in scenarios and {"margin_compiled", "margin_drake"} <= set(flip)


# --------------------------------------------------------------------------------- a wrong twin


def _wrong_friction(monkeypatch) -> None:
    """The twin's friction 5 % off in every process of the study (its worker processes inherit
    the environment): `twin.WRONG_FRICTION_ENV`, a hook of the twin's plant, not of the check."""
    from stsmc.pipeline.sim.twin import WRONG_FRICTION_ENV

    monkeypatch.setenv(WRONG_FRICTION_ENV, "1.05")


def _assert_names_a_metric(error, study: str) -> None:
    message = str(error)
    assert "\n" not in message and message.startswith(f"{study}: the compiled twin differs from "
                                                      "Drake"), message
    assert "beyond the chaos floor" in message or "beyond tolerance" in message, message
    assert ": twin " in message and ", Drake " in message  # the metric's two values, named
    print(message)  # the wrong-twin check's one line (pytest -s shows it)


@pytest.mark.slow  # a study on Dask with its Drake check
def test_a_sweep_on_a_twin_with_friction_5_percent_off_fails_its_check(write_params, tmp_path,
                                                                        monkeypatch) -> None:
    """Two 0.5 s scenarios, both checked: the uncertain runs' friction is off, they leave
    Drake's trajectory at once, and a metric differs far beyond the twin′ runs' spread."""
    from stsmc.pipeline.config import load_params
    from stsmc.pipeline.studies.parts import StudyError
    from stsmc.pipeline.studies.sweep.run import run_sweep

    _wrong_friction(monkeypatch)
    params = load_params(_tiny(write_params, **{"sweep.scenarios": 2}))
    with pytest.raises(StudyError) as failed:
        run_sweep(params=params, out_dir=tmp_path / "sweep", workers=1)
    _assert_names_a_metric(failed.value, "sweep")


@pytest.mark.slow  # a study on Dask with its Drake check
def test_a_tune_on_a_twin_with_friction_5_percent_off_fails_its_check(tmp_path,
                                                                       monkeypatch) -> None:
    """Two 0.3 s TPE trials of TSMC on the default setup (uncertain, and the certain front),
    two runs checked on Drake."""
    from stsmc.pipeline.config import load_params, with_values
    from stsmc.pipeline.io.provenance import REPO_ROOT
    from stsmc.pipeline.studies.parts import StudyError
    from stsmc.pipeline.studies.tune.run import run_tune

    _wrong_friction(monkeypatch)
    params = with_values(load_params(REPO_ROOT / "params.yaml"),
                         {"tune.trials": 2, "tune.batch": 2, "tune.duration": 0.3,
                          "tune.controllers": ["tsmc"]}, "test")
    with pytest.raises(StudyError) as failed:
        # every run checked: a certain run (whose plant has no friction) does not show it
        run_tune(params, out=tmp_path / "tune", setups=["default"], workers=1, drake_check=10)
    _assert_names_a_metric(failed.value, "tune")


@pytest.mark.slow  # a study on Dask with its Drake check
def test_a_calibration_on_a_twin_with_friction_5_percent_off_fails_its_check(tmp_path,
                                                                              monkeypatch) -> None:
    """Two 1 s setups (six runs each), both checked on Drake."""
    from stsmc.pipeline.config import load_params
    from stsmc.pipeline.studies.calibrate.run import run_calibration
    from stsmc.pipeline.studies.parts import StudyError
    from tests.test_calibrate import SWEEP, tiny_params

    _wrong_friction(monkeypatch)
    params = load_params(tiny_params(tmp_path, trials=2, batch=2, warm_start=0, around=0))
    with pytest.raises(StudyError) as failed:
        run_calibration(params, out=tmp_path / "calibration", sweep_runs=SWEEP, workers=1)
    _assert_names_a_metric(failed.value, "calibration")


@pytest.mark.slow  # a study on Dask with its Drake check
def test_an_inference_on_a_twin_with_friction_5_percent_off_fails_its_check(tmp_path,
                                                                             monkeypatch) -> None:
    """One generation of 4 particles of 1 s runs, two particles checked on Drake."""
    from stsmc.pipeline.config import load_params
    from stsmc.pipeline.studies.infer.run import run_inference
    from stsmc.pipeline.studies.parts import StudyError
    from tests.test_infer import tiny_params

    _wrong_friction(monkeypatch)
    params = load_params(tiny_params(tmp_path, max_generations=1))
    with pytest.raises(StudyError) as failed:
        run_inference(params, out=tmp_path / "inference", workers=1)
    _assert_names_a_metric(failed.value, "inference")


# --------------------------------------------------------------------------------- stsmc drake-check


@pytest.mark.slow  # a study on Dask with its Drake check
def test_drake_check_makes_a_committed_check_again_its_values_untouched(write_params, tmp_path,
                                                                        monkeypatch,
                                                                        shared_cluster) -> None:
    """A 2-scenario 0.5 s sweep on the twin, its record replaced by an old-style one; `stsmc
    drake-check sweep` re-runs the recorded units and writes the new record: the table's Arrow
    data equal, the metadata but the record equal. With the twin's friction 5 % off (the
    committed values are the right twin's, but the trajectory Drake is held to is the wrong
    twin's) it fails in one line, exit 1, and writes nothing. The sweep and the right twin's
    check on the session's shared cluster; the wrong twin's on a cluster of its own, whose
    worker inherits the environment that makes it wrong."""
    import json

    import pyarrow.parquet as pq

    from stsmc.pipeline.sim.twin import WRONG_FRICTION_ENV
    from stsmc.pipeline.studies.drake_check.recheck import rewrite_metadata
    from stsmc.pipeline.studies.sweep.run import read_sweep_metadata

    params = _tiny(write_params, **{"sweep.scenarios": 2})
    results = tmp_path / "results"
    done = stsmc("sweep", "-p", params, "-o", results / "sweep", *shared_cluster, "-q",
                 timeout=600)
    assert done.returncode == 0, done.stderr
    path = results / "sweep" / "runs.parquet"
    units = read_sweep_metadata(path)["drake_check"]["units"]
    rewrite_metadata(path, {"drake_check": {"units": units, "switching_sensitive_reported": 3}})
    before, old = pq.read_table(path), read_sweep_metadata(path)
    again = stsmc("drake-check", "sweep", "-p", params, "-r", results, *shared_cluster, "-q",
                  timeout=600)
    assert again.returncode == 0, again.stderr
    assert f"Drake check of {len(units)} sweep units" in again.stdout
    after, new = pq.read_table(path), read_sweep_metadata(path)
    assert after.equals(before)  # every column, every value
    assert {k: v for k, v in new.items() if k != "drake_check"} == \
        {k: v for k, v in old.items() if k != "drake_check"}
    record = new["drake_check"]
    assert record["units"] == units and "switching_sensitive_reported" not in record
    assert record["runs"] == 20 and record["floor"]["runs"] == 20
    monkeypatch.setenv(WRONG_FRICTION_ENV, "1.05")
    wrong = stsmc("drake-check", "sweep", "-p", params, "-r", results, "-w", "1", "-q",
                  timeout=600)
    assert wrong.returncode == 1
    lines = wrong.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: sweep: the compiled twin differs "
                                                   "from Drake "), lines
    assert json.dumps(read_sweep_metadata(path), sort_keys=True) == json.dumps(new, sort_keys=True)


def test_the_report_says_each_check_in_one_line() -> None:
    """report.md's provenance line of a study's Drake check (`report.common.drake_check_line`):
    the sample, the runs on and off the twin's trajectory, the largest judged difference with
    its unit and basis, the tests; a record from before the floor says so; none on Drake."""
    from stsmc.pipeline.report.common import drake_check_line

    record = {"units": ["scenario 1", "scenario 2"], "values": 400, "identical": 300, "runs": 20,
              "runs_on_the_twins_trajectory": 12, "runs_separated": 8,
              "judged_against_the_floor": 5, "beyond_tolerance": 0,
              "rule": {"twin_prime_runs": 6},
              "largest_difference": {"unit": "scenario 2", "row": "2/esmc/certain",
                                     "column": "rms_error_m", "absolute": 1e-5, "allowed": 2e-5,
                                     "basis": "floor", "share_of_allowed": 0.5},
              "tests": {"tests": 30, "metrics": 16, "smallest_p_holm": 0.42},
              "floor": {"whole_run_values_separated": 90, "beyond_the_floor": 1,
                        "twin_prime_values_left_out": 540,
                        "twin_prime_beyond_the_floor_left_out": 2, "fisher_p": 0.4}}
    line = drake_check_line("sweep", record)
    assert "\n" not in line and line.startswith("Drake check of the sweep: 2 units, 400 values")
    assert "20 runs, 12 on the twin's trajectory" in line and "8 separated" in line
    assert "rms_error_m of scenario 2 (2/esmc/certain): 1e-05, 0.5 of its floor" in line
    assert "30 tests over 16 metrics, smallest Holm-adjusted p 0.42" in line
    assert "1 of 90 whole-run values of separated runs beyond the floor (twin′ left out: 2 of " \
        "540, Fisher p 0.4); 0 failing." in line
    old = {k: v for k, v in record.items() if k != "judged_against_the_floor"}
    assert "recorded before the chaos floor" in drake_check_line("tune", old)
    assert drake_check_line("tune", None) is None


@pytest.mark.parametrize(("study", "table"), [
    ("sweep", "sweep/runs.parquet"), ("tune", "tune/trials.parquet"),
    ("calibration", "calibration/trials.parquet"), ("calibration", "calibration/runs.parquet"),
    ("inference", "inference/runs.parquet")])
def test_every_committed_study_records_its_check_the_same_way(study, table) -> None:
    """One record for every study (`DrakeCheck.provenance`, re-recorded by `stsmc
    drake-check`): the sample, the runs on and off the twin's trajectory, every value judged
    and none beyond, the largest judged difference with its unit named, the floor and the
    tests, none of them rejecting."""
    import json

    import pyarrow.parquet as pq

    from tests.conftest import REPO

    metadata = pq.read_schema(REPO / "results" / table).metadata
    (key,) = [k for k in metadata if k.startswith(b"stsmc.")]
    record = json.loads(metadata[key])["drake_check"]
    assert record["units"] and record["beyond_tolerance"] == 0
    assert record["runs"] == record["runs_on_the_twins_trajectory"] + record["runs_separated"]
    assert record["runs"] == record["trajectories"]["runs"] == record["floor"]["runs"]
    assert record["largest_difference"]["unit"] and record["trajectories"]["largest_in"]
    largest = record["largest_difference"]
    assert largest["share_of_allowed"] <= 1.0 or largest["basis"] == "floor"
    assert record["floor"]["mcnemar_exact_p"] >= TEST_ALPHA
    assert record["floor"]["fisher_p"] >= TEST_ALPHA  # beyond the floor no more than twin′
    assert record["tests"]["rejected"] == 0
    assert record["rule"]["twin_prime_runs"] == TWIN_PRIME_RUNS
    assert "switching_sensitive_reported" not in record
    if study == "calibration":  # calibration.json carries the same record
        summary = json.loads((REPO / "results" / "calibration" / "calibration.json").read_text())
        assert summary["drake_check"] == record
