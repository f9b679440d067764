"""`stsmc infer`: which setups give the paper's Tables 1–2? ABC-SMC on Dask (method §13)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from stsmc.cli.calibrate import parse_fixed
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
    fail,
    handles_errors,
    report_drake_check,
    run_study,
)
from stsmc.cli.run import default_jobs
from stsmc.pipeline.config import ParamsError, load_params


def register(app: typer.Typer) -> None:
    @app.command()
    @handles_errors
    def infer(
        params: ParamsOption = Path("params.yaml"),
        population: Annotated[int | None, typer.Option(
            "--population", "-n", help="Setups accepted per generation (overrides "
            "infer.population).", show_default=False)] = None,
        generations: Annotated[int | None, typer.Option(
            "--generations", "-g", help="Generations at most (overrides infer.max_generations).",
            show_default=False)] = None,
        budget: Annotated[int | None, typer.Option(
            "--budget", "-b", help="Runs at most for the search, 6 per setup (overrides "
            "infer.budget_runs).", show_default=False)] = None,
        duration: Annotated[float | None, typer.Option(
            "--duration", "-d", help="Simulated seconds per run (overrides infer.duration).",
            show_default=False)] = None,
        fix: Annotated[list[str] | None, typer.Option(
            "--fix", help="Hold a factor, NAME=VALUE (repeatable; adds to infer.fixed).",
            show_default=False)] = None,
        workers: WorkersOption = default_jobs(),
        scheduler: SchedulerOption = None,
        out: Annotated[Path, typer.Option(
            "--out", "-o", help="Folder for history.db, runs.parquet, inference.json, "
            "posterior.parquet, best.yaml, tables/ and figures/.")] = Path("results/inference"),
        resume: Annotated[bool, typer.Option(
            "--resume", help="Go on with the inference in --out (its history and parts); "
            "without it an existing history is refused.")] = False,
        early_rejection: Annotated[bool, typer.Option(
            "--early-rejection/--no-early-rejection", help="Stop a setup's runs once its "
            "distance is certain to exceed the generation's ε (exact: the same posterior).")
        ] = True,
        across_code: Annotated[bool, typer.Option(
            "--across-code", help="With --resume: go on with a history made by other code "
            "(its identity the same but the code's hash; the earlier hash kept in the history). "
            "Sound only when the change leaves the stored generations as they are.")] = False,
        connect_timeout: ConnectTimeoutOption = 10.0,
        engine: EngineOption = "compiled",
        drake_check: DrakeCheckOption = None,
        tolerances: TolerancesOption = None,
        analyse_only: Annotated[bool, typer.Option(
            "--analyse-only", help="Infer nothing: make inference.json, posterior.parquet, "
            "best.yaml, tables/ and figures/ again from DIR's history.db and runs.parquet (the "
            "best setup's six runs are run again to check best.yaml; DVC's infer_report "
            "stage).")] = False,
        calibration: Annotated[Path | None, typer.Option(
            "--calibration", help="A calibration's trials.parquet of the same space: its best "
            "setup placed in the posterior (inference.json's `calibration`, the report's "
            "table).", show_default=False)] = None,
        figures: FiguresOption = True,
        quiet: ProgressQuietOption = False,
    ) -> None:
        """ABC-SMC: which setups give the paper's Tables 1–2, how likely each claim is there.

        The posterior's setups over the scenario space, each factor's marginal beside its prior,
        the best setup (best.yaml) and each claim's posterior probability."""
        from stsmc.pipeline.studies.calibrate.rerun import rerun_text
        from stsmc.pipeline.studies.infer.analysis import write_inference
        from stsmc.pipeline.studies.infer.run import HISTORY_FILE, run_inference, with_overrides

        check_count_options((population, "--population", "setups a generation"),
                            (generations, "--generations", "generations"),
                            (budget, "--budget", "runs"))
        if across_code and not resume:
            raise ParamsError("--across-code goes on with a history: it needs --resume")
        tolerance_table = check_study_options(duration=duration, workers=workers, engine=engine,
                                              tolerances=tolerances, drake_check=drake_check)
        params_ = with_overrides(load_params(params), population=population,
                                 generations=generations, budget_runs=budget, duration=duration,
                                 fixed=parse_fixed(fix) if fix else None)
        if calibration is not None and not calibration.is_file():
            raise fail(f"{calibration}: no such calibration table (--calibration)")

        def analyse() -> None:
            document = write_inference(out, params_, calibration=calibration, figures=figures)
            if not quiet:
                typer.echo(f"{out}: inference.json, posterior.parquet, best.yaml, tables/, "
                           f"{'figures/ ' if figures else ''}from its history; best particle {document['best']['key']} "
                           f"at {document['best']['distance']:.3f} ({rerun_text(document['rerun'])})")

        def refuse_a_history() -> None:
            if (out / HISTORY_FILE).exists() and not resume:
                raise fail(f"{out / HISTORY_FILE}: an inference is there already: run with "
                           "--resume to go on with it, or delete it (or choose another --out) to "
                           "start over")

        def run(progress):
            result = run_inference(params_, out=out, workers=workers, scheduler=scheduler,
                                   connect_timeout_s=connect_timeout, resume=resume,
                                   progress=progress, engine=engine, drake_check=drake_check,
                                   tolerances=tolerance_table, early_rejection=early_rejection,
                                   across_code=across_code)
            return result, write_inference(out, params_, stop=result.outcome.stop,
                                           calibration=calibration, figures=figures)

        done = run_study(out, noun="setups (of the budget)", run=run, quiet=quiet,
                         analyse_only=analyse_only, analyse=analyse, before_run=refuse_a_history)
        if analyse_only:
            return
        result, document = done
        post, best = document["posterior"], document["best"]
        typer.echo(f"{out}: {len(document['generations'])} generations, {document['runs_spent']} "
                   f"runs ({result.computed} tasks computed now, {result.kept} kept), "
                   f"{result.wall_s:.1f} s wall; stopped: {document['stop']['text']}")
        for row in document["generations"]:
            epsilon = "any finished" if row["epsilon"] is None else f"{row['epsilon']:.4f}"
            move = row.get("move")
            if move:
                typer.echo(f"  generation {row['generation']} (resample-move): ε {epsilon}, "
                           f"{move['accepted']} of {move['proposals']} moves accepted in "
                           f"{move['sweeps']} sweeps ({move['simulated']} simulated), "
                           f"{100 * move['moved_share']:.1f} % of {move['copies']} copies moved, "
                           f"{move['particles']} distinct, n_eff {row['n_eff']:.0f}, "
                           f"{row['runs']} runs ({row['runs_saved']} saved)")
                continue
            typer.echo(f"  generation {row['generation']}: ε {epsilon}, {row['particles']} of "
                       f"{row['proposed']} accepted ({row['evaluated']} evaluated), n_eff "
                       f"{row['n_eff']:.0f}, {row['runs']} runs ({row['runs_saved']} saved)")
        identified = document["marginals"]["identified"]
        typer.echo(f"  posterior: n_eff {post['n_eff']:.0f}; identified: "
                   f"{', '.join(identified) or 'none'}; best particle {best['key']} at "
                   f"{best['distance']:.3f} → {out}/best.yaml ({rerun_text(document['rerun'])})")
        for name in ("paper/error_ranking", "paper/hostsmc_insensitivity", "paper/chattering_ranking"):
            entry = document["claims"][name]
            if entry["probability"] is not None:
                typer.echo(f"  P({name.split('/')[-1]}) = {entry['probability']:.2f} ± "
                           f"{entry['standard_error']:.2f}")
        report_drake_check(result.drake_check)
