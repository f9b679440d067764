"""`write_report`: the whole results folder — metrics.json, tables/, figures/, report.md —
built in a temporary sibling folder and only then moved into place, so an exception anywhere
(bad log, plotting error, full disk) leaves the previous results intact and never a partial
table. Only the entries it owns (`OWNED_ENTRIES`) are replaced; anything else in the folder is
left alone. `staging` and `install_entries` do the same for a sweep's folder
(`studies.install.write_sweep_claims`)."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from stsmc.pipeline.analysis.claims import evaluate_claims, unavailable_runs
from stsmc.pipeline.analysis.metrics import (
    TEXT_SIGNIFICANT_DIGITS,
    all_metrics,
    atomic_write_text,
    validate_run_log,
    write_metrics_json,
)
from stsmc.pipeline.interfaces import RunLog
from stsmc.pipeline.report.common import ProgressCallback
from stsmc.pipeline.report.figures import runs_by_condition, write_figures
from stsmc.pipeline.report.markdown import report_markdown
from stsmc.pipeline.report.tables import report_tables, write_tables
from stsmc.pipeline.studies.sweep.markdown import sweep_section_markdown

if TYPE_CHECKING:
    from stsmc.pipeline.studies.sweep.factors import SweepAnalysis

OWNED_ENTRIES = ("metrics.json", "tables", "figures", "report.md")
SWEEP_LINK = "sweep"  # the sweep folder as report.md links it (results/sweep beside report.md)
TUNE_LINK = "tune"  # likewise the tune study's folder (results/tune)
CALIBRATION_LINK = "calibration"  # and the calibration's (results/calibration)
INFERENCE_LINK = "inference"  # and the inference's (results/inference)
VERDICTS_FIGURE = "verdicts.png"  # the forest plot of every claim across the evidence


def _added_in_sweep(out_dir: Path) -> list[str]:
    """The controllers beside the paper's three that the committed sweep's claims compare
    HOSTSMC with (when the single run has none of them)."""
    from stsmc.pipeline.analysis.verdicts import read_claims
    from stsmc.pipeline.studies.sweep.claims import added_controllers

    claims, _ = read_claims(out_dir / SWEEP_LINK / "claims.json", "sweep")
    names = {key.split("/")[1] for key in claims or {} if key.startswith("versus/")}
    return added_controllers(sorted(names))


@contextmanager
def staging(out_dir: Path) -> Iterator[Path]:
    """A temporary folder beside `out_dir` (so that moving out of it is a rename), removed
    at the end whatever happens."""
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    folder = Path(tempfile.mkdtemp(dir=out_dir.parent, prefix=f".{out_dir.name}.staging-"))
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def owned(entries: tuple[str, ...], figures: bool) -> tuple[str, ...]:
    """A study's owned `entries`, without "figures" when its figures were not drawn."""
    return entries if figures else tuple(e for e in entries if e != "figures")


def install_entries(staging: Path, out_dir: Path, entries: tuple[str, ...] = OWNED_ENTRIES) -> None:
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
    tuned: Any = None,
    calibration: Mapping[str, Any] | None = None,
    inference: Mapping[str, Any] | None = None,
    progress: ProgressCallback | None = None,
    figures: bool = True,
) -> dict[str, Any]:
    """Write metrics.json, tables/, figures/ and report.md into `out_dir` as a whole and
    return the all_metrics() dict. `chattering_cutoff_hz` [Hz], `reaching_band` [rad/s],
    `steady_state_from_s` [s] (T₀ of the "t ≥ T₀" columns, verdict lines and findings);
    `sweep`: a sweep's claims, for the "Over the scenario space" section (linking to its
    folder `out_dir/sweep`, written by `studies.install.write_sweep_claims`); `tuned`: a tune
    study's `studies.tuned.TunedAnalysis`, for "Tuned with the same budget" (linking to
    `out_dir/tune`); `calibration`: a calibration's calibration.json (`studies.calibrated.
    read_summary`), for "Nearest the paper" (linking to `out_dir/calibration`); `inference`: an
    inference's inference.json (`infer.analysis.read_summary`), for "What the paper's tables
    imply" (linking to `out_dir/inference`); `progress(message)`
    is called before each step; `figures=False`: the other files only, byte for byte the same,
    an existing figures/ left as it is. Raises (leaving `out_dir` untouched) on invalid logs."""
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

    with staging(out_dir) as folder:
        write_metrics_json(metrics, folder / "metrics.json", digits=TEXT_SIGNIFICANT_DIGITS)

        step("tables")
        tables = report_tables(metrics, unavailable, chattering_cutoff_hz)
        write_tables(tables, folder / "tables", metrics["provenance"])

        drawn = write_figures(
            runs_by_condition(logs),
            folder / "figures",
            chattering_cutoff_hz=chattering_cutoff_hz,
            reaching_band=reaching_band,
            steady_state_from_s=steady_state_from_s,
            progress=progress,
            draw=figures,
        )

        step("report.md")
        section = None
        if sweep is not None:
            section = sweep_section_markdown(sweep, metrics, unavailable, link_prefix=SWEEP_LINK)
        tuned_section = None
        if tuned is not None:
            from stsmc.pipeline.studies.tune.markdown import tuned_section_markdown

            tuned_section = tuned_section_markdown(tuned, TUNE_LINK).splitlines()
        calibration_section = None
        if calibration is not None:
            from stsmc.pipeline.studies.calibrate.markdown import calibration_section_markdown

            calibration_section = calibration_section_markdown(
                calibration, CALIBRATION_LINK).splitlines()
        inference_section = None
        if inference is not None:
            from stsmc.pipeline.studies.infer.markdown import inference_section_markdown

            inference_section = inference_section_markdown(inference, INFERENCE_LINK).splitlines()
        from stsmc.pipeline.report.common import drake_check_line

        # each study's Drake check, one line at the end of its section
        for lines, study, record in (
                (section, "sweep", sweep and sweep.table.metadata.get("drake_check")),
                (tuned_section, "tune", tuned and tuned.metadata.get("drake_check")),
                (calibration_section, "calibration", calibration and calibration.get("drake_check")),
                (inference_section, "inference",
                 inference and inference.get("provenance", {}).get("drake_check"))):
            text = drake_check_line(study, record)
            if lines is not None and text:
                lines += ["", text]
        from stsmc.pipeline.report.baselines import baselines_section_markdown

        baselines = baselines_section_markdown(metrics, unavailable, sweep=sweep, tuned=tuned,
                                               sweep_link=SWEEP_LINK, tune_link=TUNE_LINK)
        from stsmc.pipeline.analysis.claims import added_in, versus_verdicts
        from stsmc.pipeline.analysis.verdict_table import forest_plot
        from stsmc.pipeline.analysis.verdicts import evidence_rows

        # from the committed claims.json files beside report.md (results/sweep, tune, calibration)
        # and the inference's inference.json (results/inference)
        evidence = evidence_rows(out_dir, verdicts, versus_verdicts(metrics, unavailable=unavailable),
                                 added_in(metrics) or _added_in_sweep(out_dir))
        if figures:
            forest_plot(evidence, folder / "figures" / VERDICTS_FIGURE)
        atomic_write_text(
            folder / "report.md",
            report_markdown(logs, metrics, tables, drawn, verdicts, unavailable,
                            sweep_section=section, calibration_section=calibration_section,
                            inference_section=inference_section,
                            tuned_section=tuned_section, baselines_section=baselines,
                            evidence=evidence, evidence_figure=f"figures/{VERDICTS_FIGURE}"),
        )

        step(f"install into {out_dir}")
        install_entries(folder, out_dir, owned(OWNED_ENTRIES, figures))
    return metrics
