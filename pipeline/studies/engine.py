"""The engine of the studies over many runs: Dask distributed, `--resume` from the part files
(`parts`: one per finished task), interrupts, the progress bar. It knows nothing of what a task
computes.

A study describes its work as `Task(key, function, args)` (plain picklable arguments, never
Drake objects), keeps results in a `PartStore` stamped with the study's identity, and calls
`Session.run(tasks)` once per batch: every task's result, in the batch's order, exactly once,
kept or computed now, whatever order the workers finish in. The same code runs on a local
cluster or any scheduler; a fault is one line (`StudyError`). The interface, Dask's set-up and
the faults in full: docs/design/engine.md.
"""

from __future__ import annotations

import errno
import logging
import signal
import time
from collections import Counter
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any

from stsmc.pipeline.studies.parts import PartStore, StudyError, Task

TASK_RETRIES = 2  # a task whose worker died is re-run by the scheduler anyway; this adds retries
# for errors raised inside the task (e.g. a worker's memory limit), not for a bug (it repeats)

Progress = Callable[[int, int], None]  # (done, total), kept results counting as done


# --------------------------------------------------------------------------------- Dask


def connect(scheduler: str | None, workers: int, timeout_s: float):
    """(client, cluster or None): a local cluster of `workers` processes, or the scheduler at
    `scheduler`. An address that does not answer within `timeout_s` is a StudyError, as is a
    scheduler with no worker after that wait. Close both with `disconnect`."""
    from distributed import Client

    if scheduler is None:
        from stsmc.pipeline.studies.local_cluster import LocalWorkerSetup, local_cluster

        cluster = local_cluster(workers)
        try:
            client = Client(cluster, set_as_default=False)
            client.register_plugin(LocalWorkerSetup())
        except BaseException:  # Ctrl-C / SIGTERM here too: never leave the workers running
            cluster.close()
            raise
        return client, cluster
    try:
        client = Client(scheduler, timeout=f"{timeout_s}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise StudyError(f"scheduler {scheduler}: did not answer within {timeout_s:g} s "
                         f"({' '.join(str(exc).split()) or type(exc).__name__})") from None
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except (TimeoutError, OSError):
        client.close()
        raise StudyError(f"scheduler {scheduler}: no worker joined within {timeout_s:g} s") from None
    return client, None


def disconnect(client: Any, cluster: Any) -> None:
    client.close()
    if cluster is not None:
        cluster.close()


class HeldLogs:
    """While started, what distributed's (and tornado's) log handlers in this process would
    print is held instead; `stop(pass_on)` prints it — or drops it after a failure the study
    words in one line, instead of distributed's page of reconnection tracebacks. A filter on
    each handler: the handlers' own levels (e.g. a LocalCluster's `silence_logs`) still apply."""

    PREFIXES = ("distributed", "tornado")

    def __init__(self) -> None:
        self.records: list[tuple[logging.Handler, logging.LogRecord]] = []
        self._holds: list[_Hold] = []

    def start(self) -> None:
        # distributed makes its log handlers when imported: import it first, so that they exist
        # to be held (the engine itself imports it only as a study connects)
        import distributed  # noqa: F401

        for name in list(logging.Logger.manager.loggerDict):
            logger = logging.getLogger(name)
            if name.split(".")[0] in self.PREFIXES:
                for handler in logger.handlers:
                    hold = _Hold(self, handler)
                    handler.addFilter(hold)
                    self._holds.append(hold)

    def stop(self, *, pass_on: bool) -> None:
        for hold in self._holds:
            hold.handler.removeFilter(hold)
        self._holds.clear()
        records, self.records = self.records, []
        for handler, record in records if pass_on else ():
            handler.handle(record)


class _Hold(logging.Filter):
    def __init__(self, held: HeldLogs, handler: logging.Handler):
        super().__init__()
        self.held, self.handler = held, handler

    def filter(self, record: logging.LogRecord) -> bool:
        self.held.records.append((self.handler, record))
        return False


class SchedulerLost(Exception):
    """The client lost its scheduler (its futures were cancelled, or it closed)."""


def _completed(client: Any, futures: Mapping[Any, int], task: str) -> Iterator[tuple[int, Any]]:
    """(key, result) of each future as it finishes. SIGINT / SIGTERM only set a flag here (a
    handler that raised could land inside Dask's event-loop thread and be lost — seen: Ctrl-C
    had no effect); the loop wakes every 0.1 s and raises `Interrupted` in the main thread."""
    from concurrent.futures import CancelledError

    from distributed import as_completed

    from stsmc.pipeline.sim.runner import Interrupted

    received: list[int] = []
    previous = {s: signal.signal(s, lambda signum, frame: received.append(signum))
                for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        finished = as_completed(list(futures), loop=client.loop)
        while not finished.is_empty():
            if received:
                raise Interrupted(received[0])
            if not finished.has_ready():
                time.sleep(0.1)
                continue
            for future in finished.next_batch(block=False):
                try:
                    value = future.result()
                except Exception as exc:
                    if isinstance(exc, CancelledError) or client.status != "running":
                        raise SchedulerLost(type(exc).__name__) from None
                    raise StudyError(f"{task} {futures[future]} failed: {type(exc).__name__}: "
                                     f"{' '.join(str(exc).split())}") from None
                yield futures[future], value
        if received:
            raise Interrupted(received[0])
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


# --------------------------------------------------------------------------------- the session


class Session:
    """One study's use of Dask over one or more batches (module docstring). `resume`: keep the
    store's finished tasks (read on entering; another study's parts refuse it there, before
    anything connects); without it the store's old parts are removed once the engine is up.
    `progress(done, total)` after the kept tasks of each batch and after each computed one;
    `total` is the study's task count if known (else the tasks of the batches so far); a study
    that learns it only as it goes (a search's re-runs of its front) gives it to `run`.
    `kept` and `computed` count the session's tasks so far."""

    def __init__(self, store: PartStore, *, scheduler: str | None = None, workers: int = 1,
                 connect_timeout_s: float = 10.0, resume: bool = False,
                 progress: Progress | None = None, total: int | None = None):
        self.store, self.scheduler, self.workers = store, scheduler, workers
        self.connect_timeout_s, self.resume = connect_timeout_s, resume
        self.progress, self._total = progress, total
        self.kept = self.computed = 0
        self._stored: dict[int, Any] = {}
        self._delivered: set[int] = set()
        self._connection: tuple[Any, Any] | None = None
        self._logs = HeldLogs()

    def __enter__(self) -> Session:
        self._stored = dict(self.store.finished(resume=self.resume))
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        self.close(failed=exc_type is not None)

    def close(self, *, failed: bool = False) -> None:
        """Close the client (and the local cluster); distributed's held log records are
        printed then, or dropped if the session `failed` (its one line says why)."""
        if self._connection is not None:
            connection, self._connection = self._connection, None
            try:
                disconnect(*connection)
            finally:
                self._logs.stop(pass_on=not failed)

    def _client(self) -> Any:
        if self._connection is None:
            self._logs.start()
            try:
                self._connection = connect(self.scheduler, self.workers, self.connect_timeout_s)
            except BaseException:
                self._logs.stop(pass_on=False)
                raise
            self.store.clear(keep_parts=self.resume)
        return self._connection[0]

    def _lost(self, total: int) -> StudyError:
        cluster = self._connection[1]
        address = self.scheduler or getattr(cluster, "scheduler_address", "of the local cluster")
        task, study = self.store.task, self.store.study
        return StudyError(f"scheduler {address}: lost mid-{study}; {self.kept + self.computed} of "
                          f"{total} {task}s finished and are kept: run the same command with "
                          "--resume to go on")

    def _unwritable(self, key: int, exc: OSError) -> StudyError:
        """The one line for a part that cannot be written (a full disk): the file, how many
        tasks are kept (every part written before it), and that --resume goes on from them."""
        path = exc.filename or self.store.path(key)
        reason = " ".join(str(exc.strerror or exc).split()) or type(exc).__name__
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            remedy = "free space and rerun with --resume"
        else:
            remedy = "rerun with --resume once it can be written"
        return StudyError(f"{reason[:1].lower()}{reason[1:]} writing {path}: "
                          f"{self.kept + self.computed} {self.store.task}s are kept; {remedy}")

    def _report(self, total: int) -> None:
        if self.progress:
            self.progress(self.kept + self.computed, total)

    def run(self, tasks: Sequence[Task], *, total: int | None = None) -> dict[int, Any]:
        """{key: result} of every task, in `tasks`' order (module docstring). `total`, if
        given, is the study's task count from this batch on (the progress callback's)."""
        keys = [task.key for task in tasks]
        again = sorted({k for k, n in Counter(keys).items() if n > 1} | (set(keys) & self._delivered))
        if again:
            raise ValueError(f"{self.store.task} {again[0]}: asked for twice in one session")
        results = {key: self._stored.pop(key) for key in keys if key in self._stored}
        self.kept += len(results)
        todo = [task for task in tasks if task.key not in results]
        if total is not None:
            self._total = total
        total = self._total or len(self._delivered) + len(tasks)
        self._report(total)
        if todo:
            client = self._client()
            try:
                if client.status != "running":
                    raise SchedulerLost(client.status)
                futures = {
                    client.submit(task.function, *task.args, retries=TASK_RETRIES, pure=False,
                                  key=f"stsmc-{self.store.task}-{self.store.digest}-{task.key}"): task.key
                    for task in todo
                }
                for key, value in _completed(client, futures, self.store.task):
                    try:
                        self.store.add(key, value)
                    except OSError as exc:
                        raise self._unwritable(key, exc) from None
                    results[key] = value
                    self.computed += 1
                    self._report(total)
            except SchedulerLost:
                raise self._lost(total) from None
        self._delivered.update(keys)
        return {key: results[key] for key in keys}


# --------------------------------------------------------------------------------- progress


@contextmanager
def progress_bar(noun: str, *, quiet: bool = False) -> Iterator[Progress]:
    """A progress bar on stderr — "NOUN ━━━━ 3/8 elapsed 0:00:14 ETA 0:00:05" — as the
    `progress(done, total)` callback of a Session. Its clock restarts at the first call, after
    the kept tasks: they are not progress, and would make the ETA far too short."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.progress import Progress as Bar

    columns = (TextColumn(noun), BarColumn(), MofNCompleteColumn(), TextColumn("elapsed"),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
    with Bar(*columns, console=Console(stderr=True, quiet=quiet)) as bar:
        task = bar.add_task(noun, total=None)
        started: list[bool] = []

        def progress(done: int, total: int) -> None:
            if not started:
                started.append(True)
                bar.reset(task, total=total, completed=done)
            else:
                bar.update(task, total=total, completed=done)

        yield progress
