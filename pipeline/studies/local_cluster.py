"""The study engine's local Dask cluster: its worker plugin and its light configuration. Its
own module, imported when a study starts one (`engine.connect`): what reads or analyses a
study's files (`stsmc report`, `stsmc claims`, `--analyse-only`) does not load Dask."""

from __future__ import annotations

import logging
import signal
from typing import Any

import dask
from distributed.diagnostics.plugin import WorkerPlugin


class LocalWorkerSetup(WorkerPlugin):
    """Worker plugin of the local cluster. Its worker processes ignore SIGINT: Ctrl-C in a
    terminal reaches the whole process group; the study (the parent) decides and closes the
    cluster, instead of every worker printing a KeyboardInterrupt traceback. And they log only
    distributed's CRITICAL records: the parent words every failure of its own workers in one
    line (a task's error comes back with its future, a dead worker's task is re-run, a lost
    scheduler is `Session._lost`), while a worker's ERROR is what the cluster's close races
    with — a heartbeat sent as the scheduler closes, under load before the nanny has stopped
    the worker, prints "Failed to communicate with scheduler during heartbeat" and its
    traceback after a clean Ctrl-C (seen once in four runs of the suite on pytest-xdist).
    `setup` runs on the worker's event loop, in its main thread, also for a worker the nanny
    restarts. `teardown`, as the worker closes: the cluster's close waits for its processes
    to exit, and Python's shutdown would run full garbage collections over every object Drake,
    numba and distributed made, so one collection there (finalizers still run), the rest frozen
    out of them (`shutdown.collect_and_freeze`). Measured: closing a 2-worker local
    cluster 0.41–0.57 s without it, 0.14–0.18 s with it."""

    name = "stsmc-local-worker"

    def setup(self, worker: Any) -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        logging.getLogger("distributed").setLevel(logging.CRITICAL)

    def teardown(self, worker: Any) -> None:
        from stsmc.pipeline.runtime.shutdown import collect_and_freeze

        collect_and_freeze()


# A local cluster as light as it can be on the cores its workers simulate on. Dask's own
# periodic work takes the GIL from a running simulation (pydrake releases it between the
# adapter's updates, which must take it back) and CPU from the other workers: the worker's
# statistical profiler samples the task's stack every 10 ms, every process ticks its event
# loop every 20 ms and polls memory every 100 ms, the scheduler looks for work to steal
# every 100 ms (nothing to steal: its queue hands a task only to an idle worker). Measured
# on 2 cores: the parent's CPU during a 4-scenario sweep 2.57 → 1.27 s; paired whole sweeps
# of 8 scenarios × 10 runs of 10 s at 2 workers, with non-interruptible AdvanceTo
# (`sim/drake.py`): CPU −3.4 %, wall time within the machine's noise. The dashboard's profile
# and the monitors' finer history are all that is lost; a cluster of your own keeps its own
# configuration.
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",  # blocked-loop warnings still after 3 s
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",  # memory limits still enforced
    "distributed.scheduler.work-stealing": False,
    # Dask's default less its malloc tunables (MALLOC_TRIM_THRESHOLD_=65536): setting any of
    # them turns off glibc's dynamic mmap threshold, so every array above 128 KiB (a run's
    # record, its log, the metrics' temporaries: tens of MB a run) was a fresh mmap,
    # page-faulted and zeroed, then unmapped. Measured: a 549-run tune at 2 workers 62.2 →
    # 51.4 s, the system time 23.9 → 3.4 s, the table identical; the rest of Dask's settings
    # (one thread per BLAS) stay.
    "distributed.nanny.pre-spawn-environ": {
        name: value for name, value in dask.config.get("distributed.nanny.pre-spawn-environ").items()
        if not name.startswith("MALLOC_")},
}


def local_cluster(workers: int) -> Any:
    """A LocalCluster of `workers` processes, one thread each, with `LOCAL_CLUSTER_CONFIG`."""
    from distributed import LocalCluster

    # Worker processes with one thread each: a simulation holds the GIL, so threads would not
    # run two at once. Loopback only, ephemeral ports for the scheduler and its HTTP server
    # (the dashboard itself needs bokeh, not installed), so parallel studies (and tests) never
    # collide. SIGINT is ignored while the workers start — they inherit that through exec,
    # until LocalWorkerSetup takes over; a Ctrl-C in those 1–2 s is lost (press it again).
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        # the scheduler (here) and the workers (the nanny hands it over) start with it
        with dask.config.set(LOCAL_CLUSTER_CONFIG):
            return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                host="127.0.0.1", scheduler_port=0,
                                dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    finally:
        signal.signal(signal.SIGINT, previous)
