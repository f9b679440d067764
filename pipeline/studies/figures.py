"""The sweep's figures: per claim, its share in the bins of every factor side by side (with
Clopper–Pearson intervals and the overall share), and per window a map of every claim's PAWN
index over the factors. PNG bytes depend only on the data (as `figures`)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.style
import numpy as np
from matplotlib.figure import Figure

from stsmc.pipeline.report.common import ProgressCallback
from stsmc.pipeline.report.figures import save_figure
from stsmc.pipeline.studies.claims import VERSUS_PREFIX, ClaimResult
from stsmc.pipeline.studies.factors import ClaimFactors, SweepAnalysis

FACTOR_COLUMNS = 5  # subplots per row of a claim's factor figure
# The claims drawn one figure each: the paper's three, each ranking on one metric in one
# condition and each insensitivity, both windows; every pair's bins are in factor_bins.csv.
FIGURE_FAMILIES = ("paper", "ranking", "insensitivity")


def figure_name(claim_name: str) -> str:
    """A file name for a claim: "ranking/rms_error_m/certain" →
    "claim_ranking_rms_error_m_certain.png"."""
    return "claim_" + claim_name.replace("<", "_lt_").replace("/", "_") + ".png"


def _share_axes(axis, effect, overall: float | None) -> None:
    shares = [b.share if b.share is not None else np.nan for b in effect.bins]
    low = [s - b.ci95[0] if b.ci95 else 0.0 for s, b in zip(shares, effect.bins, strict=True)]
    high = [b.ci95[1] - s if b.ci95 else 0.0 for s, b in zip(shares, effect.bins, strict=True)]
    positions = np.arange(len(effect.bins))
    axis.bar(positions, shares, color="tab:blue", alpha=0.7, width=0.7)
    axis.errorbar(positions, shares, yerr=[low, high], fmt="none", ecolor="black", lw=0.8,
                  capsize=2)
    if overall is not None:
        axis.axhline(overall, color="tab:red", lw=0.8, ls="--")
    axis.set_xticks(positions, [f"{b.label}\nn={b.n}" for b in effect.bins], fontsize=6,
                    rotation=30 if len(effect.bins) > 3 else 0)
    pawn = "—" if effect.pawn_median is None else f"{effect.pawn_median:.2f}"
    # y given: matplotlib then skips placing the title clear of top tick labels (there are
    # none), which measured ≈ 20 % of drawing these 25-panel figures
    axis.set_title(f"{effect.factor}\nPAWN {pawn}", fontsize=8, y=1.0)
    axis.set_ylim(0.0, 1.0)
    axis.tick_params(axis="y", labelsize=7)
    axis.grid(True, axis="y", alpha=0.3)


def _claim_figure(result: ClaimResult, factors: ClaimFactors, path: Path) -> None:
    effects = factors.effects
    rows = max(1, -(-len(effects) // FACTOR_COLUMNS))
    figure = Figure(figsize=(2.6 * FACTOR_COLUMNS, 2.3 * rows + 0.9))
    axes = figure.subplots(rows, FACTOR_COLUMNS, squeeze=False).ravel()
    share = result.share
    overall = "not usable anywhere" if share.share is None else (
        f"{share.k}/{share.n} = {100 * share.share:.0f} % "
        f"[{100 * share.ci95[0]:.0f}, {100 * share.ci95[1]:.0f}] %")
    figure.suptitle(f"{result.claim.text}\nholds in {overall} (red dashed); bars: share per "
                    "bin, 95 % Clopper–Pearson", fontsize=9)
    for axis, effect in zip(axes, effects, strict=False):
        _share_axes(axis, effect, share.share)
    for axis in axes[len(effects):]:
        axis.set_visible(False)
    figure.subplots_adjust(left=0.05, right=0.99, bottom=0.1, top=1 - 0.9 / (2.3 * rows + 0.9),
                           wspace=0.25, hspace=0.9)
    save_figure(figure, path)


def _sensitivity_map(results: Sequence[ClaimResult], analysis: SweepAnalysis, title: str,
                     path: Path) -> None:
    names = [r.claim.name for r in results]
    factors = [e.factor for e in analysis.factors[names[0]].effects] if names else []
    values = np.array([[np.nan if e.pawn_median is None else e.pawn_median
                        for e in analysis.factors[name].effects] for name in names])
    width, height = 3.5 + 0.5 * len(factors), 2.3 + 0.18 * len(names)  # inches
    figure = Figure(figsize=(width, height))
    axis = figure.subplots()
    top = max(0.5, float(np.nanmax(values, initial=0.0)))  # one colour scale up to ≥ ½
    image = axis.imshow(values, cmap="viridis", vmin=0.0, vmax=top, aspect="auto")
    axis.set_xticks(range(len(factors)), factors, rotation=60, ha="right", fontsize=7)
    axis.set_yticks(range(len(names)), names, fontsize=6)
    figure.colorbar(image, ax=axis, label="PAWN median (KS distance)")
    axis.set_title(title, fontsize=9)
    # room for the claim names (≈ 3 in at 6 pt) and the rotated factor names (≈ 1.9 in)
    figure.subplots_adjust(left=3.1 / width, right=0.98, bottom=1.9 / height, top=1 - 0.3 / height)
    save_figure(figure, path)


def write_sweep_figures(analysis: SweepAnalysis, figures_dir: Path, *,
                        progress: ProgressCallback | None = None) -> dict[str, str]:
    """The figures into `figures_dir`; returns {claim name or "sensitivity/…": file name}."""
    figures_dir.mkdir(parents=True, exist_ok=True)
    written = {}
    with matplotlib.style.context("default"):  # independent of any user matplotlibrc
        for result in analysis.results:
            if result.claim.name.split("/")[0] not in FIGURE_FAMILIES:
                continue
            name = figure_name(result.claim.name)
            if progress:
                progress(f"figure {name}")
            _claim_figure(result, analysis.factors[result.claim.name], figures_dir / name)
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
