"""`stsmc report`: metrics, tables, figures and report.md from the MCAP logs alone."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from stsmc.cli.common import FiguresOption, ParamsOption, fail, handles_errors
from stsmc.pipeline.config import ParamsError, load_params

LogsOption = Annotated[Path, typer.Option("--logs", "-l", help="Folder of MCAP run logs.")]
OutOption = Annotated[Path, typer.Option("--out", "-o", help="Folder for metrics, tables, figures, report.")]


SweepOption = Annotated[Path | None, typer.Option(
    "--sweep", "-s", show_default=False,
    help="A sweep's runs.parquet: add the \"Over the scenario space\" section (its claims.json, "
    "tables and figures, from `stsmc claims`, are linked as OUT/sweep/).")]


TuneOption = Annotated[Path | None, typer.Option(
    "--tune", "-t", show_default=False,
    help="A tune study's trials.parquet: add the \"Tuned with the same budget\" section (its "
    "claims.json and figures, from `stsmc tune`, are linked as OUT/tune/).")]


CalibrationOption = Annotated[Path | None, typer.Option(
    "--calibration", "-c", show_default=False,
    help="A calibration's calibration.json: add the \"Nearest the paper\" section (its files, "
    "from `stsmc calibrate`, are linked as OUT/calibration/).")]


ReadmeOption = Annotated[Path | None, typer.Option(
    "--readme", show_default=False,
    help="Write report.md's first table into this file's <!-- verdicts:start --> … "
    "<!-- verdicts:end --> block (README.md's results).")]
InferenceOption = Annotated[Path | None, typer.Option(
    "--inference", "-i", show_default=False,
    help="An inference's inference.json: add the \"What the paper's tables imply\" section (its "
    "files, from `stsmc infer`, are linked as OUT/inference/).")]


def _load_summary(params_path: Path, summary: Path, read_summary, params_identity, what: str,
                  command: str) -> dict:
    """A study's summary JSON (`read_summary`), which must be of these parameters: one line
    naming `what` it is of and the `command` that makes it, if not."""
    from stsmc.pipeline.studies.parts import StudyError

    try:
        document = read_summary(summary)
    except StudyError as exc:
        raise ParamsError(str(exc)) from None
    expected = params_identity(load_params(params_path))
    found = document["provenance"].get("params_identity")
    if found != expected:
        raise ParamsError(f"{summary}: {what} of other parameters (identity {found}, "
                          f"these give {expected}): run `{command}`")
    return document


def load_inference(params_path: Path, summary: Path) -> dict:
    """inference.json, which must be an inference of these parameters (one line if not)."""
    from stsmc.pipeline.studies.infer.analysis import read_summary
    from stsmc.pipeline.studies.infer.run import params_identity

    return _load_summary(params_path, summary, read_summary, params_identity, "an inference",
                         "stsmc infer")


def load_calibration(params_path: Path, summary: Path) -> dict:
    """calibration.json (with claims.json beside it), which must be a calibration of these
    parameters (one line if not)."""
    from stsmc.pipeline.studies.calibrate.analysis import params_identity, read_summary

    return _load_summary(params_path, summary, read_summary, params_identity, "a calibration",
                         "stsmc calibrate")


def read_tune_study(params_path: Path, trials: Path):
    """(frame, metadata) of `trials`, which must be a tune study of these parameters (one line
    if not)."""
    from stsmc.pipeline.studies.parts import StudyError
    from stsmc.pipeline.studies.tune.run import read_trials, tune_hash

    try:
        frame, metadata = read_trials(trials)
    except StudyError as exc:
        raise ParamsError(str(exc)) from None
    expected = tune_hash(load_params(params_path), metadata["setups"])
    if metadata.get("tune_hash") != expected:
        raise ParamsError(f"{trials}: a tune study of other parameters (tune_hash "
                          f"{metadata.get('tune_hash')}, these give {expected}): run `stsmc tune`")
    return frame, metadata


def load_tuned_analysis(params_path: Path, trials: Path):
    """The tuned claims of `trials`, which must be a study of these parameters (one line if
    not)."""
    from stsmc.pipeline.studies.tune.analysis import analyse

    return analyse(*read_tune_study(params_path, trials))


def build_report(params_path: Path, logs_dir: Path, out_dir: Path, *, quiet: bool = False,
                 sweep_runs: Path | None = None, tune_trials: Path | None = None,
                 calibration: Path | None = None, inference: Path | None = None,
                 figures: bool = True) -> dict:
    """Read every log in `logs_dir`, write the report into `out_dir` (atomically); with
    `sweep_runs`, the report includes that sweep's claims."""
    from stsmc.cli.claims import load_sweep_analysis
    from stsmc.pipeline.analysis.metrics import validate_run_log
    from stsmc.pipeline.io.logs import LogError, read_run_logs, run_log_paths
    from stsmc.pipeline.report.install import write_report

    settings = load_params(params_path).report
    sweep = None if sweep_runs is None else load_sweep_analysis(params_path, sweep_runs)
    tuned = None if tune_trials is None else load_tuned_analysis(params_path, tune_trials)
    calibrated = None if calibration is None else load_calibration(params_path, calibration)
    inferred = None if inference is None else load_inference(params_path, inference)
    logs = read_run_logs(logs_dir)
    # A log can be readable yet unusable for metrics (e.g. a run that diverged at its first
    # step has one sample): refuse it here, naming the file, before anything is written.
    paths = run_log_paths(logs_dir)
    for path, log in zip(paths, logs, strict=True):
        try:
            validate_run_log(log)
        except ValueError as exc:
            raise LogError(f"{path}: cannot compute metrics from this log ({exc})") from None
    check_logs_belong_together(paths, logs)
    metrics = write_report(
        logs,
        out_dir,
        chattering_cutoff_hz=settings.chattering_cutoff_hz,
        reaching_band=settings.reaching_band,
        steady_state_from_s=settings.steady_state_from_s,
        sweep=sweep,
        tuned=tuned,
        calibration=calibrated,
        inference=inferred,
        figures=figures,
    )
    if not quiet:
        drawn = f", {out_dir}/figures/" if figures else " (no figures)"
        typer.echo(f"report: {len(logs)} runs from {logs_dir} → {out_dir}/report.md, "
                   f"{out_dir}/metrics.json, {out_dir}/tables/{drawn}")
    return metrics


def check_logs_belong_together(paths: list[Path], logs: list) -> None:
    """One report is one set of runs: one log per controller × condition, all from the same
    parameters and source (e.g. not a partial re-run with other parameters into the folder)."""
    from stsmc.pipeline.io.logs import LogError

    seen: dict[tuple[str, str], Path] = {}
    first = None
    for path, log in zip(paths, logs, strict=True):
        key = (log.metadata.get("controller"), log.metadata.get("condition"))
        if key in seen:
            raise LogError(f"{path}: a second log of {key[0]}-{key[1]} (the first is {seen[key]})")
        seen[key] = path
        stamp = (log.metadata.get("params_hash"), log.metadata.get("git_revision"))
        if first is None:
            first = (path, stamp)
        elif stamp != first[1]:
            raise LogError(
                f"{path}: made with params_hash {stamp[0]} at revision {stamp[1]}, but "
                f"{first[0]} with {first[1][0]} at {first[1][1]}: re-run them together"
            )


def register(app: typer.Typer) -> None:
    @app.command()
    @handles_errors
    def report(
        logs: LogsOption = Path("results/logs"),
        out: OutOption = Path("results"),
        params: ParamsOption = Path("params.yaml"),
        sweep: SweepOption = None,
        tune: TuneOption = None,
        calibration: CalibrationOption = None,
        inference: InferenceOption = None,
        readme: ReadmeOption = None,
        figures: FiguresOption = True,
    ) -> None:
        """Compute metrics from the logs; write tables, figures and report.md (and README's
        results block, with --readme)."""
        if out.exists() and not out.is_dir():
            raise fail(f"{out}: --out must be a folder")
        if readme is not None and not readme.is_file():
            raise fail(f"{readme}: --readme must be an existing file")
        build_report(params, logs, out, sweep_runs=sweep, tune_trials=tune,
                     calibration=calibration, inference=inference, figures=figures)
        if readme is not None:
            from stsmc.pipeline.analysis.verdict_table import write_readme_block

            try:
                write_readme_block(readme, (out / "report.md").read_text(encoding="utf-8"))
            except ValueError as exc:
                raise fail(str(exc)) from None
