"""`stsmc sweep` on Dask: the scenario space (Sobol points and seeds a function of (seed, i)
alone, families inside the joint limits, the stiffness step rule), and the engine with real
scheduler and worker processes — a LocalCluster, a `dask scheduler` + `dask worker` started
as separate processes on localhost, resume after a signal, a worker killed mid-task, 1 vs 2
workers — always giving the same table, bit for bit; and under faults: a scheduler lost
mid-sweep and a damaged part, each one line saying how to go on."""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import psutil
import pytest
import yaml

from stsmc.pipeline.config import ParamsError, load_params, params_from_dict
from stsmc.pipeline.control.reference import Reference, urdf_joint_limits
from stsmc.pipeline.interfaces import CONDITION_NAMES, PAPER_CONTROLLER_NAMES
from stsmc.pipeline.sim.run import Measurement
from stsmc.pipeline.studies.scenarios import (
    VAN_SCRIPT_OFFSET,
    factor_names,
    family_reference,
    friction_stiffness,
    scenario,
    unit_points,
)
from stsmc.pipeline.studies.sweep.run import RUNS_FILE, read_sweep_metadata
from tests.conftest import edited_params, stsmc_in_process
from tests.process_control import act_when, interrupt_then_resume, start

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
STSMC, DASK = BIN / "stsmc", BIN / "dask"
SCENARIOS, DURATION = 4, 1.5  # 4 scenarios × 6 runs of 1.5 s (0.5 s past T₀ = 1 s); every factor varies
# params.yaml with the sweep of the paper's three only (the committed sweep adds the two
# baselines): the engine's tests do not need five controllers, and the suite stays fast; the
# baselines and a plugin in a sweep are test_example_plugin.py's
RUNS = [(c, k) for c in PAPER_CONTROLLER_NAMES for k in CONDITION_NAMES]
PARAMS_FILE = Path(tempfile.mkdtemp(prefix="stsmc-test-sweep-")) / "params.yaml"
PARAMS_FILE.write_text(yaml.safe_dump(edited_params(
    {"sweep.controllers": list(PAPER_CONTROLLER_NAMES)}), sort_keys=False), encoding="utf-8")


@pytest.fixture(scope="module")
def params():
    return load_params(PARAMS_FILE)


def sweep_args(out: Path, *extra: str | Path) -> list[str]:
    return [str(STSMC), "sweep", "-p", str(PARAMS_FILE), "--scenarios", str(SCENARIOS),
            "--duration", str(DURATION), "--out", str(out), "-q", *map(str, extra)]


def run_sweep_cli(out: Path, *extra: str | Path, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run(sweep_args(out, *extra), capture_output=True, text=True, cwd="/",
                          timeout=timeout, check=False)


def parts(out: Path) -> list[Path]:
    return sorted((out / "parts").glob("scenario-*.parquet")) if (out / "parts").is_dir() else []


@pytest.fixture(scope="module")
def reference_table(tmp_path_factory) -> Path:
    """The uninterrupted sweep on a LocalCluster of 2 worker processes."""
    out = tmp_path_factory.mktemp("sweep") / "two-workers"
    done = run_sweep_cli(out, "--workers", "2")
    assert done.returncode == 0, done.stderr
    return out / RUNS_FILE


# ------------------------------------------------------------------------ scenario space


def test_scenario_i_depends_on_seed_and_i_only(params) -> None:
    # scenario 2 computed alone (the sequence skipped to it), as the 3rd of 4 and of 64 points;
    # every point of the committed sweep's size alone as in the batch the client hands its
    # tasks (`run_sweep`: a worker draws no point of its own), to the bit
    assert np.array_equal(unit_points(params, 1, start=2)[0], unit_points(params, 64)[2])
    committed = load_params(REPO / "params.yaml").sweep.scenarios
    batch = unit_points(params, committed)
    assert all(np.array_equal(unit_points(params, 1, start=i)[0], batch[i])
               for i in range(committed))
    alone = scenario(params, 2)
    for count in (4, 64):
        again = scenario(params, 2, unit_points(params, count)[2])
        assert again.factors == alone.factors and again.seed == alone.seed
        assert again.params == alone.params
    other_seed = params_from_dict({**params.to_dict(), "sweep": {**params.to_dict()["sweep"],
                                                                 "seed": params.sweep.seed + 1}})
    assert scenario(other_seed, 2).factors != alone.factors
    assert scenario(params, 3).seed != alone.seed


def test_every_varied_factor_spans_its_range(params) -> None:
    points = unit_points(params, 64)
    values = [scenario(params, i, points[i]).factors for i in range(0, 64, 4)]
    frame = pd.DataFrame(values)
    factors = params.sweep.factors
    for name in factor_names(factors):
        spec = getattr(factors, name)
        if spec.distribution in ("uniform", "log_uniform"):
            assert frame[name].between(spec.low, spec.high).all(), name
            assert frame[name].nunique() == len(frame), name  # a Sobol point per scenario
        elif spec.distribution == "choice":
            assert set(frame[name]) <= set(spec.values), name
            assert frame[name].nunique() > 1, name


def test_scenarios_stay_inside_the_joint_limits_and_record_their_plant(params) -> None:
    lower, upper = urdf_joint_limits()
    points = unit_points(params, 32)
    for i in range(32):
        s = scenario(params, i, points[i])
        reference = Reference(s.params.reference)
        low, high = reference.range(s.params.simulation.duration)  # includes q(0)
        assert np.all(low >= lower) and np.all(high <= upper), i
        error = np.asarray(s.params.reference.initial_error)
        np.testing.assert_allclose(np.abs(error), s.factors["initial_error"], rtol=0, atol=0)
        uncertain = s.params.conditions.uncertain
        moment = 0.4 * s.factors["payload_mass"] * s.factors["payload_radius"] ** 2
        assert uncertain.payload_inertia == [moment] * 3
        assert s.params.simulation.control_period == s.factors["control_period"]
        assert s.params.simulation.measurement.noise_std == s.factors["noise_std"]


def test_van_script_family_keeps_the_script_shape(params) -> None:
    """Mapped family minus its centre = the script's q_d minus the script's offsets (method §3)."""
    reference = Reference(family_reference(params.reference, "van_script", amplitude_scale=1.0,
                                           frequency=1.0 / 6.0, initial_error=[0.0] * 6))
    t = np.linspace(0.0, 6.0, 61)
    w = np.pi / 3.0
    script = np.stack([np.sin(w * t) - 0.5, 1.5 * np.cos(w * t + np.pi / 3) - 1.3,
                       np.sin(w * t + np.pi / 3) - 0.2, 0 * t, 0 * t, 0 * t], axis=1)
    shape = reference(t).q - np.asarray(params.reference.offset)
    # 1e-12 rad: the same sines, phases written as cos x = sin(x + π/2) (round-off only)
    np.testing.assert_allclose(shape, script - np.asarray(VAN_SCRIPT_OFFSET), atol=1e-12)


@pytest.mark.slow  # full-length runs on Drake
def test_step_rule_makes_stiff_friction_accurate(params) -> None:
    """v_s = 0.001 rad/s: at 1 ms fixed-step RK3 is outside its stability region on the friction
    mode (h·λ ≈ 7.8) and tanh's saturation turns that into a spurious velocity oscillation; the
    scenario rule's step (h·λ = 1.25) agrees with error-controlled RK3 at 1e-9."""
    from stsmc.pipeline.control.design import resolve_gains
    from stsmc.pipeline.sim.drake import simulate_run

    data = params.to_dict()
    data["conditions"]["uncertain"]["coulomb_smoothing_velocity"] = 0.001
    data["simulation"]["duration"] = 0.3
    stiff = params_from_dict(data)
    stiffness = friction_stiffness(stiff)
    data["conditions"]["uncertain"]["coulomb_smoothing_velocity"] = 0.01
    # λ ∝ 1/v_s (the viscous part B is < 0.1 % of F_c/v_s): ×10 within 1 %
    assert friction_stiffness(params_from_dict(data)) == pytest.approx(stiffness / 10, rel=0.01)
    assert friction_stiffness(params) * params.simulation.max_step < 1.25  # default: no reduction
    gains = resolve_gains(stiff)

    def positions(**simulation):
        edited = stiff.to_dict()
        edited["simulation"].update(simulation)
        return simulate_run(params=params_from_dict(edited), controller_name="esmc",
                            condition_name="uncertain", gains=gains, true_uncertainty=False).log.q

    accurate = positions(error_control=True, accuracy=1e-9)
    fixed_1ms = np.abs(positions(max_step=1e-3) - accurate).max()
    by_rule = np.abs(positions(max_step=1.25 / stiffness) - accurate).max()
    # measured: 7.9e-4 rad at 1 ms, 4.6e-6 rad by the rule; the bounds leave 5× room each way
    assert fixed_1ms > 1.5e-4 and by_rule < 2.5e-5, (fixed_1ms, by_rule)


def test_measurement_noise_is_seeded_and_quantization_is_the_encoder_resolution(params) -> None:
    config = params.simulation.measurement
    noisy = type(config)(noise_std=1e-4, quantization="none", encoder_counts=1000)
    a, b = Measurement(noisy, steps=10, seed=7), Measurement(noisy, steps=10, seed=7)
    q = np.linspace(-1.0, 1.0, 6)
    assert np.array_equal(a(3, q), b(3, q)) and not np.array_equal(a(3, q), q)
    assert not np.array_equal(Measurement(noisy, steps=10, seed=8)(3, q), a(3, q))
    encoder = Measurement(type(config)(noise_std=0.0, quantization="encoder", encoder_counts=1000),
                          steps=10, seed=0)
    resolution = 2 * np.pi / (1000 * np.abs([62.6111, 107.815, 53.7063, 76.0364, 71.923, 76.686]))
    measured = encoder(0, q)
    # on the grid k·resolution (to round-off of the product), within half a count of the truth
    np.testing.assert_allclose(measured / resolution, np.round(measured / resolution), atol=1e-6)
    assert np.all(np.abs(measured - q) <= resolution / 2 + 1e-15)
    assert Measurement(config, steps=10, seed=0).is_exact


@pytest.mark.parametrize(
    ("factor", "value", "mentions"),
    [
        ("initial_errr", {"distribution": "uniform", "low": 0.1, "high": 0.2}, "unknown key"),
        ("payload_mass", {"distribution": "uniform", "low": 2.0, "high": 1.0}, "inverted"),
        ("payload_mass", {"distribution": "uniform", "low": 1.0, "high": 1.0}, "empty"),
        ("payload_mass", {"distribution": "log_uniform", "low": 0.0, "high": 5.0}, "above 0"),
        ("reference_frequency", {"distribution": "log_uniform", "low": 0.0, "high": 0.5}, "> 0"),
        ("friction_scale", {"distribution": "normal", "low": 0.0, "high": 1.0}, "distribution"),
        ("reference_family", {"distribution": "choice", "values": ["sinusoid", "spiral"]}, "spiral"),
        ("reference_family", {"distribution": "uniform", "low": 0, "high": 1}, "choice"),
        ("torque_limit", {"distribution": "choice", "values": ["none", "huge"]}, "huge"),
        ("amplitude_scale", {"distribution": "uniform", "low": 0.5, "high": 2.0}, "van_script"),
        ("control_period", {"distribution": "choice", "values": []}, "non-empty"),
    ],
)
def test_bad_scenario_space_is_one_line_and_exit_2(write_params, tmp_path, factor, value, mentions):
    path = write_params({f"sweep.factors.{factor}": value})
    with pytest.raises(ParamsError, match=mentions):
        load_params(path)
    out = tmp_path / "out"
    done = stsmc_in_process("sweep", "-p", path, "--out", out, "-q")
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and mentions in done.stderr, done.stderr
    assert not out.exists()


@pytest.mark.parametrize("args", [["--scenarios", "0"], ["--duration", "-1"], ["--workers", "0"]])
def test_bad_options_are_one_line_and_exit_2(tmp_path, args) -> None:
    done = stsmc_in_process("sweep", "-p", PARAMS_FILE, "--out", tmp_path / "out", *args)
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not (tmp_path / "out").exists()


def test_scheduler_that_does_not_answer_is_one_line_exit_1(tmp_path) -> None:
    with socket.socket() as s:  # a free port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # bounded: the subprocess's timeout fails a CLI that waits for ever, and the message names
    # the wait it gave up after (the option's, not the default 10 s); no wall-clock assertion,
    # which a loaded machine would fail (speed is measured in benchmarks/)
    done = run_sweep_cli(tmp_path / "out", "--scheduler", f"tcp://127.0.0.1:{port}",
                         "--connect-timeout", "2", timeout=120)
    assert done.returncode == 1, done.stderr
    assert done.stderr.strip().startswith(f"error: scheduler tcp://127.0.0.1:{port}")
    assert "did not answer within 2 s" in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not (tmp_path / "out" / RUNS_FILE).exists()


# ------------------------------------------------------------------------ the engine


@pytest.mark.slow
def test_local_cluster_sweep_writes_every_run_with_factors_and_metrics(reference_table, params):
    table = pd.read_parquet(reference_table)
    assert len(table) == SCENARIOS * len(RUNS)
    keys = list(zip(table["scenario"], table["controller"], table["condition"], strict=True))
    assert keys == [(i, c, k) for i in range(SCENARIOS) for c, k in RUNS]  # sorted, each once
    assert (table["status"] == "ok").all(), table[["status", "message"]]
    for column in (*factor_names(params.sweep.factors), "initial_error_j1", "scenario_seed",
                   "gain_tsmc_switching_gain_j1", "gain_bounds_gamma_j6", "rms_error_m",
                   "average_error_m", "rms_error_steady_m", "torque_total_variation_nm_per_s",
                   "torque_hf_power_share", "reaching_time_s", "package_version",
                   "git_revision", "params_hash", "sweep_hash"):
        assert column in table.columns, column
    assert table["rms_error_m"].gt(0).all()
    # no λ_true without --logs: the λ metrics of uncertain runs are absent (NaN), not zero
    uncertain = table[(table["condition"] == "uncertain") & (table["controller"] != "tsmc")]
    assert uncertain["lambda_estimation_rms_error_rad_per_s2"].isna().all()
    metadata = read_sweep_metadata(reference_table)
    assert metadata["factors"] == factor_names(params.sweep.factors)
    assert metadata["sweep"]["seed"] == params.sweep.seed


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "to_group", "resumed_on"),  # exit codes 130, 143: 128 + signum
                         [(signal.SIGINT, True, "shared"), (signal.SIGTERM, False, "1")],
                         ids=["SIGINT-to-group", "SIGTERM-to-parent"])
def test_resume_after_a_signal_recomputes_nothing_and_duplicates_nothing(
    reference_table, tmp_path, signum, to_group, resumed_on, shared_cluster
) -> None:
    """Interrupted on 1 worker process, resumed on 2 (SIGINT: the session's shared cluster) or
    on 1 again (SIGTERM: the whole sweep on one worker): the table of the uninterrupted sweep
    on 2 workers, bit for bit."""
    resumed_where = shared_cluster if resumed_on == "shared" else ("--workers", resumed_on)
    out = tmp_path / "interrupted"

    def stopped(stderr: str) -> None:
        assert "interrupted" in stderr
        finished = parts(out)
        assert 1 <= len(finished) < SCENARIOS
        assert not (out / RUNS_FILE).exists()
        assert sorted(p.name for p in out.rglob("*") if p.is_file()) == [p.name for p in finished]

    # SIGINT to the group as Ctrl-C in a terminal (every process of it), SIGTERM to the parent
    _, kept, resumed = interrupt_then_resume(
        sweep_args(out, "--workers", "1"),
        lambda: run_sweep_cli(out, *resumed_where, "--resume"),
        lambda: len(parts(out)), 1, "the first finished scenario", signum=signum,
        to_group=to_group, timeout=120, stopped=stopped)
    assert f"({SCENARIOS - kept} scenarios computed now, {kept} kept)" in resumed.stdout
    assert (out / RUNS_FILE).read_bytes() == reference_table.read_bytes()
    assert not (out / "parts").exists()


def store_with_a_part(out: Path, params, *, true_lambda: bool = False):
    """A SweepStore of the repo's sweep holding one real part: scenario 0's rows of the
    reference table (written by the store's own code)."""
    from stsmc.pipeline.studies.sweep.run import SweepStore, store_identity, sweep_provenance

    store = SweepStore(out, params, sweep_provenance(params),
                       store_identity(params, true_lambda=true_lambda))
    return store


@pytest.mark.slow
def test_resume_refuses_parts_of_another_sweep(reference_table, params, tmp_path) -> None:
    from stsmc.pipeline.studies.parts import StudyError as SweepError

    rows = pd.read_parquet(reference_table).query("scenario == 0").to_dict("records")
    with_lambda = store_with_a_part(tmp_path / "out", params, true_lambda=True)
    with_lambda.add(0, rows)  # a part made with --logs (true λ) ...
    without = store_with_a_part(tmp_path / "out", params, true_lambda=False)
    with pytest.raises(SweepError, match="another sweep"):  # ... is not one made without
        without.finished(resume=True)
    assert len(with_lambda.finished(resume=True)) == 1
    # and from the command line: a part of another seed's sweep is one line, exit 1, untouched
    part = tmp_path / "out" / "parts" / "scenario-000000.parquet"
    before = part.read_bytes()
    done = run_sweep_cli(tmp_path / "out", "--resume", timeout=60)
    assert done.returncode == 1 and "another sweep" in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert part.read_bytes() == before


@pytest.mark.slow
def test_resume_replaces_another_sweeps_table_with_a_note(reference_table, tmp_path,
                                                          write_params, shared_cluster) -> None:
    out = tmp_path / "other"
    out.mkdir()
    (out / RUNS_FILE).write_bytes(reference_table.read_bytes())
    changed = write_params({"sweep.seed": 7, "sweep.controllers": list(PAPER_CONTROLLER_NAMES)})
    done = subprocess.run([str(STSMC), "sweep", "-p", str(changed), "--scenarios", "1",
                           "--duration", "0.3", *shared_cluster, "--out", str(out), "--resume",
                           "-q"],
                          capture_output=True, text=True, timeout=120, cwd="/", check=False)
    assert done.returncode == 0, done.stderr
    assert "another sweep's table" in done.stderr and "(1 scenarios computed now, 0 kept)" in done.stdout
    table = pd.read_parquet(out / RUNS_FILE)
    assert set(table["sweep_seed"]) == {7} and len(table) == len(RUNS)


@pytest.mark.slow
def test_a_sweep_that_cannot_start_keeps_the_parts_it_found(reference_table, params,
                                                            tmp_path) -> None:
    rows = pd.read_parquet(reference_table).query("scenario == 0").to_dict("records")
    store_with_a_part(tmp_path / "out", params).add(0, rows)
    part = tmp_path / "out" / "parts" / "scenario-000000.parquet"
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    done = run_sweep_cli(tmp_path / "out", "--scheduler", f"tcp://127.0.0.1:{port}",
                         "--connect-timeout", "1", timeout=60)  # no --resume: would start over
    assert done.returncode == 1, done.stderr
    assert part.is_file()  # the interrupted sweep can still be resumed


@pytest.fixture
def external_cluster(external_processes) -> tuple[str, subprocess.Popen]:
    """(address, worker's nanny process) of `external_processes`."""
    address, _, worker = external_processes
    return address, worker


@pytest.mark.slow
def test_external_scheduler_and_worker_give_the_same_table(reference_table, external_cluster,
                                                           tmp_path) -> None:
    address, _ = external_cluster
    out = tmp_path / "external"
    done = run_sweep_cli(out, "--scheduler", address, "--connect-timeout", "60")
    assert done.returncode == 0, done.stderr
    assert (out / RUNS_FILE).read_bytes() == reference_table.read_bytes()


def sweep_with_a_fault(out: Path, address: str, fault) -> subprocess.CompletedProcess:
    """A sweep on the scheduler at `address`; `fault()` once its first scenario is finished."""
    process = start(sweep_args(out, "--scheduler", address, "--connect-timeout", "60"), cwd="/")
    stdout, stderr = act_when(process, lambda: len(parts(out)) >= 1, "the first finished scenario",
                              fault, timeout=120, exit_timeout=240)
    return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)


@pytest.mark.slow
def test_worker_killed_mid_sweep_is_replaced_and_every_row_comes_once(
    reference_table, external_cluster, tmp_path
) -> None:
    address, nanny = external_cluster
    out = tmp_path / "killed"

    def kill_the_worker() -> None:
        # the worker process (the nanny's child) is inside the next scenario's task now
        (worker,) = [child for child in psutil.Process(nanny.pid).children(recursive=True)
                     if "spawn_main" in " ".join(child.cmdline())]
        worker.kill()

    done = sweep_with_a_fault(out, address, kill_the_worker)
    stdout, stderr = done.stdout, done.stderr
    assert done.returncode == 0, stderr
    assert f"{SCENARIOS} scenarios, {SCENARIOS * len(RUNS)} runs" in stdout
    table = pd.read_parquet(out / RUNS_FILE)
    assert not table.duplicated(["scenario", "controller", "condition"]).any()
    assert (out / RUNS_FILE).read_bytes() == reference_table.read_bytes()


@pytest.fixture
def small_disk(tmp_path):
    """A folder on a tmpfs of 400 KiB (two of the sweep's ≈ 164 KB parts), remounted larger by
    calling the fixture's value; a real full disk needs root to mount, else the test is
    skipped (test_engine's full-disk test runs everywhere)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a small tmpfs needs root (and mount)")
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=400k", "tmpfs", str(disk)],
                             capture_output=True, text=True, check=False)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs: {mounted.stderr.strip()}")

    def grow() -> None:
        subprocess.run(["mount", "-o", "remount,size=64m", str(disk)], check=True)

    try:
        yield disk, grow
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


@pytest.mark.slow
def test_a_full_disk_mid_sweep_names_the_part_and_resume_goes_on(reference_table, small_disk,
                                                                  shared_cluster) -> None:
    # the parent writes the parts: the sweep and its resume on the session's shared cluster
    disk, grow = small_disk
    out = disk / "sweep"
    done = run_sweep_cli(out, *shared_cluster)
    assert done.returncode == 1, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    match = re.fullmatch(r"error: no space left on device writing (\S+): (\d+) scenarios are kept; "
                         r"free space and rerun with --resume", done.stderr.strip())
    assert match, done.stderr
    kept = int(match[2])
    assert Path(match[1]).parent == out / "parts" and Path(match[1]).name.startswith("scenario-")
    assert kept < SCENARIOS and len(parts(out)) == kept
    assert not list((out / "parts").glob(".*.tmp"))  # the half-written part removed
    grow()  # space freed
    resumed = run_sweep_cli(out, *shared_cluster, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert f"({SCENARIOS - kept} scenarios computed now, {kept} kept)" in resumed.stdout
    assert (out / RUNS_FILE).read_bytes() == reference_table.read_bytes()


@pytest.mark.slow
def test_scheduler_lost_mid_sweep_is_one_line_and_resume_goes_on(
    reference_table, external_processes, tmp_path, shared_cluster
) -> None:
    """SIGTERM to the scheduler (it closes its connections: the client's reconnection attempts
    were a page of distributed's tracebacks on stderr) once a scenario is finished; resumed on
    another cluster (the session's shared one)."""
    address, scheduler, _ = external_processes
    out = tmp_path / "lost"
    done = sweep_with_a_fault(out, address, lambda: os.killpg(scheduler.pid, signal.SIGTERM))
    stderr = done.stderr
    assert done.returncode == 1, stderr
    assert len(stderr.strip().splitlines()) == 1, stderr
    kept = len(parts(out))
    assert 1 <= kept < SCENARIOS
    assert stderr.startswith(f"error: scheduler {address}: lost mid-sweep; {kept} of {SCENARIOS} "
                             "scenarios finished and are kept") and "--resume" in stderr, stderr
    resumed = run_sweep_cli(out, *shared_cluster, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert f"({SCENARIOS - kept} scenarios computed now, {kept} kept)" in resumed.stdout
    assert (out / RUNS_FILE).read_bytes() == reference_table.read_bytes()


def damage_a_data_page(path: Path) -> None:
    """Flip one byte inside the compressed data of the part's largest column chunk (its
    footer intact: the file opens, its metadata reads)."""
    import pyarrow.parquet as pq

    group = pq.ParquetFile(path).metadata.row_group(0)
    chunk = max((group.column(i) for i in range(group.num_columns)),
                key=lambda c: c.total_compressed_size)
    data = bytearray(path.read_bytes())
    data[chunk.data_page_offset + chunk.total_compressed_size // 2] ^= 0xFF
    path.write_bytes(bytes(data))


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["truncated", "data page"])
def test_a_damaged_part_is_named_with_the_way_to_recover(reference_table, params, tmp_path,
                                                         damage) -> None:
    from stsmc.pipeline.studies.sweep.run import with_overrides

    rows = pd.read_parquet(reference_table).query("scenario == 0").to_dict("records")
    this_sweep = with_overrides(params, scenarios=SCENARIOS, duration=DURATION)
    store_with_a_part(tmp_path / "out", this_sweep).add(0, rows)
    part = tmp_path / "out" / "parts" / "scenario-000000.parquet"
    if damage == "truncated":
        part.write_bytes(part.read_bytes()[: part.stat().st_size // 2])
    else:  # a page checksum refuses it: never read back as other values
        damage_a_data_page(part)
    before = part.read_bytes()
    done = run_sweep_cli(tmp_path / "out", "--resume", timeout=60)
    assert done.returncode == 1, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert done.stderr.startswith(f"error: {part}: damaged"), done.stderr
    assert "delete it" in done.stderr and "--resume" in done.stderr
    assert part.read_bytes() == before and not (tmp_path / "out" / RUNS_FILE).exists()


@pytest.mark.slow
def test_logs_option_writes_every_run_with_its_true_lambda(tmp_path, shared_cluster) -> None:
    from stsmc.pipeline.io.logs import read_run_log

    out, logs = tmp_path / "out", tmp_path / "logs"
    done = subprocess.run([str(STSMC), "sweep", "-p", str(PARAMS_FILE), "--scenarios",
                           "1", "--duration", "0.3", *shared_cluster, "--out", str(out),
                           "--logs", str(logs), "-q"], capture_output=True, text=True,
                          timeout=120, cwd="/", check=False)
    assert done.returncode == 0, done.stderr
    names = sorted(p.name for p in (logs / "scenario-000000").iterdir())
    assert names == sorted(f"{c}-{k}.mcap" for c, k in RUNS)
    log = read_run_log(logs / "scenario-000000" / "hostsmc-uncertain.mcap")
    assert log.metadata["scenario"] == 0 and np.all(np.isfinite(log.lambda_true))
    assert log.metadata["params"]["conditions"]["uncertain"]["payload_inertia"]
    table = pd.read_parquet(out / RUNS_FILE)
    row = table[(table.controller == "hostsmc") & (table.condition == "uncertain")].iloc[0]
    assert np.isfinite(row["lambda_estimation_rms_error_rad_per_s2"])
