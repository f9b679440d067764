"""`stsmc check`: fresh (or given) metrics against a committed baseline, within tolerances."""

from __future__ import annotations

import json
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import typer

from stsmc.cli.common import (
    EXIT_FAILED,
    ConnectTimeoutOption,
    ParamsOption,
    fail,
    handles_errors,
)
from stsmc.cli.run import DurationOption, JobsOption, default_jobs, execute, prepare
from stsmc.pipeline.config import load_params


def _read_json_object(path: Path, what: str) -> dict:
    if not path.is_file():
        raise fail(f"{path}: {what} not found")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise fail(f"{path}: {what} is not valid JSON ({exc.__class__.__name__})") from None
    if not isinstance(data, dict):
        raise fail(f"{path}: {what} must be a JSON object")
    return data


def _read_json(path: Path, what: str) -> dict:
    data = _read_json_object(path, what)
    _check_metrics_layout(data, path, what)
    return data


def _check_metrics_layout(data: dict, path: Path, what: str) -> None:
    """metrics.json's layout: {controller: {condition: {metric: number | null}}} (+ provenance),
    so a wrong file is one line here rather than an exception deep in the comparison."""
    from stsmc.pipeline.analysis.metrics import NON_RUN_KEYS

    for controller, by_condition in data.items():
        if controller in NON_RUN_KEYS:
            continue
        if not isinstance(by_condition, dict):
            raise fail(f"{path}: {what} is not a metrics file: '{controller}' must map "
                       "conditions to metrics")
        for condition, values in by_condition.items():
            if not isinstance(values, dict):
                raise fail(f"{path}: {what} is not a metrics file: '{controller}.{condition}' "
                           "must map metric names to numbers")
            for name, value in values.items():
                if value is not None and (isinstance(value, bool)
                                          or not isinstance(value, (int, float))):
                    raise fail(f"{path}: {what} is not a metrics file: "
                               f"'{controller}.{condition}.{name}' is {value!r}, not a number")


def _load_tolerances(path: Path) -> dict:
    import yaml

    from stsmc.pipeline.analysis.regression import load_tolerances

    if not path.is_file():
        raise fail(f"{path}: tolerance file not found")
    try:
        return load_tolerances(path)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise fail(f"{path}: malformed tolerance file{where}: {problem}") from None
    except (ValueError, TypeError) as exc:  # JSON/Unicode errors are ValueErrors too
        raise fail(f"{path}: bad tolerance file: {' '.join(str(exc).split())}") from None


def fresh_metrics(params_path: Path, baseline: dict, duration: float | None, jobs: int) -> dict:
    """Simulate every run the baseline has, in a temporary folder, and compute its metrics."""
    from stsmc.pipeline.analysis.metrics import all_metrics, iter_run_metrics
    from stsmc.pipeline.io.logs import read_run_logs

    present = {(c, k) for c, k, _ in iter_run_metrics(baseline)}
    controllers = sorted({c for c, _ in present}) or None
    conditions = sorted({k for _, k in present}) or None
    params, runs = prepare(params_path, controllers, conditions, duration)
    with tempfile.TemporaryDirectory(prefix="stsmc-check-") as tmp:
        summaries = execute(params, runs, Path(tmp), jobs, quiet=True)
        diverged = [f"{s.controller}-{s.condition}" for s in summaries if s.status != "ok"]
        if diverged:
            typer.echo(f"warning: diverged runs: {', '.join(diverged)}", err=True)
        return all_metrics(
            read_run_logs(Path(tmp)),
            chattering_cutoff_hz=params.report.chattering_cutoff_hz,
            reaching_band=params.report.reaching_band,
            steady_state_from_s=params.report.steady_state_from_s,
        )


TINY_SWEEP_SCENARIOS = 3  # a new sweep baseline without --scenarios: enough for every claim
TINY_SWEEP_DURATION_S = 1.5  # … and without --duration: past T₀ = 1 s, so t ≥ T₀ is decided


def _read_claims(path: Path, what: str) -> dict:
    data = _read_json_object(path, what)
    if not isinstance(data.get("claims"), dict) or not isinstance(data.get("provenance"), dict):
        raise fail(f"{path}: {what} is not a claims.json (no claims / provenance objects)")
    return data


def fresh_claims(params_path: Path, scenarios: int, duration: float, workers: int,
                 scheduler: str | None = None, connect_timeout_s: float = 10.0) -> dict:
    """Run a sweep of `scenarios` × `duration` s in a temporary folder, on a local cluster of
    `workers` processes or the Dask scheduler at `scheduler`; its claims.json content (as
    written: through JSON, so NaN is null like in the baseline)."""
    from stsmc.cli.claims import load_sweep_analysis
    from stsmc.pipeline.analysis.metrics import metrics_json_text
    from stsmc.pipeline.studies.parts import StudyError
    from stsmc.pipeline.studies.sweep.run import run_sweep, with_overrides
    from stsmc.pipeline.studies.sweep.tables import claims_document

    params = with_overrides(load_params(params_path), scenarios=scenarios, duration=duration)
    with tempfile.TemporaryDirectory(prefix="stsmc-check-sweep-") as tmp:
        try:
            result = run_sweep(params=params, out_dir=Path(tmp), workers=workers,
                               scheduler=scheduler, connect_timeout_s=connect_timeout_s)
        except StudyError as exc:
            raise fail(str(exc), EXIT_FAILED) from None
        analysis = load_sweep_analysis(params_path, result.path)
        return json.loads(metrics_json_text(claims_document(analysis)))


@dataclass(frozen=True)
class CheckKind:
    """One kind of regression check: how its files are read, how fresh values are made, and
    how both are laid out for `compare_metrics` ({group: {name: {value name: number}}})."""

    noun: str  # what is counted in the messages, e.g. "metrics"
    given_option: str  # the option naming a file to check instead of computing afresh
    read: Callable[[Path, str], dict]  # (path, what it is) → content, or one-line exit
    fresh: Callable[[dict | None], dict]  # the baseline (None: none yet) → fresh content
    as_metrics: Callable[[dict], dict]


def run_check(kind: CheckKind, baseline: Path, tolerances: Path, given: Path | None,
              write_baseline: bool) -> None:
    """Compare `given` (or fresh values) with `baseline`, or write a fresh baseline."""
    from stsmc.pipeline.analysis.metrics import NON_RUN_KEYS, write_metrics_json
    from stsmc.pipeline.analysis.regression import compare_metrics

    if write_baseline:
        if given is not None:
            raise fail(f"--write-baseline computes afresh; do not give {kind.given_option}")
        template = kind.read(baseline, "baseline") if baseline.exists() else None
        write_metrics_json(kind.fresh(template), baseline)
        typer.echo(f"wrote baseline {baseline}")
        return
    reference = kind.read(baseline, "baseline")
    limits = _load_tolerances(tolerances)
    fresh = kind.fresh(reference) if given is None else kind.read(given, kind.given_option[2:])
    expected = kind.as_metrics(reference)
    deviations = compare_metrics(kind.as_metrics(fresh), expected, limits)
    checked = sum(len(values) for group, by_name in expected.items() if group not in NON_RUN_KEYS
                  for values in by_name.values())
    if deviations:
        for deviation in deviations:
            typer.echo(f"moved: {deviation}", err=True)
        typer.echo(f"check failed: {len(deviations)} of {checked} {kind.noun} beyond tolerance "
                   f"(baseline {baseline})", err=True)
        raise typer.Exit(EXIT_FAILED)
    typer.echo(f"check passed: {checked} {kind.noun} within tolerance of {baseline}")


def metrics_check(params: Path, duration: float | None, jobs: int) -> CheckKind:
    """Run metrics (metrics.json) of the single runs."""
    return CheckKind("metrics", "--metrics", _read_json,
                     lambda reference: fresh_metrics(params, reference or {}, duration, jobs),
                     lambda metrics: metrics)


def sweep_check(params: Path, scenarios: int | None, duration: float | None,
                workers: int, scheduler: str | None = None,
                connect_timeout_s: float = 10.0) -> CheckKind:
    """A sweep's claims.json; the fresh sweep has the baseline's N and duration unless given
    (a first baseline: TINY_SWEEP_*)."""
    from stsmc.pipeline.analysis.regression import claims_as_metrics

    def fresh(reference: dict | None) -> dict:
        size = (reference or {}).get("provenance", {})
        return fresh_claims(params, scenarios or int(size.get("scenarios", TINY_SWEEP_SCENARIOS)),
                            duration or float(size.get("duration_s", TINY_SWEEP_DURATION_S)),
                            workers, scheduler, connect_timeout_s)

    return CheckKind("sweep values", "--claims", _read_claims, fresh, claims_as_metrics)


def register(app: typer.Typer) -> None:
    @app.command()
    @handles_errors
    def check(
        metrics: Annotated[
            Path | None,
            typer.Option("--metrics", "-m", help="metrics.json to check; default: simulate afresh.",
                         show_default=False),
        ] = None,
        baseline: Annotated[
            Path, typer.Option("--baseline", "-b", help="Committed baseline metrics.json.")
        ] = Path("results/metrics.json"),
        tolerances: Annotated[
            Path, typer.Option("--tolerances", "-t", help="Per-metric tolerances (YAML).")
        ] = Path("results/tolerances.yaml"),
        params: ParamsOption = Path("params.yaml"),
        duration: DurationOption = None,
        jobs: JobsOption = default_jobs(),
        write_baseline: Annotated[
            bool, typer.Option("--write-baseline", help="Write the fresh metrics as the new baseline.")
        ] = False,
        sweep_baseline: Annotated[
            Path | None,
            typer.Option("--sweep-baseline", show_default=False,
                         help="Check a sweep's claims.json against this one instead (fresh: a "
                         "sweep of the baseline's N and duration; --duration is sweep.duration)."),
        ] = None,
        claims: Annotated[
            Path | None,
            typer.Option("--claims", show_default=False,
                         help="With --sweep-baseline: the claims.json to check; default: "
                         "sweep afresh."),
        ] = None,
        scenarios: Annotated[
            int | None,
            typer.Option("--scenarios", "-n", min=1, show_default=False,
                         help="With --sweep-baseline: scenarios of the fresh sweep."),
        ] = None,
        scheduler: Annotated[
            str | None,
            typer.Option("--scheduler", show_default=False,
                         help="With --sweep-baseline: the fresh sweep on the running Dask "
                         "scheduler at this address (tcp://HOST:PORT); default: a local cluster "
                         "of --jobs workers."),
        ] = None,
        connect_timeout: ConnectTimeoutOption = 10.0,
    ) -> None:
        """Compare metrics with a baseline; non-zero exit naming every metric that moved."""
        if sweep_baseline is not None:
            if metrics is not None:
                raise fail("--metrics is for run metrics; with --sweep-baseline use --claims")
            run_check(sweep_check(params, scenarios, duration, jobs, scheduler, connect_timeout),
                      sweep_baseline, tolerances, claims, write_baseline)
            return
        if claims is not None or scenarios is not None or scheduler is not None:
            raise fail("--claims, --scenarios and --scheduler need --sweep-baseline")
        run_check(metrics_check(params, duration, jobs), baseline, tolerances, metrics,
                  write_baseline)
