"""`stsmc reproduce`: the full reproduction on the given parameters (run + report + replays)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from stsmc.cli.common import ParamsOption, handles_errors
from stsmc.cli.report import build_report
from stsmc.cli.run import JobsOption, default_jobs, execute, prepare, print_summary, report_failures


def write_replays(summaries, logs_dir: Path, out_dir: Path) -> None:
    """OUT/replays/{condition}.html: the paper's three controllers of each condition side by side
    (the controllers run, if none of them is among those). A condition with a failed run is
    skipped (its shorter log cannot share a timeline); the failure itself is reported by
    `report_failures`."""
    from stsmc.pipeline.interfaces import PAPER_CONTROLLER_NAMES
    from stsmc.pipeline.report.replay import write_condition_replays

    # the paper's three side by side, as DVC's replay stage (the baselines are in the logs)
    ran = list(dict.fromkeys(s.controller for s in summaries))
    controllers = [c for c in ran if c in PAPER_CONTROLLER_NAMES] or ran
    conditions = list(dict.fromkeys(s.condition for s in summaries))
    complete = [k for k in conditions if all(s.status == "ok" for s in summaries
                                             if s.condition == k and s.controller in controllers)]
    for condition in conditions:
        if condition not in complete:
            typer.echo(f"replay of {condition} skipped: one of its runs failed", err=True)
    for result in write_condition_replays(logs_dir, out_dir / "replays", controllers, complete):
        typer.echo(f"replay: {result.path} ({result.logs} runs, {result.frames} frames, "
                   f"{result.bytes / 1e6:.1f} MB)")


def committed_study(path: Path, check, section: str) -> Path | None:
    """`path` when it is a committed study of these parameters (`check(path)` passes), so
    report.md keeps its `section`; a file of other parameters is left out with a note, not an
    error (no study is re-run here); None when there is no file."""
    from stsmc.pipeline.config import ParamsError
    from stsmc.pipeline.studies.sweep.table import SweepTableError

    if not path.is_file():
        return None
    try:
        check(path)
    except (ParamsError, SweepTableError) as exc:
        typer.echo(f"note: report without {section}: {exc}", err=True)
        return None
    return path


def committed_studies(params_path: Path, out_dir: Path) -> dict[str, Path | None]:
    """The committed sweep (OUT/sweep/runs.parquet, `make sweep`: "Over the scenario space"),
    tune study (OUT/tune/trials.parquet, `make tune`: "Tuned with the same budget") and
    calibration (OUT/calibration/calibration.json, `make calibrate`: "Nearest the paper") and
    inference (OUT/inference/inference.json, `make infer`: "What the paper's tables imply") of
    these parameters, as `build_report`'s keywords."""
    from stsmc.cli.report import load_calibration, load_inference, read_tune_study
    from stsmc.pipeline.config import load_params
    from stsmc.pipeline.studies.sweep.table import check_made_with, read_sweep_table

    def check_sweep(runs: Path) -> None:
        check_made_with(read_sweep_table(runs), load_params(params_path))

    return {
        "sweep_runs": committed_study(out_dir / "sweep" / "runs.parquet", check_sweep,
                                      "the sweep's section"),
        "tune_trials": committed_study(out_dir / "tune" / "trials.parquet",
                                       lambda trials: read_tune_study(params_path, trials),
                                       "the tuned section"),
        "calibration": committed_study(out_dir / "calibration" / "calibration.json",
                                       lambda summary: load_calibration(params_path, summary),
                                       "the calibration's section"),
        "inference": committed_study(out_dir / "inference" / "inference.json",
                                     lambda summary: load_inference(params_path, summary),
                                     "the inference's section"),
    }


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
        build_report(params, out / "logs", out, **committed_studies(params, out))
        write_replays(summaries, out / "logs", out)
        report_failures(summaries)
