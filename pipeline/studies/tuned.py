"""What the tuned controllers say (SPEC §9): claims over trials.parquet, the fronts' figures,
report.md's "Tuned with the same budget".

Per setup, on the uncertain condition, each controller's T tuned trials give a Pareto front
(RMS e_p vs τ total variation, both minimised; `fronts.py`). The claims, decided per setup:

- `tuned/dominates/<a>><b>`: a's front dominates b's (every point of b weakly dominated by one
  of a, one strictly), each ordered pair;
- `tuned/ranking/rms_error_m/matched_tv`: at a common chattering budget — the median τ total
  variation over all the setup's tuned trials of the three — the lowest RMS each controller
  reaches within it ranks HOSTSMC < ESMC < TSMC;
- `tuned/ranking/torque_total_variation_nm_per_s/matched_rms`: its dual — at a common RMS
  budget (the median RMS e_p over all the setup's tuned trials of the three), the lowest τ
  total variation each reaches within it ranks HOSTSMC < ESMC < TSMC;
- `tuned/insensitivity/hostsmc/rms_error_m`: HOSTSMC's point of that ranking (a front point),
  run again certain: |RMS uncertain / RMS certain − 1| < 5 %;
- against each controller b beside the paper's three, in both directions:
  `tuned/versus/hostsmc>b/dominates` and `tuned/versus/b>hostsmc/dominates` (whose front
  dominates whose), `tuned/versus/hostsmc<b/rms_error_m/matched_tv` (the lower RMS within the
  chattering budget) and `tuned/versus/hostsmc<b/torque_total_variation_nm_per_s/matched_rms`
  (the lower chattering within the RMS budget).

Over the setups: k/n with exact (Clopper–Pearson) intervals, as over the sweep. One rule for
runs that did not finish, the same as the single run's and the sweep's claims: a run that
diverged is worse than any finished one (+∞ on every metric); a setup is not usable for a claim
only where what it needs is missing (no finite chattering budget, no certain re-run).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stsmc.pipeline.studies.claims import Share, share_of
from stsmc.pipeline.studies.fronts import (
    best_within,
    calmest_within,
    front_dominates,
    front_mask,
    objectives,
)
from stsmc.pipeline.studies.tune import OBJECTIVES, RULE_TRIAL

ORDER = ("hostsmc", "esmc", "tsmc")  # the paper's ranking, best first
PAPER = ("tsmc", "esmc", "hostsmc")
THRESHOLD = 0.05  # nearly insensitive: |uncertain/certain − 1| < 5 % (as the single run's claim)


class _Lookup(dict):
    def __init__(self, values, fallback):
        super().__init__(values)
        self.fallback = fallback

    def __missing__(self, name):
        return self.fallback(name)


def _label(name: str) -> str:
    from stsmc.pipeline.controllers.registry import label

    return label(name)


LABELS = _Lookup({"tsmc": "TSMC", "esmc": "ESMC", "hostsmc": "HOSTSMC"}, _label)
COLORS = _Lookup({"tsmc": "tab:red", "esmc": "tab:blue", "hostsmc": "tab:green",
                  "computed_torque": "tab:purple", "boundary_layer": "tab:orange"},
                 lambda name: "tab:gray")


def _points(frame, controller: str) -> tuple[np.ndarray, Any]:
    rows = frame[(frame.controller == controller) & (frame.condition == "uncertain")
                 & (frame.trial != RULE_TRIAL)].sort_values("trial")
    finished = (rows.status == "ok").to_numpy()
    values = rows[list(OBJECTIVES)].to_numpy(dtype=float, copy=True) if len(rows) else np.zeros((0, 2))
    values[~finished] = math.inf  # a diverged or failed trial: +∞
    return objectives(values), rows


@dataclass
class SetupDecision:
    setup: str
    dominates: dict[str, bool]  # "a>b"
    budget: float | None  # the matched τ total variation [N·m/s]
    best: dict[str, float]  # lowest RMS within the budget, per controller [m]
    best_trial: dict[str, int | None]
    ranking: bool | None
    insensitivity: bool | None
    hostsmc_ratio: float | None  # RMS uncertain / certain at HOSTSMC's matched point
    versus: dict[str, bool | None] = None  # added controller → HOSTSMC's best < its best (budget)
    rms_budget: float | None = None  # the matched RMS e_p [m] (the dual)
    calmest: dict[str, float] = None  # lowest τ total variation within it, per controller [N·m/s]
    calm_ranking: bool | None = None  # HOSTSMC < ESMC < TSMC on that
    calmer: dict[str, bool | None] = None  # added controller → HOSTSMC's calmest < its calmest


def decide_setup(frame, setup: str, controllers: Sequence[str]) -> SetupDecision:
    """The paper's claims among its three (`controllers` ∩ PAPER; the budget is theirs), and
    HOSTSMC against each added controller: its front dominates theirs, and its lowest RMS at
    the same budget is lower."""
    rows = frame[frame.setup == setup]
    points = {c: _points(rows, c) for c in controllers}
    fronts = {c: p[front_mask(p)] if len(p) else p for c, (p, _) in points.items()}
    paper = [c for c in controllers if c in PAPER]
    added = [c for c in controllers if c not in PAPER]
    dominance = {f"{a}>{b}": front_dominates(fronts[a], fronts[b])
                 for a in paper for b in paper if a != b}
    if "hostsmc" in points:
        dominance |= {f"hostsmc>{b}": front_dominates(fronts["hostsmc"], fronts[b]) for b in added}
        dominance |= {f"{b}>hostsmc": front_dominates(fronts[b], fronts["hostsmc"]) for b in added}
    tv = (np.concatenate([points[c][0][:, 1] for c in paper]) if paper else np.zeros(0))
    tv = tv[np.isfinite(tv)]
    budget = float(np.median(tv)) if tv.size else None
    best, best_trial = {}, {}
    for c, (p, trial_rows) in points.items():
        if budget is None:
            best[c], best_trial[c] = math.inf, None
            continue
        best[c] = best_within(p, budget)
        inside = np.flatnonzero((p[:, 1] <= budget) & (p[:, 0] == best[c]))
        best_trial[c] = int(trial_rows.trial.to_numpy()[inside[0]]) if inside.size else None
    ranking = None
    if budget is not None and all(c in best for c in ORDER):
        ranking = bool(best["hostsmc"] < best["esmc"] < best["tsmc"])
    insensitivity, ratio = None, None
    trial = best_trial.get("hostsmc")
    if trial is not None:
        pair = rows[(rows.controller == "hostsmc") & (rows.trial == trial)]
        uncertain = pair[pair.condition == "uncertain"]
        certain = pair[pair.condition == "certain"]
        if len(certain) and len(uncertain):
            if certain.status.iloc[0] != "ok":  # diverged when certain: not insensitive
                insensitivity, ratio = False, math.inf
            else:
                value = float(certain.rms_error_m.iloc[0])
                if math.isfinite(value) and value > 0:
                    ratio = float(uncertain.rms_error_m.iloc[0]) / value
                    insensitivity = abs(ratio - 1.0) < THRESHOLD
    versus = {b: (None if budget is None or "hostsmc" not in best
                  else bool(best["hostsmc"] < best[b])) for b in added}
    # the dual: a common RMS budget, the least chattering within it
    rms = (np.concatenate([points[c][0][:, 0] for c in paper]) if paper else np.zeros(0))
    rms = rms[np.isfinite(rms)]
    rms_budget = float(np.median(rms)) if rms.size else None
    calmest = {c: (math.inf if rms_budget is None else calmest_within(p, rms_budget))
               for c, (p, _) in points.items()}
    calm_ranking = None
    if rms_budget is not None and all(c in calmest for c in ORDER):
        calm_ranking = bool(calmest["hostsmc"] < calmest["esmc"] < calmest["tsmc"])
    calmer = {b: (None if rms_budget is None or "hostsmc" not in calmest
                  else bool(calmest["hostsmc"] < calmest[b])) for b in added}
    return SetupDecision(setup, dominance, budget, best, best_trial, ranking, insensitivity, ratio,
                         versus, rms_budget, calmest, calm_ranking, calmer)


@dataclass
class TunedAnalysis:
    setups: list[str]
    controllers: list[str]
    decisions: list[SetupDecision]
    claims: dict[str, Share]
    metadata: dict[str, Any]


def claim_texts(controllers: Sequence[str]) -> dict[str, str]:
    paper = [c for c in controllers if c in PAPER]
    texts = {f"tuned/dominates/{a}>{b}": f"{LABELS[a]}'s front dominates {LABELS[b]}'s"
             for a in paper for b in paper if a != b}
    texts["tuned/ranking/rms_error_m/matched_tv"] = (
        "HOSTSMC < ESMC < TSMC on RMS e_p at a matched chattering budget")
    texts["tuned/ranking/torque_total_variation_nm_per_s/matched_rms"] = (
        "HOSTSMC < ESMC < TSMC on τ total variation at a matched RMS e_p budget")
    texts["tuned/insensitivity/hostsmc/rms_error_m"] = (
        "HOSTSMC nearly insensitive (±5 %) at that point, RMS e_p")
    texts.update(versus_texts(controllers))
    return texts


def versus_texts(controllers: Sequence[str]) -> dict[str, str]:
    """HOSTSMC against each controller beside the paper's three (SPEC §11)."""
    texts = {}
    for b in (c for c in controllers if c not in PAPER):
        texts[f"tuned/versus/hostsmc>{b}/dominates"] = f"HOSTSMC's front dominates {LABELS[b]}'s"
        texts[f"tuned/versus/{b}>hostsmc/dominates"] = f"{LABELS[b]}'s front dominates HOSTSMC's"
        texts[f"tuned/versus/hostsmc<{b}/rms_error_m/matched_tv"] = (
            f"HOSTSMC < {LABELS[b]} on RMS e_p at the matched chattering budget")
        texts[f"tuned/versus/hostsmc<{b}/torque_total_variation_nm_per_s/matched_rms"] = (
            f"HOSTSMC < {LABELS[b]} on τ total variation at the matched RMS e_p budget")
    return texts


def analyse(frame, metadata: Mapping[str, Any]) -> TunedAnalysis:
    from stsmc.pipeline.studies.claims import added_controllers

    setups = list(metadata["setups"])
    present = set(frame.controller)
    controllers = [c for c in PAPER if c in present] + added_controllers(present)
    decisions = [decide_setup(frame, setup, controllers) for setup in setups]
    claims: dict[str, Share] = {}
    for name in claim_texts(controllers):
        if name.startswith("tuned/versus/"):
            pair = name.split("/")[2]
            if name.endswith("/dominates"):
                per = {i: d.dominates.get(pair) for i, d in enumerate(decisions)}
            elif name.endswith("/matched_rms"):
                other = pair.removeprefix("hostsmc<")
                per = {i: d.calmer.get(other) for i, d in enumerate(decisions)}
            else:
                other = pair.removeprefix("hostsmc<")
                per = {i: d.versus.get(other) for i, d in enumerate(decisions)}
            missing = sum(v is None for v in per.values())
        elif name.startswith("tuned/dominates/"):
            per = {i: d.dominates[name.removeprefix("tuned/dominates/")] for i, d in enumerate(decisions)}
            missing = 0
        elif name.endswith("/matched_rms"):
            per = {i: d.calm_ranking for i, d in enumerate(decisions)}
            missing = sum(v is None for v in per.values())
        elif name.startswith("tuned/ranking/"):
            per = {i: d.ranking for i, d in enumerate(decisions)}
            missing = sum(v is None for v in per.values())
        else:
            per = {i: d.insensitivity for i, d in enumerate(decisions)}
            missing = sum(v is None for v in per.values())
        claims[name] = share_of(per, {"missing": missing})
    return TunedAnalysis(setups, controllers, decisions, claims, dict(metadata))


def _number(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


def claims_document(analysis: TunedAnalysis) -> dict[str, Any]:
    texts = claim_texts(analysis.controllers)
    return {
        "claims": {name: {"text": texts[name], "k": s.k, "n": s.n, "share": s.share,
                          "ci95": list(s.ci95) if s.ci95 else None, "not_usable": s.excluded}
                   for name, s in analysis.claims.items()},
        "setups": {d.setup: {"dominates": d.dominates, "matched_tv_budget": _number(d.budget),
                             "best_rms_within_budget_m": {c: _number(v) for c, v in d.best.items()},
                             "best_trial": d.best_trial, "ranking": d.ranking,
                             "hostsmc_better_at_budget": d.versus,
                             "matched_rms_budget_m": _number(d.rms_budget),
                             "least_tv_within_rms_budget_nm_per_s": {
                                 c: _number(v) for c, v in (d.calmest or {}).items()},
                             "calm_ranking": d.calm_ranking,
                             "hostsmc_calmer_at_rms_budget": d.calmer,
                             "insensitivity": d.insensitivity,
                             "hostsmc_uncertain_over_certain": _number(d.hostsmc_ratio)}
                   for d in analysis.decisions},
        "methods": {"sampler": "Optuna TPE, multi-objective, multivariate, constant liar; "
                               "batch-synchronous ask-and-tell, seeded per setup, controller, batch",
                    "objectives": list(OBJECTIVES), "condition": "uncertain",
                    "interval": "Clopper–Pearson exact 95 %",
                    "unusable_runs": "a diverged run is worse than any finished one (+∞)"},
        "provenance": analysis.metadata,
    }


def write_front_figures(frame, analysis: TunedAnalysis, folder: Path) -> list[Path]:
    """One PNG per setup: the controllers' trials and fronts, RMS e_p vs τ total variation (log
    axes), each rule-designed point marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for decision in analysis.decisions:
        rows = frame[frame.setup == decision.setup]
        figure, axis = plt.subplots(figsize=(6.4, 4.6))
        for c in analysis.controllers:
            points, _ = _points(rows, c)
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
        if decision.budget is not None:
            axis.axvline(decision.budget, color="grey", lw=0.8, ls="--",
                         label="matched chattering budget")
        if decision.rms_budget is not None:
            axis.axhline(decision.rms_budget * 1e3, color="grey", lw=0.8, ls=":",
                         label="matched RMS budget")
        axis.set_xscale("log")
        axis.set_yscale("log")
        axis.set_xlabel("τ total variation [N·m/s] (chattering)")
        axis.set_ylabel("RMS e_p, whole run [mm]")
        axis.set_title(f"Tuned with the same budget — setup {decision.setup} (★ rule-designed)")
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=8)
        figure.tight_layout()
        path = folder / f"front-{decision.setup}.png"
        figure.savefig(path, dpi=110)
        plt.close(figure)
        paths.append(path)
    return paths


def _share_text(share: Share) -> str:
    if share.n == 0:
        return "not decided (no usable setup)"
    low, high = share.ci95
    return f"{share.k}/{share.n} = {100 * share.share:.0f} % [{100 * low:.1f}, {100 * high:.1f}] %"


def tuned_section_markdown(analysis: TunedAnalysis, link: str) -> str:
    """report.md's "Tuned with the same budget"; `link` is the tune folder relative to it."""
    meta = analysis.metadata
    texts = claim_texts(analysis.controllers)
    lines = [
        "## Tuned with the same budget",
        "",
        f"Each controller's own design factors (α, its margins, μ, HOSTSMC's rule; ranges of "
        f"`sweep.factors`) searched with the same budget — {meta['trials']} trials per controller "
        f"and setup, the same seeded sampler (Optuna's multi-objective TPE) and the same two "
        f"objectives on the uncertain condition: RMS e_p (whole run) and τ total variation — on "
        f"{len(analysis.setups)} setups ({', '.join(analysis.setups)}), {meta['duration_s']:g} s "
        f"runs (SPEC §9). A diverged trial counts as infinitely bad, never dropped. "
        f"Trials: [`{link}/trials.parquet`]({link}/trials.parquet); claims: "
        f"[`{link}/claims.json`]({link}/claims.json).",
        "",
        "| claim over the setups | holds in (k/n, exact 95 %) |",
        "|---|---|",
    ]
    for name, share in analysis.claims.items():
        if name.startswith("tuned/versus/"):  # report.md's "Against the textbook baselines"
            continue
        lines.append(f"| {texts[name]} | {_share_text(share)} |")
    lines += ["", "| setup | matched budget [N·m/s] | best RMS within it, TSMC / ESMC / HOSTSMC [mm] "
              "| ranking | HOSTSMC unc./cert. |", "|---|---|---|---|---|"]
    for d in analysis.decisions:
        best = " / ".join("—" if not math.isfinite(d.best.get(c, math.inf)) else
                          f"{1e3 * d.best[c]:.3f}" for c in ("tsmc", "esmc", "hostsmc"))
        ratio = "—" if d.hostsmc_ratio is None else f"{d.hostsmc_ratio:.3f}"
        budget = "—" if d.budget is None else f"{d.budget:,.0f}".replace(",", " ")
        lines.append(f"| {d.setup} | {budget} | {best} | "
                     f"{'holds' if d.ranking else 'fails' if d.ranking is False else '—'} | {ratio} |")
    lines += [""]
    for d in analysis.decisions:
        lines.append(f"![fronts, setup {d.setup}]({link}/figures/front-{d.setup}.png)")
    lines.append("")
    return "\n".join(lines)


TUNED_OWNED_ENTRIES = ("claims.json", "figures")


def write_tuned(trials_path: Path, out_dir: Path) -> dict[str, Any]:
    """claims.json and figures/ of a tune study into `out_dir` (staged, then swapped in; the
    trials table is left alone); returns claims.json's content."""
    from stsmc.pipeline.metrics import write_metrics_json
    from stsmc.pipeline.report.install import install_entries, staging
    from stsmc.pipeline.studies.tune import read_trials

    frame, metadata = read_trials(trials_path)
    analysis = analyse(frame, metadata)
    document = claims_document(analysis)
    out_dir = Path(out_dir)
    with staging(out_dir) as folder:
        write_metrics_json(document, folder / "claims.json")
        write_front_figures(frame, analysis, folder / "figures")
        install_entries(folder, out_dir, TUNED_OWNED_ENTRIES)
    return document
