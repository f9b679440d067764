"""The DVC pipeline and the README's main job: in a fresh clone, offline and with no remote,
`stsmc reproduce` rebuilds every log and replay, DVC's own stages rebuild them byte for byte,
and both leave every committed file as it is but for the source-revision stamps (numbers,
tables, figures, report, metrics.json: the text numbers are rounded so that the logs' last
bits, which depend on the CPU, do not show; dvc.lock's hashes of those logs are the machine's);
metrics show and experiments work."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from stsmc.pipeline.io.fingerprint import stale_fingerprints
from stsmc.pipeline.studies.verification.against_head import (
    MACHINE_OUTPUTS,
    changes_beyond_stamps,
)

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent  # the venv's bin: dvc and stsmc
DVC = BIN / "dvc"
SOURCE = ("cli", "pipeline", "models", "pyproject.toml", "constraints.txt")

pytestmark = [
    pytest.mark.slow,  # a clone, `stsmc reproduce`, `dvc repro` and an experiment in it
    pytest.mark.skipif(
        shutil.which("git") is None or not (REPO / ".git").exists() or not DVC.exists(),
        reason="needs a git checkout and dvc (make test installs it)",
    ),
]


def run(*args: str | Path, cwd: Path, timeout: float = 300.0) -> subprocess.CompletedProcess:
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
           "DVC_NO_ANALYTICS": "1"}
    return subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout, check=False)


def source_is_committed() -> bool:
    # the clone runs this checkout's code (the venv's editable install): uncommitted code
    # would be measured against the committed results and dvc.lock. Anything else may be
    # touched (e.g. `make reproduce` rewrote results/ here): the clone has the committed files.
    status = run("git", "status", "--porcelain", "--untracked-files=no", "--", *SOURCE, cwd=REPO)
    return status.returncode == 0 and status.stdout.strip() == ""


def _lock_hashes(text: str) -> dict[str, dict]:
    """dvc.lock's hash fields (md5, size, nfiles) by stage and path, and the rest of each stage."""
    hashes = {}
    for name, stage in (yaml.safe_load(text) or {}).get("stages", {}).items():
        for kind in ("deps", "outs"):
            for entry in stage.get(kind) or []:
                hashes[(name, kind, entry["path"])] = {k: v for k, v in entry.items()
                                                       if k != "path"}
        hashes[(name, "stage", "")] = {k: v for k, v in stage.items() if k not in ("deps", "outs")}
    return hashes


def changes_beyond_stamps_and_their_hashes(clone: Path) -> list[str]:
    """What `changes_beyond_stamps` says of results/, and of dvc.lock the entries that changed
    other than the hashes of (a) the machine's outputs (the logs and replays) and (b) files
    that are themselves unchanged but for the source-revision stamps: any commit to the
    source, a docstring's included, moves the stamp that report.md and metrics.json carry, and
    with it their hashes (docs/design/dvc-fingerprint.md)."""
    changed = changes_beyond_stamps(clone, ("results",))
    old = _lock_hashes(run("git", "show", "HEAD:dvc.lock", cwd=clone).stdout)
    new = _lock_hashes((clone / "dvc.lock").read_text(encoding="utf-8"))
    for key in sorted(set(old) | set(new)):
        if old.get(key) == new.get(key):
            continue
        stage, kind, path = key
        if kind != "stage" and key in old and key in new and (
                path.startswith(MACHINE_OUTPUTS) or changes_beyond_stamps(clone, (path,)) == []):
            continue  # the same file, but for its stamps: only its hash moved
        changed.append(f"dvc.lock: {stage} {kind} {path}".rstrip())
    return changed


@pytest.fixture(scope="module")
def clone(tmp_path_factory) -> Path:
    if not source_is_committed():
        pytest.skip("uncommitted source (cli/, pipeline/, models/, pyproject.toml, "
                    "constraints.txt): the clone would run it against the committed results")
    target = tmp_path_factory.mktemp("dvc") / "clone"
    done = run("git", "clone", "--quiet", "--no-hardlinks", REPO, target, cwd=REPO)
    assert done.returncode == 0, done.stderr
    return target


def test_fresh_clone_reproduce_then_repro_give_the_committed_results(clone: Path) -> None:
    # dvc.yaml's stages depend on the code's fingerprints (docs/design/dvc-fingerprint.md),
    # which must be the code's: a change to what runs is recorded in dvc.lock through them
    assert stale_fingerprints(clone) == [], (
        "fingerprints/ does not match the code: `stsmc fingerprint`, then `make verify-results` "
        "or `make results`")
    status = json.loads(run(DVC, "status", "--json", cwd=clone).stdout or "{}")
    # the fingerprint stage runs at every `dvc repro` (always_changed) and rewrites its files
    # only when the code changed; so a docstring- or comment-only commit changes nothing here
    assert status.pop("fingerprint", None) == ["always changed"]
    for stage, changes in status.items():
        for change in changes:
            # a fresh clone lacks only the logs and the replays (git-ignored, no remote); code
            # and parameters must be those dvc.lock records (`make verify-results` records a
            # change that moves no number, `make results` one that does)
            assert set(change) <= {"changed outs", "changed deps"}, (stage, change)
            for path, why in {**change.get("changed outs", {}), **change.get("changed deps", {})}.items():
                assert path.startswith(MACHINE_OUTPUTS) and why in ("not in cache", "deleted"), (
                    f"{stage}: {path} {why}: dvc.lock does not record the current code or "
                    "parameters (`make verify-results` or `make results`)")
    # the README's main job: every committed file as it is, but for the revision stamps
    reproduce = run(BIN / "stsmc", "reproduce", "--jobs", "2", cwd=clone, timeout=900)
    assert reproduce.returncode == 0, reproduce.stdout + reproduce.stderr
    assert changes_beyond_stamps_and_their_hashes(clone) == [], (
        "stsmc reproduce changed committed files")
    # DVC records reproduce's logs and replays as its stages' outputs (their hashes are this
    # machine's: the logs' last bits are its CPU's), then one simulate and one replay stage —
    # the two templates of dvc.yaml's matrices — rebuild their files from DVC's own commands:
    # byte for byte reproduce's. (Every stage rebuilt took ten runs: it proved no more of the
    # commands, and reproduce's runs are these very ones.)
    rebuilt = ("results/logs/hostsmc-uncertain.mcap", "results/replays/uncertain.html")
    reproduced = {path: (clone / path).read_bytes() for path in rebuilt}
    commit = run(DVC, "commit", "--force", "simulate", "replay", cwd=clone)
    assert commit.returncode == 0, commit.stdout + commit.stderr
    again = run(DVC, "repro", "--force", "--single-item", "simulate@hostsmc-uncertain",
                "replay@uncertain", cwd=clone, timeout=900)
    assert again.returncode == 0, again.stdout + again.stderr
    for stage in ("simulate@hostsmc-uncertain", "replay@uncertain"):
        assert f"Running stage '{stage}'" in again.stdout, stage
    assert {path: (clone / path).read_bytes() for path in rebuilt} == reproduced
    # dvc repro: the single runs and replays are now DVC's, the studies committed and up to
    # date, so nothing but the fingerprints may run
    repro = run(DVC, "repro", cwd=clone, timeout=900)
    assert repro.returncode == 0, repro.stdout + repro.stderr
    assert [line for line in repro.stdout.splitlines() if line.startswith("Running stage")] == [
        "Running stage 'fingerprint':"]
    for name in ("tsmc", "esmc", "hostsmc", "computed_torque", "boundary_layer"):
        for condition in ("certain", "uncertain"):
            assert (clone / "results" / "logs" / f"{name}-{condition}.mcap").is_file()
    for condition in ("certain", "uncertain"):
        assert (clone / "results" / "replays" / f"{condition}.html").is_file()
    status = json.loads(run(DVC, "status", "--json", cwd=clone).stdout or "{}")
    assert status == {"fingerprint": ["always changed"]}
    assert changes_beyond_stamps_and_their_hashes(clone) == [], "dvc repro changed committed files"


def stage_edges(clone: Path) -> set[tuple[str, str]]:
    """dvc dag's edges (stage → the stage that reads its outputs), by stage name."""
    shown = run(DVC, "dag", "--md", cwd=clone)
    assert shown.returncode == 0, shown.stderr
    names = dict(re.findall(r'(node\d+)\["([^"]+)"\]', shown.stdout))
    return {(names[a], names[b]) for a, b in re.findall(r"(node\d+)-->(node\d+)", shown.stdout)}


def test_metrics_show_and_an_experiment(clone: Path) -> None:
    shown = run(DVC, "metrics", "show", "--json", cwd=clone)
    assert shown.returncode == 0, shown.stderr
    assert "rms_error_m" in shown.stdout
    assert "ranking/rms_error_m/certain" in shown.stdout  # the sweep's claims.json
    # what a change re-runs: the sweep's table feeds its claims and the calibration (warm start,
    # its space), every study's claims the report; the single runs feed only the report and
    # the replays, so no study's change re-runs them
    edges = stage_edges(clone)
    assert {("sweep", "claims"), ("sweep", "calibrate"), ("claims", "report"),
            ("calibrate", "calibrate_report"), ("calibrate", "infer_report"),
            ("calibrate_report", "report"), ("infer_report", "report"),
            ("tune", "tune_claims"), ("tune_claims", "report")} <= edges
    assert {b for a, b in edges if a.startswith("simulate@")} == {
        "report", "replay@certain", "replay@uncertain"}
    # an experiment on the calibration re-runs it, its report, the inference's analysis (which
    # places the calibration's best in the posterior) and the report — never the sweep, its
    # claims or the single runs (2 setups of 1 s in the sweep's space, whose runs' duration is
    # the calibration's, keep it short). What a change to the sweep re-runs is the edges above:
    # an experiment on it (2 scenarios of 1.5 s) took more than twice this one's CPU, most of
    # the difference the claims stage's 28 figures, which test_claims draws.
    experiment = run(DVC, "exp", "run", "-S", "calibrate.trials=2", "-S", "calibrate.around=1",
                     "-S", "calibrate.duration=1.0", "-S", "calibrate.space=sweep",
                     cwd=clone, timeout=900)
    assert experiment.returncode == 0, experiment.stdout + experiment.stderr
    ran = {line.split("'")[1] for line in experiment.stdout.splitlines()
           if line.startswith("Running stage")}
    assert ran == {"fingerprint", "calibrate", "calibrate_report", "infer_report", "report"}, ran
    # best.yaml is a complete parameter file: both copies carry the experiment's values (their
    # stages declare the whole params.yaml, not only the keys their analyses read)
    for study in ("calibration", "inference"):
        best = yaml.safe_load((clone / "results" / study / "best.yaml").read_text())
        assert best["calibrate"]["trials"] == 2 and best["calibrate"]["space"] == "sweep", study
    calibration = json.loads((clone / "results" / "calibration" / "calibration.json").read_text())
    assert calibration["trials_used"] == 2
    # the metrics that moved (against HEAD): the calibration's and what reads it, not the
    # sweep's (whose claims.json, made by the claims stage with its figures, is what its table
    # gives without them: test_regression)
    moved = json.loads(run(DVC, "metrics", "diff", "--json", cwd=clone).stdout or "{}")
    assert "results/calibration/calibration.json" in moved and "results/sweep/claims.json" not in moved
