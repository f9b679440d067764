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
        """Run every controller × condition of the parameters, then write the report and the
        3-D replays (OUT/replays/{condition}.html)."""
        params_, runs = prepare(params, None, None, None)
        summaries = execute(params_, runs, out / "logs", jobs)
        print_summary(summaries)
        build_report(params, out / "logs", out)
        write_replays(summaries, out / "logs", out)
        report_failures(summaries)
