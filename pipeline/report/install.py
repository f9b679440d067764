"""`write_report`: the whole results folder — metrics.json, tables/, figures/, report.md —
built in a temporary sibling folder and only then moved into place, so an exception anywhere
(bad log, plotting error, full disk) leaves the previous results intact and never a partial
table. Only the entries it owns (`OWNED_ENTRIES`) are replaced; anything else in the folder is
left alone. `write_sweep_claims` does the same for a sweep's folder (claims.json, tables/,
figures/ beside runs.parquet, which it leaves alone)."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from stsmc.pipeline.interfaces import RunLog
from stsmc.pipeline.metrics import (
    all_metrics,
    atomic_write_text,
    validate_run_log,
    write_metrics_json,
)
from stsmc.pipeline.report.claims import evaluate_claims, unavailable_runs
from stsmc.pipeline.report.common import ProgressCallback
from stsmc.pipeline.report.figures import runs_by_condition, write_figures
from stsmc.pipeline.report.markdown import report_markdown
from stsmc.pipeline.report.sweep_factors import SweepAnalysis
from stsmc.pipeline.report.sweep_figures import write_sweep_figures
from stsmc.pipeline.report.sweep_markdown import sweep_section_markdown
from stsmc.pipeline.report.sweep_tables import claims_document, sweep_tables
from stsmc.pipeline.report.tables import report_tables, write_tables

OWNED_ENTRIES = ("metrics.json", "tables", "figures", "report.md")
SWEEP_OWNED_ENTRIES = ("claims.json", "tables", "figures")
SWEEP_LINK = "sweep"  # the sweep folder as report.md links it (results/sweep beside report.md)


def _install(staging: Path, out_dir: Path, entries: tuple[str, ...] = OWNED_ENTRIES) -> None:
    """Move the owned `entries` from `staging` into `out_dir`, rolling back on failure."""
    if not out_dir.exists():
        os.replace(staging, out_dir)  # one rename: atomic
        return
    backup = Path(tempfile.mkdtemp(dir=out_dir.parent, prefix=f".{out_dir.name}.old-"))
    moved_aside: list[str] = []
    installed: list[str] = []
    try:
        for name in entries:
            target = out_dir / name
            if target.exists() or target.is_symlink():
                os.replace(target, backup / name)
                moved_aside.append(name)
            os.replace(staging / name, target)
            installed.append(name)
    except BaseException:
        for name in reversed(installed):
            os.replace(out_dir / name, staging / name)
        for name in reversed(moved_aside):
            os.replace(backup / name, out_dir / name)
        raise
    finally:
        shutil.rmtree(backup, ignore_errors=True)


def write_report(
    logs: list[RunLog],
    out_dir: Path,
    *,
    chattering_cutoff_hz: float,
    reaching_band: float,
    steady_state_from_s: float = 0.0,
    sweep: SweepAnalysis | None = None,
    progress: ProgressCallback | None = None,
) -> dict[str, Any]:
    """Write metrics.json, tables/, figures/ and report.md into `out_dir` as a whole and
    return the all_metrics() dict. `chattering_cutoff_hz` [Hz], `reaching_band` [rad/s],
    `steady_state_from_s` [s] (T₀ of the "t ≥ T₀" columns, verdict lines and findings);
    `sweep`: a sweep's claims, for the "Over the scenario space" section (linking to its
    folder `out_dir/sweep`, written by `write_sweep_claims`); `progress(message)` is called
    before each step. Raises (leaving `out_dir` untouched) on invalid logs."""
    out_dir = Path(out_dir)

    def step(message: str) -> None:
        if progress:
            progress(message)

    step("metrics")
    for log in logs:
        validate_run_log(log)
    metrics = all_metrics(
        logs,
        chattering_cutoff_hz=chattering_cutoff_hz,
        reaching_band=reaching_band,
        steady_state_from_s=steady_state_from_s,
    )
    unavailable = unavailable_runs(logs)
    verdicts = evaluate_claims(metrics, unavailable=unavailable)

    out_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=out_dir.parent, prefix=f".{out_dir.name}.staging-"))
    try:
        write_metrics_json(metrics, staging / "metrics.json")

        step("tables")
        tables = report_tables(metrics, unavailable, chattering_cutoff_hz)
        write_tables(tables, staging / "tables", metrics["provenance"])

        figures = write_figures(
            runs_by_condition(logs),
            staging / "figures",
            chattering_cutoff_hz=chattering_cutoff_hz,
            reaching_band=reaching_band,
            steady_state_from_s=steady_state_from_s,
            progress=progress,
        )

        step("report.md")
        section = None
        if sweep is not None:
            section = sweep_section_markdown(sweep, metrics, unavailable, link_prefix=SWEEP_LINK)
        atomic_write_text(
            staging / "report.md",
            report_markdown(logs, metrics, tables, figures, verdicts, unavailable,
                            sweep_section=section),
        )

        step(f"install into {out_dir}")
        _install(staging, out_dir)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return metrics


def write_sweep_claims(
    analysis: SweepAnalysis, out_dir: Path, *, progress: ProgressCallback | None = None
) -> dict[str, Any]:
    """Write claims.json, tables/ and figures/ of a sweep into `out_dir` as a whole (staged,
    then swapped in; anything else there, e.g. runs.parquet, is left alone) and return
    claims.json's content."""
    out_dir = Path(out_dir)
    document = claims_document(analysis)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=out_dir.parent, prefix=f".{out_dir.name}.staging-"))
    try:
        write_metrics_json(document, staging / "claims.json")
        if progress:
            progress("tables")
        write_tables(sweep_tables(analysis), staging / "tables", document["provenance"])
        write_sweep_figures(analysis, staging / "figures", progress=progress)
        if progress:
            progress(f"install into {out_dir}")
        _install(staging, out_dir, SWEEP_OWNED_ENTRIES)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return document
