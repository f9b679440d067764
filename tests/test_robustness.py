"""Robustness of the real CLI: bad parameters and names are refused before any simulation,
bad logs are refused without touching the results, SIGINT/SIGTERM leave only complete logs,
a diverging run stops early and fails alone, and the same parameters give the same bytes."""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from typer.testing import CliRunner

from stsmc.cli.main import app
from stsmc.pipeline.io.logs import read_run_log
from tests.process_control import signal_when, start, wait_until

FINAL_LOG_NAME = re.compile(r"^(tsmc|esmc|hostsmc)-(certain|uncertain)\.mcap$")
ALLOWED_CONTROLLERS = "tsmc, esmc, hostsmc, computed_torque, boundary_layer"


@pytest.fixture(scope="module")
def cli() -> CliRunner:
    return CliRunner()


def one_error_line(stderr: str) -> str:
    """The single `error: …` line a refusal prints (and nothing else, no traceback)."""
    lines = [line for line in stderr.strip().splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error: "), stderr
    return lines[0]


def assert_refused(result, code: int, *mentions: str) -> str:
    assert result.exit_code == code, result.output
    # ended through typer.Exit (SystemExit), not an escaped exception
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception
    )
    line = one_error_line(result.stderr)
    for text in mentions:
        assert text in line, line
    return line


# ------------------------------------------------------------------ 1. parameter errors

# (id, edits, deleted keys, verbatim text, what the message must name besides the file)
PARAMETER_ERRORS = [
    ("malformed-yaml", None, (), "simulation:\n  duration: [1.0, 2.0\n", ["malformed YAML", "line"]),
    ("empty-file", None, (), "", ["empty"]),
    ("not-a-mapping", None, (), "- 1\n- 2\n", ["top level", "mapping"]),
    ("unknown-key", {"simulation.bogus": 1}, (), None,
     ["'simulation.bogus'", "allowed in simulation", "duration", "control_period"]),
    ("missing-key", None, ("simulation.duration",), None, ["missing key", "'simulation.duration'"]),
    ("wrong-type", {"simulation.duration": "ten"}, (), None,
     ["simulation.duration", "must be a number", "'ten'"]),
    ("wrong-type-int", {"simulation.seed": 1.5}, (), None, ["simulation.seed", "integer"]),
    ("wrong-type-bool", {"simulation.duration": True}, (), None, ["simulation.duration", "number"]),
    ("zero-duration", {"simulation.duration": 0}, (), None, ["simulation.duration", "> 0", "got 0"]),
    ("negative-duration", {"simulation.duration": -1.0}, (), None, ["simulation.duration", "> 0"]),
    ("nan-duration", {"simulation.duration": float("nan")}, (), None,
     ["simulation.duration", "finite"]),
    ("zero-control-period", {"simulation.control_period": 0.0}, (), None,
     ["simulation.control_period", "> 0"]),
    ("period-beyond-duration", {"simulation.duration": 0.0015}, (), None,
     ["simulation.duration", "at least two control", "simulation.control_period"]),
    ("negative-max-torque", {"simulation.divergence.max_torque": -5.0}, (), None,
     ["simulation.divergence.max_torque", "> 0"]),
    ("unknown-integrator", {"simulation.integrator": "euler"}, (), None,
     ["simulation.integrator", "runge_kutta2", "'euler'"]),
    ("negative-switching-gain", {"controllers.tsmc.switching_gain": [-1.0, 1, 1, 1, 1, 1]}, (), None,
     ["controllers.tsmc.switching_gain[0]", "≥ 0"]),
    ("negative-integral-gain", {"controllers.hostsmc.integral_gain": [1.0, 1, 1, 1, 1, -2]}, (), None,
     ["controllers.hostsmc.integral_gain[5]", "≥ 0"]),
    ("negative-slope", {"controllers.sliding_slope": [-10.0] * 6}, (), None,
     ["controllers.sliding_slope[0]", "> 0"]),
    ("gain-wrong-length", {"controllers.hostsmc.root_gain": [1.0, 2.0]}, (), None,
     ["controllers.hostsmc.root_gain", "6 entries"]),
    ("empty-controller-list", {"run.controllers": []}, (), None,
     ["run.controllers", "empty", ALLOWED_CONTROLLERS]),
    ("unknown-controller-in-file", {"run.controllers": ["smc"]}, (), None,
     ["run.controllers", "'smc'", ALLOWED_CONTROLLERS]),
    ("unknown-condition-in-file", {"run.conditions": ["nominal"]}, (), None,
     ["run.conditions", "'nominal'", "certain, uncertain"]),
    ("reference-beyond-limits", {"reference.amplitude": [5.0] * 6}, (), None,
     ["reference", "j1", "limits", "allowed"]),
    # j5's limits are ±100° = ±1.745 rad; q_d,5(0) = 0.785 + 0.4 = 1.185 rad, + 3 rad start error
    ("start-beyond-limits", {"reference.initial_error": [0.0, 0.0, 0.0, 0.0, 3.0, 0.0]}, (), None,
     ["reference", "j5", "limits", "allowed"]),
]


@pytest.mark.parametrize(
    ("edits", "delete", "text", "mentions"),
    [case[1:] for case in PARAMETER_ERRORS],
    ids=[case[0] for case in PARAMETER_ERRORS],
)
def test_bad_parameter_file_is_refused_before_any_run(
    cli, write_params, tmp_path, edits, delete, text, mentions
):
    params = write_params(edits, delete=delete, text=text)
    out = tmp_path / "logs"
    # --duration overrides the file's duration only after the file itself was checked
    result = cli.invoke(app, ["run", "-p", str(params), "--out", str(out), "--duration", "0.2"])
    assert_refused(result, 2, str(params), *mentions)
    assert not out.exists()  # refused before the runner created anything


def test_missing_parameter_file(cli, tmp_path):
    missing = tmp_path / "nowhere.yaml"
    result = cli.invoke(app, ["run", "-p", str(missing), "--out", str(tmp_path / "logs")])
    assert_refused(result, 2, str(missing), "not found")
    assert not (tmp_path / "logs").exists()


@pytest.mark.parametrize(
    ("args", "mentions"),
    [
        (["-c", "foo"], ["--controller", "'foo'", ALLOWED_CONTROLLERS]),
        (["-c", "tsmc", "-k", "bar"], ["--condition", "'bar'", "certain, uncertain"]),
        (["--duration", "-1"], ["--duration", "positive", "-1"]),
        (["--duration", "0"], ["--duration", "positive"]),
        (["--duration", "nan"], ["--duration", "positive"]),
        (["--duration", "0.0001"], ["--duration", "control period"]),
    ],
    ids=["controller", "condition", "duration-negative", "duration-zero", "duration-nan",
         "duration-below-period"],
)
def test_bad_names_and_duration_on_the_command_line(cli, repo_params, tmp_path, args, mentions):
    out = tmp_path / "logs"
    result = cli.invoke(app, ["run", "-p", str(repo_params), "--out", str(out), *args])
    assert_refused(result, 2, *mentions)
    assert not out.exists()


def test_every_command_refuses_bad_parameters(
    cli, write_params, repo_params, short_logs, short_report, tmp_path
):
    params = write_params({"simulation.bogus": 1})
    out = tmp_path / "out"
    tolerances = repo_params.parent / "results" / "tolerances.yaml"
    commands = [
        ["gains", "-p", str(params)],
        ["reproduce", "-p", str(params), "--out", str(out)],
        ["report", "-p", str(params), "--logs", str(short_logs), "--out", str(out)],
        # without --metrics, check simulates afresh from the parameters
        ["check", "-p", str(params), "--baseline", str(short_report / "metrics.json"),
         "--tolerances", str(tolerances)],
    ]
    for args in commands:
        result = cli.invoke(app, args)
        assert_refused(result, 2, str(params), "'simulation.bogus'")
    assert not out.exists()


def test_real_executable_gives_one_line_and_exit_2(run_stsmc, write_params, tmp_path):
    """The console script, not just the in-process app: exit status and stderr as a user sees."""
    params = write_params({"controllers.tsmc.switching_gain": [-1.0] * 6})
    bad_params = run_stsmc("run", "-p", params, "--out", tmp_path / "logs")
    assert bad_params.returncode == 2
    assert "controllers.tsmc.switching_gain[0]" in one_error_line(bad_params.stderr)
    bad_value = run_stsmc("run", "--duration", "abc", "--out", tmp_path / "logs")
    assert bad_value.returncode == 2
    assert "--duration" in one_error_line(bad_value.stderr)
    assert bad_params.stdout == bad_value.stdout == ""
    assert not (tmp_path / "logs").exists()


# ------------------------------------------------------------------ 2. log errors


def rewrite_log(source: Path, target: Path, *, drop_topic: str | None = None,
                keep_metadata: bool = True) -> None:
    """Copy an MCAP log record by record, optionally without one channel or the metadata:
    a log as another version of the program (or another program) might have written it."""
    with open(source, "rb") as reading, open(target, "wb") as writing:
        reader = make_reader(reading)
        writer = Writer(writing)
        writer.start(profile="", library="another-version")
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages():
            if channel.topic == drop_topic:
                continue
            if schema.id not in schema_ids:
                schema_ids[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channel_ids:
                channel_ids[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schema_ids[schema.id]
                )
            writer.add_message(channel_ids[channel.id], message.log_time, message.data,
                               message.publish_time)
        if keep_metadata:
            for record in reader.iter_metadata():
                writer.add_metadata(record.name, record.metadata)
        writer.finish()


def first_topic(path: Path) -> str:
    with open(path, "rb") as stream:
        return next(iter(make_reader(stream).get_summary().channels.values())).topic


def damage(path: Path, how: str) -> str:
    """Damage the log at `path`; returns what the error message must say."""
    data = path.read_bytes()
    if how == "empty":
        path.write_bytes(b"")
        return "empty"
    if how == "truncated":  # an unfinished write: the first half of a log
        path.write_bytes(data[: len(data) // 2])
        return "truncated"
    if how == "truncated-end":  # only the closing magic missing
        path.write_bytes(data[:-4])
        return "truncated"
    if how == "not-mcap":
        path.write_text("t,q1,q2\n0.0,0.1,0.2\n")
        return "not an MCAP file"
    if how == "corrupted":  # same size and magics, garbage inside a compressed chunk
        middle = len(data) // 2
        path.write_bytes(data[:middle] + bytes(b ^ 0xFF for b in data[middle:middle + 64])
                         + data[middle + 64:])
        return "unreadable"
    if how == "missing-channel":
        topic = first_topic(path)
        source = path.with_name(".source.bin")  # hidden, so it is not a log itself
        source.write_bytes(data)
        rewrite_log(source, path, drop_topic=topic)
        source.unlink()
        return topic
    if how == "no-metadata":
        source = path.with_name(".source.bin")
        source.write_bytes(data)
        rewrite_log(source, path, keep_metadata=False)
        source.unlink()
        return "metadata"
    raise ValueError(how)


@pytest.fixture
def previous_results(short_report, tmp_path, tree_bytes) -> tuple[Path, dict[str, bytes]]:
    """A results folder from an earlier good report, and its exact contents."""
    out = tmp_path / "results"
    shutil.copytree(short_report, out)
    return out, tree_bytes(out)


@pytest.mark.parametrize(
    "how",
    ["empty", "truncated", "truncated-end", "not-mcap", "corrupted", "missing-channel",
     "no-metadata"],
)
def test_bad_log_is_refused_and_previous_results_stay(
    cli, repo_params, short_logs, tmp_path, previous_results, tree_bytes, how
):
    logs = tmp_path / "logs"
    shutil.copytree(short_logs, logs)
    victim = logs / "hostsmc-uncertain.mcap"
    problem = damage(victim, how)
    out, before = previous_results
    result = cli.invoke(app, ["report", "-p", str(repo_params), "--logs", str(logs),
                              "--out", str(out)])
    assert_refused(result, 1, str(victim), problem)
    assert tree_bytes(out) == before  # not one table or figure replaced


def test_missing_or_empty_log_folder_is_refused(cli, repo_params, tmp_path, previous_results,
                                                tree_bytes):
    out, before = previous_results
    for folder, problem in ((tmp_path / "absent", "no such log folder"),
                            (tmp_path / "empty", "no *.mcap logs")):
        if folder.name == "empty":
            folder.mkdir()
            (folder / "notes.txt").write_text("not a log\n")
        result = cli.invoke(app, ["report", "-p", str(repo_params), "--logs", str(folder),
                                  "--out", str(out)])
        assert_refused(result, 1, str(folder), problem)
    assert tree_bytes(out) == before


def test_leftover_temporary_and_other_files_are_not_logs(cli, repo_params, short_logs, tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    shutil.copy(short_logs / "tsmc-certain.mcap", logs)
    (logs / ".esmc-certain.mcap.tmp-4242").write_bytes(b"\x89MCAP0\r\n half a log")
    (logs / "notes.txt").write_text("not a log\n")
    out = tmp_path / "results"
    result = cli.invoke(app, ["report", "-p", str(repo_params), "--logs", str(logs),
                              "--out", str(out)])
    assert result.exit_code == 0, result.output
    metrics = json.loads((out / "metrics.json").read_text())
    runs = {(c, k) for c, by in metrics.items() if c != "provenance" for k in by}
    assert runs == {("tsmc", "certain")}


# ------------------------------------------------------------------ 3. atomic logs & signals


def start_run(out: Path, params: Path, jobs: int) -> subprocess.Popen:
    """`stsmc run` of all six runs at the full 10 s (≈ 1 s of wall time each), in its own
    process group so a signal can go to the whole group as Ctrl-C in a terminal does."""
    stsmc = Path(sys.executable).with_name("stsmc")
    return start([str(stsmc), "run", "-p", str(params), "--out", str(out), "-j", str(jobs),
                  "--duration", "10"], cwd="/")


def assert_only_complete_logs(out: Path, duration_steps: int) -> list[str]:
    names = sorted(p.name for p in out.iterdir())
    for name in names:
        assert FINAL_LOG_NAME.match(name), f"leftover {name!r} in {names}"
        log = read_run_log(out / name)  # strict: refuses a truncated or damaged file
        assert len(log.t) == duration_steps, name
    return names


def assert_process_group_gone(pgid: int, timeout: float = 5.0) -> None:
    def gone() -> bool:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        return False

    wait_until(gone, timeout, f"every worker of process group {pgid} to exit")


@pytest.mark.parametrize(
    ("signum", "exit_code", "to_group"),
    [(signal.SIGINT, 130, True), (signal.SIGTERM, 143, False)],
    ids=["SIGINT-to-group", "SIGTERM-to-parent"],
)
def test_signal_stops_all_workers_and_leaves_only_complete_logs(
    repo_params, tmp_path, signum, exit_code, to_group
):
    out = tmp_path / "logs"
    process = start_run(out, repo_params, jobs=2)
    # the first entry is the temporary file of the first finished simulation, being written
    stderr = signal_when(process, lambda: out.is_dir() and any(out.iterdir()), "the first log file",
                         signum=signum, to_group=to_group, timeout=60, exit_timeout=30)
    assert process.returncode == exit_code, stderr
    assert f"interrupted ({signal.Signals(signum).name})" in stderr
    assert "Traceback" not in stderr
    names = assert_only_complete_logs(out, duration_steps=10_000)
    # two workers: at most the two runs in flight and the one a worker took up the moment it
    # finished its first (ProcessPoolExecutor hands out one call ahead; a run now takes ≈ 0.7 s,
    # so that one can finish within the stop's 0.1 s check) — the other three never start
    assert len(names) <= 3, names
    assert_process_group_gone(process.pid)


def test_sigterm_between_serial_runs_keeps_the_finished_log(repo_params, tmp_path):
    out = tmp_path / "logs"
    process = start_run(out, repo_params, jobs=1)
    first = out / "tsmc-certain.mcap"
    stderr = signal_when(process, first.exists, "the first complete log", signum=signal.SIGTERM,
                         to_group=False, timeout=60, exit_timeout=30)
    assert process.returncode == 143, stderr
    names = assert_only_complete_logs(out, duration_steps=10_000)
    # runs go in order; the one in progress may just have finished, no later one started
    assert names in (["tsmc-certain.mcap"], ["tsmc-certain.mcap", "tsmc-uncertain.mcap"]), names
    assert_process_group_gone(process.pid)


def test_signal_while_workers_start_is_not_lost(repo_params, tmp_path):
    """The runner creates the folder, installs its handlers and forks the workers: a signal
    in that window must still stop the run (a handler that raised inside the fork hook was
    swallowed, and the run went on to exit 0)."""
    out = tmp_path / "logs"
    process = start_run(out, repo_params, jobs=2)
    stderr = signal_when(process, out.is_dir, "the log folder", timeout=60, exit_timeout=30)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert sorted(p.name for p in out.iterdir()) == []  # no run had time to finish
    assert_process_group_gone(process.pid)


# ------------------------------------------------------------------ 4. divergence


def test_diverging_run_stops_early_fails_alone(run_stsmc, write_params, tmp_path, cli):
    params = write_params({"controllers.tsmc.switching_gain": [1.0e9] * 6})
    out = tmp_path / "logs"
    result = run_stsmc("run", "-p", params, "--duration", "0.5", "-c", "tsmc", "-c", "esmc",
                       "-k", "certain", "-j", "2", "--out", out)
    assert result.returncode == 1, result.stderr
    assert "Traceback" not in result.stderr
    message = next(line for line in result.stderr.splitlines() if line.startswith("error: "))
    assert "tsmc-certain" in message and "diverged" in message
    assert re.search(r"t = \d+\.\d+ s", message), message
    rows = {line.split()[1]: line for line in result.stdout.splitlines() if "-certain" in line}
    assert "diverged" in rows["tsmc-certain"]
    assert " ok " in rows["esmc-certain"]
    assert sorted(p.name for p in out.iterdir()) == ["esmc-certain.mcap", "tsmc-certain.mcap"]
    diverged = read_run_log(out / "tsmc-certain.mcap")
    assert diverged.metadata["status"] == "diverged"
    assert len(diverged.t) < 500  # stopped before the 500 steps of 0.5 s
    finished = read_run_log(out / "esmc-certain.mcap")
    assert finished.metadata["status"] == "ok"
    assert len(finished.t) == 500

    # the report of such a folder: either it flags the run, or it refuses it in one line
    report = cli.invoke(app, ["report", "-p", str(params), "--logs", str(out),
                              "--out", str(tmp_path / "results")])
    assert report.exception is None or isinstance(report.exception, SystemExit), repr(
        report.exception
    )
    if report.exit_code == 0:
        text = (tmp_path / "results" / "report.md").read_text()
        assert "tsmc/certain" in text and "diverged" in text
    else:
        one_error_line(report.stderr)
        assert str(out / "tsmc-certain.mcap") in report.stderr
        assert not (tmp_path / "results").exists()


# ------------------------------------------------------------------ 5. determinism


def test_same_parameters_give_identical_logs_and_metrics(
    run_stsmc, repo_params, short_logs, short_report, tmp_path, cli
):
    again = tmp_path / "logs"
    # serial this time (the shared run used parallel workers): must not matter either
    result = run_stsmc("run", "-p", repo_params, "--duration", "0.5", "--out", again, "-q",
                       "-j", "1")
    assert result.returncode == 0, result.stderr
    names = sorted(p.name for p in short_logs.iterdir())
    assert len(names) == 10  # params run: the paper's three and the two baselines × 2 conditions
    assert sorted(p.name for p in again.iterdir()) == names
    for name in names:
        assert (again / name).read_bytes() == (short_logs / name).read_bytes(), name
    out = tmp_path / "results"
    report = cli.invoke(app, ["report", "-p", str(repo_params), "--logs", str(again),
                              "--out", str(out), "--no-figures"])  # the numbers are compared
    assert report.exit_code == 0, report.output
    assert (out / "metrics.json").read_bytes() == (short_report / "metrics.json").read_bytes()
    assert (out / "report.md").read_bytes() == (short_report / "report.md").read_bytes()
    for table in sorted((short_report / "tables").iterdir()):
        assert (out / "tables" / table.name).read_bytes() == table.read_bytes(), table.name
    metrics = json.loads((out / "metrics.json").read_text())
    assert math.isfinite(metrics["hostsmc"]["uncertain"]["rms_error_m"])  # a real value


def test_a_workers_sigterm_is_recorded_and_raised_at_its_next_report(monkeypatch):
    """The worker's SIGTERM handler only records the signal (raised inside a ctypes callback,
    e.g. numba's object cache while a worker loads its kernels, Python printed the traceback
    and swallowed it: seen as a flaky traceback on Ctrl-C); the run leaves at its next progress
    report, or before it starts, with the exit code 128 + 15."""
    import signal as signals

    from stsmc.pipeline.sim import runner

    monkeypatch.setattr(runner, "_stop_signal", [])
    runner.stop_worker_if_signalled()  # nothing received: goes on
    assert runner._exit_on_sigterm(signals.SIGTERM, None) is None  # records, does not raise
    with pytest.raises(SystemExit) as stopped:
        runner.stop_worker_if_signalled()
    assert stopped.value.code == 143
