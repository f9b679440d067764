"""What every command shares: one-line errors with exit codes, and the options' types."""

from __future__ import annotations

import errno
import functools
import math
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from stsmc.pipeline.config import ParamsError

# Exit codes: 1 a run or check failed, 2 bad input (parameters, names, paths), 128+N a signal.
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2

ParamsOption = Annotated[
    Path, typer.Option("--params", "-p", help="Parameter file (YAML).", show_default=True)
]

# The options of the studies on Dask (`stsmc sweep`, `stsmc tune`)
WorkersOption = Annotated[int, typer.Option(
    "--workers", "-w", help="Worker processes of the local Dask cluster (not used with "
    "--scheduler).")]
SchedulerOption = Annotated[str | None, typer.Option(
    "--scheduler", envvar="DASK_SCHEDULER_ADDRESS", show_default=False,
    help="Address of a running Dask scheduler (tcp://HOST:PORT); default: a local cluster.")]
ConnectTimeoutOption = Annotated[float, typer.Option(
    "--connect-timeout", help="Seconds to wait for --scheduler and its first worker.", min=0.1)]
ProgressQuietOption = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")]
# which simulator runs a study's runs (`stsmc.pipeline.sim.engines`), and its Drake check
EngineOption = Annotated[str, typer.Option(
    "--engine", help="compiled (the twin of the Drake closed loop; Drake for what it cannot "
    "run, e.g. a plugin) or drake.")]
DrakeCheckOption = Annotated[int | None, typer.Option(
    "--drake-check", help="Units re-run on Drake to check the compiled twin (default and "
    "least: 2 % of them, at least 2).", show_default=False)]
FiguresOption = Annotated[bool, typer.Option(
    "--figures/--no-figures", help="Draw figures/ (--no-figures: the other files only, byte "
    "for byte the same; an existing figures/ left as it is).")]
TolerancesOption = Annotated[Path | None, typer.Option(
    "--tolerances", help="Per-metric tolerances of the Drake check (YAML; default: the "
    "repository's results/tolerances.yaml).", show_default=False)]


def study_engine_options(engine: str, tolerances: Path | None,
                         drake_check: int | None) -> dict[str, Any] | None:
    """Check --engine (one line, exit 2, if unknown) and --drake-check, and read --tolerances
    (for the compiled engine's Drake check; None on Drake)."""
    from stsmc.pipeline.analysis.regression import load_tolerances
    from stsmc.pipeline.sim.engines import check_engine
    from stsmc.pipeline.studies.drake_check import check_requested, default_tolerances_path

    check_engine(engine)
    check_requested(drake_check)
    if engine == "drake":
        return None
    tolerances = default_tolerances_path() if tolerances is None else tolerances
    try:
        return load_tolerances(tolerances)
    except (OSError, ValueError) as exc:
        raise ParamsError(f"{tolerances}: {exc}") from None


def check_count_options(*counts: tuple[int | None, str, str]) -> None:
    """Each given (value, option, what) is a positive count: a one-line ParamsError if not."""
    for value, option, what in counts:
        if value is not None and value < 1:
            raise ParamsError(f"{option} must be a positive number of {what}, got {value}")


def check_study_options(*, duration: float | None, workers: int, engine: str,
                        tolerances: Path | None, drake_check: int | None) -> dict[str, Any] | None:
    """The options every study command shares, checked in one order (--duration, --workers,
    then --engine, --drake-check, --tolerances); returns the Drake check's tolerances."""
    check_duration_option(duration)
    check_workers_option(workers)
    return study_engine_options(engine, tolerances, drake_check)


def run_study(
    out: Path,
    *,
    noun: str,
    run: Callable[[Callable[[int, int], None]], Any],
    quiet: bool = False,
    analyse_only: bool = False,
    analyse: Callable[[], None] | None = None,
    before_run: Callable[[], None] | None = None,
) -> Any:
    """The flow the four study commands share once their parameters are read: --out must be a
    folder; with --analyse-only, `analyse()` remakes the analysis from what --out holds and
    nothing runs (None is returned); otherwise `before_run()` refuses what it must, then
    `run(progress)` under a progress bar counting `noun` (resume is the study's own option)
    and its result is returned. A StudyError is one line, exit 1."""
    from stsmc.pipeline.studies.engine import progress_bar
    from stsmc.pipeline.studies.parts import StudyError

    if out.exists() and not out.is_dir():
        raise fail(f"{out}: --out must be a folder")
    try:
        if analyse_only:
            if analyse is not None:
                analyse()
            return None
        if before_run is not None:
            before_run()
        with progress_bar(noun, quiet=quiet) as progress:
            return run(progress)
    except StudyError as exc:
        raise fail(str(exc), EXIT_FAILED) from None


def report_drake_check(result_check: Any) -> None:
    """The study's Drake check in one line (nothing on Drake)."""
    if result_check is not None:
        typer.echo(result_check.summary())


def check_workers_option(workers: int) -> None:
    if workers < 1:
        raise ParamsError(f"--workers must be at least 1, got {workers}")


def fail(message: str, code: int = EXIT_BAD_INPUT) -> typer.Exit:
    """Print one line on stderr and return the Exit to raise."""
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code)


def handles_errors(command: Callable[..., Any]) -> Callable[..., Any]:
    """Turn the project's expected errors into one line on stderr and an exit code."""
    from stsmc.pipeline.io.logs import LogError
    from stsmc.pipeline.sim.runner import Interrupted

    def on_sigterm(signum: int, frame: Any) -> None:
        raise Interrupted(signum)  # unwinds like Ctrl-C: temporary files are removed

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        previous = signal.signal(signal.SIGTERM, on_sigterm)
        try:
            return command(*args, **kwargs)
        except ParamsError as exc:
            raise fail(str(exc), EXIT_BAD_INPUT) from None
        except LogError as exc:
            raise fail(str(exc), EXIT_FAILED) from None
        except Interrupted as exc:
            typer.echo(f"interrupted ({exc}): stopped; only complete files are kept", err=True)
            raise typer.Exit(exc.exit_code) from None
        except KeyboardInterrupt:
            typer.echo("interrupted (SIGINT)", err=True)
            raise typer.Exit(130) from None
        except OSError as exc:
            raise fail(os_error_message(exc, resumable="resume" in kwargs), EXIT_FAILED) from None
        finally:
            signal.signal(signal.SIGTERM, previous)

    return wrapper


def os_error_message(exc: OSError, *, resumable: bool = False) -> str:
    """An OSError in one line, naming its file if it has one; a full disk says what to do (a
    study, a command with --resume: that --resume keeps the finished parts there are; a full
    disk while a part is written is the study's own line, `engine.Session`, with their count)."""
    reason = " ".join(str(exc.strerror or exc).split()) or type(exc).__name__
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        where = f" writing {exc.filename}" if exc.filename else ""
        again = ("rerun with --resume (it keeps whatever finished parts are there)" if resumable
                 else "run it again")
        return f"{reason[:1].lower()}{reason[1:]}{where}: free space and {again}"
    return f"{exc.filename}: {reason}" if exc.filename else reason


def check_duration_option(duration: float | None) -> None:
    """--duration, when given, is a positive finite number of seconds (ParamsError otherwise)."""
    if duration is not None and not (duration > 0 and math.isfinite(duration)):
        raise ParamsError(f"--duration must be a positive number of seconds, got {duration:g}")


def stderr_is_terminal() -> bool:
    return sys.stderr.isatty()
