"""`stsmc claims` and `stsmc report --sweep` on a real tiny sweep (2 scenarios × 1.5 s), and
their refusals: one line, exit 1 for a bad table (2 for bad parameters), nothing half-written."""

from __future__ import annotations

import json
import shutil
import socket
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from stsmc.pipeline.analysis.metrics import metrics_json_text
from stsmc.pipeline.config import load_params
from stsmc.pipeline.studies.sweep.factors import analyse_sweep
from stsmc.pipeline.studies.sweep.run import PARQUET_METADATA_KEY
from stsmc.pipeline.studies.sweep.table import read_sweep_table
from stsmc.pipeline.studies.sweep.tables import claims_document
from tests.conftest import REPO, stsmc_in_process

TINY_SCENARIOS = 2
TINY_DURATION_S = 1.5  # past T₀ = 1 s: the t ≥ T₀ claims have values


@pytest.fixture(scope="module")
def tiny_sweep(run_stsmc, repo_params, tmp_path_factory, shared_cluster) -> Path:
    """runs.parquet of a real sweep with the repo's parameters, on the session's shared
    cluster (the table is the same on 1 or 2 workers: test_sweep). Read-only."""
    out = tmp_path_factory.mktemp("tiny_sweep")
    result = run_stsmc("sweep", "-p", repo_params, "--scenarios", TINY_SCENARIOS, "--duration",
                       TINY_DURATION_S, *shared_cluster, "--out", out, "--quiet", timeout=300)
    assert result.returncode == 0, result.stderr
    return out / "runs.parquet"


@pytest.fixture(scope="module")
def tiny_claims(run_stsmc, repo_params, tiny_sweep, tmp_path_factory) -> Path:
    """claims.json and tables/ of the tiny sweep. The claim figures, which `stsmc claims` draws
    by `write_sweep_figures` unless --no-figures: their count, bytes and layout in test_claims
    (its 28 figures drawn again here would prove only the option's wiring)."""
    out = tmp_path_factory.mktemp("tiny_claims") / "sweep"
    result = run_stsmc("claims", "-p", repo_params, "--runs", tiny_sweep, "--out", out,
                       "--no-figures")
    assert result.returncode == 0, result.stderr
    assert "(a) HOSTSMC < ESMC < TSMC: RMS and average error" in result.stdout
    return out


@pytest.mark.slow
def test_claims_writes_claims_json_and_tables(tiny_claims, tiny_sweep, repo_params):
    document = json.loads((tiny_claims / "claims.json").read_text())
    assert document["provenance"]["scenarios"] == TINY_SCENARIOS
    assert document["provenance"]["duration_s"] == TINY_DURATION_S
    assert document["provenance"]["sweep_seed"] == load_params(repo_params).sweep.seed
    claim = document["claims"]["ranking/rms_error_m/certain"]
    assert set(claim) >= {"k", "n", "share", "ci95", "not_usable", "decided_by", "pawn"}
    assert claim["n"] + sum(claim["not_usable"].values()) == TINY_SCENARIOS
    assert document["claims"]["paper/error_ranking/steady"]["n"] >= 1  # runs reach past T₀
    for stem in ("claims", "runs", "ratios", "sensitivity", "factor_bins", "nearest_to_paper"):
        assert (tiny_claims / "tables" / f"{stem}.md").is_file()
        assert (tiny_claims / "tables" / f"{stem}.csv").is_file()
    assert not (tiny_claims / "figures").exists()  # --no-figures
    # claims.json is a function of runs.parquet (and T₀) alone: recomputed, byte for byte
    analysis = analyse_sweep(read_sweep_table(tiny_sweep), steady_state_from_s=1.0)
    assert metrics_json_text(claims_document(analysis)) == (tiny_claims / "claims.json").read_text()


@pytest.mark.slow
def test_report_with_the_sweep_places_its_section_beside_the_verdicts(
    run_stsmc, repo_params, short_logs, tiny_sweep, tmp_path
):
    out = tmp_path / "results"
    result = run_stsmc("report", "-p", repo_params, "--logs", short_logs, "--out", out,
                       "--sweep", tiny_sweep, "--no-figures")  # report.md is read
    assert result.returncode == 0, result.stderr
    assert not (out / "figures").exists()
    text = (out / "report.md").read_text()
    verdicts = text.index("## Verdicts on the paper's claims")
    section = text.index("## Over the scenario space")
    assert verdicts < section < text.index("## Findings")
    assert f"N = {TINY_SCENARIOS} scenarios" in text
    assert "verdict over the sweep" in text  # the single run's verdicts beside the sweep's


def one_line_failure(result, code: int, mentions: str) -> None:
    assert result.returncode == code, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert mentions in lines[0]


def damaged_tables(tiny_sweep: Path, folder: Path) -> dict[str, tuple[Path, str]]:
    """name → (a broken runs.parquet, what the error must say)."""
    garbage = folder / "garbage.parquet"
    garbage.write_bytes(b"PAR1 this is not parquet")
    truncated = folder / "truncated.parquet"
    truncated.write_bytes(tiny_sweep.read_bytes()[:200])
    table = pq.read_table(tiny_sweep)
    no_metadata = folder / "no_metadata.parquet"
    pq.write_table(table.replace_schema_metadata({}), no_metadata)
    no_column = folder / "no_column.parquet"
    stored = {PARQUET_METADATA_KEY: table.schema.metadata[PARQUET_METADATA_KEY]}
    pq.write_table(table.drop(["rms_error_m"]).replace_schema_metadata(stored), no_column)
    empty = folder / "empty.parquet"
    pq.write_table(pa.Table.from_pylist([], schema=table.schema), empty)
    return {
        "missing": (folder / "absent.parquet", "sweep table not found"),
        "garbage": (garbage, "not a readable Parquet file"),
        "truncated": (truncated, "not a readable Parquet file"),
        "no metadata": (no_metadata, "not a stsmc sweep table"),
        "no column": (no_column, "no column rms_error_m"),
        "no rows": (empty, "has no rows"),
    }


@pytest.mark.slow
def test_claims_refuses_bad_tables_in_one_line_and_writes_nothing(
    run_stsmc, repo_params, tiny_sweep, tiny_claims, tmp_path, tree_bytes
):
    out = tmp_path / "sweep"
    shutil.copytree(tiny_claims, out)
    before = tree_bytes(out)
    for name, (path, mentions) in damaged_tables(tiny_sweep, tmp_path).items():
        # in this process: each refusal stops on reading the table (the console script's own
        # one-line errors are test_robustness.py's)
        result = stsmc_in_process("claims", "-p", repo_params, "--runs", path, "--out", out)
        one_line_failure(result, 1, mentions)
        assert tree_bytes(out) == before, name
    assert not list(tmp_path.glob(".sweep.staging-*"))


@pytest.mark.slow
def test_claims_refuses_a_table_of_other_parameters_and_bad_parameters(
    run_stsmc, tiny_sweep, write_params, tmp_path
):
    out = tmp_path / "out"
    other = write_params({"report.steady_state_from_s": 0.5})  # the sweep used 1.0 s
    result = run_stsmc("claims", "-p", other, "--runs", tiny_sweep, "--out", out)
    one_line_failure(result, 1, "made with other parameters")
    broken = write_params({"report.steady_state_from_s": "soon"}, name="broken.yaml")
    result = run_stsmc("claims", "-p", broken, "--runs", tiny_sweep, "--out", out)
    one_line_failure(result, 2, "steady_state_from_s")
    a_file = tmp_path / "file"
    a_file.write_text("")
    result = run_stsmc("claims", "-p", write_params(name="ok.yaml"), "--runs", tiny_sweep,
                       "--out", a_file)
    one_line_failure(result, 2, "--out must be a folder")
    assert not out.exists()


@pytest.mark.slow  # a sweep on Dask, then the report
def test_report_refuses_a_broken_sweep_and_keeps_the_results(
    run_stsmc, repo_params, short_logs, short_report, tmp_path, tree_bytes
):
    out = tmp_path / "results"
    shutil.copytree(short_report, out)
    before = tree_bytes(out)
    result = run_stsmc("report", "-p", repo_params, "--logs", short_logs, "--out", out,
                       "--sweep", tmp_path / "absent.parquet")
    one_line_failure(result, 1, "sweep table not found")
    assert tree_bytes(out) == before


def test_check_sweep_options_refuse_bad_combinations_and_files(run_stsmc, repo_params, tmp_path):
    result = run_stsmc("check", "-p", repo_params, "--claims", tmp_path / "claims.json")
    one_line_failure(result, 2, "need --sweep-baseline")
    result = stsmc_in_process("check", "-p", repo_params, "--scheduler", "tcp://127.0.0.1:1")
    one_line_failure(result, 2, "--claims, --scenarios and --scheduler need --sweep-baseline")
    # the fresh sweep goes to --scheduler: one that does not answer is the sweep's one line
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    result = stsmc_in_process("check", "-p", repo_params, "--sweep-baseline",
                              REPO / "results" / "baselines" / "sweep-tiny" / "claims.json",
                              "--scheduler", f"tcp://127.0.0.1:{port}", "--connect-timeout", "1")
    one_line_failure(result, 1, f"scheduler tcp://127.0.0.1:{port}: did not answer within 1 s")
    not_claims = tmp_path / "metrics.json"
    not_claims.write_text(json.dumps({"tsmc": {"certain": {"rms_error_m": 1.0}}}))
    result = run_stsmc("check", "-p", repo_params, "--sweep-baseline", not_claims)
    one_line_failure(result, 2, "is not a claims.json")
