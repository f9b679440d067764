"""`stsmc tune`: each controller tuned with the same budget, on Dask (method §9)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from stsmc.cli.common import (
    EXIT_FAILED,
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
    fail,
    handles_errors,
    report_drake_check,
    run_study,
)
from stsmc.cli.run import default_jobs
from stsmc.pipeline.config import ParamsError, load_params, with_values


def register(app: typer.Typer) -> None:
    @app.command()
    @handles_errors
    def tune(
        params: ParamsOption = Path("params.yaml"),
        scenario: Annotated[list[str] | None, typer.Option(
            "--scenario", "-s", help="A setup to tune on: 'default' (the parameter file's own) or "
            "a sweep scenario index; repeat for several (default: the tune section's).",
            show_default=False)] = None,
        trials: Annotated[int | None, typer.Option(
            "--trials", "-t", help="Trials per controller and setup (overrides tune.trials).",
            show_default=False)] = None,
        duration: Annotated[float | None, typer.Option(
            "--duration", "-d", help="Simulated seconds per run (overrides tune.duration).",
            show_default=False)] = None,
        workers: WorkersOption = default_jobs(),
        scheduler: SchedulerOption = None,
        out: Annotated[Path, typer.Option("--out", "-o", help="Folder for trials.parquet, "
                                          "claims.json and figures.")] = Path("results/tune"),
        resume: Annotated[bool, typer.Option(
            "--resume", help="Keep the trials of the same study in --out; run the rest.")] = False,
        connect_timeout: ConnectTimeoutOption = 10.0,
        engine: EngineOption = "compiled",
        drake_check: DrakeCheckOption = None,
        tolerances: TolerancesOption = None,
        analyse_only: Annotated[bool, typer.Option(
            "--analyse-only", help="Run nothing: make DIR/claims.json and DIR/figures/ again "
            "from DIR/trials.parquet (a study of these parameters), e.g. after a change to the "
            "claims (DVC's tune_claims stage).")] = False,
        figures: FiguresOption = True,
        quiet: ProgressQuietOption = False,
    ) -> None:
        """Tune every controller's design on each setup with the same budget; write
        DIR/trials.parquet, DIR/claims.json and DIR/figures/."""
        from stsmc.pipeline.studies.tune.install import write_tuned
        from stsmc.pipeline.studies.tune.run import parse_setup, run_tune, setup_names

        check_count_options((trials, "--trials", "trials"))
        tolerance_table = check_study_options(duration=duration, workers=workers, engine=engine,
                                              tolerances=tolerances, drake_check=drake_check)
        params_ = load_params(params)
        overrides = {}
        if trials is not None:
            overrides["tune.trials"] = trials
        if duration is not None:
            overrides["tune.duration"] = duration
        if overrides:
            params_ = with_values(params_, overrides, "--trials/--duration")
        setups = [parse_setup(name) for name in scenario] if scenario else setup_names(params_)
        if len(set(setups)) != len(setups):
            raise ParamsError(f"--scenario: a setup is named twice ({', '.join(setups)})")
        for name in setups:
            if name != "default" and int(name) >= params_.sweep.scenarios:
                raise ParamsError(f"--scenario {name}: out of range (the sweep has scenarios "
                                  f"0 … {params_.sweep.scenarios - 1}: sweep.scenarios)")

        def analyse() -> None:
            from stsmc.pipeline.studies.tune.run import TRIALS_FILE, read_trials, tune_hash

            trials_path = out / TRIALS_FILE
            _, metadata = read_trials(trials_path)
            if metadata.get("tune_hash") != tune_hash(params_, setups):
                raise fail(f"{trials_path}: a tune study of other parameters or setups: run "
                           "`stsmc tune`", EXIT_FAILED)
            document = write_tuned(trials_path, out, figures=figures)
            if not quiet:
                typer.echo(f"{out}/claims.json{f', {out}/figures/' if figures else ''}: {len(document['claims'])} claims "
                           f"from {trials_path}")

        def run(progress):
            return run_tune(params_, out=out, setups=setups, workers=workers, scheduler=scheduler,
                            connect_timeout_s=connect_timeout, resume=resume, progress=progress,
                            engine=engine, drake_check=drake_check, tolerances=tolerance_table)

        result = run_study(out, noun="trials", run=run, quiet=quiet, analyse_only=analyse_only,
                           analyse=analyse)
        if analyse_only:
            return
        document = write_tuned(result.path, out, figures=figures)
        typer.echo(f"{result.path}: {result.rows} runs ({result.computed} computed now, "
                   f"{result.kept} kept); {result.wall_s:.1f} s wall")
        report_drake_check(result.drake_check)
        for name, claim in document["claims"].items():
            if "curve" in claim:  # a matched claim: its verdict over the budgets
                share = claim["verdict"]["text"]
            else:
                share = "—" if claim["share"] is None else f"{claim['k']}/{claim['n']}"
            typer.echo(f"  {name}: {share}")
