"""Shared fixtures of the CLI tests: the real `stsmc` executable, temporary parameter files
made from the repo's params.yaml with edits, and one short run (and its report) per session."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.process_control import wait_until

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "params.yaml"
# the console script of the editable install, next to the interpreter running the tests
STSMC = Path(sys.executable).with_name("stsmc")
SHORT_DURATION = 0.5  # s of simulated time per run of the shared session run (500 steps)
# `make test` runs on pytest-xdist with `--dist loadscope --no-loadscope-reorder`: each module
# goes whole to the next free worker, in collection order. These modules hold most of the
# suite's time (`pytest --durations`, measured on 2 cores; the figures are in the issue notes),
# longest first, so that the short ones fill in after and none is left to run alone at the end;
# then the modules that hold most of `make test-fast` (-m "not slow": the slow tests of the
# modules above left out), longest first.
LONGEST_MODULES_FIRST = ("test_dvc", "test_sweep", "test_infer", "test_calibrate",
                         "test_drake_check", "test_tune", "test_regression", "test_claims",
                         "test_claims_cli", "test_robustness", "test_verify", "test_moves",
                         "test_example_plugin", "test_report", "test_twin", "test_mechanisms",
                         "test_replay", "test_cli", "test_controllers")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    rank = {name: i for i, name in enumerate(LONGEST_MODULES_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.stem, len(rank)))  # stable: order within


def stsmc(*args: str | Path, timeout: float = 120.0, **kwargs: Any) -> subprocess.CompletedProcess:
    """Run the real CLI in a subprocess (cwd: a neutral folder, so no default path is used
    by accident); bounded by `timeout` seconds so a test can never hang."""
    kwargs.setdefault("cwd", "/")
    return subprocess.run(
        [str(STSMC), *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "COLUMNS": "200"},
        check=False,
        **kwargs,
    )


def stsmc_in_process(*args: str | Path) -> subprocess.CompletedProcess:
    """The CLI in this process (typer's CliRunner), as `stsmc` returns it: for the refusals,
    which stop before any run, without a subprocess's start-up (≈ 2 s of imports each). The
    console script itself is tested by `stsmc` (above) and tests/test_robustness.py."""
    from typer.testing import CliRunner

    from stsmc.cli.main import app

    result = CliRunner().invoke(app, [str(a) for a in args])
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception  # a traceback is a failure of the test, as it would be a bug
    return subprocess.CompletedProcess(["stsmc", *map(str, args)], result.exit_code,
                                       result.stdout, result.stderr)


def edited_params(edits: dict[str, Any], delete: tuple[str, ...] = ()) -> dict[str, Any]:
    """The repo's params.yaml as a dict with dotted-key edits ("simulation.duration": 0)
    and dotted keys removed."""
    result = yaml.safe_load(PARAMS.read_text(encoding="utf-8"))

    def parent_of(dotted: str) -> tuple[dict[str, Any], str]:
        *parents, last = dotted.split(".")
        node = result
        for part in parents:
            node = node[part]
        return node, last

    for dotted, value in edits.items():
        node, last = parent_of(dotted)
        node[last] = value
    for dotted in delete:
        node, last = parent_of(dotted)
        del node[last]
    return result


@pytest.fixture
def write_params(tmp_path: Path) -> Callable[..., Path]:
    """Factory: `write_params({"simulation.duration": 0}, delete=("report",))` → path of a
    temp params file made from the repo's; `text=` writes that text verbatim instead."""

    def write(
        edits: dict[str, Any] | None = None,
        *,
        delete: tuple[str, ...] = (),
        text: str | None = None,
        name: str = "params.yaml",
    ) -> Path:
        path = tmp_path / name
        if text is None:
            text = yaml.safe_dump(edited_params(edits or {}, delete), sort_keys=False)
        path.write_text(text, encoding="utf-8")
        return path

    return write


@pytest.fixture(scope="session")
def short_logs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every controller × condition for 0.5 s with the repo's params, in parallel workers.
    Read-only: tests that damage logs copy the folder first."""
    out = tmp_path_factory.mktemp("short") / "logs"
    result = stsmc("run", "-p", PARAMS, "--duration", SHORT_DURATION, "--out", out, "-q")
    assert result.returncode == 0, result.stderr
    return out


@pytest.fixture(scope="session")
def short_report(short_logs: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`stsmc report` of the shared run (metrics.json, tables/, figures/, report.md). Read-only."""
    out = tmp_path_factory.mktemp("short_report") / "results"
    result = stsmc("report", "--logs", short_logs, "--out", out, "-p", PARAMS)
    assert result.returncode == 0, result.stderr
    return out


def _tree_bytes(folder: Path) -> dict[str, bytes]:
    return {
        str(path.relative_to(folder)): path.read_bytes()
        for path in sorted(folder.rglob("*"))
        if path.is_file()
    }


# Helpers as fixtures: test modules are imported by importlib (pyproject), so they cannot
# `import conftest`.


@pytest.fixture(scope="module")
def params():
    """The repo's params.yaml, loaded (a module's own `params` fixture overrides it)."""
    from stsmc.pipeline.config import load_params

    return load_params(PARAMS)


@pytest.fixture(scope="module")
def gains(params):
    """The gains params.yaml's rules give (a module's own `gains` fixture overrides it)."""
    from stsmc.pipeline.control.design import resolve_gains

    return resolve_gains(params)


@pytest.fixture(scope="session")
def run_stsmc() -> Callable[..., subprocess.CompletedProcess]:
    """`run_stsmc("run", "--duration", 0.3, ...)`: the real CLI in a subprocess."""
    return stsmc


@pytest.fixture(scope="session")
def repo_params() -> Path:
    """The repo's params.yaml (read-only)."""
    return PARAMS


@pytest.fixture(scope="session")
def tree_bytes() -> Callable[[Path], dict[str, bytes]]:
    """`tree_bytes(folder)`: relative path → content of every file, to prove it is untouched."""
    return _tree_bytes


@pytest.fixture(scope="session")
def shared_cluster() -> Iterator[tuple[str, str]]:
    """`("--scheduler", address)` of one local Dask cluster of 2 worker processes — the one a
    study starts itself (`engine.connect`), in a process of its own (tests/cluster_process.py)
    — that this test process's studies share, as a user's
    long-lived cluster serves study after study. For the tests about what a study computes,
    not about its cluster: a study that starts its own pays its workers' start (distributed,
    numba's first dispatch, pydrake). A fault's resume runs here; the tests of worker counts,
    signals, the local cluster itself, plugins and the wrong twin keep clusters of their own
    (`--workers`). One per pytest-xdist worker, closed at the session's end."""
    process = subprocess.Popen([sys.executable, "-m", "tests.cluster_process"], cwd=REPO,
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                               start_new_session=True)
    try:
        address = process.stdout.readline().strip()
        assert address.startswith("tcp://"), f"the shared cluster did not start ({address!r})"
        yield "--scheduler", address
    finally:
        process.stdin.close()  # its signal to close the cluster
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=10)


DASK = Path(sys.executable).with_name("dask")


@pytest.fixture
def external_processes(tmp_path) -> Iterator[tuple[str, subprocess.Popen, subprocess.Popen]]:
    """`dask scheduler` and one `dask worker` (a nanny and its worker process), each its own
    process on localhost with an ephemeral port; yields (address, scheduler process, worker's
    nanny process)."""
    scheduler_file = tmp_path / "scheduler.json"
    log = open(tmp_path / "dask.log", "w")  # noqa: SIM115 - closed below
    common = dict(stdout=log, stderr=subprocess.STDOUT, cwd="/", start_new_session=True)
    scheduler = subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0",
                                  "--no-dashboard", "--scheduler-file", str(scheduler_file)],
                                 **common)
    worker = None
    try:
        wait_until(scheduler_file.exists, 60, "the scheduler file")
        wait_until(lambda: scheduler_file.stat().st_size > 0, 10, "the scheduler address")
        address = json.loads(scheduler_file.read_text())["address"]
        worker = subprocess.Popen([str(DASK), "worker", address, "--nworkers", "1", "--nthreads",
                                   "1", "--no-dashboard", "--host", "127.0.0.1"], **common)
        yield address, scheduler, worker
    finally:
        for process in (worker, scheduler):
            if process is not None and process.poll() is None:
                os.killpg(process.pid, signal.SIGTERM)
                try:
                    process.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    os.killpg(process.pid, signal.SIGKILL)
                    process.wait(timeout=10)
        log.close()
