"""The report's figures, one PNG per figure and condition: the paper's Figs. 6–11 (joint
positions and torques, e_p(t)) and ours beyond them (e_p(t) on a log scale, torque spectra,
the sliding variable S₁(t)), drawn from the RunLogs."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib.style
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullLocator

from stsmc.pipeline.analysis.metrics import (
    TEXT_SIGNIFICANT_DIGITS,
    position_error_m,
    round_significant,
    run_key,
    torque_amplitude_spectrum,
)
from stsmc.pipeline.interfaces import CONDITION_NAMES, PAPER_CONTROLLER_NAMES, RunLog
from stsmc.pipeline.report.common import CONTROLLER_LABELS, ProgressCallback

FIGURE_DPI = 110
ZOOM_WINDOW_S = 0.1  # s, the zoomed tail of the joint-1 torque and S₁ figures
CONTROLLER_COLOURS = {"tsmc": "tab:red", "esmc": "tab:blue", "hostsmc": "tab:green",
                      "computed_torque": "tab:purple", "boundary_layer": "tab:orange"}


def runs_by_condition(logs: Sequence[RunLog]) -> dict[str, dict[str, RunLog]]:
    """{condition: {controller: log}}, the paper's conditions first, then any others."""
    grouped: dict[str, dict[str, RunLog]] = {}
    for log in logs:
        controller, condition = run_key(log)
        grouped.setdefault(condition, {})[controller] = log
    ordered_conditions = [c for c in CONDITION_NAMES if c in grouped] + [
        c for c in grouped if c not in CONDITION_NAMES
    ]
    return {c: grouped[c] for c in ordered_conditions}


def freeze_limits(figure: Figure) -> None:
    """Every axis's limits rounded to TEXT_SIGNIFICANT_DIGITS. Autoscaled limits follow the
    data's extremes to the last bit, and a spine ending exactly between two pixels is snapped
    to one or the other by that bit: on another CPU the same figure differed in 12 corner
    pixels. Rounded limits make the bytes depend on the data only beyond those last bits."""
    for axis in figure.axes:
        axis.set_xlim(*(round_significant(float(v), TEXT_SIGNIFICANT_DIGITS) for v in axis.get_xlim()))
        axis.set_ylim(*(round_significant(float(v), TEXT_SIGNIFICANT_DIGITS) for v in axis.get_ylim()))


def save_figure(figure: Figure, path: Path) -> None:
    # No "Software" tag, so the PNG bytes depend only on the plotted data.
    freeze_limits(figure)
    figure.savefig(path, dpi=FIGURE_DPI, metadata={"Software": None})


def _joint_grid(title: str) -> tuple[Figure, np.ndarray]:
    figure = Figure(figsize=(11, 8))
    axes = figure.subplots(3, 2, sharex=True, squeeze=False).ravel()
    # Fixed margins: constrained layout would double the drawing time of the figure set.
    figure.subplots_adjust(left=0.08, right=0.98, bottom=0.07, top=0.93, wspace=0.22, hspace=0.12)
    figure.suptitle(title)
    return figure, axes


def _single_axes(title: str) -> tuple[Figure, Any]:
    figure = Figure(figsize=(8, 4.5))
    axis = figure.subplots()
    figure.subplots_adjust(left=0.11, right=0.97, bottom=0.12, top=0.9)
    figure.suptitle(title)
    return figure, axis


def _ordered(runs: Mapping[str, RunLog]) -> list[tuple[str, RunLog]]:
    return [(c, runs[c]) for c in PAPER_CONTROLLER_NAMES if c in runs] + [
        (c, log) for c, log in runs.items() if c not in PAPER_CONTROLLER_NAMES
    ]


def _label(controller: str) -> str:
    return CONTROLLER_LABELS[controller]


def _colour(controller: str) -> str | None:
    return CONTROLLER_COLOURS.get(controller)


def _plot_joint_signal(
    axes: Sequence[Any],
    runs: Mapping[str, RunLog],
    signal: str,
    reference: str | None,
    ylabel: str,
    joints: Sequence[int],
) -> None:
    for axis, joint in zip(axes, joints, strict=True):
        if reference is not None:
            first = _ordered(runs)[0][1]
            axis.plot(
                first.t, getattr(first, reference)[:, joint], "k--", lw=1.0, label="reference"
            )
        for controller, log in _ordered(runs):
            axis.plot(
                log.t,
                getattr(log, signal)[:, joint],
                color=_colour(controller),
                lw=0.8,
                label=_label(controller),
            )
        axis.set_ylabel(f"joint {joint + 1}: {ylabel}")
        axis.grid(True, alpha=0.3)
    for axis in axes[-2:] if len(axes) > 1 else axes:
        axis.set_xlabel("time [s]")
    axes[0].legend(loc="best", fontsize="small")


def _figure_joint_positions(runs, condition, path: Path) -> None:
    figure, axes = _joint_grid(f"Joint positions vs reference — {condition} condition")
    _plot_joint_signal(axes, runs, "q", "q_d", "q [rad]", range(len(axes)))
    save_figure(figure, path)


def _figure_joint1_position(runs, condition, path: Path) -> None:
    figure, axis = _single_axes(f"Joint 1 position vs reference — {condition} condition")
    _plot_joint_signal([axis], runs, "q", "q_d", "q [rad]", [0])
    save_figure(figure, path)


def _figure_torques(runs, condition, path: Path) -> None:
    figure, axes = _joint_grid(f"Joint torques — {condition} condition")
    _plot_joint_signal(axes, runs, "tau", None, "τ [N·m]", range(len(axes)))
    save_figure(figure, path)


def _full_and_zoom(title: str) -> tuple[Figure, Any, Any]:
    """Two stacked axes: the whole run, and the last `ZOOM_WINDOW_S` where chattering shows."""
    figure = Figure(figsize=(8, 6.5))
    full, zoom = figure.subplots(2, 1)
    figure.subplots_adjust(left=0.11, right=0.97, bottom=0.08, top=0.92, hspace=0.3)
    figure.suptitle(title)
    return figure, full, zoom


def _plot_zoom(axis: Any, runs: Mapping[str, RunLog], signal: str, ylabel: str) -> None:
    """Joint-1 `signal` over the last ZOOM_WINDOW_S of the shortest run, as held samples."""
    end = min(float(log.t[-1]) for log in runs.values())
    for controller, log in _ordered(runs):
        shown = (log.t >= end - ZOOM_WINDOW_S) & (log.t <= end)
        axis.plot(
            log.t[shown], getattr(log, signal)[shown, 0], color=_colour(controller), lw=0.9,
            drawstyle="steps-post", label=_label(controller),
        )  # fmt: skip
    axis.set_title(f"zoom: last {ZOOM_WINDOW_S * 1000:g} ms", fontsize="medium")
    axis.set_xlabel("time [s]")
    axis.set_ylabel(ylabel)
    axis.grid(True, alpha=0.3)


def _figure_joint1_torque(runs, condition, path: Path) -> None:
    figure, full, zoom = _full_and_zoom(f"Joint 1 torque — {condition} condition")
    _plot_joint_signal([full], runs, "tau", None, "τ [N·m]", [0])
    _plot_zoom(zoom, runs, "tau", "joint 1: τ [N·m]")
    save_figure(figure, path)


def position_error_figure(runs, condition: str, path: Path, *, setup: str = "") -> None:
    """e_p(t) of each run in `runs` ({controller: RunLog}); `condition` (and `setup`, e.g.
    "calibrated setup") name them in the title."""
    where = f"{condition} condition" + (f", {setup}" if setup else "")
    figure, axis = _single_axes(f"Output-position error e_p(t) = ‖p_d − p‖ — {where}")
    for controller, log in _ordered(runs):
        axis.plot(
            log.t,
            position_error_m(log.p, log.p_d),
            color=_colour(controller),
            lw=0.9,
            label=_label(controller),
        )
    axis.set_xlabel("time [s]")
    axis.set_ylabel("e_p [m]")
    axis.grid(True, alpha=0.3)
    axis.legend(loc="best", fontsize="small")
    save_figure(figure, path)


def _figure_position_error_log(runs, condition, path: Path, steady_state_from_s: float) -> None:
    figure, axis = _single_axes(f"Output-position error e_p(t), log scale — {condition} condition")
    for controller, log in _ordered(runs):
        axis.semilogy(
            log.t,
            position_error_m(log.p, log.p_d),
            color=_colour(controller),
            lw=0.9,
            label=_label(controller),
        )
    if steady_state_from_s > 0:
        axis.axvline(
            steady_state_from_s, color="k", ls=":", lw=1.0, label=f"T₀ = {steady_state_from_s:g} s"
        )
    axis.yaxis.set_minor_locator(NullLocator())  # decades suffice; minor log ticks are slow
    axis.set_xlabel("time [s]")
    axis.set_ylabel("e_p [m] (log)")
    axis.grid(True, alpha=0.3)
    axis.legend(loc="best", fontsize="small")
    save_figure(figure, path)


def _log_binned_peaks(
    frequencies: np.ndarray, amplitude: np.ndarray, num_bins: int = 600
) -> tuple[np.ndarray, np.ndarray]:
    """The largest amplitude in each of `num_bins` log-spaced frequency bins (positive
    frequencies only): same picture on a log axis, peaks kept, far fewer points to draw."""
    if len(frequencies) <= num_bins:
        return frequencies, amplitude
    edges = np.geomspace(frequencies[0], frequencies[-1] * (1 + 1e-12), num_bins + 1)
    bin_index = np.searchsorted(edges, frequencies, side="right") - 1
    starts = np.flatnonzero(np.r_[True, np.diff(bin_index) != 0])
    peaks = np.maximum.reduceat(amplitude, starts)
    peak_positions = starts + np.array(
        [
            np.argmax(amplitude[a:b])
            for a, b in zip(starts, np.r_[starts[1:], len(amplitude)], strict=True)
        ]
    )
    return frequencies[peak_positions], peaks


def _figure_torque_spectrum(runs, condition, path: Path, cutoff_hz: float) -> None:
    figure, axes = _joint_grid(
        f"Torque amplitude spectrum (mean removed, Hann window) — {condition} condition"
    )
    for controller, log in _ordered(runs):
        frequencies, amplitude = torque_amplitude_spectrum(log.tau, log.control_period)
        for joint, axis in enumerate(axes):
            shown_frequencies, shown_amplitude = _log_binned_peaks(
                frequencies[1:], amplitude[1:, joint]
            )
            axis.loglog(
                shown_frequencies,
                shown_amplitude,
                color=_colour(controller),
                lw=0.7,
                label=_label(controller),
            )
    for joint, axis in enumerate(axes):
        # Show 7 decades below the peak: round-off floors (~1e-15) would only add empty decades.
        top = max((float(np.nanmax(line.get_ydata())) for line in axis.get_lines()), default=1.0)
        if math.isfinite(top) and top > 0:
            axis.set_ylim(top * 1e-7, top * 3)
        axis.axvline(cutoff_hz, color="k", ls=":", lw=1.0, label=f"cut-off {cutoff_hz:g} Hz")
        axis.set_ylabel(f"joint {joint + 1}: |τ| [N·m]")
        # Minor log ticks on 12 axes cost ~1 s per figure; major decades suffice here.
        axis.xaxis.set_minor_locator(NullLocator())
        axis.yaxis.set_minor_locator(NullLocator())
        axis.grid(True, alpha=0.3)
    for axis in axes[-2:]:
        axis.set_xlabel("frequency [Hz]")
    axes[0].legend(loc="best", fontsize="small")
    save_figure(figure, path)


def _figure_sliding_joint1(runs, condition, path: Path, band: float) -> None:
    figure, axis, zoom = _full_and_zoom(f"Sliding variable S₁(t), joint 1 — {condition} condition")
    for controller, log in _ordered(runs):
        axis.plot(
            log.t, log.sliding[:, 0], color=_colour(controller), lw=0.8, label=_label(controller)
        )
    for target in (axis, zoom):
        for sign in (1.0, -1.0):
            target.axhline(
                sign * band, color="k", ls=":", lw=1.0, label="reaching band" if sign > 0 else None
            )
    axis.set_yscale("symlog", linthresh=band if band > 0 else 1e-3)
    axis.set_xlabel("time [s]")
    axis.set_ylabel("S₁ [rad/s] (symlog)")
    axis.grid(True, alpha=0.3)
    axis.legend(loc="best", fontsize="small")
    _plot_zoom(zoom, runs, "sliding", "S₁ [rad/s]")
    save_figure(figure, path)


def write_figures(
    runs_by_condition: Mapping[str, Mapping[str, RunLog]],
    figures_dir: Path,
    *,
    chattering_cutoff_hz: float,
    reaching_band: float,
    steady_state_from_s: float = 0.0,
    progress: ProgressCallback | None = None,
    draw: bool = True,
) -> dict[str, list[tuple[str, str]]]:
    """Paper-style figures (Figs. 6–11) plus e_p(t) on a log scale (T₀ marked), torque
    spectra and S₁(t), per condition. Returns {condition: [(caption, file name)]}; with
    `draw=False` the same list, nothing drawn (report.md links them all the same)."""
    if draw:
        figures_dir.mkdir(parents=True, exist_ok=True)
    written: dict[str, list[tuple[str, str]]] = {}
    for condition, runs in runs_by_condition.items():
        if not runs:
            continue
        # (caption, file stem, drawing function, its extra arguments after (runs, condition, path))
        plots: list[tuple[str, str, Callable[..., None], tuple[Any, ...]]] = [
            (
                "Joint positions vs reference (cf. paper Fig. 6a/9a)",
                "joint_positions",
                _figure_joint_positions,
                (),
            ),
            ("Joint 1 position (cf. Fig. 6b/9b)", "joint1_position", _figure_joint1_position, ()),
            ("Joint torques (cf. Fig. 7a/10a)", "torques", _figure_torques, ()),
            ("Joint 1 torque (cf. Fig. 7b/10b)", "joint1_torque", _figure_joint1_torque, ()),
            (
                "Output-position error e_p(t) (cf. Fig. 8/11)",
                "position_error",
                position_error_figure,
                (),
            ),
            (
                "Output-position error e_p(t), log scale (steady-state differences)",
                "position_error_log",
                _figure_position_error_log,
                (steady_state_from_s,),
            ),
            (
                "Torque amplitude spectrum (chattering)",
                "torque_spectrum",
                _figure_torque_spectrum,
                (chattering_cutoff_hz,),
            ),
            ("Sliding variable S₁(t)", "sliding_joint1", _figure_sliding_joint1, (reaching_band,)),
        ]
        written[condition] = []
        with matplotlib.style.context("default"):  # independent of any user matplotlibrc
            for caption, stem, drawing, extra in plots:
                file_name = f"{stem}_{condition}.png"
                if draw:
                    if progress:
                        progress(f"figure {file_name}")
                    drawing(runs, condition, figures_dir / file_name, *extra)
                written[condition].append((caption, file_name))
    return written
