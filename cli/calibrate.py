"""`stsmc calibrate`: the setup nearest the paper's Tables 1–2, searched on Dask (method §10)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from stsmc.cli.common import (
    ConnectTimeoutOption,
    DrakeCheckOption,
    EngineOption,
    FiguresOption,
    ParamsOption,
    ProgressQuietOption,
    SchedulerOption,
    TolerancesOption,
    WorkersOption,
    check_count_options,
    check_study_options,
    handles_errors,
    report_drake_check,
    run_study,
)
from stsmc.cli.run import default_jobs
from stsmc.pipeline.config import ParamsError, load_params, with_values


def parse_fixed(items: list[str]) -> dict[str, object]:
    """--fix NAME=VALUE (repeatable) → {name: value}; the value read as YAML (0.001, eq27)."""
    import yaml

    fixed: dict[str, object] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name.strip():
            raise ParamsError(f"--fix {item!r}: expected NAME=VALUE (e.g. control_period=0.001)")
        try:
            fixed[name.strip()] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ParamsError(f"--fix {item!r}: the value is not a number or a name") from None
    return fixed


def register(app: typer.Typer) -> None:
    @app.command()
    @handles_errors
    def calibrate(
        params: ParamsOption = Path("params.yaml"),
        trials: Annotated[int | None, typer.Option(
            "--trials", "-t", help="Setups the search evaluates, the warm start included "
            "(overrides calibrate.trials).", show_default=False)] = None,
        duration: Annotated[float | None, typer.Option(
            "--duration", "-d", help="Simulated seconds per run (overrides calibrate.duration).",
            show_default=False)] = None,
        sampler: Annotated[str | None, typer.Option(
            "--sampler", help="tpe or cmaes (overrides calibrate.sampler).",
            show_default=False)] = None,
        fix: Annotated[list[str] | None, typer.Option(
            "--fix", help="Hold a factor, NAME=VALUE (repeatable; adds to calibrate.fixed).",
            show_default=False)] = None,
        sweep: Annotated[Path, typer.Option(
            "--sweep", "-s", help="The sweep whose nearest setups start the search "
            "(calibrate.warm_start of them).")] = Path("results/sweep/runs.parquet"),
        workers: WorkersOption = default_jobs(),
        scheduler: SchedulerOption = None,
        out: Annotated[Path, typer.Option(
            "--out", "-o", help="Folder for trials.parquet, runs.parquet, best.yaml, "
            "calibration.json, claims.json, tables/ and figures/.")] = Path("results/calibration"),
        resume: Annotated[bool, typer.Option(
            "--resume", help="Keep the setups of the same calibration in --out; run the rest.")] = False,
        connect_timeout: ConnectTimeoutOption = 10.0,
        engine: EngineOption = "compiled",
        drake_check: DrakeCheckOption = None,
        tolerances: TolerancesOption = None,
        analyse_only: Annotated[bool, typer.Option(
            "--analyse-only", help="Search nothing: make best.yaml, calibration.json, "
            "claims.json, tables/ and figures/ again from DIR's trials.parquet and runs.parquet "
            "(the best setup's six runs are run again to check best.yaml; DVC's "
            "calibrate_report stage).")] = False,
        figures: FiguresOption = True,
        quiet: ProgressQuietOption = False,
    ) -> None:
        """Search the scenario space for the setup nearest the paper's Tables 1–2; write its
        parameter file (best.yaml), its cells beside the paper's and the claims near it."""
        from stsmc.pipeline.studies.calibrate.analysis import write_calibration
        from stsmc.pipeline.studies.calibrate.rerun import rerun_text
        from stsmc.pipeline.studies.calibrate.run import run_calibration

        check_count_options((trials, "--trials", "setups"))
        tolerance_table = check_study_options(duration=duration, workers=workers, engine=engine,
                                              tolerances=tolerances, drake_check=drake_check)
        params_ = load_params(params)
        overrides: dict[str, object] = {}
        if trials is not None:
            overrides["calibrate.trials"] = trials
        if duration is not None:
            overrides["calibrate.duration"] = duration
        if sampler is not None:
            overrides["calibrate.sampler"] = sampler
        if fix:
            overrides["calibrate.fixed"] = {**params_.calibrate.fixed, **parse_fixed(fix)}
        if overrides:
            params_ = with_values(params_, overrides, "--trials/--duration/--sampler/--fix")

        def analyse() -> None:
            document = write_calibration(out, params_, figures=figures)
            if not quiet:
                best = document["best"]
                typer.echo(f"{out}: best.yaml, calibration.json, claims.json, tables/{', figures/' if figures else ''} "
                           f"from its tables; nearest the paper: trial {best['trial']} at "
                           f"{best['distance']:.3f} ({rerun_text(document['rerun'])})")

        def run(progress):
            result = run_calibration(params_, out=out, sweep_runs=sweep, workers=workers,
                                     scheduler=scheduler, connect_timeout_s=connect_timeout,
                                     resume=resume, progress=progress, engine=engine,
                                     drake_check=drake_check, tolerances=tolerance_table)
            return result, write_calibration(out, params_, figures=figures)

        done = run_study(out, noun="setups", run=run, quiet=quiet, analyse_only=analyse_only,
                         analyse=analyse)
        if analyse_only:
            return
        result, document = done
        best = document["best"]
        typer.echo(f"{out}: {len(result.trials)} setups ({result.computed} computed now, "
                   f"{result.kept} kept), {result.wall_s:.1f} s wall; nearest the paper: trial "
                   f"{best['trial']} at {best['distance']:.3f} (worst cell ×"
                   f"{best['worst_cell_factor']:.2f}) → {out}/best.yaml "
                   f"({rerun_text(document['rerun'])})")
        report_drake_check(result.drake_check)
        for name, shares in (document["claims"] or {}).items():
            if shares:
                text = ", ".join(f"{claim.split('/')[-1]} {s['k']}/{s['n']}"
                                 for claim, s in shares.items())
                typer.echo(f"  {name}: {text}")
