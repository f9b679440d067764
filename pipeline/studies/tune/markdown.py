"""report.md's "Tuned with the same budget" (`tuned_section_markdown`), and the tuned claims'
lines the other sections and tables show: a claim's curve, its convergence in trials, its one
cell (`cell_text`) and the claims about the controllers beside the paper's three
(`versus_texts`)."""

from __future__ import annotations

from collections.abc import Sequence

from stsmc.pipeline.analysis.definitions import wording
from stsmc.pipeline.studies.sweep.claims import Share
from stsmc.pipeline.studies.tune.analysis import (
    LABELS,
    PAPER,
    TunedAnalysis,
    TunedClaim,
    tuned_claims,
)
from stsmc.pipeline.studies.tune.decisions import PERCENTILES, POOL_RULE, UNREACHED
from stsmc.pipeline.studies.tune.figures import families


def _share_text(share: Share) -> str:
    if share.n == 0:
        return "not decided (no usable setup)"
    low, high = share.ci95
    return f"{share.k}/{share.n} = {100 * share.share:.0f} % [{100 * low:.1f}, {100 * high:.1f}] %"


def _kn(share: Share) -> str:
    return f"{share.k}/{share.n}" if share.n else "—"


def _interval(share: Share) -> str:
    if not share.n:
        return ""
    low, high = share.ci95
    return f" [{100 * low:.0f}, {100 * high:.0f}]"


def curve_text(entry: TunedClaim) -> str:
    """k/n and its exact 95 % interval [%] at every budget, e.g. "p10 20/24 [63, 95], …"."""
    return ", ".join(f"p{b.percentile} {_kn(b.share)}{_interval(b.share)}" for b in entry.curve)


def convergence_text(entry: TunedClaim) -> str:
    """k/n with 16, 32, 48, 64 trials: at p10, p50, p90 for a matched claim."""
    parts = []
    for cap, values in entry.convergence.items():
        if entry.curve is None:
            parts.append(f"{cap}: {values[0][0]}/{values[0][1]}")
        else:
            shown = [values[PERCENTILES.index(p)] for p in (10, 50, 90)]
            parts.append(f"{cap}: " + " · ".join(f"{k}/{n}" for k, n in shown))
    return "; ".join(parts)


def versus_texts(controllers: Sequence[str]) -> dict[str, str]:
    """The tuned claims about the controllers beside the paper's three (method §11)."""
    return {f"tuned/{d.name}": wording(d) for d in tuned_claims(controllers) if not d.paper
            and not set(d.controllers) <= set(PAPER)}


def cell_text(entry: TunedClaim) -> str:
    """A tuned claim in one line: its verdict over the budgets (or k/n) and its curve's ends."""
    if entry.curve is None:
        return _share_text(entry.share)
    ends = [entry.curve[0], entry.curve[len(entry.curve) // 2], entry.curve[-1]]
    return (f"{entry.verdict['text']}; " + ", ".join(f"p{b.percentile} {_kn(b.share)}"
                                                     for b in ends))


def tuned_section_markdown(analysis: TunedAnalysis, link: str) -> str:
    """report.md's "Tuned with the same budget"; `link` is the tune folder relative to it."""
    meta = analysis.metadata
    chosen = [s for s in analysis.setups if s not in analysis.sampled]
    lines = [
        "## Tuned with the same budget",
        "",
        f"Each controller's own design factors (α, its margins, μ, HOSTSMC's rule; ranges of "
        f"`sweep.factors`) searched with the same budget — {meta['trials']} trials per controller "
        f"and setup, the same seeded sampler (Optuna's multi-objective TPE) and the same two "
        f"objectives on the uncertain condition: RMS e_p (whole run) and τ total variation — on "
        f"{len(analysis.setups)} setups, {meta['duration_s']:g} s runs (method §9). A diverged "
        f"trial counts as infinitely bad, never dropped. Intervals are over the "
        f"**{len(analysis.sampled)} sampled setups** (the sweep's Sobol scenarios "
        f"{analysis.sampled[0]}–{analysis.sampled[-1]}); the {len(chosen)} chosen ones "
        f"({', '.join(chosen)}: the file's own setup and those picked near the paper) are points "
        f"of their own. Trials: [`{link}/trials.parquet`]({link}/trials.parquet); claims: "
        f"[`{link}/claims.json`]({link}/claims.json).",
        "",
        f"Each claim is tested as worded, on each controller's matched trial: the trial with the "
        f"lowest value of the other objective among those within a common budget, run uncertain "
        f"and again certain. The budgets: {POOL_RULE}. A setup where some controller has no trial "
        f"within the budget is counted apart (*unreached*), not decided.",
        "",
        "| claim over the sampled setups | verdict over the budgets | k/n [exact 95 %, %] at p10, "
        "p20, …, p90 (among the setups where all reach the budget) | unreached at p10 … p90 | "
        "rule-designed points |",
        "|---|---|---|---|---|",
    ]
    for key, entry in analysis.claims.items():
        if entry.curve is None:
            continue
        unreached = " ".join(str(b.unreached) for b in entry.curve)
        lines.append(f"| {entry.text} | {entry.verdict['text']} | {curve_text(entry)} | "
                     f"{unreached} | {_share_text(entry.rules)} |")
    lines += ["", "| front dominance over the sampled setups | holds in (k/n, exact 95 %) |",
              "|---|---|"]
    for key, entry in analysis.claims.items():
        if entry.curve is None:
            lines.append(f"| {entry.text} | {_share_text(entry.share)} |")
    for name, share in analysis.parts.items():
        a, b = name.split("/")[2].split(">")
        lines.append(f"| {LABELS[a]}'s front dominates {LABELS[b]}'s | {_share_text(share)} |")
    lines += ["", "**Convergence in trials** (k/n with the first 16, 32, 48, 64 trials of every "
              "search; matched claims at p10 · p50 · p90). A matched trial of a shorter search "
              "that is not on the full search's front has no certain re-run: that setup is not "
              "usable for a claim in both conditions (counted in claims.json).", ""]
    for key, entry in analysis.claims.items():
        moves = " — **still moves**" if entry.moves else ""
        lines.append(f"- {entry.text}: {convergence_text(entry)}{moves}")
    lines += ["", "**The chosen setups as points** (each matched claim at p10 … p90: + holds, "
              "− fails, ∞ a controller reaches no trial within the budget, ? not usable; front "
              "dominance: + or −):", "",
              "| setup | " + " | ".join(e.text for e in analysis.claims.values()) + " |",
              "|---|" + "---|" * len(analysis.claims)]
    symbol = {True: "+", False: "−", None: "?", UNREACHED: "∞"}
    for s in chosen:
        cells = ["".join(symbol[v] for v in e.per_setup[s]) for e in analysis.claims.values()]
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    lines += [""]
    for family in families(analysis):
        lines.append(f"![{family}]({link}/figures/{family}.png)")
    lines += [""]
    for setup in analysis.setups:
        lines.append(f"![fronts, setup {setup}]({link}/figures/front-{setup}.png)")
    lines.append("")
    return "\n".join(lines)
