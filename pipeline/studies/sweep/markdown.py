"""report.md's "Over the scenario space" section: which single-run verdicts survive the sweep,
every claim's share, what decides it, the paired ratios, and the setups nearest the paper."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from stsmc.pipeline.analysis.claims import OUTCOMES, UNUSABLE_RULE, decide_claim
from stsmc.pipeline.report.common import RunKey, escape_cell, format_number, steady_state_start
from stsmc.pipeline.studies.sweep.claims import PAPER_CLAIMS, ClaimResult, Share
from stsmc.pipeline.studies.sweep.factors import SweepAnalysis
from stsmc.pipeline.studies.sweep.figures import figure_name
from stsmc.pipeline.studies.sweep.paper_distance import WITHIN_FACTOR
from stsmc.pipeline.studies.sweep.table import RUN_STATUSES
from stsmc.pipeline.studies.sweep.tables import (
    METHODS,
    nearest_table,
    not_usable_text,
    ratios_table,
    share_text,
)

MAJORITY = 0.5  # a verdict survives when the sweep's whole interval is on its side of ½


def sweep_verdict(share: Share) -> bool | None:
    """True: the claim holds in most setups (interval above ½); False: in few (below ½); None:
    the interval contains ½, or no scenario was usable."""
    if share.ci95 is None:
        return None
    low, high = share.ci95
    if low > MAJORITY:
        return True
    if high < MAJORITY:
        return False
    return None


def survival_text(single: bool | None, share: Share) -> str:
    """Whether a single-run verdict survives the sweep (`sweep_verdict`), in words."""
    over_sweep = sweep_verdict(share)
    if over_sweep is None:
        return "open: the sweep's interval contains ½"
    if single is None:
        return "single run not evaluated; the sweep says " + OUTCOMES[over_sweep]
    word = "survives" if single == over_sweep else "overturned"
    return f"**{word}**: the sweep says {OUTCOMES[over_sweep]}"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(map(escape_cell, header)) + " |",
             "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(map(escape_cell, row)) + " |" for row in rows]
    return lines


def _paper_claim_rows(
    analysis: SweepAnalysis, metrics: Mapping[str, Any] | None,
    unavailable: Mapping[RunKey, str],
) -> list[list[str]]:
    rows = []
    with_steady = metrics is not None and steady_state_start(metrics) is not None
    for name, (claim, text) in PAPER_CLAIMS.items():
        for steady in (False, True):
            result = analysis.result(name + ("/steady" if steady else ""))
            single = None
            if metrics is not None and (with_steady or not steady):
                window = claim.over_steady_state() if steady else claim
                single = decide_claim(window, metrics, unavailable=unavailable)
            cells = [text + (", t ≥ T₀" if steady else ""), share_text(result.share),
                     not_usable_text(result.share)]
            if metrics is not None:
                cells.insert(1, OUTCOMES[single])
                cells.append(survival_text(single, result.share))
            else:
                over_sweep = sweep_verdict(result.share)
                cells.append("open" if over_sweep is None else OUTCOMES[over_sweep])
            rows.append(cells)
    return rows


def _claim_row(analysis: SweepAnalysis, result: ClaimResult) -> list[str]:
    return [f"`{result.claim.name}`", result.claim.text, share_text(result.share),
            not_usable_text(result.share), analysis.factors[result.claim.name].sentence]


def _design_or_setup_table(analysis: SweepAnalysis) -> list[str]:
    """Per paper claim (and each part of it): whether a design factor (method §9: α, the margins,
    μ, HOSTSMC's rule) or a setup factor (the paper's unknowns) decides it — the largest PAWN
    index, when it exceeds the noise floor (the dummy factor's) — and the strongest of each
    kind."""
    from stsmc.pipeline.studies.sweep.factors import deciding_factor, factor_kind, ranked

    rows = []
    names = [*PAPER_CLAIMS, *(r.claim.name for r in analysis.results if not r.claim.steady_state
                              and r.claim.name.startswith(("pairwise/", "insensitivity/")))]
    for name in names:
        factors = analysis.factors[name]
        top = deciding_factor(factors)
        strongest = {}
        for effect in ranked(factors.effects):
            if effect.pawn_median:
                strongest.setdefault(factor_kind(effect.factor), effect)

        def cell(kind: str, factors=factors, strongest=strongest) -> str:
            effect = strongest.get(kind)
            if effect is None:
                return "—"
            noise = "" if factors.above_floor(effect) else ", not above the floor"
            return f"{effect.factor} ({effect.pawn_median:.2f}{noise})"

        floor = factors.dummy.pawn_median if factors.dummy else None
        decided = ("no factor above the noise floor" if top is None
                   else f"**{factor_kind(top.factor)}** ({top.factor})")
        rows.append([analysis.result(name).claim.text, decided, cell("design"), cell("setup"),
                     "—" if floor is None else f"{floor:.2f}"])
    header = ["claim", "decided by", "strongest design factor (PAWN median)",
              "strongest setup factor (PAWN median)", "noise floor (dummy's PAWN median)"]
    return ["**Design or setup: which decides each claim** (the largest PAWN index, by kind, "
            "when it exceeds the dummy factor's; a design factor is the designer's choice above "
            "the rules' bounds, method §9)", "", *_table(header, rows)]


def sweep_section_markdown(
    analysis: SweepAnalysis,
    metrics: Mapping[str, Any] | None = None,
    unavailable: Mapping[RunKey, str] | None = None,
    *,
    link_prefix: str = "sweep",
) -> list[str]:
    """The section's lines; `metrics`/`unavailable`: the single run's (its verdicts beside
    the sweep's), `link_prefix`: the sweep's output folder relative to the Markdown file."""
    unavailable = unavailable or {}
    provenance = analysis.table.provenance()
    runs = sum(sum(c.values()) for c in analysis.statuses.values())
    by_status = {s: sum(counts[s] for counts in analysis.statuses.values())
                 for s in RUN_STATUSES}
    t0 = format_number(analysis.steady_state_from_s)
    lines = [
        "## Over the scenario space",
        "",
        f"The paper's unknowns as a scenario space (method §7): **N = {provenance['scenarios']} "
        f"scenarios** of {format_number(provenance['duration_s'])} s (seed "
        f"{provenance['sweep_seed']}, sweep hash `{provenance['sweep_hash']}`, source "
        f"`{provenance['git_revision']}`): {runs} runs, {by_status['ok']} ok, "
        f"{by_status['diverged']} diverged, {by_status['error']} error "
        f"([runs by status]({link_prefix}/tables/runs.md)). Each claim is decided in each "
        "scenario by the same rule as the verdicts above; k/n counts the scenarios where it "
        "holds among those where it could be decided (the rest are *not usable*, counted by "
        f"reason). {UNUSABLE_RULE} Intervals: exact Clopper–Pearson 95 %. T₀ = {t0} s.",
        "",
        "A single-run verdict **survives** the sweep when the sweep's interval lies wholly on "
        "its side of ½ (reproduced: the claim holds in most setups; not reproduced: in few); "
        "an interval containing ½ leaves it open.",
        "",
    ]
    header = ["claim", "over the sweep: k/n = share [95 % CI]", "not usable"]
    if metrics is not None:
        header = [header[0], "single run (above)", *header[1:], "verdict over the sweep"]
    else:
        header.append("over the sweep")
    lines += _table(header, _paper_claim_rows(analysis, metrics, unavailable)) + [""]

    lines += ["### Each part of the claims", "",
              "The ranking on one error in one condition, and each of its pairs: a full ranking "
              "can fail on one pair only. What decides it: the factor with the largest PAWN "
              "index (below), if it exceeds the noise floor (a dummy factor's), and the claim's "
              "share in its best and worst bin.", ""]
    parts = [r for r in analysis.results  # the baselines' claims: "Against the textbook baselines"
             if not r.claim.name.startswith(("paper/", "versus/"))]
    header = ["claim", "in words", "k/n = share [95 % CI]", "not usable", "what decides it"]
    lines += _table(header, [_claim_row(analysis, r) for r in parts]) + [""]
    lines += [f"Table: [claims.md]({link_prefix}/tables/claims.md) "
              f"([CSV]({link_prefix}/tables/claims.csv)); every claim's share per factor bin: "
              f"[factor_bins.csv]({link_prefix}/tables/factor_bins.csv).", ""]

    lines += ["### What decides each claim", "",
              f"Sensitivity measure: {METHODS['sensitivity']}. A PAWN median of 0.2 means the "
              "claim's share in a typical slice of that factor is 20 points away from its "
              "overall share; by chance alone a slice of m scenarios differs by ≈ "
              "sqrt(p(1 − p)/m), so at this N only large values mean much. Noise floor: "
              f"{METHODS['noise_floor']}. Per factor and claim: "
              f"[sensitivity.md]({link_prefix}/tables/sensitivity.md).", ""]
    lines += _design_or_setup_table(analysis) + [""]
    for key, window in (("sensitivity/whole_run", "whole run"), ("sensitivity/steady", "t ≥ T₀")):
        caption = (f"PAWN median per claim and factor ({window}); grey: at or below the "
                   "dummy's (the noise floor)")
        name = figure_name(key).removeprefix("claim_")
        lines += [f"**{caption}**", "", f"![{caption}]({link_prefix}/figures/{name})", ""]
    for name in PAPER_CLAIMS:
        result = analysis.result(name)
        lines += [f"**{result.claim.text}: share per factor bin**", "",
                  f"![{name}]({link_prefix}/figures/{figure_name(name)})", ""]
    lines += [f"Figures of every ranking and insensitivity claim, both windows: "
              f"[{link_prefix}/figures/]({link_prefix}/figures/).", ""]

    ratios = ratios_table(analysis)
    lines += ["### Effect sizes: paired ratios", "", ratios.markdown_body(), ""]

    distances = analysis.distances
    lines += ["### The setups nearest the paper", ""]
    if not distances:
        lines += ["No scenario has all 12 cells of Tables 1–2 from finished runs.", ""]
        return lines
    best = distances[0]
    within = sum(d.worst_factor <= WITHIN_FACTOR for d in distances)
    lines += [
        f"Distance to the paper's Tables 1–2: {METHODS['distance']}. {len(distances)} of "
        f"{provenance['scenarios']} scenarios have all 12 cells; the nearest, scenario "
        f"{best.scenario}, is at {best.distance:.3f} (a typical cell off by ×"
        f"{math.exp(best.distance):.3g}), its worst cell off by ×{best.worst_factor:.3g}. "
        + (f"**{within} scenario(s) come within a factor {WITHIN_FACTOR:g} of all 12 cells.**"
           if within else f"**No scenario comes within a factor {WITHIN_FACTOR:g} of all 12 "
           "cells.**"),
        "",
        nearest_table(analysis).markdown_body(),
        "",
    ]
    return lines

