"""The DVC pipeline: in a fresh clone, offline and with no remote, `dvc repro` rebuilds every
log and replay and reproduces the committed results byte for byte (and dvc.lock: the replays
are deterministic); metrics show and experiments work."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent  # the venv's bin: dvc and stsmc
DVC = BIN / "dvc"

pytestmark = pytest.mark.skipif(
    shutil.which("git") is None or not (REPO / ".git").exists() or not DVC.exists(),
    reason="needs a git checkout and dvc (make test installs it)",
)


def run(*args: str | Path, cwd: Path, timeout: float = 300.0) -> subprocess.CompletedProcess:
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
           "DVC_NO_ANALYTICS": "1"}
    return subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout, check=False)


def source_is_committed() -> bool:
    # the logs record the source revision: uncommitted code would (rightly) change them
    status = run("git", "status", "--porcelain", "--untracked-files=no", "--", "cli", "pipeline",
                 "models", "pyproject.toml", "params.yaml", "dvc.yaml", "dvc.lock", "results",
                 cwd=REPO)
    return status.returncode == 0 and status.stdout.strip() == ""


@pytest.fixture(scope="module")
def clone(tmp_path_factory) -> Path:
    if not source_is_committed():
        pytest.skip("uncommitted changes: the committed results are not expected to match")
    target = tmp_path_factory.mktemp("dvc") / "clone"
    done = run("git", "clone", "--quiet", "--no-hardlinks", REPO, target, cwd=REPO)
    assert done.returncode == 0, done.stderr
    return target


def test_fresh_clone_repro_reproduces_committed_results(clone: Path) -> None:
    status = json.loads(run(DVC, "status", "--json", cwd=clone).stdout or "{}")
    for stage, changes in status.items():
        for change in changes:
            # a fresh clone lacks only the logs and the replays (git-ignored, no remote); code
            # and parameters must match dvc.lock, or the committed results are stale
            assert set(change) <= {"changed outs", "changed deps"}, (stage, change)
            for path, why in {**change.get("changed outs", {}), **change.get("changed deps", {})}.items():
                assert path.startswith(("results/logs/", "results/replays/")) and why in (
                    "not in cache", "deleted"), (stage, path, why)
    # the sweep's runs.parquet is committed and up to date: only the logs' stages (and the
    # replays) run, ≈ 1 min; the sweep's own determinism is test_sweep.py's
    repro = run(DVC, "repro", cwd=clone, timeout=900)
    assert repro.returncode == 0, repro.stdout + repro.stderr
    assert "Running stage 'sweep'" not in repro.stdout
    for name in ("tsmc", "esmc", "hostsmc"):
        for condition in ("certain", "uncertain"):
            assert (clone / "results" / "logs" / f"{name}-{condition}.mcap").is_file()
    for condition in ("certain", "uncertain"):
        assert (clone / "results" / "replays" / f"{condition}.html").is_file()
    diff = run("git", "status", "--porcelain", cwd=clone)
    assert diff.stdout.strip() == "", f"dvc repro changed committed files:\n{diff.stdout}"


def test_metrics_show_and_an_experiment(clone: Path) -> None:
    shown = run(DVC, "metrics", "show", "--json", cwd=clone)
    assert shown.returncode == 0, shown.stderr
    assert "rms_error_m" in shown.stdout
    assert "ranking/rms_error_m/certain" in shown.stdout  # the sweep's claims.json
    # an experiment on the sweep's size re-runs the sweep, its claims, the calibration (warm-
    # started from the sweep) and the report, never the single runs (every `report` key is read
    # by the sweep's metrics too, so a report-only experiment does not exist; 2 scenarios of
    # 1.5 s and a calibration of 2 setups of 1 s keep it short)
    experiment = run(DVC, "exp", "run", "-S", "sweep.scenarios=2", "-S", "sweep.duration=1.5",
                     "-S", "calibrate.trials=2", "-S", "calibrate.warm_start=2",
                     "-S", "calibrate.around=1", "-S", "calibrate.duration=1.0",
                     cwd=clone, timeout=900)
    assert experiment.returncode == 0, experiment.stdout + experiment.stderr
    assert "Running stage 'simulate@" not in experiment.stdout
    for stage in ("sweep", "claims", "calibrate", "report"):
        assert f"Running stage '{stage}'" in experiment.stdout, stage
    claims = json.loads((clone / "results" / "sweep" / "claims.json").read_text())
    assert claims["provenance"]["scenarios"] == 2
    calibration = json.loads((clone / "results" / "calibration" / "calibration.json").read_text())
    assert calibration["trials_used"] == 2
