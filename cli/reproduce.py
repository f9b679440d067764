"""`stsmc reproduce`: the full reproduction on the given parameters (run + report + replays)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from stsmc.cli.common import ParamsOption, handles_errors
from stsmc.cli.report import build_report
from stsmc.cli.run import JobsOption, default_jobs, execute, prepare, print_summary, report_failures


def write_replays(summaries, logs_dir: Path, out_dir: Path) -> None:
    """OUT/replays/{condition}.html: the controllers of each condition side by side. A condition
    with a failed run is skipped (its shorter log cannot share a timeline); the failure itself
    is reported by `report_failures`."""
    from stsmc.pipeline.replay import write_condition_replays

    controllers = list(dict.fromkeys(s.controller for s in summaries))
    conditions = list(dict.fromkeys(s.condition for s in summaries))
    complete = [k for k in conditions if all(s.status == "ok" for s in summaries if s.condition == k)]
    for condition in conditions:
        if condition not in complete:
            typer.echo(f"replay of {condition} skipped: one of its runs failed", err=True)
    for result in write_condition_replays(logs_dir, out_dir / "replays", controllers, complete):
        typer.echo(f"replay: {result.path} ({result.logs} runs, {result.frames} frames, "
                   f"{result.bytes / 1e6:.1f} MB)")


def committed_sweep(params_path: Path, out_dir: Path) -> Path | None:
    """OUT/sweep/runs.parquet when it is a sweep of these parameters (the committed default
    sweep, `make sweep`), so report.md keeps its "Over the scenario space" section; a table of
    other parameters is left out with a note, not an error (the sweep is not re-run here)."""
    from stsmc.pipeline.config import load_params
    from stsmc.pipeline.studies.claims import (
        SweepTableError,
        check_made_with,
        read_sweep_table,
    )

    runs = out_dir / "sweep" / "runs.parquet"
    if not runs.is_file():
        return None
    try:
        check_made_with(read_sweep_table(runs), load_params(params_path))
    except SweepTableError as exc:
        typer.echo(f"note: report without the sweep's section: {exc}", err=True)
        return None
    return runs


def committed_tune(params_path: Path, out_dir: Path) -> Path | None:
    """OUT/tune/trials.parquet when it is a tune study of these parameters (the committed one,
    `make tune`), so report.md keeps "Tuned with the same budget"; else a note, not an error."""
    from stsmc.cli.report import load_tuned_analysis
    from stsmc.pipeline.config import ParamsError

    trials = out_dir / "tune" / "trials.parquet"
    if not trials.is_file():
        return None
    try:
        load_tuned_analysis(params_path, trials)
    except ParamsError as exc:
        typer.echo(f"note: report without the tuned section: {exc}", err=True)
        return None
    return trials


def committed_calibration(params_path: Path, out_dir: Path) -> Path | None:
    """OUT/calibration/calibration.json when it is a calibration of these parameters (the
    committed one, `make calibrate`), so report.md keeps "Nearest the paper"; else a note."""
    from stsmc.cli.report import load_calibration
    from stsmc.pipeline.config import ParamsError

    summary = out_dir / "calibration" / "calibration.json"
    if not summary.is_file():
        return None
    try:
        load_calibration(params_path, summary)
    except ParamsError as exc:
        typer.echo(f"note: report without the calibration's section: {exc}", err=True)
        return None
    return summary


def register(app: typer.Typer) -> None:
    @app.command()
    @handles_errors
    def reproduce(
        params: ParamsOption = Path("params.yaml"),
        out: Annotated[Path, typer.Option("--out", "-o", help="Results folder (logs go in OUT/logs).")] = Path(
            "results"
        ),
        jobs: JobsOption = default_jobs(),
    ) -> None:
        """Run every controller × condition of the parameters, then write the report (with the
        claims of OUT/sweep/runs.parquet, when it is a sweep of these parameters) and the 3-D
        replays (OUT/replays/{condition}.html)."""
        params_, runs = prepare(params, None, None, None)
        summaries = execute(params_, runs, out / "logs", jobs)
        print_summary(summaries)
        build_report(params, out / "logs", out, sweep_runs=committed_sweep(params, out),
                     tune_trials=committed_tune(params, out),
                     calibration=committed_calibration(params, out))
        write_replays(summaries, out / "logs", out)
        report_failures(summaries)
