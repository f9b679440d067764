"""`stsmc tune` (method §9): a tiny study (2 setups × 3 controllers × 4 trials × 1 s) on real
Dask worker processes — the same trials.parquet bytes with 1 or 2 workers, after SIGINT and
--resume, and after a scheduler killed mid-study and --resume; bad input is one line, exit 2,
nothing written; the tuned claims on hand-made trials."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd
import pytest
import yaml

from stsmc.pipeline.studies.tune.run import TRIALS_FILE, read_trials
from tests.conftest import edited_params, stsmc_in_process
from tests.process_control import act_when, interrupt_then_resume, start

REPO = Path(__file__).resolve().parents[1]
STSMC = Path(sys.executable).with_name("stsmc")
TRIALS, DURATION = 4, 1.0
SETUPS = ("default", "3")
# params.yaml with the tune of the paper's three only (the committed tune adds the two
# baselines, whose claims are tested on hand-made trials below): the suite stays fast
PARAMS_FILE = Path(tempfile.mkdtemp(prefix="stsmc-test-tune-")) / "params.yaml"
PARAMS_FILE.write_text(yaml.safe_dump(edited_params(
    {"tune.controllers": ["tsmc", "esmc", "hostsmc"]}), sort_keys=False), encoding="utf-8")


def tune_args(out: Path, *extra: str | Path, params: Path = PARAMS_FILE) -> list[str]:
    args = [str(STSMC), "tune", "-p", str(params), "--trials", str(TRIALS), "--duration",
            str(DURATION), "--out", str(out), "-q"]
    for setup in SETUPS:
        args += ["--scenario", setup]
    return args + [str(x) for x in extra]


def run_tune_cli(out: Path, *extra: str | Path, params: Path = PARAMS_FILE,
                 timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(tune_args(out, *extra, params=params), capture_output=True, text=True,
                          cwd="/", timeout=timeout, check=False)


def parts(out: Path) -> list[Path]:
    return sorted((out / "parts").glob("trial-*.json")) if (out / "parts").is_dir() else []


@pytest.fixture(scope="module")
def reference(tmp_path_factory, shared_cluster) -> Path:
    """The uninterrupted tiny study on a LocalCluster of 2 worker processes (the session's
    shared cluster)."""
    out = tmp_path_factory.mktemp("tune") / "two-workers"
    done = run_tune_cli(out, *shared_cluster)
    assert done.returncode == 0, done.stderr
    return out


@pytest.mark.slow
def test_tiny_tune_writes_every_trial_its_fronts_and_claims(reference) -> None:
    frame, metadata = read_trials(reference / TRIALS_FILE)
    uncertain = frame[frame.condition == "uncertain"]
    # per setup and controller: the rule-designed point and T tuned trials, each exactly once
    assert len(uncertain) == len(SETUPS) * 3 * (TRIALS + 1)
    assert not frame.duplicated(["setup", "controller", "trial", "condition"]).any()
    assert set(uncertain.trial) == {-1, *range(TRIALS)}
    assert metadata["setups"] == list(SETUPS) and metadata["trials"] == TRIALS
    # every front point (and every rule point) was run again certain
    fronts = uncertain[uncertain.on_front]
    certain = frame[frame.condition == "certain"]
    assert len(certain) == len(fronts) + len(SETUPS) * 3
    assert len(fronts) >= len(SETUPS) * 3  # every search has a front
    for column in ("design_sliding_slope", "gain_alpha_j1", "rms_error_m",
                   "torque_total_variation_nm_per_s", "status"):
        assert column in frame.columns
    # the whole-run metrics only: no per-joint metric (the gains stay per joint)
    assert "rms_torque_nm" in frame.columns and "rms_torque_nm_j1" not in frame.columns
    assert not [c for c in frame.columns if c.endswith("_j1") and not c.startswith("gain_")]
    # the design a trial ran with is the design its gains came from: α is the surface slope
    ok = frame[frame.status == "ok"]
    assert (ok.design_sliding_slope == ok.gain_alpha_j1).all()
    import json

    claims = json.loads((reference / "claims.json").read_text())["claims"]
    # neither setup is a Sobol point 0 … m − 1: no sampled setup, each a point of its own
    assert {"k", "n", "share", "ci95"} <= set(claims["tuned/dominance/hostsmc>esmc>tsmc"])
    for name in ("tuned/paper/error_ranking", "tuned/paper/hostsmc_insensitivity"):
        assert [p["n"] for p in claims[name]["curve"]] == [0] * 9
        assert set(claims[name]["chosen"]) == set(SETUPS)
        assert claims[name]["verdict"]["kind"] == "open"
    assert sorted(p.name for p in (reference / "figures").iterdir()) == sorted(
        [f"front-{s}.png" for s in SETUPS] + ["budget-change-at-tv.png",
                                               "budget-ranking-at-rms.png",
                                               "budget-ranking-at-tv.png"])
    assert not (reference / "parts").exists()


@pytest.mark.slow  # the tiny tune of the fixture
def test_the_claims_without_figures_are_the_same_claims(reference, tmp_path) -> None:
    """`write_tuned(figures=False)` (what `stsmc verify` compares): claims.json alone, the same
    bytes as the study's own, which drew its figures."""
    from stsmc.pipeline.studies.tune.install import write_tuned

    out = tmp_path / "claims-only"
    write_tuned(reference / TRIALS_FILE, out, figures=False)
    assert sorted(p.name for p in out.iterdir()) == ["claims.json"]
    assert (out / "claims.json").read_bytes() == (reference / "claims.json").read_bytes()


@pytest.mark.slow
def test_one_worker_sigint_then_resume_gives_the_same_bytes(reference, tmp_path) -> None:
    """On 1 worker process, interrupted inside the first batch and resumed (on 1 worker again),
    without figures: the trials and claims of the uninterrupted run on 2 workers, with figures
    — what a worker count, a resume and --no-figures leave the same, in one tune."""
    out = tmp_path / "interrupted"

    def stopped(stderr: str) -> None:
        assert not (out / TRIALS_FILE).exists()

    # past the rule points, inside the first batch; SIGINT to the group, as Ctrl-C
    interrupt_then_resume(tune_args(out, "--workers", "1", "--no-figures"),
                          lambda: run_tune_cli(out, "--workers", "1", "--resume", "--no-figures"),
                          lambda: len(parts(out)), 8, "8 finished trials", stopped=stopped)
    assert (out / TRIALS_FILE).read_bytes() == (reference / TRIALS_FILE).read_bytes()
    assert (out / "claims.json").read_bytes() == (reference / "claims.json").read_bytes()
    assert (reference / "figures").is_dir() and not (out / "figures").exists()


@pytest.mark.slow
def test_scheduler_killed_mid_tune_is_one_line_and_resume_goes_on(
    reference, external_processes, tmp_path, shared_cluster
) -> None:
    # resumed on another cluster: the session's shared one
    address, scheduler, _ = external_processes
    out = tmp_path / "lost"
    process = start(tune_args(out, "--scheduler", address, "--connect-timeout", "60"), cwd="/")
    _, stderr = act_when(process, lambda: len(parts(out)) >= 3, "3 finished trials",
                         lambda: os.killpg(scheduler.pid, signal.SIGKILL), exit_timeout=240)
    assert process.returncode == 1, stderr
    assert len(stderr.strip().splitlines()) == 1, stderr
    assert stderr.startswith(f"error: scheduler {address}: lost mid-tune") and "--resume" in stderr
    resumed = run_tune_cli(out, *shared_cluster, "--resume", "--no-figures")
    assert resumed.returncode == 0, resumed.stderr
    assert (out / TRIALS_FILE).read_bytes() == (reference / TRIALS_FILE).read_bytes()


@pytest.mark.parametrize(
    ("edit", "extra", "message"),
    [
        ({"sweep.factors.alpha_slope": 2.0}, (), "unknown key 'sweep.factors.alpha_slope'"),
        ({"sweep.factors.sliding_slope": {"distribution": "uniform", "low": 5.0, "high": 5.0}},
         (), "empty or inverted"),
        ({"sweep.factors.tsmc_gain_margin": {"distribution": "uniform", "low": 0.5, "high": 2.0}},
         (), "≥ 1"),
        ({}, ("--trials", "0"), "--trials must be a positive"),
        ({}, ("--scenario", "100000"), "out of range"),
        ({}, ("--scenario", "fifth"), "expected 'default' or a sweep scenario index"),
    ],
    ids=["unknown-factor", "empty-range", "margin-below-1", "trials-0", "scenario-out-of-range",
         "scenario-not-a-number"],
)
def test_bad_input_is_one_line_exit_2_nothing_written(write_params, tmp_path, edit, extra,
                                                      message) -> None:
    path = write_params(edit) if edit else REPO / "params.yaml"
    out = tmp_path / "out"
    done = stsmc_in_process("tune", "-p", path, "--out", out, "-q", *extra)
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and message in done.stderr, done.stderr
    assert not out.exists()


def trial_rows(setup, controller, rms_scale, *, tv_offset=0.0, certain_rms=None,
               status="ok", trials=4):
    """A search of `trials` hand-made trials: trial t has RMS rms_scale·(1 + t), average error
    half of it, τ TV 100·(trials − t) + tv_offset, HF share rms_scale/10; each re-run certain
    with the same values (or RMS `certain_rms`), and a rule point."""
    rows = []
    for trial in range(trials):
        rms = rms_scale * (1 + trial)
        values = {"rms_error_m": rms, "average_error_m": rms / 2,
                  "torque_total_variation_nm_per_s": 100.0 * (trials - trial) + tv_offset,
                  "torque_hf_power_share": rms_scale / 10}
        base = {"setup": setup, "controller": controller, "trial": trial, "status": status,
                "on_front": True}
        rows.append({**base, "condition": "uncertain", **values})
        again = dict(values) if certain_rms is None else {**values, "rms_error_m": certain_rms,
                                                          "average_error_m": certain_rms / 2}
        rows.append({**base, "condition": "certain", **again})
    for condition in ("uncertain", "certain"):
        rows.append({"setup": setup, "controller": controller, "trial": -1, "status": "ok",
                     "condition": condition, "on_front": False, "rms_error_m": 1.0 + rms_scale,
                     "average_error_m": 0.5, "torque_total_variation_nm_per_s": 100.0,
                     "torque_hf_power_share": 0.1})
    return rows


def hand_made(setups, extra=()):
    rows = []
    for setup, edits in setups.items():
        for c, scale in (("tsmc", 3.0), ("esmc", 2.0), ("hostsmc", 1.0), *extra):
            rows += trial_rows(setup, c, scale, **edits.get(c, {}))
    return pd.DataFrame(rows)


def test_tuned_claims_are_tested_as_worded_at_the_matched_trials() -> None:
    """Setup 0: the ranking holds in both errors and both conditions; setup 1: HOSTSMC's
    certain re-runs are worse (RMS 100), so (a) fails as worded and (b) fails, though the
    uncertain condition alone would rank it first; "default" is chosen, not sampled: a point,
    outside k/n."""
    from stsmc.pipeline.studies.tune.analysis import analyse, sampled_setups
    from stsmc.pipeline.studies.tune.decisions import PERCENTILES

    frame = hand_made({"0": {}, "1": {"hostsmc": {"certain_rms": 100.0}},
                       "default": {"hostsmc": {"certain_rms": 100.0}}})
    analysis = analyse(frame, {"setups": ["default", "0", "1"], "trials": 4, "duration_s": 1.0})
    assert analysis.sampled == ["0", "1"] == sampled_setups(["default", "0", "1", "7"])
    a = analysis.claims["tuned/paper/error_ranking"]
    # pool: τ TV 100…400 three times; at every percentile each controller reaches the budget
    # (its trial 3 has τ TV 100 ≤ p10 = 100), so no setup is unreached
    assert [b.unreached for b in a.curve] == [0] * len(PERCENTILES)
    assert [(b.share.k, b.share.n) for b in a.curve] == [(1, 2)] * len(PERCENTILES)
    assert a.per_setup["0"] == [True] * 9 and a.per_setup["1"] == [False] * 9
    assert a.per_setup["default"] == [False] * 9  # a point of its own
    b = analysis.claims["tuned/paper/hostsmc_insensitivity"]
    assert [(p.share.k, p.share.n) for p in b.curve] == [(1, 2)] * 9
    assert analysis.claims["tuned/dominance/hostsmc>esmc>tsmc"].share.k == 2
    assert analysis.parts["tuned/dominates/hostsmc>esmc"].k == 2


def test_a_controller_with_no_trial_within_the_budget_is_counted_apart() -> None:
    """TSMC's trials all chatter more (τ TV 1 100 … 1 400) than the others' (100 … 400): below
    its τ TV it reaches no trial, and the setup is unreached — never a TSMC at +∞ that ranks
    last; at the top budgets (above 1 100) every controller reaches one."""
    from stsmc.pipeline.studies.tune.analysis import analyse
    from stsmc.pipeline.studies.tune.decisions import PERCENTILES, pool_budgets, setup_searches

    frame = hand_made({"0": {"tsmc": {"tv_offset": 1000.0}}})
    analysis = analyse(frame, {"setups": ["0"], "trials": 4, "duration_s": 1.0})
    a = analysis.claims["tuned/paper/error_ranking"]
    budgets = pool_budgets(setup_searches(frame, ["tsmc", "esmc", "hostsmc"]), a.claim)
    # np.percentile of the 12 pooled τ TVs (100 … 400 twice, 1 100 … 1 400), linear
    expected = [p for p, b in zip(PERCENTILES, budgets) if b < 1100.0]
    assert expected and [b.percentile for b in a.curve if b.unreached == 1] == expected
    assert all(b.unreached_by == {"hostsmc": 0, "esmc": 0, "tsmc": 1}
               for b in a.curve if b.unreached)
    assert all(b.share.n == 0 for b in a.curve if b.unreached)
    assert any(b.share.n == 1 and b.share.k == 1 for b in a.curve)  # above 1 100: it holds


def test_tuned_claims_against_a_baseline_in_both_directions() -> None:
    """A baseline whose trials are all better than HOSTSMC's (half its RMS, same τ TV) in
    setup 0 and all worse in setup 1: both directions of front dominance are claims of their
    own, and HOSTSMC < it on the errors fails in 0 and holds in 1 at every budget (its pool:
    HOSTSMC's and the baseline's trials)."""
    from stsmc.pipeline.studies.tune.analysis import analyse

    rows = pd.concat([hand_made({"0": {}}, extra=(("computed_torque", 0.5),)),
                      hand_made({"1": {}}, extra=(("computed_torque", 1.5),))])
    analysis = analyse(rows, {"setups": ["0", "1"], "trials": 4, "duration_s": 1.0})
    claims = analysis.claims
    assert claims["tuned/dominance/computed_torque>hostsmc"].per_setup == {"0": [True], "1": [False]}
    assert claims["tuned/dominance/hostsmc>computed_torque"].per_setup == {"0": [False], "1": [True]}
    errors = claims["tuned/versus/computed_torque/errors"]
    assert errors.per_setup == {"0": [False] * 9, "1": [True] * 9}
    assert errors.claim.controllers == ("hostsmc", "computed_torque")


@pytest.mark.parametrize(("shares", "kind"), [
    ([(9, 10)] * 9, "holds"),
    ([(1, 10)] * 9, "fails"),
    ([(30, 30)] * 4 + [(15, 30)] + [(0, 30)] * 4, "trade-off"),
    ([(5, 10)] * 9, "open"),
    ([(30, 30), (0, 30)] * 4 + [(30, 30)], "mixed"),
])
def test_the_verdict_over_the_budgets(shares, kind) -> None:
    from stsmc.pipeline.analysis.definitions import claim_named
    from stsmc.pipeline.studies.sweep.claims import share_of
    from stsmc.pipeline.studies.tune.analysis import BudgetPoint, curve_verdict
    from stsmc.pipeline.studies.tune.decisions import PERCENTILES

    curve = [BudgetPoint(p, share_of({i: i < k for i in range(n)}, {}), 0, {}, 100.0 * p,
                         None) for p, (k, n) in zip(PERCENTILES, shares)]
    verdict = curve_verdict(claim_named("paper/error_ranking"), curve, lambda p: 10.0 * p)
    assert verdict["kind"] == kind
    if kind == "trade-off":  # the share crosses ½ at p50 exactly (15/30): X = p50, 500 N·m/s
        assert verdict["crossing"] == {"percentile": 50.0, "budget": 500.0}
        assert verdict["text"] == ("a trade-off: holds for τ total variation budgets below "
                                   "500 N·m/s (p50 of the pool)")
    if kind == "open":
        assert "every budget's interval contains ½" in verdict["text"]


@pytest.mark.parametrize("setup", ["default", "9"])
@pytest.mark.parametrize("controller", ["tsmc", "hostsmc", "boundary_layer"])
def test_a_trial_from_the_cached_setup_equals_the_chain_of_builds(setup, controller) -> None:
    """A trial's parameters from the per-process setup cache and one build (design and
    duration together) equal the chain it replaces: the setup's parameters, then the design,
    then the duration, each checked through the file's loader. Exact equality (dataclass ==
    and to_dict ==): any difference would move the tune's numbers, so no tolerance."""
    from stsmc.pipeline.config import load_params, params_from_dict, with_duration
    from stsmc.pipeline.studies.scenarios import apply_design
    from stsmc.pipeline.studies.tune import run as tune

    params = load_params(Path(__file__).resolve().parents[1] / "params.yaml")
    design = tune.rule_design(params, controller)
    design = {k: v * 1.5 if isinstance(v, float) else v for k, v in design.items()}
    data = tune.setup_params(params, setup).to_dict()
    apply_design(data["controllers"], dict(design))
    chained = with_duration(params_from_dict(data, source=tune.setup_params(params, setup).source),
                            params.tune.duration)

    study, cached = tune.study_and_setup_params(params.to_dict(), params.source, setup)
    again = tune.study_and_setup_params(params.to_dict(), params.source, setup)[1]
    assert again is cached  # built once per process
    built = tune.with_design(cached, design, duration=params.tune.duration)
    assert study == params
    assert built == chained and built.to_dict() == chained.to_dict()
    assert built.source == chained.source


def test_a_bad_study_file_is_raised_by_the_trial_not_cached() -> None:
    from stsmc.pipeline.config import ParamsError, load_params
    from stsmc.pipeline.studies.tune import run as tune

    data = load_params(Path(__file__).resolve().parents[1] / "params.yaml").to_dict()
    data["tune"]["duration"] = -1.0
    for _ in range(2):  # the second call must raise too: the error is not cached
        with pytest.raises(ParamsError, match="duration"):
            tune.evaluate_trial(data, "bad.yaml", "default", "tsmc", {}, "uncertain")


@pytest.mark.slow
def test_the_table_is_stamped_with_the_code_it_ran_not_a_commit_made_meanwhile(
        monkeypatch, tmp_path, shared_cluster) -> None:
    """The source revision is read when the study starts: a source commit made while its trials
    run (here: the revision changes once the first trial is done) must not stamp the table."""
    from stsmc.pipeline.config import load_params, with_values
    from stsmc.pipeline.io import provenance
    from stsmc.pipeline.studies.tune.run import run_tune

    current = {"revision": "the-code-it-ran"}
    monkeypatch.setattr(provenance, "source_revision", lambda: current["revision"])

    def progress(done: int, total: int) -> None:
        current["revision"] = "committed-meanwhile"

    params = with_values(load_params(PARAMS_FILE), {"tune.trials": 2, "tune.batch": 2,
                                                    "tune.duration": 0.2,
                                                    "tune.controllers": ["tsmc"]}, "test")
    result = run_tune(params, out=tmp_path / "tune", setups=["default"],
                      scheduler=shared_cluster[1], progress=progress, drake_check=2)
    assert current["revision"] == "committed-meanwhile"  # the trials did report progress
    _, metadata = read_trials(result.path)
    assert metadata["git_revision"] == "the-code-it-ran"


def test_convergence_in_trials_counts_a_shorter_searchs_point_without_a_certain_rerun() -> None:
    """20 trials per search, each better in RMS than the last at the same τ TV; only trials
    16–19 (the full search's front, here) were re-run certain. With the first 16 trials the
    matched trial is trial 15, which has no certain re-run: the setup is not usable for a claim
    in both conditions (counted), while with all 20 it is decided."""
    from stsmc.pipeline.studies.tune.analysis import analyse
    from stsmc.pipeline.studies.tune.install import claims_document

    rows = []
    for c, scale in (("tsmc", 3.0), ("esmc", 2.0), ("hostsmc", 1.0)):
        for trial in range(20):
            values = {"rms_error_m": scale * (20 - trial), "average_error_m": scale,
                      "torque_total_variation_nm_per_s": 100.0, "torque_hf_power_share": 0.5}
            base = {"setup": "0", "controller": c, "trial": trial, "status": "ok", "on_front": True}
            rows.append({**base, "condition": "uncertain", **values})
            if trial >= 16:
                rows.append({**base, "condition": "certain", **values})
    analysis = analyse(pd.DataFrame(rows), {"setups": ["0"], "trials": 20, "duration_s": 1.0})
    a = analysis.claims["tuned/paper/error_ranking"]
    assert a.convergence[16] == [(0, 0)] * 9 and a.convergence[20] == [(1, 1)] * 9
    entries = claims_document(analysis)["claims"]["tuned/paper/error_ranking"]["convergence"]
    assert [p["no_certain_rerun"] for p in entries["16"]] == [1] * 9
    assert [p["no_certain_rerun"] for p in entries["20"]] == [0] * 9
