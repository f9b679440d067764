"""The studies' engine on its own (pipeline/studies/engine.py), with a task that is a builtin
(operator.mul: the workers import it, no Drake): several batches in one session on one
client, resume from the parts, another study's parts refused, a failing task, a key asked for
twice — each result exactly once."""

from __future__ import annotations

import errno
import json
import operator
import os
import re
from pathlib import Path

import pytest

from stsmc.pipeline.studies.engine import Session
from stsmc.pipeline.studies.parts import JsonFormat, PartStore, StudyError, Task

pytestmark = pytest.mark.slow  # on Dask: the session's shared cluster, or a local one

IDENTITY = {"study_hash": "abc", "source_hash": "def"}


def store(folder, identity=IDENTITY) -> PartStore:
    return PartStore(folder, identity, format=JsonFormat(), task="trial", study="search")


def doubled(keys) -> list[Task]:
    return [Task(key, operator.mul, (key, 2)) for key in keys]


@pytest.fixture(scope="module")
def resumed(tmp_path_factory, shared_cluster):
    """Two batches in one session, then a resumed session asking for more (on the session's
    shared cluster)."""
    scheduler = shared_cluster[1]
    folder = tmp_path_factory.mktemp("engine") / "parts"
    calls: list[tuple[int, int]] = []
    with Session(store(folder), scheduler=scheduler, progress=lambda *a: calls.append(a)) as session:
        first = session.run(doubled([2, 0, 1]))
        client = session._connection[0]
        second = session.run(doubled([3, 4]))
        same_client = session._connection[0] is client
        counts = (session.kept, session.computed)
    names = sorted(p.name for p in folder.iterdir())
    (folder / "trial-000004.json").unlink()  # as if the first session had stopped before it
    with Session(store(folder), scheduler=scheduler, resume=True, total=6) as again:
        third = again.run(doubled(range(6)))
        again_counts = (again.kept, again.computed)
    return dict(first=first, second=second, same_client=same_client, counts=counts, names=names,
                calls=calls, third=third, again_counts=again_counts, folder=folder)


def test_batches_share_one_client_and_give_every_result_once_in_order(resumed) -> None:
    assert list(resumed["first"].items()) == [(2, 4), (0, 0), (1, 2)]  # the batch's order
    assert resumed["second"] == {3: 6, 4: 8}
    assert resumed["same_client"] and resumed["counts"] == (0, 5)
    assert resumed["names"] == [f"trial-{k:06d}.json" for k in range(5)]
    stamp = json.loads((resumed["folder"] / "trial-000000.json").read_text())["stamp"]
    assert stamp == IDENTITY
    # progress: after the kept ones (none) and after each computed one; total = batches so far
    assert resumed["calls"][0] == (0, 3) and resumed["calls"][3] == (3, 3)
    assert resumed["calls"][4] == (3, 5) and resumed["calls"][-1] == (5, 5)


def test_resume_keeps_the_parts_and_computes_only_the_rest(resumed) -> None:
    assert resumed["third"] == {k: 2 * k for k in range(6)}
    assert resumed["again_counts"] == (4, 2)  # 0–3 kept; 4 (removed) and 5 computed


def test_a_total_learnt_as_the_study_goes_is_given_to_run(resumed) -> None:
    calls: list[tuple[int, int]] = []  # every task kept: no client is started
    with Session(store(resumed["folder"]), resume=True, total=2,
                 progress=lambda *a: calls.append(a)) as session:
        session.run(doubled([0, 1]))
        session.run(doubled([2, 3, 4]), total=6)
        session.run(doubled([5]))  # the total given stays
    assert calls == [(2, 2), (5, 6), (6, 6)]


def test_another_studys_parts_are_refused_in_one_line(resumed) -> None:
    other = store(resumed["folder"], {**IDENTITY, "source_hash": "xyz"})
    with pytest.raises(StudyError, match="another search's runs") as refused:
        with Session(other, resume=True):
            pass
    assert "\n" not in str(refused.value) and "--resume" in str(refused.value)
    assert store(resumed["folder"]).finished(resume=False) == {}  # without resume: nothing


def test_a_failing_task_is_one_line_and_a_key_is_asked_for_once(tmp_path, shared_cluster) -> None:
    with Session(store(tmp_path / "parts"), scheduler=shared_cluster[1]) as session:
        with pytest.raises(ValueError, match="trial 1: asked for twice"):
            session.run(doubled([1, 1]))
        assert session.run(doubled([1])) == {1: 2}
        with pytest.raises(ValueError, match="trial 1"):
            session.run(doubled([1]))
        with pytest.raises(StudyError, match="^trial 7 failed: ZeroDivisionError: division by zero$"):
            session.run([Task(7, operator.truediv, (1, 0))])
    assert not (tmp_path / "parts" / "trial-000007.json").exists()


class FullDisk(JsonFormat):
    """A part format whose writes fail as a full disk's do (ENOSPC, naming no file) after
    `room` parts."""

    def __init__(self, room: int):
        self.room = room

    def write(self, value, stream, stamp) -> None:
        if self.room == 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.room -= 1
        super().write(value, stream, stamp)


def test_a_full_disk_names_the_part_and_how_many_are_kept(tmp_path, shared_cluster) -> None:
    folder = tmp_path / "parts"
    full = PartStore(folder, IDENTITY, format=FullDisk(room=2), task="trial", study="search")
    with pytest.raises(StudyError) as stopped:
        with Session(full, scheduler=shared_cluster[1]) as session:
            session.run(doubled(range(4)))
    kept = sorted(path.name for path in folder.iterdir())
    assert len(kept) == 2 and not list(folder.glob(".*.tmp"))  # the half-written part removed
    message = str(stopped.value)
    match = re.fullmatch(r"no space left on device writing (\S+): 2 trials are kept; free space "
                         r"and rerun with --resume", message)
    assert match, message
    assert Path(match[1]).parent == folder and Path(match[1]).name not in kept
    with Session(store(folder), scheduler=shared_cluster[1], resume=True) as again:  # space freed
        assert again.run(doubled(range(4))) == {k: 2 * k for k in range(4)}
        assert (again.kept, again.computed) == (2, 2)


def _worker_config() -> dict:
    import dask

    from stsmc.pipeline.studies.local_cluster import LOCAL_CLUSTER_CONFIG

    return {key: dask.config.get(key) for key in LOCAL_CLUSTER_CONFIG}


def _worker_environ() -> dict:
    import os

    return dict(os.environ)


def test_local_cluster_runs_with_its_light_configuration() -> None:
    """Dask's profiler and monitors take the GIL and the cores from the simulations: a local
    cluster's workers and scheduler start with `LOCAL_CLUSTER_CONFIG`, and the study's own
    process keeps its configuration after."""
    import dask

    from stsmc.pipeline.studies.engine import connect, disconnect
    from stsmc.pipeline.studies.local_cluster import LOCAL_CLUSTER_CONFIG

    before = _worker_config()
    client, cluster = connect(None, 2, 30.0)
    try:
        for seen in client.run(_worker_config).values():
            assert seen == LOCAL_CLUSTER_CONFIG
        stealing = client.run_on_scheduler(lambda dask_scheduler: "stealing" in dask_scheduler.extensions)
        assert stealing is False
        # glibc keeps its dynamic mmap threshold (no malloc tunable set): a run's big arrays
        # reuse freed heap instead of a fresh mmap each (LOCAL_CLUSTER_CONFIG's comment)
        for environ in client.run(_worker_environ).values():
            assert "MALLOC_TRIM_THRESHOLD_" not in environ
            assert environ["OMP_NUM_THREADS"] == environ["OPENBLAS_NUM_THREADS"] == "1"
    finally:
        disconnect(client, cluster)
    assert _worker_config() == before
    assert dask.config.get("distributed.worker.profile.enabled") is True  # the default here


def _worker_log_error() -> tuple[int, bool]:
    """In a worker: log an ERROR as distributed's heartbeat does when the scheduler has gone
    (with a traceback); the effective level and whether SIGINT is ignored."""
    import logging
    import signal

    logger = logging.getLogger("distributed.worker")
    try:
        raise OSError("Stream is closed")
    except OSError:
        logger.exception("Failed to communicate with scheduler during heartbeat.")
    return logger.getEffectiveLevel(), signal.getsignal(signal.SIGINT) is signal.SIG_IGN


def test_local_workers_ignore_sigint_and_print_no_error_record(capfd) -> None:
    """The parent words its workers' failures; a worker's ERROR (the heartbeat that races the
    cluster's close after Ctrl-C) must not reach the terminal as a traceback — while the
    parent's own records are its business (HeldLogs) and a task's error still comes back."""
    import logging

    from stsmc.pipeline.studies.engine import connect, disconnect

    client, cluster = connect(None, 1, 30.0)
    try:
        seen = list(client.run(_worker_log_error).values())
    finally:
        disconnect(client, cluster)
    assert seen == [(logging.CRITICAL, True)]
    _, stderr = capfd.readouterr()
    assert "heartbeat" not in stderr and "Traceback" not in stderr, stderr
    assert logging.getLogger("distributed").getEffectiveLevel() < logging.CRITICAL  # not here


def test_a_local_worker_leaves_its_heap_out_of_pythons_shutdown() -> None:
    """The plugin's teardown (as the worker closes) collects once and freezes the heap: the
    cluster's close waits for its processes, whose shutdown would walk every object."""
    import subprocess
    import sys

    probe = ("import gc; from stsmc.pipeline.studies.local_cluster import LocalWorkerSetup\n"
             "before = gc.get_freeze_count(); LocalWorkerSetup().teardown(None)\n"
             "print(before == 0, gc.get_freeze_count() > 0)")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=60, check=True)
    assert done.stdout.split() == ["True", "True"], done.stdout + done.stderr
