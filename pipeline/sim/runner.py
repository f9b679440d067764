"""Run several simulations, in parallel worker processes, each writing one MCAP log.

Interruption (SIGINT / SIGTERM) stops every worker; logs are written to a temporary name
and renamed when complete, so only complete logs ever appear under their final names, and
the temporary files of interrupted workers are removed.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stsmc.pipeline.config import Params


@dataclass(frozen=True)
class RunSummary:
    """One line of `stsmc run`'s summary table."""

    controller: str
    condition: str
    status: str  # "ok", "diverged" or "error" (the controller raised)
    message: str
    log_path: str
    simulated_s: float  # s of simulated time actually covered
    wall_s: float  # s of wall time for simulation + log write
    final_joint_error_rad: float  # max_i |q_i − q_d,i| at the last step
    rms_joint_error_rad: float  # sqrt(mean_t ‖q − q_d‖²)
    rms_cartesian_error_m: float  # sqrt(mean_t e_p²) (Table 1's metric)
    peak_torque_nm: float  # max over time and joints of |τ|

    @property
    def real_time_factor(self) -> float:
        return self.simulated_s / self.wall_s if self.wall_s > 0 else float("inf")


class Interrupted(Exception):
    """The run was stopped by a signal; `exit_code` is 130 (SIGINT) or 143 (SIGTERM)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.exit_code = 128 + signum


def _summarise(log, path: Path, wall: float, status: str, message: str) -> RunSummary:
    from stsmc.pipeline.analysis.metrics import position_error_m, rms_error_m

    error = log.q - log.q_d
    n = len(log.t)
    Ts = log.control_period if n > 1 else 0.0
    return RunSummary(
        controller=log.metadata["controller"],
        condition=log.metadata["condition"],
        status=status,
        message=message,
        log_path=str(path),
        simulated_s=n * Ts,
        wall_s=wall,
        final_joint_error_rad=float(np.abs(error[-1]).max()) if n else float("nan"),
        rms_joint_error_rad=float(np.sqrt(np.mean(np.sum(error**2, axis=1)))) if n else float("nan"),
        rms_cartesian_error_m=rms_error_m(position_error_m(log.p, log.p_d)) if n else float("nan"),
        peak_torque_nm=float(np.abs(log.tau).max()) if n else float("nan"),
    )


def run_one(
    *,
    params: Params,
    controller: str,
    condition: str,
    gains: dict,
    metadata: dict,
    out_dir: Path,
    progress: Callable[[float], None] | None = None,
) -> RunSummary:
    """Simulate one run and write its log atomically; returns its summary line."""
    from stsmc.pipeline.io.logs import log_file_name, write_run_log
    from stsmc.pipeline.sim.drake import simulate_run

    start = time.perf_counter()
    outcome = simulate_run(
        params=params,
        controller_name=controller,
        condition_name=condition,
        gains=gains,
        metadata=metadata,
        progress=progress,
    )
    path = out_dir / log_file_name(controller, condition)
    if len(outcome.log.t):
        write_run_log(path, outcome.log)
    else:  # no step was taken (a plugin that raised when built): no log, and no stale one
        path.unlink(missing_ok=True)
    wall = time.perf_counter() - start
    return _summarise(outcome.log, path, wall, outcome.status, outcome.message)


# --------------------------------------------------------------------------- worker side

_progress_queue = None


def _worker_init(queue) -> None:
    global _progress_queue
    _progress_queue = queue
    # The parent decides when to stop: Ctrl-C in a terminal reaches the whole process group,
    # so workers ignore SIGINT and leave on the parent's SIGTERM, which unwinds Python code
    # (removing a half-written temporary log) through SystemExit.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_on_sigterm)


class _StopWorker(SystemExit):
    """Raised in a worker by the parent's SIGTERM."""


_stop_signal: list[int] = []  # a worker's SIGTERM, recorded by its handler


def _exit_on_sigterm(signum, frame) -> None:
    # Record only: raising here could land in a ctypes callback (numba's object cache, seen
    # while the workers load their kernels), where Python prints the exception's traceback and
    # swallows it. The run stops at its next progress report (`stop_worker_if_signalled`).
    _stop_signal.append(signum)


def stop_worker_if_signalled() -> None:
    """In a worker: leave through _StopWorker once the parent's SIGTERM has arrived."""
    if _stop_signal:
        raise _StopWorker(128 + _stop_signal[0])


def _worker_run(kwargs: dict) -> RunSummary:
    key = (kwargs["controller"], kwargs["condition"])

    def progress(fraction: float) -> None:
        stop_worker_if_signalled()
        if _progress_queue is not None:
            _progress_queue.put((key, fraction))

    try:
        stop_worker_if_signalled()
        return run_one(**kwargs, progress=progress)
    except _StopWorker as stop:
        # The exception has unwound the log writer (its temporary file is gone). Leave now:
        # concurrent.futures' worker loop catches BaseException, would report it as this
        # run's result and start the next queued run, so the pool would finish every run.
        os._exit(stop.code)


# --------------------------------------------------------------------------- parent side


def remove_temporary_logs(out_dir: Path, runs: list[tuple[str, str]]) -> None:
    """Remove what killed workers of these runs left (`.{log}.tmp-{pid}`), and nothing else:
    another process may be writing other logs into the same folder."""
    from stsmc.pipeline.io.logs import TEMP_MARKER, log_file_name

    for controller, condition in runs:
        for leftover in out_dir.glob(f".{log_file_name(controller, condition)}{TEMP_MARKER}*"):
            leftover.unlink(missing_ok=True)


def run_many(
    *,
    params: Params,
    runs: list[tuple[str, str]],
    gains: dict,
    metadata: dict,
    out_dir: Path,
    jobs: int,
    progress: Callable[[tuple[str, str], float], None] | None = None,
    done: Callable[[RunSummary], None] | None = None,
) -> list[RunSummary]:
    """Run every (controller, condition) pair, `jobs` at a time, in `runs` order of results.

    Raises `Interrupted` after cleaning up when SIGINT or SIGTERM arrives."""
    out_dir.mkdir(parents=True, exist_ok=True)
    common = dict(params=params, gains=gains, metadata=metadata, out_dir=out_dir)
    results: dict[tuple[str, str], RunSummary] = {}

    # The handler only records the signal; `stop_if_signalled` raises at the next check
    # (≤ 0.1 s in the parallel loop, every progress report of a serial run). Raising inside
    # the handler itself could land in a fork hook or a finaliser, where Python swallows the
    # exception and the signal would be lost (seen: SIGINT during the workers' fork).
    received: list[int] = []

    def on_signal(signum, frame):
        received.append(signum)

    def stop_if_signalled() -> None:
        if received:
            raise Interrupted(received[0])

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        if jobs <= 1 or len(runs) <= 1:
            for controller, condition in runs:
                stop_if_signalled()
                key = (controller, condition)

                def report(fraction: float, key=key) -> None:
                    stop_if_signalled()  # also stops a serial run mid-simulation
                    if progress:
                        progress(key, fraction)

                summary = run_one(**common, controller=controller, condition=condition,
                                  progress=report)
                results[key] = summary
                if done:
                    done(summary)
            stop_if_signalled()
        else:
            _run_parallel(common, runs, jobs, results, progress, done, stop_if_signalled)
    except BaseException:
        remove_temporary_logs(out_dir, runs)
        raise
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    return [results[key] for key in runs]


def _run_parallel(common, runs, jobs, results, progress, done, stop_if_signalled) -> None:
    # fork: workers inherit the imported Drake and the resolved gains, so none re-imports
    # (≈ 0.7 s each); the worker count never exceeds the runs or the cores asked for.
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    executor = ProcessPoolExecutor(
        max_workers=min(jobs, len(runs)),
        mp_context=context,
        initializer=_worker_init,
        initargs=(queue,),
    )
    try:
        pending: dict[Future, tuple[str, str]] = {
            executor.submit(_worker_run, dict(common, controller=c, condition=k)): (c, k)
            for c, k in runs
        }
        while pending:
            finished, _ = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
            stop_if_signalled()
            _drain(queue, progress)
            for future in finished:
                key = pending.pop(future)
                results[key] = future.result()
                if done:
                    done(results[key])
        stop_if_signalled()
        _drain(queue, progress)
        executor.shutdown(wait=True)
    except BaseException:
        _terminate(executor)
        raise


def _drain(queue, progress) -> None:
    while True:
        try:
            key, fraction = queue.get_nowait()
        except Exception:  # queue.Empty (and a closed queue while shutting down)
            return
        if progress:
            progress(key, fraction)


def _terminate(executor: ProcessPoolExecutor) -> None:
    processes = list(getattr(executor, "_processes", {}).values())
    for process in processes:
        if process.is_alive():
            os.kill(process.pid, signal.SIGTERM)
    for process in processes:
        process.join(timeout=5)
        if process.is_alive():
            process.kill()
    executor.shutdown(wait=False, cancel_futures=True)
