"""A replay of run logs as a self-contained 3-D animation: one HTML file made by Drake's Meshcat.

Nothing is simulated: the arm is posed at the logged q (and a translucent "ghost" arm at the
logged reference q_d) at sampled log instants, and Drake's `MeshcatVisualizer` records the
link poses it computes from those positions into a Meshcat animation. `Meshcat.StaticHtml()`
then gives one HTML file with meshcat.js inlined, every object, the animation, and no server or
network needed to view it.

- Scene: one `MultibodyPlant` holding, per log, two copies of `models/puma560.urdf` (its
  visual geometry and materials): the logged arm `{name}::actual::puma560` and the reference
  ghost `{name}::desired::puma560`, the ghost's materials replaced by one translucent colour.
  The logs stand side by side along the world y axis (the first on the left as the camera sees
  it), each on a coloured floor disc that the legend names; each pedestal stands on Meshcat's
  floor grid. The wrist-centre paths (actual in the log's colour, desired in the ghost's) are
  static lines through the wrist centre at every frame.
- Timeline: frame k plays at k / fps seconds and shows the log sample nearest to log time
  t₀ + k·speed / fps (a logged value, never an interpolation), so --speed 0.25 is slow motion.
  Every log shares that timeline, so they must have the same Ts and number of samples.
- Ports: a Meshcat object always serves a websocket; `port=0` lets the OS choose a free port,
  so replays made in parallel (tests, DVC stages) never collide, and `host="localhost"` keeps
  it off the network. No browser ever connects: only `StaticHtml()` is used.
- The file is written atomically (a temp file beside it, then a rename).
"""

from __future__ import annotations

import html
import logging
import math
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stsmc.pipeline.analysis.metrics import atomic_write_text
from stsmc.pipeline.config import ParamsError
from stsmc.pipeline.interfaces import RunLog
from stsmc.pipeline.io.logs import LogError, log_file_name, read_run_log

# [frames/s] smooth for a 1/6 Hz reference. Three 10 s logs: 3.8 MB at 30, 5.6 MB at Meshcat's
# default 64 (2.3 MB of either is meshcat.js; the animation is ≈ 1.7 kB per frame and log).
DEFAULT_FPS = 30
DEFAULT_SPEED = 1.0  # [-] playback time per log time
MAX_FRAMES = 20_000  # ≈ 34 MB per log (1.7 kB a frame): more is a typo, not a wish
ARM_SPACING_M = 1.3  # [m] between bases: the wrist stays within y ∈ [−0.4, 0.3] m of its base
# The URDF's pedestal visual reaches down to z = −0.672 m (the toolbox's d1 with pedestal):
# lifting every base by it stands the arms on Meshcat's floor grid.
PEDESTAL_HEIGHT_M = 0.672
GHOST_RGBA = (0.1, 0.85, 0.25, 0.45)  # translucent green: reads as "where it should be"
DESIRED_PATH_RGBA = (0.1, 0.6, 0.2, 1.0)
# One colour per log (disc, actual path, legend); no green, which is the ghost's.
LOG_COLOURS = (
    (0.12, 0.47, 0.71),
    (0.84, 0.15, 0.16),
    (0.58, 0.40, 0.74),
    (1.00, 0.50, 0.05),
    (0.55, 0.34, 0.29),
    (0.89, 0.47, 0.76),
)


@dataclass(frozen=True)
class Timeline:
    """Which log sample each animation frame shows."""

    fps: int
    speed: float
    sample_index: np.ndarray  # (frames,) index into the log's samples, frame k → sample

    @property
    def frames(self) -> int:
        return len(self.sample_index)


@dataclass(frozen=True)
class ReplayResult:
    path: Path
    logs: int
    frames: int
    bytes: int
    wall_s: float


def check_parameters(*, fps: int, speed: float) -> None:
    """--fps and --speed in range, or `ParamsError` (exit code 2)."""
    if not (isinstance(fps, int) and fps >= 1):
        raise ParamsError(f"--fps must be a whole number of frames per second ≥ 1, got {fps}")
    if not (math.isfinite(speed) and speed > 0):
        raise ParamsError(f"--speed must be a positive finite factor, got {speed:g}")


def replay_timeline(t: np.ndarray, *, fps: int, speed: float) -> Timeline:
    """Frames 0..K at k / fps s of playback, K = ⌊(t_last − t₀)·fps / speed⌋; frame k shows the
    sample nearest to t₀ + k·speed / fps. Parameters out of range raise `ParamsError`."""
    check_parameters(fps=fps, speed=speed)
    sample_period = float(t[1] - t[0])
    duration = float(t[-1] - t[0])
    # + 1e-9: a duration that is a whole number of frames (up to rounding) keeps its last frame
    last_frame = math.floor(duration * fps / speed + 1e-9)
    if last_frame + 1 > MAX_FRAMES:
        raise ParamsError(
            f"--fps {fps} at --speed {speed:g} gives {last_frame + 1} frames for {duration:g} s "
            f"of log (at most {MAX_FRAMES}): lower --fps or raise --speed"
        )
    log_time = np.arange(last_frame + 1) * (speed / fps)
    index = np.rint(log_time / sample_period).astype(np.int64)
    return Timeline(fps=fps, speed=speed, sample_index=np.minimum(index, len(t) - 1))


# ---------------------------------------------------------------------------------------------
# Logs


def check_replayable(path: Path, log: RunLog) -> None:
    """A log the replay can show: ≥ 2 samples (so Ts is defined) and finite q and q_d."""
    if len(log.t) < 2:
        raise LogError(f"{path}: {len(log.t)} sample, a replay needs at least 2")
    for name in ("q", "q_d"):
        finite = np.isfinite(getattr(log, name)).all(axis=1)
        if not finite.all():
            first = int(np.argmin(finite))
            raise LogError(
                f"{path}: non-finite {name} at t = {log.t[first]:.3f} s "
                f"(status {log.metadata.get('status', '?')}): nothing to show from there"
            )


def check_one_timeline(paths: Sequence[Path], logs: Sequence[RunLog]) -> None:
    """Logs on one timeline: the same start, Ts and number of samples as the first."""
    first_path, first = paths[0], logs[0]

    def span(log: RunLog) -> str:
        return (f"{len(log.t)} samples every {log.control_period * 1e3:g} ms from "
                f"t = {log.t[0]:g} s")

    for path, log in zip(paths[1:], logs[1:], strict=True):
        same = (
            len(log.t) == len(first.t)
            and math.isclose(log.control_period, first.control_period, rel_tol=1e-9)
            and math.isclose(log.t[0], first.t[0], abs_tol=1e-12)
        )
        if not same:
            raise LogError(
                f"{path}: {span(log)}, but {first_path} has {span(first)}: logs on one "
                "timeline need the same duration and Ts"
            )


def read_replay_logs(paths: Sequence[Path]) -> list[RunLog]:
    """Read and check every log before anything is built; one-line `LogError` naming the file."""
    if not paths:
        raise LogError("no log given")
    logs = [read_run_log(Path(path)) for path in paths]
    for path, log in zip(paths, logs, strict=True):
        check_replayable(Path(path), log)
    check_one_timeline([Path(p) for p in paths], logs)
    return logs


def log_names(logs: Sequence[RunLog]) -> list[str]:
    """Scene names `controller-condition`, with -2, -3, … for a run given more than once."""
    names: list[str] = []
    for log in logs:
        base = f"{log.metadata['controller']}-{log.metadata['condition']}"
        name, copy = base, 1
        while name in names:
            copy += 1
            name = f"{base}-{copy}"
        names.append(name)
    return names


# ---------------------------------------------------------------------------------------------
# The scene


def base_offsets(count: int) -> np.ndarray:
    """(count, 3) world positions of the arms' bases [m]: a row along y, centred on y = 0."""
    y = (np.arange(count) - (count - 1) / 2) * ARM_SPACING_M
    return np.column_stack([np.zeros(count), y, np.full(count, PEDESTAL_HEIGHT_M)])


def arm_urdf_text(base_in_world: np.ndarray, ghost_rgba: tuple[float, ...] | None = None) -> str:
    """The PUMA 560 URDF with its base welded at `base_in_world`; for the ghost (`ghost_rgba`
    given) every material that colour and no pedestal, which never moves and would only tint
    the logged arm's."""
    from stsmc.models.model_file import MODEL_PATH

    ET.register_namespace("drake", "http://drake.mit.edu")
    root = ET.parse(MODEL_PATH).getroot()
    weld = next(j for j in root.iter("joint") if j.get("name") == "world_weld")
    weld.find("origin").set("xyz", " ".join(repr(float(v)) for v in base_in_world))
    if ghost_rgba is not None:
        for colour in root.iter("color"):
            colour.set("rgba", " ".join(repr(float(v)) for v in ghost_rgba))
        base = next(link for link in root.iter("link") if link.get("name") == "base_link")
        for visual in base.findall("visual"):
            base.remove(visual)
    return ET.tostring(root, encoding="unicode")


@contextmanager
def _quiet_drake_info() -> Iterator[None]:
    """Meshcat logs "listening for connections at http://…" at INFO: a URL nobody should open
    (the server lives only while the file is made), and noise on the command's stderr."""
    logger = logging.getLogger("drake")
    level = logger.level
    logger.setLevel(logging.WARNING)
    try:
        yield
    finally:
        logger.setLevel(level)


def _legend_html(names: Sequence[str], logs: Sequence[RunLog], paths: Sequence[Path],
                 timeline: Timeline) -> str:
    rows = []
    for index, (name, log, path) in enumerate(zip(names, logs, paths, strict=True)):
        r, g, b = (round(255 * c) for c in LOG_COLOURS[index % len(LOG_COLOURS)])
        meta = log.metadata
        status = "" if meta.get("status") == "ok" else f" — {html.escape(str(meta.get('status')))}"
        rows.append(
            f'<div><span style="display:inline-block;width:0.9em;height:0.9em;'
            f'background:rgb({r},{g},{b});margin-right:0.4em"></span>'
            f"<b>{html.escape(meta['controller'].upper())}</b> × "
            f"{html.escape(meta['condition'])}{status} "
            f'<span style="color:#555">({html.escape(Path(path).name)})</span></div>'
        )
    gr, gg, gb = (round(255 * c) for c in GHOST_RGBA[:3])
    first = logs[0].metadata
    source = html.escape(f"stsmc {first.get('package_version')}, revision "
                         f"{first.get('git_revision')}, params {first.get('params_hash')}")
    return (
        '\n<div id="stsmc-legend" style="position:fixed;left:10px;bottom:10px;z-index:10;'
        "background:rgba(255,255,255,0.85);padding:6px 10px;border-radius:4px;"
        'font:13px sans-serif;color:#111;pointer-events:none">'
        f"<div><b>stsmc replay</b>{', left to right' if len(logs) > 1 else ''} — "
        f"{timeline.speed:g}× real time, "
        f"{timeline.fps} frames/s, {timeline.frames} frames</div>"
        + "".join(rows)
        + f'<div style="color:#333">solid arm: logged q; translucent '
        f'<span style="color:rgb({gr},{gg},{gb})">green</span> arm: reference q_d; lines: '
        "wrist-centre path (log colour: actual, green: desired)</div>"
        f'<div style="color:#555;font-size:11px">{source}</div></div>\n'
    )


def replay_html(paths: Sequence[Path], logs: Sequence[RunLog], *, fps: int = DEFAULT_FPS,
                speed: float = DEFAULT_SPEED) -> tuple[str, Timeline]:
    """The self-contained HTML replay of `logs` (checked by `read_replay_logs`) and its timeline."""
    from pydrake.geometry import (
        Cylinder,
        Meshcat,
        MeshcatParams,
        MeshcatVisualizer,
        MeshcatVisualizerParams,
        Rgba,
    )
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from stsmc.models.puma560 import WRIST_CENTER_BODY

    timeline = replay_timeline(logs[0].t, fps=fps, speed=speed)
    names = log_names(logs)
    offsets = base_offsets(len(logs))

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    instances = []  # (actual, desired) model instances per log
    for name, offset in zip(names, offsets, strict=True):
        pair = []
        for role, rgba in (("actual", None), ("desired", GHOST_RGBA)):
            parser = Parser(plant, f"{name}::{role}")
            parser.SetStrictParsing()
            (instance,) = parser.AddModelsFromString(arm_urdf_text(offset, rgba), "urdf")
            pair.append(instance)
        instances.append(tuple(pair))
    plant.Finalize()

    with _quiet_drake_info():
        meshcat = Meshcat(MeshcatParams(host="localhost", port=0))
    MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, MeshcatVisualizerParams())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    wrists = [
        tuple(plant.GetBodyByName(WRIST_CENTER_BODY, instance) for instance in pair)
        for pair in instances
    ]

    def pose_arms(frame: int) -> None:
        sample = timeline.sample_index[frame]
        for log, (actual, desired) in zip(logs, instances, strict=True):
            plant.SetPositions(plant_context, actual, log.q[sample])
            plant.SetPositions(plant_context, desired, log.q_d[sample])

    # The static scene (what shows before the animation starts) is frame 0.
    pose_arms(0)
    diagram.ForcedPublish(context)

    meshcat.StartRecording(frames_per_second=float(fps), set_visualizations_while_recording=False)
    paths_m = np.empty((len(logs), 2, timeline.frames, 3))  # log, (actual, desired), frame, xyz
    for frame in range(timeline.frames):
        pose_arms(frame)
        # Meshcat files a pose under frame ⌊time·fps⌋: the middle of the frame's interval keeps
        # k/fps·fps = k − 1e-16 from landing in frame k − 1.
        context.SetTime((frame + 0.5) / fps)
        diagram.ForcedPublish(context)
        for index, pair in enumerate(wrists):
            for role, body in enumerate(pair):
                paths_m[index, role, frame] = plant.EvalBodyPoseInWorld(
                    plant_context, body
                ).translation()
    meshcat.StopRecording()
    meshcat.PublishRecording()

    for index, name in enumerate(names):
        colour = LOG_COLOURS[index % len(LOG_COLOURS)]
        meshcat.SetLine(f"/drake/paths/{name}/actual", paths_m[index, 0].T, 2.0, Rgba(*colour, 1.0))
        meshcat.SetLine(f"/drake/paths/{name}/desired", paths_m[index, 1].T, 2.0,
                        Rgba(*DESIRED_PATH_RGBA))
        disc = f"/drake/floor/{name}"
        meshcat.SetObject(disc, Cylinder(0.35, 0.01), Rgba(*colour, 1.0))
        meshcat.SetTransform(disc, RigidTransform([offsets[index, 0], offsets[index, 1], 0.005]))

    # From the front (+x, the arms reach that way), to the right and above, far enough back
    # for the whole row, so the row reads left to right in the order the logs were given.
    width = ARM_SPACING_M * (len(logs) - 1)
    meshcat.SetCameraPose(
        camera_in_world=np.array([1.2 + 0.5 * width, -0.8 - 0.2 * width, 1.6 + 0.2 * width]),
        target_in_world=np.array([0.3, 0.0, PEDESTAL_HEIGHT_M]),
    )
    text = meshcat.StaticHtml()

    title = "stsmc replay: " + ", ".join(names)
    text = text.replace("<title>Drake MeshCat</title>", f"<title>{html.escape(title)}</title>", 1)
    legend = _legend_html(names, logs, paths, timeline)
    if "</body>" not in text:
        raise RuntimeError("Meshcat's StaticHtml has no </body>: cannot add the legend")
    head, tail = text.rsplit("</body>", 1)
    return head + legend + "</body>" + tail, timeline


def write_replay(paths: Sequence[Path], out: Path, *, fps: int = DEFAULT_FPS,
                 speed: float = DEFAULT_SPEED) -> ReplayResult:
    """Read and check the logs, build the replay, write it to `out` atomically."""
    started = time.perf_counter()
    paths = [Path(p) for p in paths]
    out = Path(out)
    logs = read_replay_logs(paths)
    replay_timeline(logs[0].t, fps=fps, speed=speed)  # refuse bad parameters before the build
    text, timeline = replay_html(paths, logs, fps=fps, speed=speed)
    try:
        atomic_write_text(out, text)
    except OSError as exc:  # name the output, not the temp file
        raise OSError(exc.errno, exc.strerror, str(out)) from None
    return ReplayResult(out, len(logs), timeline.frames, out.stat().st_size,
                        time.perf_counter() - started)


def condition_replay_path(out_dir: Path, condition: str) -> Path:
    return Path(out_dir) / f"{condition}.html"


def write_condition_replays(logs_dir: Path, out_dir: Path, controllers: Sequence[str],
                            conditions: Sequence[str], *, fps: int = DEFAULT_FPS,
                            speed: float = DEFAULT_SPEED) -> list[ReplayResult]:
    """One replay per condition, its controllers side by side in the given order:
    `out_dir/{condition}.html` from `logs_dir/{controller}-{condition}.mcap`."""
    return [
        write_replay(
            [Path(logs_dir) / log_file_name(controller, condition) for controller in controllers],
            condition_replay_path(out_dir, condition),
            fps=fps,
            speed=speed,
        )
        for condition in conditions
    ]


__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_SPEED",
    "ReplayResult",
    "Timeline",
    "arm_urdf_text",
    "base_offsets",
    "check_one_timeline",
    "check_parameters",
    "condition_replay_path",
    "check_replayable",
    "log_names",
    "read_replay_logs",
    "replay_html",
    "replay_timeline",
    "write_condition_replays",
    "write_replay",
]
