"""Numeric regression: fresh simulations against the committed baselines (`stsmc check`).

The short check (all six runs, 2 s each) is CI's guard: any change to a controller, the model,
the reference or a metric moves some metric beyond the tolerances of results/tolerances.yaml
(each tolerance's reason is written there). The full check runs the default 10 s and compares
with the committed results/metrics.json, which is what the README promises to reproduce."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from stsmc.cli.main import app

REPO = Path(__file__).resolve().parents[1]
SHORT_BASELINE = REPO / "results" / "baselines" / "short-2s" / "metrics.json"
FULL_BASELINE = REPO / "results" / "metrics.json"
TOLERANCES = REPO / "results" / "tolerances.yaml"


def check(*args: str | Path):
    # every path given explicitly: the CLI's defaults are relative to the working directory
    return CliRunner().invoke(app, ["check", "--params", str(REPO / "params.yaml"), *map(str, args)])


def test_short_regression_matches_the_committed_baseline() -> None:
    result = check("--duration", "2", "--baseline", SHORT_BASELINE, "--tolerances", TOLERANCES)
    assert result.exit_code == 0, result.output
    assert "check passed" in result.output


@pytest.fixture(scope="module")
def fresh_full(tmp_path_factory) -> Path:
    """The default full-length metrics of every run the committed metrics.json has (the
    paper's three and the baselines: DVC simulates all five), simulated afresh."""
    path = tmp_path_factory.mktemp("fresh") / "metrics.json"
    path.write_bytes(FULL_BASELINE.read_bytes())  # the template: which runs to simulate
    result = check("--baseline", path, "--tolerances", TOLERANCES, "--write-baseline")
    assert result.exit_code == 0, result.output
    return path


@pytest.mark.slow
def test_fresh_full_run_reproduces_the_committed_results(fresh_full: Path) -> None:
    result = check("--metrics", fresh_full, "--baseline", FULL_BASELINE, "--tolerances", TOLERANCES)
    assert result.exit_code == 0, result.output


@pytest.mark.slow
def test_check_fails_when_a_committed_rms_error_is_worsened_by_half(
    fresh_full: Path, tmp_path: Path
) -> None:
    baseline = json.loads(FULL_BASELINE.read_text())
    baseline["esmc"]["uncertain"]["rms_error_m"] *= 1.5
    worsened = tmp_path / "baseline.json"
    worsened.write_text(json.dumps(baseline))
    result = check("--metrics", fresh_full, "--baseline", worsened, "--tolerances", TOLERANCES)
    assert result.exit_code == 1
    assert "esmc/uncertain/rms_error_m" in result.output
    assert "1 of" in result.output  # exactly that metric, nothing else


# --------------------------------------------------------------------------------- the sweep

SWEEP_BASELINE = REPO / "results" / "baselines" / "sweep-tiny" / "claims.json"
COMMITTED_SWEEP = REPO / "results" / "sweep"


@pytest.mark.slow
def test_tiny_sweep_claims_match_the_committed_baseline(tmp_path: Path, shared_cluster) -> None:
    # a fresh sweep of the baseline's size (3 scenarios × 1.5 s, on the session's shared
    # cluster): any change to a controller, the model, a metric or a claim moves a count, ratio
    # or distance. It runs the controllers the baseline has (its "runs"): a baseline made
    # before the method §11 baselines joined the sweep has the paper's three, whose scenarios
    # and rows those do not change.
    import yaml

    from stsmc.pipeline.control.registry import controller_names
    from tests.conftest import edited_params

    present = {key.split("/")[0] for key in json.loads(SWEEP_BASELINE.read_text())["runs"]}
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(edited_params(
        {"sweep.controllers": [c for c in controller_names() if c in present]}), sort_keys=False))
    result = CliRunner().invoke(app, ["check", "--params", str(params), "--sweep-baseline",
                                      str(SWEEP_BASELINE), "--tolerances", str(TOLERANCES),
                                      *shared_cluster])
    assert result.exit_code == 0, result.output
    assert "check passed" in result.output


def test_sweep_check_names_a_claim_whose_count_moved(tmp_path: Path) -> None:
    baseline = json.loads(SWEEP_BASELINE.read_text())
    name = "pairwise/hostsmc<tsmc/rms_error_m/certain"
    claim = baseline["claims"][name]
    claim["k"] = claim["k"] - 1 if claim["k"] else 1  # one scenario's verdict flipped
    moved = tmp_path / "claims.json"
    moved.write_text(json.dumps(baseline))
    result = check("--sweep-baseline", moved, "--claims", SWEEP_BASELINE, "--tolerances",
                   TOLERANCES)
    assert result.exit_code == 1
    assert f"claims/{name}/k" in result.output
    assert "1 of" in result.output  # exactly that value, nothing else


@pytest.mark.slow  # the committed sweep's whole analysis (its 512 scenarios' sensitivities)
@pytest.mark.skipif(not (COMMITTED_SWEEP / "runs.parquet").is_file(),
                    reason="results/sweep/runs.parquet not present (a DVC output: `make results` "
                    "or `dvc pull`/`dvc repro` makes it)")
def test_committed_claims_match_the_committed_sweep_table() -> None:
    from stsmc.pipeline.analysis.metrics import metrics_json_text
    from stsmc.pipeline.config import load_params
    from stsmc.pipeline.studies.sweep.factors import analyse_sweep
    from stsmc.pipeline.studies.sweep.table import read_sweep_table
    from stsmc.pipeline.studies.sweep.tables import claims_document

    t0 = load_params(REPO / "params.yaml").report.steady_state_from_s
    analysis = analyse_sweep(read_sweep_table(COMMITTED_SWEEP / "runs.parquet"),
                             steady_state_from_s=t0)
    committed = (COMMITTED_SWEEP / "claims.json").read_text(encoding="utf-8")
    assert metrics_json_text(claims_document(analysis)) == committed, (
        "results/sweep/claims.json is stale: run `make results`")
