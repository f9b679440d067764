"""report.md's "Against the textbook baselines" (method §11): HOSTSMC against computed torque and
boundary-layer SMC — and any other controller run beside the paper's three (a plugin) — on RMS
and average e_p and on chattering, decided by the rules of the paper's own claims: in the single
run (when its logs include them), over the sweep (k/n, exact Clopper–Pearson 95 %), and over the
tuned fronts (front dominance, and claims.yaml's claims at the matched trials over the range of
budgets, `studies.tuned`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from stsmc.pipeline.analysis.claims import UNUSABLE_RULE, added_in, versus_verdicts
from stsmc.pipeline.report.common import CONTROLLER_LABELS, RunKey, escape_cell, format_number

INTRO = (
    "The answers a textbook gives, through the same controller interface, on the same arm, "
    "scenarios and tuning budget as the paper's three (method §11): **computed torque** — PD on "
    "the nominal model, τ = M₀(q̈_d − K_d(x̂₂ − q̇_d) − K_p e) + C₀x̂₂ + g₀, K_p = ω², K_d = 2ω "
    "(ζ = 1), ω = `controllers.computed_torque.bandwidth` — and **boundary-layer SMC** — TSMC "
    "with sgn S replaced by sat(S/φ), K_ω = margin·Γ as TSMC, φ = `layer_width`·K_ω·Ts. Both use "
    "the backward-difference velocity like TSMC (no observer); their gains and rules are listed "
    "under the controller gains below. Each claim is HOSTSMC < the baseline, decided by the same "
    "rule as the paper's claims.")


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(map(escape_cell, header)) + " |",
             "|" + "|".join("---" for _ in header) + "|"]
    return lines + ["| " + " | ".join(map(escape_cell, row)) + " |" for row in rows]


def _sweep_lines(sweep: Any, link: str) -> list[str]:
    from stsmc.pipeline.studies.sweep.claims import VERSUS_PREFIX, added_controllers
    from stsmc.pipeline.studies.sweep.tables import not_usable_text, share_text

    added = added_controllers(sweep.table.frame["controller"].unique())
    if not added:
        return ["The sweep ran the paper's three only (add the baselines to `sweep.controllers`).",
                ""]
    provenance = sweep.table.provenance()
    lines = [f"Over the sweep's N = {provenance['scenarios']} scenarios (the section above), "
             f"k/n of the usable scenarios, exact 95 % intervals; every claim and its factors: "
             f"[`{link}/claims.json`]({link}/claims.json).", ""]
    rows = []
    for result in sweep.results:
        name = result.claim.name
        if not name.startswith(VERSUS_PREFIX):
            continue
        combined = name.endswith(("/errors", "/chattering", "/errors/steady", "/chattering/steady"))
        if result.claim.steady_state and not combined:
            continue  # the per-metric t ≥ T₀ parts are in claims.json
        rows.append([f"`{name}`", result.claim.text, share_text(result.share),
                     not_usable_text(result.share), sweep.factors[name].sentence])
    lines += _table(["claim", "in words", "k/n = share [95 % CI]", "not usable",
                     "what decides it"], rows) + [""]
    ratios = [r for r in sweep.ratios if r.name.split("/")[1] in added
              and r.numerator[0] == "hostsmc" and r.metric == "rms_error_m"]
    if ratios:
        rows = []
        for ratio in ratios:
            interval = (f" [{format_number(ratio.ci95[0], 3)}, {format_number(ratio.ci95[1], 3)}]"
                        if ratio.ci95 else "")
            rows.append([ratio.text, str(len(ratio.values)),
                         format_number(ratio.median, 3) + interval])
        lines += ["Paired ratios, HOSTSMC over the baseline, same scenario and condition (below 1: "
                  "HOSTSMC's error is the smaller):", ""]
        lines += _table(["ratio", "scenarios", "median [95 % CI]"], rows) + [""]
    return lines


def _tuned_lines(tuned: Any, link: str) -> list[str]:
    from stsmc.pipeline.studies.tune.markdown import cell_text, versus_texts

    texts = versus_texts(tuned.controllers)
    if not texts:
        return ["The tune study tuned the paper's three only (add the baselines to "
                "`tune.controllers`).", ""]
    lines = [f"Each baseline's own design factors searched with the same budget as the paper's "
             f"three (section \"Tuned with the same budget\"; `{link}/claims.json`): HOSTSMC's "
             "front against the baseline's, and each claim at the matched trials over the whole "
             "range of budgets (the sampled setups).", ""]
    rows = [[texts[name], cell_text(tuned.claims[name])] for name in texts]
    return lines + _table(["claim over the sampled setups", "verdict (k/n at p10, p50, p90) or "
                           "k/n, exact 95 %"], rows) + [""]


def baselines_section_markdown(
    metrics: Mapping[str, Any],
    unavailable: Mapping[RunKey, str],
    *,
    sweep: Any = None,
    tuned: Any = None,
    sweep_link: str = "sweep",
    tune_link: str = "tune",
) -> list[str]:
    """The section's lines, or none when no source has a controller beside the paper's three."""
    from stsmc.pipeline.studies.sweep.claims import added_controllers

    single = added_in(metrics)
    in_sweep = [] if sweep is None else added_controllers(sweep.table.frame["controller"].unique())
    in_tune = [] if tuned is None else [c for c in tuned.controllers if c not in
                                        ("tsmc", "esmc", "hostsmc")]
    if not (single or in_sweep or in_tune):
        return []
    lines = ["## Against the textbook baselines", "", INTRO, "", "### Single run", ""]
    if single:
        rows = [[v.claim, f"**{v.outcome}**", v.details]
                for v in versus_verdicts(metrics, unavailable=unavailable)]
        lines += _table(["claim", "verdict", "numbers"], rows) + ["", UNUSABLE_RULE, ""]
    else:
        lines += ["The single run's logs have the paper's three only (`stsmc run -c "
                  "computed_torque -c boundary_layer` adds the baselines' logs).", ""]
    if sweep is not None:
        lines += ["### Over the scenario space", "", *_sweep_lines(sweep, sweep_link)]
    if tuned is not None:
        lines += ["### Tuned with the same budget", "", *_tuned_lines(tuned, tune_link)]
    names = ", ".join(CONTROLLER_LABELS[c] for c in dict.fromkeys([*single, *in_sweep, *in_tune]))
    lines += [f"Controllers compared here: {names}.", ""]
    return lines

