"""The tune's figures: per setup, the controllers' trials and fronts (RMS e_p vs τ total
variation) with the rule-designed points and the budgets (`write_front_figures`); per claim
family (`families`), each matched claim's share over the budget percentiles with its exact 95 %
band (`write_budget_figures`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stsmc.pipeline.studies.tune.analysis import (
    COLORS,
    HALF,
    LABELS,
    OBJECTIVE_WORDS,
    TunedAnalysis,
)
from stsmc.pipeline.studies.tune.decisions import PERCENTILES, search_points
from stsmc.pipeline.studies.tune.fronts import front_mask
from stsmc.pipeline.studies.tune.run import OBJECTIVES, RULE_TRIAL


def write_front_figures(frame, analysis: TunedAnalysis, folder: Path) -> list[Path]:
    """One PNG per setup: the controllers' trials and fronts, RMS e_p vs τ total variation (log
    axes), each rule-designed point marked, (a)'s τ TV budgets and (c)'s RMS budgets (p10, p50,
    p90 of their pools) as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    lines = {key: entry for key, entry in analysis.claims.items()
             if key in ("tuned/paper/error_ranking", "tuned/paper/chattering_ranking")}
    for setup in analysis.setups:
        rows = frame[frame.setup == setup]
        figure, axis = plt.subplots(figsize=(6.4, 4.6))
        for c in analysis.controllers:
            points, _ = search_points(rows, c)
            finite = np.all(np.isfinite(points), axis=1) & np.all(points > 0, axis=1)
            axis.scatter(points[finite, 1], points[finite, 0] * 1e3, s=10, alpha=0.35,
                         color=COLORS[c])
            front = points[front_mask(points)] if len(points) else points
            front = front[np.all(np.isfinite(front), axis=1)]
            front = front[np.argsort(front[:, 1])]
            axis.plot(front[:, 1], front[:, 0] * 1e3, "-o", ms=4, color=COLORS[c],
                      label=f"{LABELS[c]} front ({int(finite.sum())}/{len(points)} finished)")
            rule = rows[(rows.controller == c) & (rows.condition == "uncertain")
                        & (rows.trial == RULE_TRIAL) & (rows.status == "ok")]
            if len(rule):
                axis.scatter(rule[OBJECTIVES[1]], rule[OBJECTIVES[0]] * 1e3, marker="*", s=160,
                             color=COLORS[c], edgecolor="black", zorder=5)
        for key, entry in lines.items():
            budgets = entry.budgets.get(setup)
            if not budgets:
                continue
            shown = [budgets[PERCENTILES.index(p)] for p in (10, 50, 90)]
            vertical = entry.claim.matched_budget == OBJECTIVES[1]
            for p, value in zip((10, 50, 90), shown):
                draw = axis.axvline if vertical else axis.axhline
                draw(value if vertical else value * 1e3, color="grey", lw=0.8,
                     ls="--" if vertical else ":",
                     label=(f"{'τ TV' if vertical else 'RMS'} budgets p10, p50, p90"
                            if p == 10 else None))
        axis.set_xscale("log")
        axis.set_yscale("log")
        axis.set_xlabel("τ total variation [N·m/s] (chattering)")
        axis.set_ylabel("RMS e_p, whole run [mm]")
        kind = "sampled" if setup in analysis.sampled else "chosen"
        axis.set_title(f"Tuned with the same budget — setup {setup}, {kind} (★ rule-designed)")
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=8)
        figure.tight_layout()
        path = folder / f"front-{setup}.png"
        figure.savefig(path, dpi=110)
        plt.close(figure)
        paths.append(path)
    return paths


def families(analysis: TunedAnalysis) -> dict[str, list[str]]:
    """The matched claims grouped by family (relation and budget objective): one figure each."""
    result: dict[str, list[str]] = {}
    for key, entry in analysis.claims.items():
        if entry.curve is None:
            continue
        name = {"ranking": "ranking", "change_within": "change"}[entry.claim.relation]
        budget = "tv" if entry.claim.matched_budget == OBJECTIVES[1] else "rms"
        result.setdefault(f"budget-{name}-at-{budget}", []).append(key)
    return result


def write_budget_figures(analysis: TunedAnalysis, folder: Path) -> list[Path]:
    """One PNG per claim family: each claim's share over the sampled setups against the budget
    percentile, its exact 95 % band, the line at ½."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    palette = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for family, keys in families(analysis).items():
        figure, axis = plt.subplots(figsize=(7.2, 4.6))
        for i, key in enumerate(keys):
            entry = analysis.claims[key]
            xs = [b.percentile for b in entry.curve if b.share.n]
            ys = [b.share.share for b in entry.curve if b.share.n]
            low = [b.share.ci95[0] for b in entry.curve if b.share.n]
            high = [b.share.ci95[1] for b in entry.curve if b.share.n]
            colour = palette[i % len(palette)]
            axis.fill_between(xs, low, high, color=colour, alpha=0.15)
            axis.plot(xs, ys, "-o", ms=4, color=colour, label=entry.text)
        axis.axhline(HALF, color="black", lw=0.8, ls="--")
        first = analysis.claims[keys[0]].claim
        axis.set_xlabel(f"budget: percentile of the pool of {OBJECTIVE_WORDS[first.matched_budget]}"
                        " (per setup)")
        axis.set_ylabel("share of the sampled setups where it holds\n(among those where all reach "
                        "the budget)")
        axis.set_ylim(-0.02, 1.02)
        axis.set_xticks(PERCENTILES)
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=7, loc="best")
        axis.set_title(f"Tuned claims over the budget ({len(analysis.sampled)} sampled setups, "
                       "exact 95 % band)", fontsize=10)
        figure.tight_layout()
        path = folder / f"{family}.png"
        figure.savefig(path, dpi=110)
        plt.close(figure)
        paths.append(path)
    return paths
