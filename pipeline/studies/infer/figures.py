"""An inference's figures (DIR/figures/): the posterior's marginals beside the prior, ε by
generation, and the claims the tables do not fix as the distance threshold tightens. Drawn from
what the analysis computed (`posterior`, `generations`, `claims`), nothing computed here."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stsmc.pipeline.config import Params
from stsmc.pipeline.studies.calibrate.run import COORDINATE_PREFIX
from stsmc.pipeline.studies.infer.posterior import MARGINAL_BINS


def marginals_figure(study: Params, posterior, document: Mapping[str, Any], path: Path) -> None:
    """One panel per coordinate: the posterior's weighted share per bin (equal bins of the unit
    cube: the prior's share is the same in each, dashed), titled with D; identified in red."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullFormatter

    from stsmc.pipeline.report.figures import save_figure

    names = list(document["factors"])
    columns = 5
    rows = max(1, math.ceil(len(names) / columns))
    figure = Figure(figsize=(3.0 * columns, 2.3 * rows + 0.8))
    axes = figure.subplots(rows, columns, squeeze=False).ravel()
    figure.subplots_adjust(left=0.05, right=0.99, bottom=0.05, top=1 - 0.75 / (2.3 * rows + 0.8),
                           wspace=0.3, hspace=0.75)
    weights = posterior["weight"].to_numpy()
    for axis, name in zip(axes, names, strict=False):
        entry = document["factors"][name]
        u = posterior[f"{COORDINATE_PREFIX}{name}"].to_numpy()
        spec = entry["prior"]
        if spec["distribution"] == "choice":
            labels = [str(v) for v in spec["values"]]
            shares = [entry["posterior"][label] for label in labels]
            axis.bar(range(len(labels)), shares, color="tab:blue", alpha=0.7)
            axis.axhline(entry["prior_probability"], color="black", ls="--", lw=1)
            axis.set_xticks(range(len(labels)), labels, fontsize=6,
                            rotation=30 if len(labels) > 3 else 0)
        else:
            factor = study.sweep.factors.spec(name)
            edges = np.array([factor.value_at(x) for x in np.linspace(0, 1, MARGINAL_BINS + 1)])
            index = np.minimum((u * MARGINAL_BINS).astype(int), MARGINAL_BINS - 1)
            shares = np.bincount(index, weights=weights / weights.sum(), minlength=MARGINAL_BINS)
            axis.stairs(shares, edges, fill=True, color="tab:blue", alpha=0.7)
            axis.stairs(np.full(MARGINAL_BINS, 1 / MARGINAL_BINS), edges, color="black", ls="--", lw=1)
            if factor.distribution == "log_uniform":
                axis.set_xscale("log")
                axis.xaxis.set_minor_formatter(NullFormatter())  # 2×10⁻¹ … overlap at this size
        axis.tick_params(which="both", labelsize=6)
        mark = (" — identified" if entry["identified"] else
                " — the distance cannot depend on it" if entry.get("inert") else "")
        axis.set_title(f"{name}\nD = {entry['ks_distance']:.2f}{mark}", fontsize=7,
                       color="tab:red" if entry["identified"] else "black")
    for axis in axes[len(names):]:
        axis.set_visible(False)
    figure.suptitle(f"Posterior marginals (bars, weighted share per bin) beside the prior (dashed); "
                    f"identified: D > {document['threshold']:.3f} (n_eff = {document['n_eff']:.0f})",
                    fontsize=9)
    save_figure(figure, path)


def epsilon_figure(table: Sequence[Mapping[str, Any]], path: Path) -> None:
    """ε by generation (from generation 1: generation 0 accepts every finished setup) against
    the runs spent; a resample-move generation keeps its predecessor's ε."""
    from matplotlib.figure import Figure

    from stsmc.pipeline.report.figures import save_figure

    figure = Figure(figsize=(7, 4))
    axis = figure.subplots()
    figure.subplots_adjust(left=0.15, right=0.97, bottom=0.13, top=0.88)  # room for 7×10⁻¹ labels
    rows = [r for r in table if r["epsilon"] is not None]
    spent = np.cumsum([r["runs"] for r in table])
    axis.plot([spent[r["generation"]] for r in rows], [r["epsilon"] for r in rows], "o-")
    for r in rows:
        axis.annotate(f"{r['generation']}" + (" (move)" if r.get("move") else ""),
                      (spent[r["generation"]], r["epsilon"]), fontsize=7,
                      xytext=(3, 3), textcoords="offset points")
    axis.set_yscale("log")
    axis.set_xlabel("runs started (6 a setup evaluated, less those early rejection skipped)")
    axis.set_ylabel("ε: distance to Tables 1–2")
    axis.grid(True, which="both", alpha=0.3)
    figure.suptitle("ABC-SMC: ε by generation (labels: generation)")
    save_figure(figure, path)


def claims_figure(tightening: Mapping[str, Any], path: Path) -> None:
    """P (with its Wilson 95 % interval) of each whole claim (the paper's, HOSTSMC against each
    baseline; not their parts) the tables do not fix, against the distance threshold (the final
    population's particles within it)."""
    from matplotlib.figure import Figure

    from stsmc.pipeline.report.figures import save_figure

    names = [n for n, e in tightening["claims"].items() if n.startswith(("paper/", "versus/"))
             and any(x["probability"] is not None for x in e["thresholds"])]
    figure = Figure(figsize=(8, 0.9 + 0.28 * max(len(names), 1) + 3))
    axis = figure.subplots()
    figure.subplots_adjust(left=0.1, right=0.62, bottom=0.1, top=0.92)
    for i, name in enumerate(names):
        steps = tightening["claims"][name]["thresholds"]
        x = [s["threshold"] for s in steps if s["probability"] is not None]
        y = [s["probability"] for s in steps if s["probability"] is not None]
        low = [s["probability"] - s["ci95"][0] for s in steps if s["probability"] is not None]
        high = [s["ci95"][1] - s["probability"] for s in steps if s["probability"] is not None]
        axis.errorbar(np.array(x) * (1 + 0.004 * (i - len(names) / 2)), y, yerr=[low, high],
                      marker="o", ms=3, capsize=2, lw=1, label=name)
    axis.set_xlabel("distance threshold (particles of the final population within it)")
    axis.set_ylabel("P(claim holds | the tables, distance ≤ threshold)")
    axis.set_ylim(-0.02, 1.02)
    axis.invert_xaxis()
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize=6, loc="center left", bbox_to_anchor=(1.01, 0.5))
    figure.suptitle("The claims the tables do not fix, as the threshold tightens (Wilson 95 %)",
                    fontsize=9)
    save_figure(figure, path)
