"""`stsmc verify`: a seeded sample of every committed study, evaluated again with the current
code and compared with the committed rows (`pipeline/studies/verification/`)."""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Annotated

import typer

from stsmc.cli.common import (
    EXIT_FAILED,
    ConnectTimeoutOption,
    ParamsOption,
    ProgressQuietOption,
    SchedulerOption,
    WorkersOption,
    check_workers_option,
    fail,
    handles_errors,
)
from stsmc.cli.run import default_jobs
from stsmc.pipeline.config import ParamsError, load_params


def _sample_option(study: str, unit: str):
    return Annotated[int, typer.Option(
        f"--{study}", help=f"{unit} of the committed {study} to evaluate again (0: leave it out).",
        min=0)]


SweepSamples = _sample_option("sweep", "Scenarios")
TuneSamples = _sample_option("tune", "Trials")
CalibrationSamples = _sample_option("calibration", "Setups")
InferenceSamples = _sample_option("inference", "Final-population particles")


def _difference_text(report) -> str:
    difference = report.largest_absolute
    if difference is None:
        return ("every value bit-identical" if report.identical == report.values
                else "no number differs")
    return (f"largest difference {difference.absolute:.3g} ({difference.relative:.2g} relative; "
            f"allowed {difference.allowed:.3g}) in {difference.column} of {difference.unit}, "
            f"{difference.row}")


def _against_head(results: Path) -> None:
    from stsmc.pipeline.studies.verification.against_head import changes_beyond_stamps
    from stsmc.pipeline.studies.verification.compare import VerificationError

    root = results.resolve()
    repo = next((p for p in (root, *root.parents) if (p / ".git").exists()), None)
    if repo is None:
        raise fail(f"{results}: not inside a git checkout", EXIT_FAILED)
    try:
        changed = changes_beyond_stamps(repo, [str(root.relative_to(repo))])
    except VerificationError as exc:
        raise fail(str(exc), EXIT_FAILED) from None
    if changed:
        raise fail(f"{len(changed)} committed files changed beyond the revision stamps: "
                   f"{', '.join(changed[:8])}{' …' if len(changed) > 8 else ''}", EXIT_FAILED)
    typer.echo(f"{results}: every committed file as at HEAD but for the revision stamps")


def register(app: typer.Typer) -> None:
    register_drake_check(app)

    @app.command()
    @handles_errors
    def verify(
        params: ParamsOption = Path("params.yaml"),
        results: Annotated[Path, typer.Option(
            "--results", "-r", help="The committed results folder (its sweep/, tune/, "
            "calibration/, inference/).")] = Path("results"),
        sweep: SweepSamples = 3,
        tune: TuneSamples = 6,
        calibration: CalibrationSamples = 2,
        inference: InferenceSamples = 2,
        seed: Annotated[int, typer.Option("--seed", help="Seeds the sample of every study.")] = 0,
        tolerances: Annotated[Path, typer.Option(
            "--tolerances", help="Per-metric tolerances (YAML).")] = Path("results/tolerances.yaml"),
        workers: WorkersOption = default_jobs(),
        scheduler: SchedulerOption = None,
        connect_timeout: ConnectTimeoutOption = 10.0,
        json_out: Annotated[Path | None, typer.Option(
            "--json", help="Also write the comparison as JSON here.", show_default=False)] = None,
        units_only: Annotated[bool, typer.Option(
            "--units-only", help="Compare the studies' units only, not the tune's, the "
            "calibration's and the inference's analyses (after a change to the claims: `make "
            "analyses`).")] = False,
        against_head: Annotated[bool, typer.Option(
            "--against-head", help="Instead: check that the files under --results differ from "
            "git HEAD in nothing but the source-revision stamps (after `dvc repro` or `stsmc "
            "reproduce`).")] = False,
        quiet: ProgressQuietOption = False,
    ) -> None:
        """Evaluate a seeded sample of each committed study (sweep scenarios, tune trials,
        calibration setups, the inference's particles) with the current code; compare every
        value with the committed row within the tolerances. Exit 1, naming the unit, if any is
        beyond them."""
        from stsmc.pipeline.analysis.regression import load_tolerances
        from stsmc.pipeline.studies.engine import progress_bar
        from stsmc.pipeline.studies.parts import StudyError
        from stsmc.pipeline.studies.verification.run import verify_studies

        if against_head:
            _against_head(results)
            return
        check_workers_option(workers)
        params_ = load_params(params)
        try:
            tolerance_table = load_tolerances(tolerances)
        except (OSError, ValueError) as exc:
            raise ParamsError(f"{tolerances}: {exc}") from None
        samples = {"sweep": sweep, "tune": tune, "calibration": calibration,
                   "inference": inference}
        if not any(samples.values()):
            raise ParamsError("nothing to verify: every sample is 0")
        start = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="stsmc-verify-") as scratch, \
                progress_bar("tasks", quiet=quiet) as progress:
            try:
                reports = verify_studies(
                    params_, results=results, samples=samples, seed=seed,
                    tolerances=tolerance_table, workers=workers, scheduler=scheduler,
                    connect_timeout_s=connect_timeout, scratch=Path(scratch),
                    analyses=not units_only, progress=progress)
            except StudyError as exc:
                raise fail(str(exc), EXIT_FAILED) from None
        for report in reports:
            verdict = "ok" if report.passed else f"{len(report.beyond)} BEYOND TOLERANCE"
            if report.sensitive:
                runs = len({(d.unit, d.row) for d in report.sensitive})
                verdict += (f" ({len(report.sensitive)} switching-sensitive values of {runs} runs "
                            "whose trajectory differs in the last bits, e.g. another CPU's, not "
                            "judged)")
            typer.echo(f"{report.study} (computed at {report.revision}): {len(report.units)} "
                       f"units, {report.values} values, {report.identical} bit-identical; "
                       f"{_difference_text(report)}: {verdict}")
        typer.echo(f"verify: {time.perf_counter() - start:.1f} s")
        if json_out is not None:
            from stsmc.pipeline.analysis.metrics import atomic_write_text

            atomic_write_text(json_out, json.dumps([{
                "study": r.study, "revision": r.revision, "units": list(r.units),
                "values": r.values, "identical": r.identical, "passed": r.passed,
                "largest": None if r.largest_absolute is None else {
                    "unit": r.largest_absolute.unit, "row": r.largest_absolute.row,
                    "column": r.largest_absolute.column,
                    "absolute": r.largest_absolute.absolute,
                    "relative": r.largest_absolute.relative,
                    "allowed": r.largest_absolute.allowed},
                "beyond": [str(d) for d in r.beyond],
                "switching_sensitive": [str(d) for d in r.sensitive]} for r in reports],
                indent=2) + "\n")
        failed = [d for r in reports for d in r.beyond]
        if failed:
            for difference in failed[:10]:
                typer.echo(f"  {difference}", err=True)
            # `make results` leaves the inference as it is (its DVC stage is frozen)
            inference = ("; the inference, frozen in dvc.yaml: remove "
                         f"{results / 'inference' / 'history.db'}, then `make infer`"
                         if any(r.study == "inference" and r.beyond for r in reports) else "")
            raise fail(f"verify: {len(failed)} values beyond tolerance, first in "
                       f"{failed[0].unit}: the committed results are stale (`make results`"
                       f"{inference})", EXIT_FAILED)
        typer.echo("verify passed: the committed studies hold with this code")


def register_drake_check(app: typer.Typer) -> None:
    @app.command("drake-check")
    @handles_errors
    def drake_check(
        studies: Annotated[list[str], typer.Argument(
            help="The committed studies whose Drake check to make again: sweep, tune, "
            "calibration, inference.")],
        params: ParamsOption = Path("params.yaml"),
        results: Annotated[Path, typer.Option(
            "--results", "-r", help="The committed results folder.")] = Path("results"),
        workers: WorkersOption = default_jobs(),
        scheduler: SchedulerOption = None,
        connect_timeout: ConnectTimeoutOption = 10.0,
        dry_run: Annotated[bool, typer.Option(
            "--dry-run", help="Check and print, write nothing.")] = False,
        keep: Annotated[Path | None, typer.Option(
            "--keep", help="Keep the runs' results in this folder (and reuse those there).",
            show_default=False)] = None,
        quiet: ProgressQuietOption = False,
    ) -> None:
        """Make a committed study's Drake check again on the units its record names (Drake,
        the twin and its twin′ ensemble) and write the new record into the study's tables'
        metadata, their values as they were (`pipeline/studies/drake_check/recheck.py`). Exit 1,
        in one line naming the metric and the unit, if the check fails (nothing is written)."""
        from stsmc.pipeline.studies.drake_check.recheck import recheck
        from stsmc.pipeline.studies.engine import progress_bar
        from stsmc.pipeline.studies.parts import StudyError
        from stsmc.pipeline.studies.verification.units import STUDIES

        check_workers_option(workers)
        unknown = [s for s in studies if s not in STUDIES]
        if unknown:
            raise ParamsError(f"unknown study {unknown[0]!r}: choose among {', '.join(STUDIES)}")
        params_ = load_params(params)
        for study in studies:
            with tempfile.TemporaryDirectory(prefix="stsmc-drake-check-") as scratch, \
                    progress_bar("runs", quiet=quiet) as progress:
                try:
                    result = recheck(params_, study, results=results, workers=workers,
                                     scheduler=scheduler, connect_timeout_s=connect_timeout,
                                     scratch=Path(scratch), progress=progress,
                                     write=not dry_run, keep=keep)
                except StudyError as exc:
                    raise fail(str(exc), EXIT_FAILED) from None
            typer.echo(result.summary())
