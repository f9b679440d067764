"""The report's section "Nearest the paper" from a calibration's calibration.json and claims.json
(`calibration_section_markdown`); a cell of Tables 1–2 in words (`cell_words`, the inference's
section's too)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from stsmc.pipeline.analysis import paper
from stsmc.pipeline.studies.calibrate.analysis import SETS

SPACES = {  # calibrate.space in words
    "sweep": "the sweep's space",
    "infer": "the inference's space (the sweep's factors widened by infer.priors: method §13's "
             "mechanisms)",
}


def _share_text(entry: Mapping[str, Any] | None) -> str:
    if not entry or not entry["n"]:
        return "0/0 (no usable setup)"
    low, high = entry["ci95"]
    return f"{entry['k']}/{entry['n']} = {100 * entry['share']:.0f} % [{100 * low:.0f}, {100 * high:.0f}] %"


def calibration_section_markdown(document: Mapping[str, Any], link: str) -> str:
    """The report's "Nearest the paper" section from calibration.json (and claims.json)."""
    from stsmc.pipeline.report.common import CONTROLLER_LABELS
    from stsmc.pipeline.studies.sweep.claims import PAPER_CLAIMS

    best, provenance = document["best"], document["provenance"]
    sweep = document.get("sweep_best")
    compared = (f"; the best of the sweep's setups was at {sweep['distance']:.2f} (scenario "
                f"{sweep['scenario']})" if sweep else "")
    lines = [
        "## Nearest the paper",
        "",
        f"Can any setup give the paper's numbers? A seeded search ({provenance['sampler'].upper()}, "
        f"{document['trials_used']} setups, {provenance['warm_start']} of them the sweep's nearest; "
        f"{provenance['duration_s']:g} s runs) over {SPACES[provenance.get('space', 'sweep')]}, "
        f"{len(provenance['dimensions'])} dimensions: the scenario space's factors, the design factors "
        f"and the initial error's direction minimised the distance to Tables 1–2 (RMS over the 12 "
        f"cells of ln(ours/paper), method §10). The nearest setup is at **{best['distance']:.3f}** "
        f"(a typical cell within ×{math.exp(best['distance']):.2f}, the worst ×"
        f"{best['worst_cell_factor']:.2f}){compared}. "
        f"[calibration.json]({link}/calibration.json), [best.yaml]({link}/best.yaml) "
        f"(`stsmc run --params results/{link}/best.yaml` reruns it), "
        f"[distance by trial]({link}/figures/distance_by_trial.png).",
        "",
        f"The setup: {best['setup']}.",
        "",
        "| controller | condition | RMS e_p: paper [m] | calibrated [m] | ratio | average e_p: paper [m] "
        "| calibrated [m] | ratio |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for controller in ("tsmc", "esmc", "hostsmc"):
        for condition in ("certain", "uncertain"):
            rms = best["cells"][f"rms_error_m/{controller}/{condition}"]
            avg = best["cells"][f"average_error_m/{controller}/{condition}"]
            lines.append(
                f"| {CONTROLLER_LABELS[controller]} ({paper.PAPER_CONTROLLER_NAMES[controller]}) "
                f"| {condition} | {rms['paper']:.5f} | {rms['ours']:.5f} | {rms['ratio']:.2f} "
                f"| {avg['paper']:.5f} | {avg['ours']:.5f} | {avg['ratio']:.2f} |")
    resisting = ", ".join(f"{cell_words(c)} (ours/paper {best['cells'][c]['ratio']:.2f})"
                          for c in best["resisting_cells"])
    shape = best["error_shape"]
    ratios = shape["rms_over_average"].values()
    paper_shape = [r["paper"] for r in ratios]
    our_shape = [r["ours"] for r in ratios]
    near, around = document["near_paper"], document["around"]
    claims = document["claims"]
    lines += [
        "",
        f"The cells that resist most: {resisting}. e_p(t) of the calibrated setup: "
        f"[certain]({link}/figures/position_error_certain.png), "
        f"[uncertain]({link}/figures/position_error_uncertain.png) (like the paper's Figures 8 "
        "and 11).",
        "",
        f"What resists is the error's shape, not its size: the paper's RMS/average of e_p is "
        f"{min(paper_shape):.2f}–{max(paper_shape):.2f} per run — an error nearly constant over "
        f"the run — while the calibrated setup's is {min(our_shape):.2f}–{max(our_shape):.2f}, "
        "an error made in the reaching phase and decaying after it. No scale of the error moves "
        "that ratio, and it alone keeps this setup at a distance of at least "
        f"{shape['distance_floor']:.2f} (each run's two cells can at best split the gap; "
        "calibration.json's `error_shape`).",
        "",
        f"The paper's claims near the paper — over the {near['setups']} evaluated setups within "
        f"{near['distance']:g} of Tables 1–2, and over {around['setups']} setups sampled round the "
        f"best (a box of half-width {around['radius']:g} in the factors' unit cube; their median "
        f"distance {_fmt(around['median_distance'])}) — k/n with exact 95 % intervals "
        f"([claims.json]({link}/claims.json)):",
        "",
        "| claim | within the distance | round the best |",
        "|---|---|---|",
    ]
    from stsmc.pipeline.analysis.definitions import claim_named, fixed_by_tables

    fixed = [name for name in PAPER_CLAIMS if fixed_by_tables(claim_named(name))]
    for name, (_, text) in PAPER_CLAIMS.items():
        cells = [_share_text((claims.get(s) or {}).get(name)) for s in SETS]
        mark = " (fixed by the tables)" if name in fixed else ""
        lines.append(f"| {text}{mark} | {cells[0]} | {cells[1]} |")
    lines += ["", "Setups within the distance come mostly from the search's last batches, so they "
              "are not independent samples: the intervals say how many, not how typical."]
    if fixed:
        lines += ["", "A claim *fixed by the tables* is a function of the 12 cells the distance "
                  "reads, which the paper's own numbers satisfy: near the paper its share "
                  "measures how near the setups are, not the claim (method §13), and report.md's "
                  "first table leaves it out of the verdict."]
    return "\n".join(lines)


def cell_words(cell: str) -> str:
    """"rms_error_m/hostsmc/uncertain" → "RMS e_p HOSTSMC uncertain"."""
    from stsmc.pipeline.report.common import CONTROLLER_LABELS

    metric, controller, condition = cell.split("/")
    kind = {"rms_error_m": "RMS", "average_error_m": "average"}[metric]
    return f"{kind} e_p {CONTROLLER_LABELS[controller]} {condition}"


def _fmt(value: float | None) -> str:
    return "—" if value is None else f"{value:.2f}"
