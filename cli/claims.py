"""`stsmc claims`: the paper's claims over a sweep's scenarios, from runs.parquet alone."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from stsmc.cli.common import EXIT_FAILED, FiguresOption, ParamsOption, fail, handles_errors
from stsmc.pipeline.config import load_params

RunsOption = Annotated[Path, typer.Option(
    "--runs", "-r", help="The sweep's table (written by `stsmc sweep`).")]


def load_sweep_analysis(params_path: Path, runs_path: Path):
    """The sweep's SweepAnalysis; a table that is missing, broken, lacks columns or was made
    with other parameters is one line and exit 1 (a bad parameter file: exit 2)."""
    from stsmc.pipeline.studies.sweep.factors import analyse_sweep
    from stsmc.pipeline.studies.sweep.table import (
        SweepTableError,
        check_made_with,
        read_sweep_table,
    )

    params = load_params(params_path)
    try:
        table = read_sweep_table(runs_path)
        check_made_with(table, params)
    except SweepTableError as exc:
        raise fail(str(exc), EXIT_FAILED) from None
    return analyse_sweep(table, steady_state_from_s=params.report.steady_state_from_s)


def register(app: typer.Typer) -> None:
    @app.command()
    @handles_errors
    def claims(
        runs: RunsOption = Path("results/sweep/runs.parquet"),
        out: Annotated[Path, typer.Option(
            "--out", "-o", help="Folder for claims.json, tables/, figures/.")] = Path(
            "results/sweep"),
        params: ParamsOption = Path("params.yaml"),
        figures: FiguresOption = True,
        quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Only errors.")] = False,
    ) -> None:
        """Shares of the paper's claims over a sweep, with intervals; what decides them; the
        setups nearest the paper. Writes claims.json, tables/ and figures/."""
        from stsmc.pipeline.studies.sweep.claims import PAPER_CLAIMS
        from stsmc.pipeline.studies.sweep.install import write_sweep_claims
        from stsmc.pipeline.studies.sweep.tables import share_text

        if out.exists() and not out.is_dir():
            raise fail(f"{out}: --out must be a folder")
        analysis = load_sweep_analysis(params, runs)
        write_sweep_claims(analysis, out, figures=figures)
        if not figures and (out / "figures").is_dir():
            typer.echo(f"note: {out}/figures/ left as it was (--no-figures): its figures may be "
                       "of another table", err=True)
        if quiet:
            return
        written = f"{out}/claims.json, {out}/tables/" + (f", {out}/figures/" if figures else "")
        typer.echo(f"claims: {len(analysis.results)} claims over "
                   f"{analysis.table.provenance()['scenarios']} scenarios of {runs} → {written}")
        for name, (_, text) in PAPER_CLAIMS.items():
            typer.echo(f"  {text}: {share_text(analysis.result(name).share)}")
