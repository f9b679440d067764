"""`stsmc replay`: the HTML is self-contained; its Meshcat animation has the expected frames;
at those frames every link of the logged arm is where Drake's forward kinematics puts it at the
logged q, and the ghost at q_d; the wrist paths go through the wrist centres; bad logs, logs
that cannot share a timeline, bad parameters and unwritable outputs are refused in one line
with nothing written.

The recording is read back out of the HTML itself: Meshcat's StaticHtml replays its scene
as msgpack commands in `data:` URLs, one of which (`set_animation`) holds every track."""

from __future__ import annotations

import base64
import math
import re
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import msgpack
import numpy as np
import pytest
from mcap.writer import Writer
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix
from typer.testing import CliRunner

from stsmc.cli.main import app
from stsmc.models.puma560 import LINK_NAMES, WRIST_CENTER_BODY, build_plant
from stsmc.pipeline.io.logs import read_run_log, write_run_log
from stsmc.pipeline.report.replay import replay_timeline, write_condition_replays

CONDITION = "uncertain"
CONTROLLERS = ("tsmc", "esmc", "hostsmc")
FPS = 30  # the 0.5 s fixture logs give 30 frames at speed 0.5; frame k shows t = k/60 s,
# between samples (16.7 k ms), so nearest-sample rounding is tested too
SPEED = 0.5
# t runs 0 … 0.499 s (500 samples): ⌊0.499 · 30 / 0.5⌋ + 1 = ⌊29.94⌋ + 1
EXPECTED_FRAMES = 30
# Both sides are float64 forward kinematics of the same URDF in Drake, and the HTML keeps
# float64: they differ by rounding only (≈ 1e-15). One control step off (a wrong sample)
# moves a link by |q̇|·Ts ≥ 1e-5 m during the reaching phase (asserted below), so 1e-9 m (and
# 1e-9 on rotation-matrix entries) separates right from wrong by four orders of magnitude.
POSE_TOLERANCE = 1e-9
# Meshcat stores line vertices as float32: ≈ 6e-8 relative on ≈ 1 m coordinates.
LINE_TOLERANCE_M = 1e-6
DATA_COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)')


@pytest.fixture(scope="module")
def cli() -> CliRunner:
    return CliRunner()


def log_paths(folder: Path) -> list[Path]:
    return [folder / f"{controller}-{CONDITION}.mcap" for controller in CONTROLLERS]


@pytest.fixture(scope="module")
def replay_file(short_logs: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The three controllers of one condition of the shared 0.5 s run, through the CLI."""
    out = tmp_path_factory.mktemp("replay") / "nested" / "replay.html"
    result = CliRunner().invoke(app, ["replay", *map(str, log_paths(short_logs)), "--out",
                                      str(out), "--fps", str(FPS), "--speed", str(SPEED)])
    assert result.exit_code == 0, result.output
    assert f"{EXPECTED_FRAMES} frames" in result.stdout
    return out


def meshcat_commands(text: str) -> list[dict]:
    return [msgpack.unpackb(base64.b64decode(data)) for data in DATA_COMMAND.findall(text)]


@pytest.fixture(scope="module")
def commands(replay_file: Path) -> list[dict]:
    return meshcat_commands(replay_file.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def animation(commands: list[dict]) -> dict:
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    return animation


def tracks(animation: dict) -> dict[str, dict[str, dict[int, list[float]]]]:
    """path → property (position, quaternion) → frame → value."""
    return {
        entry["path"]: {
            track["name"].lstrip("."): {key["time"]: key["value"] for key in track["keys"]}
            for track in entry["clip"]["tracks"]
        }
        for entry in animation["animations"]
    }


def recorded_pose(track: dict[str, dict[int, list[float]]], frame: int) -> RigidTransform:
    x, y, z, w = track["quaternion"][frame]  # three.js order
    return RigidTransform(RotationMatrix(Quaternion(w, x, y, z)), track["position"][frame])


def body_path(name: str, role: str, body: str) -> str:
    return f"/drake/visualizer/{name}/{role}/puma560/{body}"


def assert_same_pose(recorded: RigidTransform, expected: RigidTransform, where: str) -> None:
    position_error = np.abs(recorded.translation() - expected.translation()).max()
    rotation_error = np.abs(recorded.rotation().matrix() - expected.rotation().matrix()).max()
    assert position_error <= POSE_TOLERANCE, (where, position_error)
    assert rotation_error <= POSE_TOLERANCE, (where, rotation_error)


# ------------------------------------------------------------------ 1. self-contained


def test_html_is_self_contained(replay_file: Path):
    text = replay_file.read_text(encoding="utf-8")
    # nothing the page loads comes from elsewhere: no script/stylesheet/image by URL,
    # every fetch is of an inline data: URL, no CSS import or url() of a remote file
    assert not re.search(r"<script[^>]*\bsrc\s*=", text, re.I)
    assert not re.search(r"<link\b", text, re.I)
    assert not re.search(r"<img\b", text, re.I)
    assert not re.search(r"@import|url\(\s*['\"]?https?:", text, re.I)
    fetched = re.findall(r"fetch\(\s*['\"]([^'\"]*)", text)
    assert fetched and all(url.startswith("data:") for url in fetched)
    # every absolute URL left is text, not a resource: documentation links in meshcat.js's
    # comments and messages, the XHTML namespace, the base of WebXR controller models that
    # meshcat.js loads only inside a VR session
    allowed = ("https://immersiveweb.dev/", "https://developer.mozilla.org/",
               "https://beej.us/", "http://www.w3.org/",
               "https://cdn.jsdelivr.net/npm/@webxr-input-profiles/")
    urls = set(re.findall(r"https?://[^\s'\"`)<>]+", text))
    assert all(url.startswith(allowed) for url in urls), sorted(urls)
    assert "<title>stsmc replay: tsmc-uncertain, esmc-uncertain, hostsmc-uncertain</title>" in text
    assert "HOSTSMC" in text and "hostsmc-uncertain.mcap" in text  # the legend


def test_html_renders_offline_in_headless_chromium(replay_file: Path, tmp_path: Path):
    """What docs/replay.md says works here, with every host name unresolvable: the arms are drawn
    (a blank white page, WebGL's usual failure, has no blue at all)."""
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("no chromium (Debian: apt-get install chromium)")
    import matplotlib.image

    shot = tmp_path / "shot.png"
    done = subprocess.run(
        [chromium, "--headless=new", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--no-sandbox", "--window-size=800,600", "--virtual-time-budget=3000",
         "--host-resolver-rules=MAP * ~NOTFOUND", f"--user-data-dir={tmp_path / 'profile'}",
         f"--screenshot={shot}", replay_file.as_uri()],
        capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0 and shot.exists(), done.stderr[-2000:]
    rgb = matplotlib.image.imread(shot)[..., :3]
    # the first log's floor disc and the URDF's blue links: saturated blue; the legend's
    # swatches are 12 × 12 px, so thousands of such pixels can only be the 3-D scene
    blue = (rgb[..., 2] > 0.55) & (rgb[..., 2] - rgb[..., 0] > 0.3)
    assert blue.sum() > 3000, blue.sum()


# ------------------------------------------------------------------ 2. frames and timing


def test_recording_has_one_keyframe_per_frame_on_every_track(animation, short_logs):
    (t_last,) = {read_run_log(path).t[-1] for path in log_paths(short_logs)}
    assert EXPECTED_FRAMES == math.floor(t_last * FPS / SPEED) + 1
    entries = animation["animations"]
    # 3 logs × (actual: base_link + 6 links, desired: 6 links — the ghost has no pedestal)
    assert len(entries) == len(CONTROLLERS) * (1 + 2 * len(LINK_NAMES))
    for entry in entries:
        assert entry["clip"]["fps"] == FPS, entry["path"]
        for track in entry["clip"]["tracks"]:
            assert [key["time"] for key in track["keys"]] == list(range(EXPECTED_FRAMES)), (
                entry["path"], track["name"])


def test_every_frame_is_filed_under_its_own_number(cli, short_logs, tmp_path):
    """Meshcat files a pose under frame ⌊time·fps⌋, and k/30·30 < k for k = 123, 245, …
    in float64: at 30 frames/s over ≥ 124 frames, a pose published at t = k/fps would land in
    frame k − 1 and leave frame k empty."""
    out = tmp_path / "slow.html"
    log_path = log_paths(short_logs)[2]
    result = cli.invoke(app, ["replay", str(log_path), "--out", str(out), "--fps", "30",
                              "--speed", "0.1", "-q"])
    assert result.exit_code == 0, result.output
    (animation,) = [c for c in meshcat_commands(out.read_text(encoding="utf-8"))
                    if c["type"] == "set_animation"]
    frames = math.floor(0.499 * 30 / 0.1) + 1  # 150
    recorded = tracks(animation)
    for path, track in recorded.items():
        for values in track.values():
            assert sorted(values) == list(range(frames)), path
    plant = build_plant()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, read_run_log(log_path).q[round(123 * 0.1 / 30 / 0.001)])
    base = recorded_pose(recorded[body_path(log_path.stem, "actual", "base_link")], 0)
    for link in LINK_NAMES:
        assert_same_pose(recorded_pose(recorded[body_path(log_path.stem, "actual", link)], 123),
                         base @ plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(link)),
                         f"{link} frame 123")


def test_timeline_samples_the_nearest_logged_instant():
    t = np.arange(1000) * 0.001  # 1 s at 1 kHz
    timeline = replay_timeline(t, fps=30, speed=0.25)  # slow motion: 4 s of playback
    assert timeline.frames == math.floor(0.999 * 30 / 0.25) + 1 == 120
    frame = np.arange(timeline.frames)
    np.testing.assert_array_equal(timeline.sample_index, np.rint(frame * 0.25 / 30 / 0.001))
    assert replay_timeline(t, fps=30, speed=1.0).frames == 30
    assert replay_timeline(t, fps=10, speed=4.0).sample_index.tolist() == [0, 400, 800]


# ------------------------------------------------------------------ 3. poses = Drake FK


def test_link_poses_equal_drake_forward_kinematics_at_logged_q_and_q_d(animation, short_logs):
    recorded = tracks(animation)
    plant = build_plant()  # a standalone PUMA 560 at the origin, not the replay's scene
    context = plant.CreateDefaultContext()
    frames = sorted({0, 1, EXPECTED_FRAMES // 2, EXPECTED_FRAMES - 1})
    bases_y = []
    moved = 0.0
    for path in log_paths(short_logs):
        log = read_run_log(path)
        name = path.stem
        base_track = recorded[body_path(name, "actual", "base_link")]
        base = recorded_pose(base_track, 0)
        bases_y.append(base.translation()[1])
        for role, q in (("actual", log.q), ("desired", log.q_d)):
            for frame in frames:
                sample = round(frame * SPEED / FPS / 0.001)  # t_k = k · 1 ms
                assert_same_pose(recorded_pose(base_track, frame), base, f"{name} base {frame}")
                for neighbour, pose_list in ((sample, "expected"), (sample + 1, "next")):
                    plant.SetPositions(context, q[neighbour])
                    for link in LINK_NAMES:
                        expected = base @ plant.EvalBodyPoseInWorld(
                            context, plant.GetBodyByName(link))
                        got = recorded_pose(recorded[body_path(name, role, link)], frame)
                        if pose_list == "expected":
                            assert_same_pose(got, expected, f"{name} {role} {link} frame {frame}")
                        elif frame == 1:  # reaching phase: the next sample is measurably off
                            moved = max(moved, np.abs(got.translation()
                                                      - expected.translation()).max())
        # the ghost is not the logged arm: 0.05–0.1 rad apart at the start
        wrist = body_path(name, "{}", WRIST_CENTER_BODY)
        gap = np.subtract(recorded[wrist.format("actual")]["position"][0],
                          recorded[wrist.format("desired")]["position"][0])
        assert np.linalg.norm(gap) > 0.01, (name, gap)
    assert moved > 1e-5, moved  # the tolerance can tell one sample from the next
    # side by side, left to right (−y to +y) in the order given, bases apart
    assert bases_y == sorted(bases_y) and min(np.diff(bases_y)) > 1.0, bases_y


def test_wrist_paths_go_through_the_wrist_centres_of_every_frame(commands, animation, short_logs):
    recorded = tracks(animation)
    lines = {c["path"]: c["object"] for c in commands if c["type"] == "set_object"
             and c["path"].startswith("/drake/paths/")}
    for path in log_paths(short_logs):
        for role in ("actual", "desired"):
            array = lines[f"/drake/paths/{path.stem}/{role}"]["geometries"][0]["data"][
                "attributes"]["position"]["array"]
            assert array.code == 23  # Float32Array
            vertices = np.frombuffer(array.data, dtype="<f4").reshape(-1, 3)
            wrist = recorded[body_path(path.stem, role, WRIST_CENTER_BODY)]["position"]
            expected = np.array([wrist[frame] for frame in range(EXPECTED_FRAMES)])
            np.testing.assert_allclose(vertices, expected, rtol=0, atol=LINE_TOLERANCE_M)


# ------------------------------------------------------------------ 4. the pipeline's replays


def test_condition_replays_are_written_side_by_side(short_logs, tmp_path):
    out = tmp_path / "replays"
    results = write_condition_replays(short_logs, out, CONTROLLERS, ("certain", "uncertain"),
                                      fps=5)
    assert sorted(p.name for p in out.iterdir()) == ["certain.html", "uncertain.html"]
    for result, condition in zip(results, ("certain", "uncertain"), strict=True):
        assert result.path == out / f"{condition}.html" and result.logs == 3
        paths = {c.get("path") for c in meshcat_commands(result.path.read_text(encoding="utf-8"))}
        for controller in CONTROLLERS:
            assert f"/drake/paths/{controller}-{condition}/actual" in paths


@pytest.mark.slow  # stsmc reproduce: a full reproduction
def test_reproduce_writes_both_condition_replays(run_stsmc, write_params, tmp_path):
    params = write_params({"simulation.duration": 0.2})
    out = tmp_path / "results"
    result = run_stsmc("reproduce", "-p", params, "--out", out, "-j", "2")
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (out / "replays").iterdir()) == ["certain.html",
                                                                    "uncertain.html"]
    for condition in ("certain", "uncertain"):
        assert f"replay: {out / 'replays' / condition}.html (3 runs" in result.stdout


def test_reproduce_skips_the_replay_of_a_condition_with_a_failed_run(short_logs, tmp_path,
                                                                      capsys):
    from stsmc.cli.reproduce import write_replays
    from stsmc.pipeline.sim.runner import RunSummary

    summaries = [
        RunSummary(controller, condition, "diverged" if (controller, condition) == (
            "esmc", "certain") else "ok", "", "", 0.5, 1.0, 0.0, 0.0, 0.0, 0.0)
        for controller in CONTROLLERS for condition in ("certain", "uncertain")
    ]
    write_replays(summaries, short_logs, tmp_path)
    assert sorted(p.name for p in (tmp_path / "replays").iterdir()) == ["uncertain.html"]
    assert "replay of certain skipped" in capsys.readouterr().err


# ------------------------------------------------------------------ 5. refusals


def one_error_line(result) -> str:
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception)
    lines = [line for line in result.stderr.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    return lines[0]


def foreign_mcap(path: Path) -> None:
    """A valid MCAP file that is not an stsmc log: one channel of someone else's data."""
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start()
        schema = writer.register_schema("other.Pose", "jsonschema", b'{"type": "object"}')
        channel = writer.register_channel("/tf", "json", schema)
        writer.add_message(channel, 0, b'{"x": 1}', 0)
        writer.finish()


def edited_log(source: Path, target: Path, *, every: int = 1, samples: int | None = None,
               nan_q_from: int | None = None):
    """A real stsmc log written by the project's writer, with fewer samples, a longer Ts, or
    non-finite q from some sample on (what a diverged run can leave)."""
    log = read_run_log(source)
    keep = slice(0, samples, every)
    arrays = {name: getattr(log, name)[keep] for name in (
        "t", "q", "q_d", "qdot", "qdot_d", "tau", "sliding", "velocity_estimate",
        "lambda_true", "p", "p_d", "z1", "z2", "z3") if getattr(log, name) is not None}
    if nan_q_from is not None:
        arrays["q"] = arrays["q"].copy()
        arrays["q"][nan_q_from:] = np.nan
    write_run_log(target, replace(log, **arrays))


@pytest.fixture
def previous_out(tmp_path) -> Path:
    out = tmp_path / "out" / "replay.html"
    out.parent.mkdir()
    out.write_text("an earlier replay\n")
    return out


def assert_untouched(out: Path) -> None:
    assert out.read_text() == "an earlier replay\n"
    assert sorted(p.name for p in out.parent.iterdir()) == ["replay.html"]  # no temp file left


@pytest.mark.parametrize("how", ["truncated", "corrupted", "not-mcap", "foreign-mcap",
                                 "missing"])
def test_bad_log_is_refused_naming_it(cli, short_logs, tmp_path, previous_out, how):
    good, victim = log_paths(short_logs)[0], tmp_path / "victim.mcap"
    data = log_paths(short_logs)[1].read_bytes()
    mentions = {
        "truncated": "truncated", "corrupted": "unreadable", "not-mcap": "not an MCAP file",
        "foreign-mcap": "missing channel", "missing": "no such file",
    }[how]
    if how == "truncated":
        victim.write_bytes(data[: len(data) // 2])
    elif how == "corrupted":  # same size and magics, garbage inside a compressed chunk
        middle = len(data) // 2
        victim.write_bytes(data[:middle] + bytes(b ^ 0xFF for b in data[middle:middle + 64])
                           + data[middle + 64:])
    elif how == "not-mcap":
        victim.write_text("t,q1,q2\n0.0,0.1,0.2\n")
    elif how == "foreign-mcap":
        foreign_mcap(victim)
    result = cli.invoke(app, ["replay", str(good), str(victim), "--out", str(previous_out)])
    assert result.exit_code == 1, result.output
    line = one_error_line(result)
    assert str(victim) in line and mentions in line, line
    assert_untouched(previous_out)


@pytest.mark.parametrize("how,edit,mentions", [
    ("shorter", {"samples": 300}, "same duration and Ts"),
    ("coarser", {"every": 2}, "every 2 ms"),
])
def test_logs_that_cannot_share_a_timeline_are_refused(cli, short_logs, tmp_path, previous_out,
                                                       how, edit, mentions):
    first, second = log_paths(short_logs)[:2]
    other = tmp_path / f"{how}.mcap"
    edited_log(second, other, **edit)
    result = cli.invoke(app, ["replay", str(first), str(other), "--out", str(previous_out)])
    assert result.exit_code == 1, result.output
    line = one_error_line(result)
    assert str(other) in line and str(first) in line and mentions in line, line
    assert_untouched(previous_out)


@pytest.mark.parametrize("how,edit,mentions", [
    ("diverged", {"nan_q_from": 123}, "non-finite q at t = 0.123 s"),
    ("one-sample", {"samples": 1}, "a replay needs at least 2"),
])
def test_logs_with_nothing_to_show_are_refused(cli, short_logs, tmp_path, previous_out, how,
                                               edit, mentions):
    victim = tmp_path / f"{how}.mcap"
    edited_log(log_paths(short_logs)[0], victim, **edit)
    result = cli.invoke(app, ["replay", str(victim), "--out", str(previous_out)])
    assert result.exit_code == 1, result.output
    line = one_error_line(result)
    assert str(victim) in line and mentions in line, line
    assert_untouched(previous_out)


def test_the_same_log_twice_stands_twice(cli, short_logs, tmp_path):
    log = str(log_paths(short_logs)[0])
    out = tmp_path / "twice.html"
    result = cli.invoke(app, ["replay", log, log, "--out", str(out), "--fps", "5", "-q"])
    assert result.exit_code == 0, result.output
    paths = {c.get("path") for c in meshcat_commands(out.read_text(encoding="utf-8"))}
    assert {"/drake/paths/tsmc-uncertain/actual", "/drake/paths/tsmc-uncertain-2/actual"} <= paths


@pytest.mark.parametrize("args,mentions", [
    (["--speed", "0"], "--speed"),
    (["--speed", "-1"], "--speed"),
    (["--speed", "nan"], "--speed"),
    (["--fps", "0"], "--fps"),
    (["--fps", "-1"], "--fps"),
    (["--fps", "abc"], "--fps"),
    (["--fps", "1000", "--speed", "0.001"], "frames"),
])
def test_bad_parameters_exit_2(cli, short_logs, previous_out, args, mentions):
    result = cli.invoke(app, ["replay", str(log_paths(short_logs)[0]), "--out",
                              str(previous_out), *args])
    assert result.exit_code == 2, result.output
    assert mentions in one_error_line(result)
    assert_untouched(previous_out)


def test_no_log_or_no_out_is_a_usage_error(cli, short_logs, tmp_path):
    for args in (["--out", str(tmp_path / "r.html")], [str(log_paths(short_logs)[0])]):
        result = cli.invoke(app, ["replay", *args])
        assert result.exit_code == 2, result.output
        one_error_line(result)


def test_unwritable_output_is_refused_naming_it(cli, short_logs, tmp_path):
    log = str(log_paths(short_logs)[0])
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder\n")
    for out in (blocker / "replay.html", tmp_path):  # parent is a file; out is a folder
        result = cli.invoke(app, ["replay", log, "--out", str(out), "--fps", "5"])
        assert result.exit_code == 1, result.output
        assert str(out) in one_error_line(result)
    assert blocker.read_text() == "not a folder\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]
