"""The sweep's claims as data: claims.json (versioned like metrics.json, written the same
deterministic way) and the tables of results/sweep/tables/ (Markdown + CSV)."""

from __future__ import annotations

from typing import Any

from stsmc.pipeline.analysis import paper
from stsmc.pipeline.report.common import CONTROLLER_LABELS, MISSING, format_number
from stsmc.pipeline.report.tables import Table
from stsmc.pipeline.studies.sweep.claims import EXCLUSION_REASONS, PAPER_CLAIMS, Share, metric_label
from stsmc.pipeline.studies.sweep.factors import (
    DUMMY_FACTOR,
    DUMMY_STREAM,
    FactorEffect,
    SweepAnalysis,
    varying_factor_specs,
)
from stsmc.pipeline.studies.sweep.paper_distance import PAPER_CELLS, WITHIN_FACTOR, PaperDistance
from stsmc.pipeline.studies.sweep.ratios import BOOTSTRAP_RESAMPLES

NEAREST_COUNT = 5  # scenarios shown nearest the paper's tables
EXCLUSION_LABELS = {"error": "error", "diverged": "diverged", "missing_run": "missing run",
                    "no_finite_value": "no finite value"}
METHODS = {
    "share": "k of n usable scenarios; exact (Clopper–Pearson) 95 % interval "
             "(scipy.stats.binomtest(k, n).proportion_ci(method='exact'))",
    "usable": "a scenario is usable for a claim when every run the claim needs finished "
              "(status ok) with finite values; the others are counted per reason in not_usable",
    "ratios": "per scenario numerator/denominator (same scenario, paired); median over the "
              f"scenarios, percentile-bootstrap 95 % interval ({BOOTSTRAP_RESAMPLES} resamples "
              "of scipy.stats.bootstrap, numpy Generator seeded with the sweep seed)",
    "sensitivity": "PAWN (SALib.analyze.pawn; categorical factors per value): the "
                   "Kolmogorov–Smirnov distance between the claim's 0/1 outcome in a slice of "
                   "the factor and over all usable scenarios, i.e. |share in the slice − overall "
                   "share|; median and max over the slices",
    "noise_floor": f"a dummy factor no run uses ({DUMMY_FACTOR!r}: uniform on [0, 1), scenario "
                   f"i's from numpy SeedSequence((sweep seed, {DUMMY_STREAM}), spawn_key=(i,))), "
                   "sliced and scored as a numeric factor: its PAWN median is what chance alone "
                   "gives at this N; a factor stands out only when its median exceeds the "
                   "dummy's, and what decides a claim names a factor only then",
    "distance": "sqrt(mean over the 12 cells of Tables 1–2 of ln(ours/paper)²); "
                f"within_factor_{WITHIN_FACTOR:g}: every cell within ×{WITHIN_FACTOR:g}",
}


def cell_name(cell: tuple[str, str, str]) -> str:
    return "/".join(cell)  # metric/controller/condition


def _share_json(share: Share) -> dict[str, Any]:
    return {"k": share.k, "n": share.n, "share": share.share,
            "ci95": list(share.ci95) if share.ci95 else None, "not_usable": share.excluded}


def _nearest_json(analysis: SweepAnalysis, distance: PaperDistance) -> dict[str, Any]:
    frame = analysis.table.frame
    row = frame[frame["scenario"] == distance.scenario].iloc[0]
    return {
        "scenario": distance.scenario,
        "distance": distance.distance,
        "worst_cell_factor": distance.worst_factor,
        "factors": {name: row[name] for name in analysis.table.factor_specs()},
        "cells": {cell_name(cell): value for cell, value in distance.cells.items()},
        "verdicts": {name: result.decisions[distance.scenario] for name, result in
                     ((r.claim.name, r) for r in analysis.results) if name.startswith("paper/")},
    }


def _floor_json(dummy: FactorEffect | None) -> dict[str, Any] | None:
    if dummy is None:
        return None
    return {"factor": dummy.factor, "median": dummy.pawn_median, "max": dummy.pawn_max}


def claims_document(analysis: SweepAnalysis) -> dict[str, Any]:
    """claims.json's content: provenance, methods, run statuses, every claim, every ratio,
    the setups nearest the paper."""
    distances = analysis.distances
    return {
        "provenance": {**analysis.table.provenance(),
                       "steady_state_from_s": analysis.steady_state_from_s},
        "methods": METHODS,
        "runs": analysis.statuses,
        "claims": {
            r.claim.name: {
                "text": r.claim.text,
                **_share_json(r.share),
                "decided_by": analysis.factors[r.claim.name].sentence,
                "pawn": {e.factor: {"median": e.pawn_median, "max": e.pawn_max}
                         for e in analysis.factors[r.claim.name].effects},
                "noise_floor": _floor_json(analysis.factors[r.claim.name].dummy),
                "above_noise_floor": [e.factor for e in
                                      analysis.factors[r.claim.name].standing_out],
            }
            for r in analysis.results
        },
        "ratios": {ratio.name: {"text": ratio.text, "n": len(ratio.values),
                                "median": ratio.median,
                                "ci95": list(ratio.ci95) if ratio.ci95 else None}
                   for ratio in analysis.ratios},
        "nearest_to_paper": {
            "scenarios_with_all_cells": len(distances),
            f"within_factor_{WITHIN_FACTOR:g}": sum(d.worst_factor <= WITHIN_FACTOR
                                                    for d in distances),
            "nearest": [_nearest_json(analysis, d) for d in distances[:NEAREST_COUNT]],
        },
    }


# --------------------------------------------------------------------------------- tables


def percent(value: float | None) -> str:
    return "—" if value is None else f"{100 * value:.1f} %"


def share_text(share: Share) -> str:
    """E.g. "7/24 = 29.2 % [12.6, 51.1] %"."""
    if share.n == 0:
        return "0/0 (no usable scenario)"
    low, high = share.ci95
    return f"{share.k}/{share.n} = {percent(share.share)} [{100 * low:.1f}, {100 * high:.1f}] %"


def not_usable_text(share: Share) -> str:
    parts = [f"{count} {EXCLUSION_LABELS[r]}" for r, count in share.excluded.items() if count]
    return ", ".join(parts) or "0"


def _csv(value: Any) -> str:
    if value is None:
        return ""
    return repr(float(value)) if isinstance(value, float) else str(value)


def claims_table(analysis: SweepAnalysis) -> Table:
    header = ["claim", "in words", "holds: k/n = share [95 % CI]", "not usable", "what decides it"]
    csv_header = ["claim", "text", "k", "n", "share", "ci95_low", "ci95_high",
                  *(f"not_usable_{r}" for r in EXCLUSION_REASONS), "decided_by"]
    rows, csv_rows = [], []
    for r in analysis.results:
        sentence = analysis.factors[r.claim.name].sentence
        rows.append([f"`{r.claim.name}`", r.claim.text, share_text(r.share),
                     not_usable_text(r.share), sentence])
        low, high = r.share.ci95 or (None, None)
        csv_rows.append([r.claim.name, r.claim.text, str(r.share.k), str(r.share.n),
                         _csv(r.share.share), _csv(low), _csv(high),
                         *(str(r.share.excluded[x]) for x in EXCLUSION_REASONS), sentence])
    note = (f"{METHODS['share']}. {METHODS['usable']}. Steady-state claims (`…steady…`) use the "
            f"metrics over t ≥ T₀, T₀ = {format_number(analysis.steady_state_from_s)} s.")
    return Table("claims", "The paper's claims over the scenario space", header, rows,
                 csv_header, csv_rows, note)


def runs_table(analysis: SweepAnalysis) -> Table:
    header = ["run", "ok", "diverged", "error"]
    rows = [[key, *(str(counts[s]) for s in ("ok", "diverged", "error"))]
            for key, counts in analysis.statuses.items()]
    return Table("runs", "Runs of the sweep by status (scenarios per controller/condition)",
                 header, rows, ["run", "ok", "diverged", "error"], rows,
                 "A run that did not finish makes its scenario unusable for the claims that "
                 "need it; it is never dropped silently.")


def ratios_table(analysis: SweepAnalysis) -> Table:
    header = ["ratio", "in words", "scenarios", "median [95 % CI]"]
    csv_header = ["ratio", "text", "n", "median", "ci95_low", "ci95_high"]
    rows, csv_rows = [], []
    for ratio in analysis.ratios:
        interval = (f" [{format_number(ratio.ci95[0], 3)}, {format_number(ratio.ci95[1], 3)}]"
                    if ratio.ci95 else "")
        rows.append([f"`{ratio.name}`", ratio.text, str(len(ratio.values)),
                     format_number(ratio.median, 3) + interval])
        low, high = ratio.ci95 or (None, None)
        csv_rows.append([ratio.name, ratio.text, str(len(ratio.values)), _csv(ratio.median),
                         _csv(low), _csv(high)])
    return Table("ratios", "Paired ratios per scenario: median and bootstrap 95 % interval",
                 header, rows, csv_header, csv_rows,
                 f"{METHODS['ratios']}. Below 1: the numerator's error is the smaller.")


def sensitivity_table(analysis: SweepAnalysis) -> Table:
    factors = list(varying_factor_specs(analysis.table))
    header = ["claim", *factors, f"{DUMMY_FACTOR} (noise floor)"]
    rows, csv_rows = [], []
    for r in analysis.results:
        # a factor that cannot change the claim's runs (an added controller's design factor,
        # `factors.relevant_specs`) is not analysed for it: "—" / empty
        found = analysis.factors[r.claim.name]
        effects = {e.factor: e for e in found.effects}
        floor = found.dummy.pawn_median if found.dummy else None

        def cell(effect: FactorEffect, found=found) -> str:
            text = format_number(effect.pawn_median, 2)
            # at or below the noise floor: in parentheses (a claim true or false everywhere
            # has every index 0, and nothing stands out either)
            return text if found.above_floor(effect) else f"({text})"

        rows.append([f"`{r.claim.name}`", *(cell(effects[f]) if f in effects else MISSING
                                              for f in factors), format_number(floor, 2)])
        csv_rows.append([r.claim.name, *(_csv(effects[f].pawn_median) if f in effects else ""
                                         for f in factors), _csv(floor)])
    return Table("sensitivity", "What decides each claim: PAWN median per factor", header, rows,
                 ["claim", *factors, DUMMY_FACTOR], csv_rows,
                 f"{METHODS['sensitivity']}. Noise floor: {METHODS['noise_floor']}. In "
                 "parentheses: at or below the dummy's median (not distinguishable from "
                 "chance at this N). 0: no slice of the factor changes the share.")


def factor_bins_table(analysis: SweepAnalysis) -> Table:
    header = ["claim", "factor", "bin", "k", "n", "share", "95 % CI"]
    csv_header = ["claim", "factor", "bin", "k", "n", "share", "ci95_low", "ci95_high"]
    rows, csv_rows = [], []
    for r in analysis.results:
        found = analysis.factors[r.claim.name]
        for effect in [*found.effects, *([found.dummy] if found.dummy else [])]:
            for item in effect.bins:
                low, high = item.ci95 or (None, None)
                interval = "—" if low is None else f"[{100 * low:.1f}, {100 * high:.1f}] %"
                rows.append([f"`{r.claim.name}`", effect.factor, item.label, str(item.k),
                             str(item.n), percent(item.share), interval])
                csv_rows.append([r.claim.name, effect.factor, item.label, str(item.k),
                                 str(item.n), _csv(item.share), _csv(low), _csv(high)])
    return Table("factor_bins", "Each claim's share per bin of each factor", header, rows,
                 csv_header, csv_rows, "Numeric factors: equal-count bins at the quantiles of "
                 "the usable scenarios; categorical: one bin per value; "
                 f"{DUMMY_FACTOR!r}: the noise floor's factor, which no run uses.")


def nearest_table(analysis: SweepAnalysis) -> Table:
    """Rows: distance, the 12 cells (paper | each scenario), factors, verdicts."""
    nearest = [_nearest_json(analysis, d) for d in analysis.distances[:NEAREST_COUNT]]
    header = ["", "paper", *(f"scenario {n['scenario']}" for n in nearest)]
    rows: list[list[str]] = [
        ["distance (RMS of ln ours/paper)", "0",
         *(format_number(n["distance"], 3) for n in nearest)],
        ["worst cell: max of ours/paper, paper/ours", "1",
         *(format_number(n["worst_cell_factor"], 3) for n in nearest)],
    ]
    csv_rows = [["distance", "0.0", *(_csv(n["distance"]) for n in nearest)],
                ["worst_cell_factor", "1.0", *(_csv(n["worst_cell_factor"]) for n in nearest)]]
    for cell in PAPER_CELLS:
        metric, controller, condition = cell
        published = paper.PAPER_TABLES[metric][controller][condition]
        label = f"{metric_label(metric)} [m], {CONTROLLER_LABELS[controller]}, {condition}"
        values = [n["cells"][cell_name(cell)] for n in nearest]
        rows.append([label, f"{published:.5f}", *(format_number(v) for v in values)])
        csv_rows.append([cell_name(cell), repr(published), *(_csv(v) for v in values)])
    for factor in analysis.table.factor_specs():
        values = [n["factors"][factor] for n in nearest]
        rows.append([factor, "?", *(_factor_text(v) for v in values)])
        csv_rows.append([factor, "", *(_csv(v) for v in values)])
    outcome = {True: "holds", False: "fails", None: "—"}
    for name in (n for n in PAPER_CLAIMS):
        for key in (name, f"{name}/steady"):
            values = [n["verdicts"].get(key) for n in nearest]
            rows.append([f"verdict `{key}`", "claimed", *(outcome[v] for v in values)])
            csv_rows.append([key, "", *(_csv(v) for v in values)])
    return Table("nearest_to_paper", "The setups nearest the paper's Tables 1–2", header, rows,
                 ["row", "paper", *(str(n["scenario"]) for n in nearest)], csv_rows,
                 f"Distance: {METHODS['distance']}. The paper publishes none of the factors (?).")


def _factor_text(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def sweep_tables(analysis: SweepAnalysis) -> list[Table]:
    return [claims_table(analysis), runs_table(analysis), ratios_table(analysis),
            sensitivity_table(analysis), factor_bins_table(analysis), nearest_table(analysis)]
