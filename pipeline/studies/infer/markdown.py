"""The report's section "What the paper's tables imply" from an inference's inference.json
(`inference_section_markdown`), with the calibration's point search placed in the posterior
(`calibration_markdown`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from stsmc.pipeline.studies.infer.tables import generation_label, number_text


def _probability_text(entry: Mapping[str, Any] | None) -> str:
    if not entry or entry["probability"] is None:
        return "— (decided on no particle)"
    low, high = entry["ci95"]
    return (f"{100 * entry['probability']:.0f} % ± {100 * entry['standard_error']:.0f} "
            f"[{100 * low:.0f}, {100 * high:.0f}] %")


def _fixed_text(entry: Mapping[str, Any] | None) -> str:
    if entry and entry.get("fixed_by_tables"):
        return " (fixed by the tables: it measures ε)"
    return ""


def _steps_text(entry: Mapping[str, Any] | None) -> str:
    if not entry:
        return "—"
    cells = ", ".join("—" if x["probability"] is None else f"{100 * x['probability']:.0f} %"
                      for x in entry["thresholds"])
    settled = {None: "", True: "; settled", False: "; not settled"}[entry["settled"]]
    return cells + settled


def _value_text(value: Any) -> str:
    return number_text(value, 3) if isinstance(value, float) else str(value)


def move_text(move: Mapping[str, Any], before: float | None) -> str:
    """The final population's resample-move in words (`moves.summary`)."""
    reached = move["moved_share"] >= move["target_share"]
    return (f"The last generation is a resample-move (method §13): the population before it, "
            f"n_eff {number_text(before, 3)}, resampled to {move['copies']} equally weighted "
            f"copies, each moved by ABC-MCMC at the same ε (a random walk of step "
            f"{move['step']:g} × the weighted covariance factor, the prior's ratio tested first, "
            f"then within ε): {move['sweeps']} sweeps, {move['simulated']} setups simulated, "
            f"{move['accepted']} moves accepted ({100 * move['acceptance_rate']:.1f} % of the "
            f"proposals); {100 * move['moved_share']:.1f} % of the copies moved at least once "
            + ("(the target, " if reached else "(short of the target ")
            + f"{100 * move['target_share']:g} %"
            + (")" if reached else f", at the cap of {move['max_sweeps']} sweeps)")
            + f", so {move['particles']} distinct particles weighted by multiplicity, n_eff "
            f"{move['effective_size']:.0f}.")


def inference_section_markdown(document: Mapping[str, Any], link: str) -> str:
    """The report's "What the paper's tables imply" section from inference.json."""
    from stsmc.pipeline.control.registry import label
    from stsmc.pipeline.studies.sweep.claims import PAPER_CLAIMS

    post, best, margins = document["posterior"], document["best"], document["marginals"]
    generations = document["generations"]
    identified = margins["identified"]
    factors = margins["factors"]
    stop = document["stop"]
    lengths = document.get("run_lengths", {}).get("posterior_s")
    prior = document["provenance"]["priors"].get("duration") or {}
    prior_text = (f"; the prior's {prior['low']:g}–{prior['high']:g} s" if "low" in prior else "")
    length_text = (f"runs of {lengths['q05']:.1f}–{lengths['q95']:.1f} s in the posterior (5–95 %, "
                   f"median {lengths['q50']:.1f} s, {lengths['min']:.1f}–{lengths['max']:.1f} s "
                   f"in all{prior_text})" if lengths else
                   f"runs of {document['provenance']['duration_s']:g} s")
    saved = document.get("runs_saved", 0)
    last = generations[-1]
    searched = next(r for r in reversed(generations) if not r.get("move"))  # the SMC's last
    inert = margins.get("inert", [])
    lines = [
        "## What the paper's tables imply",
        "",
        f"Which setups could the paper have used? ABC-SMC (pyabc, {len(generations)} generations of "
        f"{document['provenance']['population']} setups, {document['runs_spent']} runs, "
        f"{length_text}) treated the scenario space's distributions as the prior and the distance "
        f"to Tables 1–2 as the discrepancy. It stopped because **{stop['text']}** (the rule: "
        f"ε ≤ {stop['rule']['minimum_epsilon']:g}, ε falling less than "
        f"{100 * stop['rule']['epsilon_drop']:g} % a generation, {stop['rule']['max_generations']} "
        f"generations or {stop['rule']['budget_runs']} runs). The posterior's setups are within "
        f"ε = {number_text(post['epsilon'], 3)} of the tables (a typical cell within "
        f"×{math.exp(post['epsilon'] or 0.0):.2f}; median distance "
        f"{post['distance_quantiles']['q50']:.3f}; n_eff = {post['n_eff']:.0f}); the nearest is at "
        f"**{best['distance']:.3f}** ([best.yaml]({link}/best.yaml): `stsmc run --params "
        f"results/{link}/best.yaml` reruns it). "
        + (f"The tables identify {len(identified)} of the {len(factors)} factors — "
           f"{', '.join(identified)} — " if identified else "The tables identify none of the factors ")
        + f"({margins['criterion']}: D > {margins['threshold']:.3f}; "
        f"[marginals]({link}/figures/marginals.png), [inference.json]({link}/inference.json))"
        + (f"; {', '.join(inert)} cannot be: the distance does not depend on it (each of the "
           "paper's three has its own factor in the space)" if inert else "")
        + ".",
        "",
        f"Exact early rejection (a setup's runs HOSTSMC's first, stopped once its distance is "
        f"certain to exceed ε) saved {saved} runs; in the last generation of the search "
        f"({searched['generation']}) {searched['runs_saved']} of {6 * searched['evaluated']} "
        f"({100 * searched['runs_saved_share']:.0f} %) and "
        f"{100 * searched['saved_s_share']:.0f} % of the simulated seconds"
        + (f", in the resample-move {100 * last['runs_saved_share']:.0f} % of its runs (its "
           f"proposals lie in the posterior's support)" if last.get("move") else "")
        + f" ([generations]({link}/tables/generations.md)).",
        "",
        "| generation | ε | acceptance rate | runs | runs saved | wall |",
        "|---|---|---|---|---|---|",
    ]
    for r in generations:
        epsilon = "any finished" if r["epsilon"] is None else f"{r['epsilon']:.3f}"
        wall = "—" if r.get("wall_s") is None else f"{r['wall_s'] / 60:.1f} min"
        lines.append(f"| {generation_label(r)} | {epsilon} | {r['acceptance_rate']:.3f} | "
                     f"{r['runs']} | {r['runs_saved']} | {wall} |")
    lines.append("")
    move = last.get("move")
    if move:
        lines += [move_text(move, generations[-2]["n_eff"] if len(generations) > 1 else None), ""]
    if identified:
        lines += ["| factor | prior | posterior |", "|---|---|---|"]
        for name in identified:
            entry = factors[name]
            if entry["prior"]["distribution"] == "choice":
                lines.append(f"| {name} | each {entry['prior_probability']:.2f} | "
                             + ", ".join(f"{k}: {v:.2f}" for k, v in entry["posterior"].items()) + " |")
            else:
                q, p = entry["prior_quantiles"], entry["posterior_quantiles"]
                lines.append(f"| {name} | {number_text(q['q50'])} [{number_text(q['q05'])}, {number_text(q['q95'])}] | "
                             f"{number_text(p['q50'])} [{number_text(p['q05'])}, {number_text(p['q95'])}] |")
        lines += ["", "(median [5 %, 95 %]; a choice: each value's probability)", ""]
    tightening = document.get("claims_as_epsilon_tightens") or {"claims": {}, "thresholds": []}
    limits = ", ".join(f"{x:.3f}" for x in tightening["thresholds"])
    lines += [
        "Given those setups, how likely is each claim? The weighted share of the posterior's "
        "setups where it holds, ± its Monte Carlo standard error with n_eff draws and a Wilson 95 % "
        "interval; a claim that is a function of the 12 cells the distance reads is fixed by the "
        "tables (its P → 1 as ε → 0 whatever the model, method §13), the others are given at the "
        f"distance thresholds {limits} over the final population "
        f"([figure]({link}/figures/claims_as_epsilon_tightens.png), "
        f"[table]({link}/tables/claims_as_epsilon_tightens.md)):",
        "",
        "| claim | P(claim holds given the paper's tables) | P as the threshold tightens |",
        "|---|---|---|",
    ]
    claims = document["claims"]
    steps = tightening["claims"]
    for name, (_, text) in PAPER_CLAIMS.items():
        for suffix, words in (("", ""), ("/steady", ", t ≥ T₀")):
            key = name + suffix
            if key in claims:
                lines.append(f"| {text}{words}{_fixed_text(claims.get(key))} | "
                             f"{_probability_text(claims.get(key))} | {_steps_text(steps.get(key))} |")
    for other in document["provenance"]["versus"]:
        for group, words in (("errors", "RMS and average error"), ("chattering", "chattering")):
            key = f"versus/{other}/{group}"
            lines.append(f"| HOSTSMC < {label(other)}: {words}, both conditions | "
                         f"{_probability_text(claims.get(key))} | {_steps_text(steps.get(key))} |")
    calibration = document.get("calibration")
    if calibration and "not_comparable" in calibration:
        lines += ["", f"The point search is not placed in the posterior: "
                      f"{calibration['not_comparable']}."]
    elif calibration:
        lines += ["", *calibration_markdown(calibration, best, factors, post)]
    from stsmc.pipeline.studies.calibrate.markdown import cell_words

    resisting = ", ".join(f"{cell_words(c)} (ours/paper {best['cells'][c]['ratio']:.2f})"
                          for c in best["resisting_cells"])
    lines += ["", f"The cells that resist most at the best setup: {resisting}; its error-shape "
              f"floor (calibration.json's `error_shape`) is "
              f"{best['error_shape']['distance_floor']:.2f}. Every claim's part "
              f"is in [claims]({link}/tables/claims.md); ε per generation in "
              f"[generations]({link}/tables/generations.md)."]
    return "\n".join(lines)


def calibration_markdown(calibration: Mapping[str, Any], best: Mapping[str, Any],
                         factors: Mapping[str, Any], post: Mapping[str, Any]) -> list[str]:
    """The point search's best and the posterior's best side by side, and where the first
    lies in the posterior."""
    nearest = calibration["nearest_particle"]
    inside = calibration["within_epsilon"]
    level = calibration["identified_level"]
    lines = [
        f"The point search and the posterior. The calibration's best setup (its search's trial "
        f"{calibration['trial']}, the same space and noise) is at "
        f"**{calibration['distance']:.3f}**, the posterior's best at **{best['distance']:.3f}** "
        f"(the nearest of the calibration's {calibration['setups']} setups, a sample round its "
        f"best, at {calibration['nearest_setup']['distance']:.3f}). "
        + ("It is within the posterior's ε, so inside the ABC posterior's support (the prior "
           "restricted to distance ≤ ε)" if inside else "It is not within the posterior's ε")
        + f"; {calibration['setups_within_epsilon']} of the calibration's setups are within ε "
        f"and {calibration['setups_within_posterior_best']} nearer the paper than the "
        f"posterior's best. Its nearest particle is {nearest['rms_gap_u']:.3f} away in the unit "
        f"cube (RMS over the coordinates), the particles' own nearest neighbours a median "
        f"{nearest['particles_nearest_neighbour_rms_gap_u']:.3f}"
        + (f"; over the identified factors it lies where the posterior's density leaves "
           f"{100 * level:.0f} % of the weight below it (0 %: outside the bulk)"
           if level is not None else "")
        + ". Each factor (posterior: median [5 %, 95 %]; CDF and density ÷ prior: the "
          "posterior's at the calibration's value):",
        "",
        "| factor | calibration's best | posterior's best | posterior | CDF there | density ÷ prior |",
        "|---|---|---|---|---|---|",
    ]
    best_values = {**best.get("factors", {}), **best.get("directions", {})}
    for name, entry in calibration["factors"].items():
        margin = factors.get(name, {})
        if margin.get("prior", {}).get("distribution") == "choice":
            summary = ", ".join(f"{k}: {v:.2f}" for k, v in margin["posterior"].items())
        elif margin:
            p = margin["posterior_quantiles"]
            summary = f"{number_text(p['q50'])} [{number_text(p['q05'])}, {number_text(p['q95'])}]"
        else:
            summary = "—"
        mark = " (identified)" if entry["identified"] else ""
        lines.append(f"| {name}{mark} | {_value_text(entry['value'])} | "
                     f"{_value_text(best_values.get(name, '—'))} | {summary} | "
                     f"{entry['posterior_cdf']:.2f} | {entry['density_ratio']:.2f} |")
    return lines
