"""The sweep's figures: per claim, its share in the bins of every factor side by side (with
Clopper–Pearson intervals and the overall share), the dummy factor's beside them (the noise
floor, `factors.noise_floor`), and per window a map of every claim's PAWN index over the
factors, grey where an index is at or below the dummy's. PNG bytes depend only on the data (as
`figures`).

Read at the size they are committed at (FIGURE_DPI): a numeric factor's bins are labelled by
their edges, with 2 significant digits (more only where two edges would read the same), at the
boundaries between the bars and upright; the scenarios per bin once per panel; the overall
share's line once, in the legend. `overlapping_texts` finds any text that overlaps another or
leaves the figure (the tests ask it of a claim figure and the map of a table like the
sweep's)."""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations
from pathlib import Path

import matplotlib.style
import numpy as np
from matplotlib.figure import Figure

from stsmc.pipeline.report.common import ProgressCallback
from stsmc.pipeline.report.figures import save_figure
from stsmc.pipeline.studies.sweep.claims import VERSUS_PREFIX, ClaimResult
from stsmc.pipeline.studies.sweep.factors import (
    DUMMY_FACTOR,
    ClaimFactors,
    FactorEffect,
    SweepAnalysis,
)

FACTOR_COLUMNS = 5  # subplots per row of a claim's factor figure
# The claims drawn one figure each: the paper's three, each ranking on one metric in one
# condition and each insensitivity, both windows; every pair's bins are in factor_bins.csv.
FIGURE_FAMILIES = ("paper", "ranking", "insensitivity")
EDGE_DIGITS = 2  # significant digits of a bin edge in the figures (tables: 3)
MAX_EDGE_DIGITS = 4  # … raised up to this where two neighbouring edges would read the same
ABOVE, BELOW, DUMMY = "tab:blue", "0.62", "0.35"  # bar colours: above / at or below the floor
BELOW_FLOOR = (0.86, 0.86, 0.86, 1.0)  # a map cell at or below the noise floor
# A claim figure's layout in inches (fixed margins: constrained layout would double the
# drawing time of the 28 figures)
PANEL_W, PANEL_H = 2.18, 1.45  # one factor's axes
GAP_W, GAP_H = 0.3, 1.05  # between panels: room for the upright edges and a 2-line title
LEFT, RIGHT, BOTTOM, TOP = 0.55, 0.15, 0.55, 1.1  # TOP: the claim and the legend


def figure_name(claim_name: str) -> str:
    """A file name for a claim: "ranking/rms_error_m/certain" →
    "claim_ranking_rms_error_m_certain.png"."""
    return "claim_" + claim_name.replace("<", "_lt_").replace("/", "_") + ".png"


def significant(value: float, digits: int) -> str:
    """`value` to `digits` significant digits, positional (no exponent), trailing zeros off:
    0.018312 → "0.018", 1.26 → "1.3", 19.6 → "20", 0.0005 → "0.0005"."""
    return np.format_float_positional(value, precision=digits, unique=False, fractional=False,
                                      trim="-")


def edge_labels(edges: Sequence[float]) -> list[str]:
    """Bin edges to EDGE_DIGITS significant digits; two neighbours that would read the same
    get one more each, up to MAX_EDGE_DIGITS."""
    digits = [EDGE_DIGITS] * len(edges)
    while True:
        labels = [significant(float(e), d) for e, d in zip(edges, digits, strict=True)]
        same = [i for i in range(len(labels) - 1) if labels[i] == labels[i + 1]
                and max(digits[i], digits[i + 1]) < MAX_EDGE_DIGITS]
        if not same:
            return labels
        for i in same:
            digits[i] = digits[i + 1] = max(digits[i], digits[i + 1]) + 1


def count_text(counts: Sequence[int]) -> str:
    """Scenarios per bin, once per panel: "16 per bin", "43/43/42 per bin", "15–17 per bin"."""
    if not counts:
        return "no usable scenario"
    if min(counts) == max(counts):
        return f"{counts[0]} per bin"
    if len(counts) <= 3:
        return "/".join(map(str, counts)) + " per bin"
    return f"{min(counts)}–{max(counts)} per bin"


def _share_axes(axis, effect: FactorEffect, factors: ClaimFactors, overall: float | None,
                first_column: bool) -> None:
    bins = effect.bins
    dummy = effect.factor == DUMMY_FACTOR
    shares = [b.share if b.share is not None else np.nan for b in bins]
    low = [s - b.ci95[0] if b.ci95 else 0.0 for s, b in zip(shares, bins, strict=True)]
    high = [b.ci95[1] - s if b.ci95 else 0.0 for s, b in zip(shares, bins, strict=True)]
    positions = np.arange(len(bins))
    colour = DUMMY if dummy else ABOVE if factors.above_floor(effect) else BELOW
    added = [axis.bar(positions, shares, color=colour, alpha=0.8, width=0.8,
                      hatch="////" if dummy else None, edgecolor="white" if dummy else None,
                      lw=0),
             axis.errorbar(positions, shares, yerr=[low, high], fmt="none", ecolor="black",
                           lw=0.8, capsize=2)]
    if overall is not None:
        added.append(axis.axhline(overall, color="tab:red", lw=0.9, ls="--"))
    axis.set_xlim(-0.5, len(bins) - 0.5)
    if bins and bins[0].edges is not None:  # numeric: the edges at the bars' boundaries
        edges = [b.edges[0] for b in bins] + [bins[-1].edges[1]]
        axis.set_xticks(np.arange(len(bins) + 1) - 0.5, edge_labels(edges), fontsize=7,
                        rotation=90)
    else:  # categorical: each value under its bar, upright when they would not fit across
        labels = [b.label for b in bins]
        across = text_width(labels, 6.5) < 0.85 * PANEL_W / max(1, len(labels))
        axis.set_xticks(positions, labels, fontsize=6.5, rotation=0 if across else 90)
    axis.tick_params(axis="x", length=2, pad=1.5)
    # the index against the noise floor, 3 decimals (PAWN of a 0/1 outcome moves in steps of
    # ≈ 1/n): "PAWN 0.109 > floor 0.078"
    floor = factors.dummy.pawn_median if factors.dummy else None
    pawn = "—" if effect.pawn_median is None else f"{effect.pawn_median:.3f}"
    if dummy:
        name, pawn = "dummy: no run uses it", f"{pawn} = the noise floor"
    else:
        name = effect.factor
        if effect.pawn_median is not None and floor is not None:
            pawn += f" {'>' if factors.above_floor(effect) else '≤'} floor {floor:.3f}"
    # y given: matplotlib then skips placing the title clear of top tick labels (there are
    # none), which measured ≈ 20 % of drawing these 25-panel figures
    axis.set_title(f"{name}\nPAWN {pawn} · {count_text([b.n for b in bins])}", fontsize=7.5,
                   y=1.0, pad=3)
    axis.set_ylim(0.0, 1.0)
    axis.set_yticks([0.0, 0.25, 0.5, 0.75, 1.0])
    axis.tick_params(axis="y", labelsize=7, labelleft=first_column)
    if first_column:
        axis.set_ylabel("share", fontsize=7, labelpad=2)
    axis.grid(True, axis="y", alpha=0.3)
    return added


def _panels(factors: ClaimFactors) -> list[FactorEffect]:
    """A claim figure's panels: every factor, then the dummy."""
    return [*factors.effects, *([factors.dummy] if factors.dummy else [])]


def _claim_grid(panels: int) -> tuple[Figure, np.ndarray]:
    """The empty figure of a claim with `panels` panels, FACTOR_COLUMNS to a row."""
    rows = max(1, -(-panels // FACTOR_COLUMNS))
    width = LEFT + RIGHT + FACTOR_COLUMNS * PANEL_W + (FACTOR_COLUMNS - 1) * GAP_W
    height = TOP + BOTTOM + rows * PANEL_H + (rows - 1) * GAP_H
    figure = Figure(figsize=(width, height))
    axes = figure.subplots(rows, FACTOR_COLUMNS, squeeze=False).ravel()
    for axis in axes[panels:]:
        axis.set_visible(False)
    figure.subplots_adjust(left=LEFT / width, right=1 - RIGHT / width, bottom=BOTTOM / height,
                           top=1 - TOP / height, wspace=GAP_W / PANEL_W, hspace=GAP_H / PANEL_H)
    return figure, axes


def claim_figure(result: ClaimResult, factors: ClaimFactors) -> Figure:
    """A claim's share per bin of every factor and of the dummy (the last panel)."""
    figure, axes = _claim_grid(len(_panels(factors)))
    _draw_claim(figure, axes, result, factors)
    return figure


class ClaimFigures:
    """The claim figures of one sweep drawn into one figure: its grid of axes is made once
    (for as many panels as the claims have) and each claim's bars, intervals, line, ticks,
    titles and legend are drawn into it after the previous claim's are removed, so that a
    claim's PNG is byte for byte the one `claim_figure` gives alone (test_claims). Making the
    axes (each makes its ticks) is the larger part of making a figure of 25 panels."""

    def __init__(self) -> None:
        self._panels: int | None = None
        self._figure: Figure | None = None
        self._axes: np.ndarray | None = None
        self._drawn: list = []

    def figure(self, result: ClaimResult, factors: ClaimFactors) -> Figure:
        panels = len(_panels(factors))
        if panels != self._panels:
            self._figure, self._axes = _claim_grid(panels)
            self._panels, self._drawn = panels, []
        for artist in self._drawn:
            artist.remove()
        self._drawn = _draw_claim(self._figure, self._axes, result, factors)
        return self._figure


def _draw_claim(figure: Figure, axes: np.ndarray, result: ClaimResult,
                factors: ClaimFactors) -> list:
    """A claim into the grid of `_claim_grid`: its title, legend and panels; returns the
    artists it added (the suptitle and the axes' titles and ticks are set, not added)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    effects = _panels(factors)
    height = figure.get_figheight()
    share = result.share
    overall = "not usable anywhere" if share.share is None else (
        f"{share.k}/{share.n} = {100 * share.share:.0f} % "
        f"[{100 * share.ci95[0]:.0f}, {100 * share.ci95[1]:.0f}] %")
    figure.suptitle(result.claim.text, fontsize=10, y=1 - 0.12 / height, va="top")
    handles = [Line2D([], [], color="tab:red", lw=0.9, ls="--"),
               Patch(color=ABOVE, alpha=0.8), Patch(color=BELOW, alpha=0.8),
               Patch(facecolor=DUMMY, alpha=0.8, hatch="////", edgecolor="white", lw=0),
               Line2D([], [], color="black", lw=0.8, marker="_", markersize=5)]
    labels = [f"holds overall: {overall}", "share per bin: PAWN above the noise floor",
              "… at or below it", "dummy factor (the noise floor)", "95 % Clopper–Pearson"]
    added = [figure.legend(handles, labels, loc="upper center", ncol=len(handles),
                           fontsize=7.5, frameon=False, bbox_to_anchor=(0.5, 1 - 0.42 / height),
                           handlelength=1.8, columnspacing=1.4)]
    for index, (axis, effect) in enumerate(zip(axes, effects, strict=False)):
        added += _share_axes(axis, effect, factors, share.share, index % FACTOR_COLUMNS == 0)
    return added


def sensitivity_map(results: Sequence[ClaimResult], analysis: SweepAnalysis,
                    title: str) -> Figure:
    """Every claim's PAWN median per factor and the dummy's (last column), coloured up to the
    largest index present; grey where an index is at or below its claim's dummy's."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    names = [r.claim.name for r in results]
    factors = [e.factor for e in analysis.factors[names[0]].effects] if names else []
    rows = [analysis.factors[name] for name in names]
    values = np.array([[np.nan if e.pawn_median is None else e.pawn_median for e in found.effects]
                       + [np.nan if found.dummy is None or found.dummy.pawn_median is None
                          else found.dummy.pawn_median] for found in rows]).reshape(
        len(names), len(factors) + 1)
    noise = np.array([[not found.above_floor(e) for e in found.effects] + [False]
                      for found in rows], dtype=bool).reshape(values.shape)
    columns = len(factors) + 1
    column_names = [*factors, "dummy (noise floor)"]
    # margins in inches: the claim names at 6 pt and the upright factor names at 7 pt as wide
    # as they are drawn, the colour bar and its label (≈ 0.9 in), a 2-line title
    # (+ 10 %: Agg's hinting at FIGURE_DPI draws a little wider than the outlines)
    left, bottom = 0.2 + 1.1 * text_width(names, 6), 0.25 + 1.1 * text_width(column_names, 7)
    right, top = 1.05, 0.6
    width, height = left + 0.5 * columns + right, top + bottom + 0.18 * len(names)
    figure = Figure(figsize=(width, height))
    axis = figure.subplots()
    largest = float(np.nanmax(values, initial=0.0)) or 1.0  # the colours: up to the largest
    norm, cmap = Normalize(0.0, largest), matplotlib.colormaps["viridis"]
    image = cmap(norm(np.nan_to_num(values)))
    image[noise] = BELOW_FLOOR
    image[np.isnan(values)] = (1.0, 1.0, 1.0, 1.0)
    axis.imshow(image, aspect="auto", interpolation="nearest")
    for row, column in zip(*np.nonzero(~noise & ~np.isnan(values)), strict=True):
        value = values[row, column]
        axis.text(column, row, f"{value:.2f}", ha="center", va="center", fontsize=5,
                  color="white" if norm(value) < 0.6 else "black")
    axis.axvline(len(factors) - 0.5, color="white", lw=3)  # the dummy apart
    axis.set_xticks(range(columns), column_names, rotation=90, fontsize=7)
    axis.set_yticks(range(len(names)), names, fontsize=6)
    figure.subplots_adjust(left=left / width, right=1 - right / width, bottom=bottom / height,
                           top=1 - top / height)
    bar = figure.add_axes((1 - 0.85 / width, bottom / height, 0.14 / width,
                           1 - (bottom + top) / height))
    figure.colorbar(ScalarMappable(norm, cmap), cax=bar, label="PAWN median (KS distance)")
    axis.set_title(f"{title}\ngrey: at or below the claim's dummy factor (the noise floor), not "
                   "told from chance at this N; numbers: the indices above it", fontsize=8.5)
    return figure


def text_width(texts: Sequence[str], size: float) -> float:
    """The widest of `texts` as drawn at `size` points, in inches (0 for none)."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import text_to_path

    font = FontProperties(size=size)
    return max((text_to_path.get_text_width_height_descent(text, font, ismath=False)[0]
                for text in texts), default=0.0) / 72


def _sensitivity_map(results: Sequence[ClaimResult], analysis: SweepAnalysis, title: str,
                     path: Path) -> None:
    save_figure(sensitivity_map(results, analysis, title), path)


def overlapping_texts(figure: Figure, *, tolerance_px: float = 0.5) -> list[str]:
    """Every pair of drawn, non-empty texts of `figure` (suptitle, legends, axes titles and
    labels, tick labels within each axis' view, annotations) whose extents overlap by more than
    `tolerance_px` both ways, and every such text not wholly inside the figure, as drawn at
    FIGURE_DPI; [] when every text reads on its own."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from stsmc.pipeline.report.figures import FIGURE_DPI

    FigureCanvasAgg(figure)
    figure.set_dpi(FIGURE_DPI)
    renderer = figure.canvas.get_renderer()
    figure.draw(renderer)
    texts = [t for t in drawn_texts(figure) if t.get_visible() and t.get_text().strip()]
    boxes = [t.get_window_extent(renderer) for t in texts]
    frame, found = figure.bbox, []
    for text, box in zip(texts, boxes, strict=True):
        if (box.x0 < frame.x0 - tolerance_px or box.y0 < frame.y0 - tolerance_px
                or box.x1 > frame.x1 + tolerance_px or box.y1 > frame.y1 + tolerance_px):
            found.append(f"{text.get_text()!r} leaves the figure")
    for (a, box_a), (b, box_b) in combinations(zip(texts, boxes, strict=True), 2):
        width = min(box_a.x1, box_b.x1) - max(box_a.x0, box_b.x0)
        height = min(box_a.y1, box_b.y1) - max(box_a.y0, box_b.y0)
        if width > tolerance_px and height > tolerance_px:
            found.append(f"{a.get_text()!r} overlaps {b.get_text()!r}")
    return found


def drawn_texts(figure: Figure) -> list:
    """The texts a figure draws: its suptitle, legends and texts, and of every visible axes its
    titles, axis labels, tick labels within the view and texts."""
    texts = [*figure.texts, *(t for legend in figure.legends for t in legend.get_texts())]
    if figure._suptitle is not None and figure._suptitle not in texts:
        texts.append(figure._suptitle)
    for axes in figure.axes:
        if not axes.get_visible():
            continue
        texts += [axes.title, axes._left_title, axes._right_title, *axes.texts]
        if axes.get_legend() is not None:
            texts += axes.get_legend().get_texts()
        for axis in (axes.xaxis, axes.yaxis):
            texts.append(axis.label)
            low, high = sorted(axis.get_view_interval())
            slack = 1e-9 * max(1.0, high - low)
            locations = axis.get_majorticklocs()
            for location, tick in zip(locations, axis.get_major_ticks(len(locations)),
                                      strict=True):
                if low - slack <= location <= high + slack:
                    texts += [label for label in (tick.label1, tick.label2)
                              if label.get_visible()]
    return texts


def write_sweep_figures(analysis: SweepAnalysis, figures_dir: Path, *,
                        progress: ProgressCallback | None = None) -> dict[str, str]:
    """The figures into `figures_dir`; returns {claim name or "sensitivity/…": file name}."""
    figures_dir.mkdir(parents=True, exist_ok=True)
    written = {}
    with matplotlib.style.context("default"):  # independent of any user matplotlibrc
        claim_figures = ClaimFigures()
        for result in analysis.results:
            if result.claim.name.split("/")[0] not in FIGURE_FAMILIES:
                continue
            name = figure_name(result.claim.name)
            if progress:
                progress(f"figure {name}")
            save_figure(claim_figures.figure(result, analysis.factors[result.claim.name]),
                        figures_dir / name)
            written[result.claim.name] = name
        for steady, window in ((False, "whole run"), (True, "t ≥ T₀")):
            # the paper's claims (HOSTSMC against the baselines: report.md's own section)
            chosen = [r for r in analysis.results if r.claim.steady_state == steady
                      and not r.claim.name.startswith(VERSUS_PREFIX)]
            key = "sensitivity/steady" if steady else "sensitivity/whole_run"
            name = figure_name(key).removeprefix("claim_")
            _sensitivity_map(chosen, analysis, f"What decides each claim ({window}): PAWN "
                             "median per factor", figures_dir / name)
            written[key] = name
    return written
