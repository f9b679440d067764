"""What an inference says (`infer.py`'s history.db and runs.parquet → DIR/inference.json,
posterior.parquet, best.yaml, tables/, figures/), and its report section "What the paper's tables
imply". Everything here is made from those two files alone (`stsmc infer --analyse-only`).

The posterior is the last stored generation: its particles (setups) with pyabc's importance
weights w (Σw = 1), all within that generation's ε of Tables 1–2. Its effective sample size is
n_eff = (Σw)²/Σw².

Which factors the tables identify. In the unit cube every factor's prior is uniform, so a
factor's posterior marginal is compared with its prior by the weighted Kolmogorov–Smirnov
distance D = sup_u |F_w(u) − u| (F_w: the weighted empirical distribution of the particles'
coordinate; for a choice factor, and the initial error's sign, the supremum over its bins'
edges, i.e. the KS distance of its values). A factor is identified when D exceeds the
one-sample KS test's 95 % critical value at n_eff, KS_CRITICAL/√n_eff (KS_CRITICAL = 1.358:
√(ln(2/0.05)/2), the asymptotic one): its posterior differs from its prior by more than a
sample of n_eff prior draws would by chance. SMC particles are not independent draws (they
descend from resampled parents), so read it as a screening threshold, with D itself beside it.

The best setup is the posterior's particle nearest the paper (smallest distance, ties: the
first proposed). best.yaml is its complete parameter file (`calibrate.best_params`, as the
calibration writes its own); its six runs are run again here, in this process, on Drake
(`calibrated.rerun`), and every cell must equal the particle's to `calibrated.REPRODUCE_RTOL`
(the calibration's check; bit-identical on the machine that ran the inference), else nothing
is written. The largest relative difference found is recorded.

Each claim's posterior probability is the weighted share of the particles where it holds,
among those where it is decided (`claims.decide_over_sweep`: the sweep's rule, the single-run
verdicts' own): P = Σ_{holds} w / Σ_{decided} w. Its Monte Carlo error treats the weighted
sample as n_eff independent draws (n_eff over the decided particles): standard error
√(P(1 − P)/n_eff) and a Wilson 95 % interval at n = n_eff; the weight of the particles where
it is not decided (a run diverged) is reported beside it. The claims are the paper's three,
their parts, and HOSTSMC against each controller of infer.versus (`claims.claim_catalogue`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stsmc.pipeline.analysis import paper
from stsmc.pipeline.config import Params
from stsmc.pipeline.studies.calibrate.analysis import plain_value
from stsmc.pipeline.studies.calibrate.run import COORDINATE_PREFIX, DIRECTIONS
from stsmc.pipeline.studies.engine import StudyError
from stsmc.pipeline.studies.infer.run import (
    HISTORY_FILE,
    RUNS_FILE,
    RUNS_PER_SETUP,
    params_identity,
    read_runs,
    study_params,
)
from stsmc.pipeline.studies.infer.weighted import (
    KS_CRITICAL,
    effective_size,
    ks_distance,
    weighted_quantiles,
    wilson,
)

SUMMARY_FILE = "inference.json"
POSTERIOR_FILE = "posterior.parquet"
BEST_FILE = "best.yaml"
OWNED_ENTRIES = (SUMMARY_FILE, POSTERIOR_FILE, BEST_FILE, "tables", "figures")
MARGINAL_BINS = 10  # bins of a numeric factor's marginal, equal in the unit cube (prior: 1/10 each)
SIGNS = ("−", "+")  # the initial error's direction on a joint: coordinate < ½, ≥ ½
REPORT_CLAIMS = ("paper/error_ranking", "paper/hostsmc_insensitivity", "paper/chattering_ranking")


# --------------------------------------------------------------------------------- reading


def open_history(path: Path):
    """The pyabc History of an inference's database, read-only in use; one line if it is not a
    readable history of `stsmc infer`."""
    import pyabc

    from stsmc.pipeline.studies.infer.history import database_url, read_identity

    path = Path(path)
    if not path.is_file():
        raise StudyError(f"{path}: no inference history (run `stsmc infer`)")
    if read_identity(path) is None:
        raise StudyError(f"{path}: not a history of `stsmc infer` (no stsmc_identity table)")
    try:
        return pyabc.History(database_url(path), create=False)
    except Exception as exc:  # sqlalchemy's / pyabc's errors for a broken file vary
        from stsmc.pipeline.studies.infer.history import damaged

        raise damaged(path, exc) from None



def posterior_frame(history, runs, dimensions: Sequence[str], factors: Sequence[str]):
    """The last generation's particles, by proposal key: key, weight, distance, coordinates,
    factor values and the per-joint initial error (from their runs), the 12 cells."""
    import pandas as pd
    from scipy.special import ndtr

    from stsmc.pipeline.interfaces import PAPER_CONTROLLER_NAMES
    from stsmc.pipeline.studies.calibrate.run import cell_column, evaluated
    from stsmc.pipeline.studies.sweep.claims import PAPER_CELLS

    t = int(history.max_t)
    population = history.get_population(t)
    paper_runs = runs[runs["controller"].isin(PAPER_CONTROLLER_NAMES)]
    by_key = {int(key): rows.reset_index(drop=True)
              for key, rows in paper_runs.groupby("scenario", sort=True)}
    empty = paper_runs.iloc[:0]
    rows = []
    for particle in population.particles:
        key = int(particle.sum_stat["key"])
        # the history holds the probit coordinates z; the setup is at u = Φ(z) (abc_smc)
        coordinates = {n: float(ndtr(particle.parameter[n])) for n in dimensions}
        frame = by_key.get(key, empty)
        if len(frame) != RUNS_PER_SETUP:
            raise StudyError(f"runs.parquet: particle {key} has {len(frame)} of its six runs: run "
                             "`stsmc infer --resume`")
        entry = evaluated(key, "inference", coordinates, frame)
        if entry.distance != float(particle.distance):
            raise StudyError(f"runs.parquet: particle {key}'s runs give distance {entry.distance!r}, "
                             f"the history {float(particle.distance)!r}: not this inference's runs")
        first = frame.iloc[0]
        row = {"key": key, "generation": t, "weight": float(particle.weight),
               "distance": entry.distance}
        row.update({f"{COORDINATE_PREFIX}{n}": v for n, v in coordinates.items()})
        row.update({name: plain_value(first[name]) for name in factors})
        row.update({f"initial_error_j{j + 1}": float(first[f"initial_error_j{j + 1}"])
                    for j in range(6)})
        row["max_step_s"] = float(first["max_step_s"])
        row.update({cell_column(c): entry.cells.get(c, math.nan) for c in PAPER_CELLS})
        rows.append(row)
    return pd.DataFrame(rows).sort_values("key", kind="stable").reset_index(drop=True)


# --------------------------------------------------------------------------------- statistics


def claim_probability(decisions: Mapping[int, bool | None], weights: Mapping[int, float]) -> dict[str, Any]:
    """A claim's weighted share over the decided particles, with its Monte Carlo error."""
    decided = [(weights[k], bool(d)) for k, d in decisions.items() if d is not None]
    total = sum(weights.values())
    undecided = 1.0 - sum(w for w, _ in decided) / total if total else 1.0
    if not decided:
        return {"probability": None, "standard_error": None, "ci95": None, "n_eff": 0.0,
                "particles": 0, "undecided_weight": undecided}
    w = np.array([x for x, _ in decided])
    holds = np.array([d for _, d in decided])
    p = float(np.sum(w[holds]) / np.sum(w))
    n_eff = effective_size(w)
    return {"probability": p, "standard_error": math.sqrt(p * (1 - p) / n_eff),
            "ci95": list(wilson(p, n_eff)), "n_eff": n_eff, "particles": int(len(decided)),
            "undecided_weight": undecided}


# --------------------------------------------------------------------------------- marginals


def dimension_spec(study: Params, name: str) -> dict[str, Any]:
    """A cube coordinate's prior as params.yaml writes a factor (a direction: a choice of signs)."""
    if name in DIRECTIONS:
        return {"distribution": "choice", "values": list(SIGNS)}
    return study.sweep.factors.spec(name).to_json()


def dimension_values(study: Params, name: str, u: np.ndarray) -> list[Any]:
    if name in DIRECTIONS:
        return [SIGNS[int(x >= 0.5)] for x in u]
    spec = study.sweep.factors.spec(name)
    return [spec.value_at(float(x)) for x in u]


NULL_DRAWS = 2000  # simulated sets of uninformative dimensions for the family-wise threshold
NULL_SEED = 38  # their seed (a fixed stream: the threshold is a function of the weights alone)
NULL_QUANTILE = 0.95


def dimension_bins(study: Params, name: str) -> int | None:
    """A coordinate's bins for the KS distance (a choice: its values; continuous: None)."""
    spec = dimension_spec(study, name)
    return len(spec["values"]) if spec["distribution"] == "choice" else None


def null_threshold(weights: np.ndarray, bins: Sequence[int | None], *, draws: int = NULL_DRAWS,
                   seed: int = NULL_SEED, quantile: float = NULL_QUANTILE) -> float:
    """The `quantile` of the largest weighted KS distance D among as many uninformative
    dimensions as `bins` (each uniform, independent of the particles, with its own bins) under
    the same `weights`, simulated: a factor whose D exceeds it is identified at 5 % for the
    whole family of tests, not 5 % each (34 tests at 5 % each flag ≈ 1.7 by chance)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    largest = np.empty(draws)
    for i in range(draws):
        u = rng.random((len(bins), len(weights)))
        largest[i] = max(ks_distance(u[k], weights, b) for k, b in enumerate(bins))
    return float(np.quantile(largest, quantile))


def inert_factors(dimensions: Sequence[str]) -> list[str]:
    """The coordinates the distance cannot depend on: a design factor that each of the paper's
    three controllers reads only through its own factor in the space (e.g. the shared
    sliding_slope when tsmc_, esmc_ and hostsmc_sliding_slope are all inferred: only the
    baselines read it, and they are not in the 12 cells)."""
    from stsmc.pipeline.interfaces import PAPER_CONTROLLER_NAMES

    names = set(dimensions)
    return [n for n in dimensions
            if all(f"{c}_{n}" in names for c in PAPER_CONTROLLER_NAMES)]


def marginals(study: Params, posterior, dimensions: Sequence[str]) -> dict[str, Any]:
    """Each coordinate's posterior beside its prior: D, identified or not (D beyond
    `null_threshold` of as many dimensions; an `inert_factors` one never), and a summary (5,
    50, 95 % weighted quantiles against the prior's, or each value's probability)."""
    weights = posterior["weight"].to_numpy()
    n_eff = effective_size(weights)
    single = KS_CRITICAL / math.sqrt(n_eff)
    threshold = null_threshold(weights, [dimension_bins(study, n) for n in dimensions])
    inert = set(inert_factors(dimensions))
    found = {}
    for name in dimensions:
        spec = dimension_spec(study, name)
        u = posterior[f"{COORDINATE_PREFIX}{name}"].to_numpy()
        choice = spec["distribution"] == "choice"
        d = ks_distance(u, weights, len(spec["values"]) if choice else None)
        entry: dict[str, Any] = {"prior": spec, "ks_distance": d,
                                 "identified": d > threshold and name not in inert,
                                 "beyond_single_test": d > single, "inert": name in inert}
        if choice:
            values = dimension_values(study, name, u)
            entry["posterior"] = {str(v): float(sum(w for w, x in zip(weights, values, strict=True)
                                                    if x == v)) for v in spec["values"]}
            entry["prior_probability"] = 1.0 / len(spec["values"])
        else:
            factor = study.sweep.factors.spec(name)
            values = np.array(dimension_values(study, name, u), dtype=float)
            entry["posterior_quantiles"] = dict(zip(("q05", "q50", "q95"),
                                                    weighted_quantiles(values, weights, (0.05, 0.5, 0.95)),
                                                    strict=True))
            entry["prior_quantiles"] = {"q05": factor.value_at(0.05), "q50": factor.value_at(0.5),
                                        "q95": factor.value_at(0.95)}
        found[name] = entry
    return {"criterion": f"weighted KS distance D to the prior beyond the 95th percentile of the "
                         f"largest D of {len(dimensions)} uninformative dimensions under the same "
                         f"weights (simulated, {NULL_DRAWS} draws)",
            "n_eff": n_eff, "threshold": threshold, "single_test_threshold": single,
            "single_test_criterion": f"{KS_CRITICAL}/√n_eff (one test at 5 %)",
            "factors": found, "inert": [n for n in dimensions if n in inert],
            "identified": [n for n in dimensions if found[n]["identified"]],
            "beyond_single_test": [n for n in dimensions if found[n]["beyond_single_test"]]}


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
    the runs spent."""
    from matplotlib.figure import Figure

    from stsmc.pipeline.report.figures import save_figure

    figure = Figure(figsize=(7, 4))
    axis = figure.subplots()
    figure.subplots_adjust(left=0.15, right=0.97, bottom=0.13, top=0.88)  # room for 7×10⁻¹ labels
    rows = [r for r in table if r["epsilon"] is not None]
    spent = np.cumsum([r["runs"] for r in table])
    axis.plot([spent[r["generation"]] for r in rows], [r["epsilon"] for r in rows], "o-")
    for r in rows:
        axis.annotate(f"{r['generation']}", (spent[r["generation"]], r["epsilon"]), fontsize=7,
                      xytext=(3, 3), textcoords="offset points")
    axis.set_yscale("log")
    axis.set_xlabel("runs started (6 a setup evaluated, less those early rejection skipped)")
    axis.set_ylabel("ε: distance to Tables 1–2")
    axis.grid(True, which="both", alpha=0.3)
    figure.suptitle("ABC-SMC: ε by generation (labels: generation)")
    save_figure(figure, path)


# --------------------------------------------------------------------------------- the document


COST_KEYS = ("runs", "runs_stopped", "runs_skipped", "simulated_s", "saved_s")


def generation_costs(evaluations: Sequence[Mapping[str, Any]]) -> dict[int, dict[str, float]]:
    """Per generation with recorded evaluations (`history.evaluation_records`): the runs
    finished, stopped within and skipped by early rejection, the simulated seconds run and
    saved, and the setups whose distance is a lower bound."""
    found: dict[int, dict[str, float]] = {}
    for entry in evaluations:
        row = found.setdefault(int(entry["t"]), {**dict.fromkeys(COST_KEYS, 0), "bounds": 0})
        for key in COST_KEYS:
            row[key] += entry["costs"].get(key, 0)
        row["bounds"] += int(entry["bound"])
    return found


def generation_walls(history, started: Sequence[Any] = ()) -> dict[int, float | None]:
    """Each stored generation's wall time [s]: from the end of the previous generation (for
    generation 0: the analysis' start), or from the start of a session (`history.sessions`:
    a resumed run) after it, to its own end; pyabc's timestamps."""
    frame = history.get_all_populations().sort_values("t")
    ends = {int(r.t): r.population_end_time for r in frame.itertuples()}
    walls: dict[int, float | None] = {}
    for t in sorted(k for k in ends if k >= 0):
        before = ends.get(t - 1)
        later = [x for x in started if (before is None or x >= before) and x <= ends[t]]
        if later:
            before = max(later)
        walls[t] = None if before is None else (ends[t] - before).total_seconds()
    return walls


def generation_table(history, records: Sequence[Mapping[str, Any]],
                     evaluations: Sequence[Mapping[str, Any]] = (),
                     started: Sequence[Any] = ()) -> list[dict[str, Any]]:
    """Per stored generation: ε (None for generation 0: any finished setup), pyabc's proposals,
    the setups evaluated (and those past the n-th acceptance: the last batch's tail), their
    runs — finished, and saved by early rejection (skipped, stopped within; the simulated
    seconds run and saved) where the history records them, else 6 a setup —, the particles,
    acceptance rate, n_eff and wall time."""
    from stsmc.pipeline.studies.infer.abc_smc import generations

    complete = {r["t"]: r for r in records if r["complete"]}
    costs = generation_costs(evaluations)
    walls = generation_walls(history, started)
    table = []
    for g in generations(history):
        evaluated = complete[g.t]["evaluated"] if g.t in complete else g.proposed
        cost = costs.get(g.t)
        row = {"generation": g.t, "epsilon": None if g.t == 0 else g.epsilon,
               "proposed": g.proposed, "evaluated": evaluated,
               "evaluated_past_population": evaluated - g.proposed,
               "runs": RUNS_PER_SETUP * evaluated, "particles": g.particles,
               "acceptance_rate": g.acceptance_rate, "n_eff": g.effective_size,
               "wall_s": walls.get(g.t)}
        if cost is not None:
            saved = cost["runs_skipped"]
            row.update({"runs": int(cost["runs"] + cost["runs_stopped"]),
                        "runs_finished": int(cost["runs"]),
                        "runs_stopped": int(cost["runs_stopped"]), "runs_saved": int(saved),
                        "runs_saved_share": saved / (RUNS_PER_SETUP * evaluated),
                        "simulated_s": cost["simulated_s"], "saved_s": cost["saved_s"],
                        "saved_s_share": cost["saved_s"] / (cost["simulated_s"] + cost["saved_s"]),
                        "bounds": int(cost["bounds"])})
        else:
            row.update({"runs_finished": None, "runs_stopped": 0, "runs_saved": 0,
                        "runs_saved_share": 0.0, "simulated_s": None, "saved_s": 0.0,
                        "saved_s_share": 0.0, "bounds": 0})
        table.append(row)
    return table


def fixed_by_tables(claim: Any) -> bool:
    """Whether a claim (`report.claims.Claim`) is a function of the 12 cells the distance reads
    — its metrics the tables' (whole-run RMS and average e_p) and its runs the paper's three in
    the two conditions — so that its P tends to the paper's own verdict as ε → 0 whatever the
    model (method §13): its P at a finite ε measures ε, not the claim."""
    from stsmc.pipeline.studies.sweep.claims import PAPER_CELLS

    metrics = {metric for metric, _, _ in PAPER_CELLS}
    runs = {(controller, condition) for _, controller, condition in PAPER_CELLS}
    return set(claim.metrics) <= metrics and set(claim.runs()) <= runs


def claim_decisions(runs, keys: Sequence[int], versus: Sequence[str]) -> list[Any]:
    """Every claim of `claims.claim_catalogue(versus)` decided on each particle `keys`."""
    from stsmc.pipeline.studies.sweep.claims import (
        SweepTable,
        claim_catalogue,
        decide_over_sweep,
        scenario_runs,
    )

    table = SweepTable(frame=runs[runs["scenario"].isin(list(keys))].reset_index(drop=True),
                       metadata={}, path=Path(RUNS_FILE))
    return decide_over_sweep(scenario_runs(table), claim_catalogue(list(versus)))


def claims_probabilities(results: Sequence[Any], weights: Mapping[int, float]) -> dict[str, Any]:
    """Each decided claim (`claim_decisions`) weighted over the particles."""
    return {r.claim.name: {"text": r.claim.text, "steady_state": r.claim.steady_state,
                           "fixed_by_tables": fixed_by_tables(r.claim.claim),
                           **claim_probability(r.decisions, weights)} for r in results}


THRESHOLD_QUANTILES = (0.75, 0.5, 0.25)  # the tighter thresholds: these weighted quantiles of
# the final population's distances (with its ε: four thresholds)


def claims_as_epsilon_tightens(results: Sequence[Any], posterior,
                               epsilon: float | None = None) -> dict[str, Any]:
    """The claims the tables do not fix (`fixed_by_tables`) at distance thresholds over the
    final population — its ε and the THRESHOLD_QUANTILES of its distances —, each P over the
    particles within the threshold (their weights renormalised) with its Wilson interval at
    their n_eff. Settled: every threshold's P inside the Wilson interval at ε (tightening moves
    it less than its Monte Carlo error)."""
    weights = dict(zip(posterior["key"].astype(int), posterior["weight"].astype(float), strict=True))
    distance = dict(zip(posterior["key"].astype(int), posterior["distance"].astype(float),
                        strict=True))
    w, d = posterior["weight"].to_numpy(), posterior["distance"].to_numpy()
    first = float(np.max(d)) if epsilon is None else float(epsilon)
    thresholds = [first] + [float(x) for x in weighted_quantiles(d, w, THRESHOLD_QUANTILES)]
    rows = {}
    for r in results:
        if fixed_by_tables(r.claim.claim):
            continue
        steps = []
        for limit in thresholds:
            kept = {k: v for k, v in weights.items() if distance[k] <= limit}
            entry = claim_probability({k: r.decisions.get(k) for k in kept}, kept)
            steps.append({"threshold": limit, "particles_within": len(kept), **entry})
        first = steps[0]
        settled = None
        if first["probability"] is not None and all(x["probability"] is not None for x in steps):
            low, high = first["ci95"]
            settled = all(low <= x["probability"] <= high for x in steps)
        rows[r.claim.name] = {"text": r.claim.text, "steady_state": r.claim.steady_state,
                              "thresholds": steps, "settled": settled}
    return {"thresholds": thresholds,
            "rule": "P over the final population's particles within each distance threshold "
                    "(its ε, then its weighted "
                    + ", ".join(f"{int(100 * q)} %" for q in THRESHOLD_QUANTILES)
                    + " quantiles); settled: every P inside the Wilson 95 % interval at the "
                      "first", "claims": rows}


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


def best_row(posterior) -> dict[str, Any]:
    """The posterior's particle nearest the paper (ties: the first proposed)."""
    return posterior.sort_values(["distance", "key"], kind="stable").iloc[0].to_dict()


def stored_cells(row: Mapping[str, Any]) -> dict[tuple[str, str, str], float]:
    """A particle's 12 cells as the inference computed them (not the rerun's, whose last bits
    depend on the CPU)."""
    from stsmc.pipeline.studies.calibrate.run import cell_column
    from stsmc.pipeline.studies.sweep.claims import PAPER_CELLS

    return {cell: float(row[cell_column(cell)]) for cell in PAPER_CELLS}


def summary_document(*, params: Params, metadata: Mapping[str, Any],
                     records, table, posterior, margins, best, claims: Mapping[str, Any],
                     stop: str | None, tightening: Mapping[str, Any] | None = None,
                     calibration: Mapping[str, Any] | None = None) -> dict[str, Any]:
    from stsmc.pipeline.studies.calibrate.analysis import REPRODUCE_RTOL, error_shape, setup_text
    from stsmc.pipeline.studies.calibrate.run import cell_column
    from stsmc.pipeline.studies.infer.abc_smc import STOP_REASONS
    from stsmc.pipeline.studies.sweep.claims import PAPER_CELLS
    from stsmc.pipeline.studies.sweep.tables import cell_name

    settings = metadata["infer"]
    cells = {}
    for cell in PAPER_CELLS:
        ours = float(best[cell_column(cell)])
        published = paper.PAPER_TABLES[cell[0]][cell[1]][cell[2]]
        cells[cell_name(cell)] = {"paper": published, "ours": ours, "ratio": ours / published}
    resisting = sorted(cells, key=lambda c: -abs(math.log(cells[c]["ratio"])))[:3]
    weights = posterior["weight"].to_numpy()
    distances = posterior["distance"].to_numpy()
    # every run started (a generation without evaluation records: 6 a setup evaluated); an
    # abandoned generation's setups: 6 each
    spent = sum(r["runs"] for r in table) + RUNS_PER_SETUP * sum(
        r["evaluated"] for r in records if not r["complete"])
    return {
        "provenance": {
            "package_version": metadata["package_version"], "git_revision": metadata["git_revision"],
            "params_identity": params_identity(params), "seed": settings["seed"],
            "population": settings["population"], "duration_s": settings["duration"],
            "epsilon_quantile": settings["epsilon_quantile"], "fixed": settings["fixed"],
            "priors": settings["priors"], "versus": settings["versus"],
            "dimensions": metadata["dimensions"],
            # the engine that ran the search (a table before the twin: Drake) and its Drake check
            "engine": metadata.get("engine", "drake"), "drake_check": metadata.get("drake_check"),
        },
        "method": "ABC-SMC (pyabc): prior = the factors' distributions (the unit cube, uniform), "
                  "discrepancy = the distance to Tables 1–2 (RMS over the 12 cells of "
                  "ln(ours/paper), method §10), ε_{t+1} = the weighted quantile of generation t's "
                  "distances; generation 0 keeps every setup whose six runs finish",
        "stop": {"rule": {"max_generations": settings["max_generations"],
                          "budget_runs": settings["budget_runs"],
                          "minimum_epsilon": settings["minimum_epsilon"],
                          "epsilon_drop": settings["epsilon_drop"]},
                 "reason": stop, "text": STOP_REASONS.get(stop, "—") if stop else "—"},
        "generations": table,
        "abandoned": [r for r in records if not r["complete"]],
        "runs_spent": spent,
        "runs_saved": sum(r["runs_saved"] for r in table),
        "simulated_s_saved": sum(r["saved_s"] for r in table),
        "early_rejection": "a setup's runs in early.RUN_ORDER (HOSTSMC's first), the rest "
                           "skipped once the finished runs' sum of ln² exceeds 12 ε_t², a run "
                           "stopped within once its cells' lower bounds do (exact: the accepted "
                           "set unchanged); runs_saved: the runs skipped",
        "run_lengths": run_lengths(posterior, table),
        "runs_versus": int(len(posterior) * 2 * len(settings["versus"])),
        "posterior": {
            "generation": int(posterior["generation"].iloc[0]), "particles": int(len(posterior)),
            "n_eff": effective_size(weights),
            "epsilon": table[-1]["epsilon"],
            "distance_quantiles": dict(zip(("q05", "q50", "q95"),
                                           weighted_quantiles(distances, weights, (0.05, 0.5, 0.95)),
                                           strict=True)),
        },
        "marginals": margins,
        "best": {
            "key": int(best["key"]), "distance": float(best["distance"]),
            "weight": float(best["weight"]), "cells": cells, "resisting_cells": resisting,
            "error_shape": error_shape(cells),
            "factors": {name: plain_value(best[name]) for name in metadata["factors"]},
            "initial_error_rad": [float(best[f"initial_error_j{j + 1}"]) for j in range(6)],
            "directions": {name: SIGNS[int(float(best[f"{COORDINATE_PREFIX}{name}"]) >= 0.5)]
                           for name in DIRECTIONS if f"{COORDINATE_PREFIX}{name}" in best},
            "setup": setup_text(best), "params_file": BEST_FILE,
            "reproduced_within": REPRODUCE_RTOL,  # relative, every cell (the rerun's own
            # difference depends on the CPU: `stsmc infer` prints it)
        },
        "claims": claims,
        "claims_as_epsilon_tightens": tightening,
        "calibration": calibration,
    }


def history_epsilon(history) -> float | None:
    """The last stored generation's ε (None for generation 0: any finished setup)."""
    from stsmc.pipeline.studies.infer.abc_smc import generations

    last = generations(history)[-1]
    return None if last.t == 0 else last.epsilon


def run_lengths(posterior, table: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """How long the runs were: the posterior's (its particles' `duration`, weighted quantiles)
    and every recorded generation's mean simulated seconds a run started (`generation_table`)."""
    found: dict[str, Any] = {}
    if "duration" in posterior:
        values = posterior["duration"].to_numpy(dtype=float)
        w = posterior["weight"].to_numpy()
        found["posterior_s"] = {"min": float(values.min()), "max": float(values.max()),
                                **dict(zip(("q05", "q50", "q95"),
                                           weighted_quantiles(values, w, (0.05, 0.5, 0.95)),
                                           strict=True)),
                                "mean": float(np.sum(w * values) / np.sum(w))}
    found["mean_run_s"] = {str(r["generation"]): r["simulated_s"] / r["runs"]
                           for r in table if r.get("simulated_s") and r["runs"]}
    return found


def _kde_level(points: np.ndarray, weights: np.ndarray, at: np.ndarray) -> float:
    """The posterior weight of the particles whose weighted Gaussian kernel density (Silverman's
    bandwidth, over these coordinates) is below the density at `at`: 0 outside the bulk, ≈ 1 at
    its mode (`at` is inside the highest-density region of mass 1 − this)."""
    w = weights / weights.sum()
    n_eff, d = 1.0 / np.sum(w**2), points.shape[1]
    scale = np.sqrt(np.maximum(np.cov(points.T, aweights=w).reshape(d, d).diagonal(), 1e-12))
    h = (4.0 / (n_eff * (d + 2))) ** (1.0 / (d + 4)) * scale

    def density(x: np.ndarray) -> float:
        return float(np.sum(w * np.exp(-0.5 * np.sum(((points - x) / h) ** 2, axis=1))))

    level = density(at)
    return float(np.sum(w[[density(p) < level for p in points]]))


def calibration_comparison(study: Params, posterior, margins: Mapping[str, Any],
                           dimensions: Sequence[str], trials_path: Path,
                           epsilon: float | None) -> dict[str, Any]:
    """The point search's best (the calibration's trials.parquet, the same space: its search's
    best, calibration.json's) beside the posterior: its distance and factors, whether it is within the posterior's ε (the ABC
    posterior's support: the prior restricted to distance ≤ ε), the posterior's weighted CDF
    and density ratio to the prior (its marginal bin) at each of its identified coordinates,
    its highest-density level over them (`_kde_level`, in the probit coordinates), its nearest
    particle in the unit cube against the particles' own nearest neighbours, and how many of
    the calibration's setups are within ε and within the posterior's best distance. A
    calibration of another space (no coordinate of one of these dimensions) is only said to be
    not comparable."""
    import pandas as pd
    from scipy.special import ndtri

    trials = pd.read_parquet(trials_path)
    trials = trials[np.isfinite(trials["distance"])]
    # the search's best, as calibration.json's (`calibrated`: the samples round it aside)
    ranked = trials.sort_values(["distance", "trial"], kind="stable")
    search = ranked[ranked["origin"] != "around"]
    columns = [f"{COORDINATE_PREFIX}{n}" for n in dimensions]
    missing = [c for c in columns if c not in trials]
    if missing or not len(search):  # e.g. `calibrate.space: sweep`: nothing to place
        return {"not_comparable": f"the calibration is not of this space (no {missing[0]})"
                if missing else "the calibration's search has no finished setup"}
    best = search.iloc[0]
    u = best[columns].to_numpy(dtype=float)
    points = posterior[columns].to_numpy(dtype=float)
    w = posterior["weight"].to_numpy()
    gap = np.sqrt(np.mean((points - u) ** 2, axis=1))
    pairwise = np.sqrt(np.mean((points[:, None, :] - points[None, :, :]) ** 2, axis=2))
    np.fill_diagonal(pairwise, np.inf)
    own = np.min(pairwise, axis=1)
    factors = {}
    for name, x in zip(dimensions, u, strict=True):
        entry = margins["factors"][name]
        column = posterior[f"{COORDINATE_PREFIX}{name}"].to_numpy()
        bin_of = min(int(x * MARGINAL_BINS), MARGINAL_BINS - 1)
        share = float(np.sum(w[np.minimum((column * MARGINAL_BINS).astype(int),
                                          MARGINAL_BINS - 1) == bin_of]) / np.sum(w))
        factors[name] = {"u": float(x), "value": dimension_values(study, name, np.array([x]))[0],
                         "posterior_cdf": float(np.sum(w[column <= x]) / np.sum(w)),
                         "density_ratio": share * MARGINAL_BINS,
                         "identified": bool(entry["identified"])}
    identified = [n for n in dimensions if margins["factors"][n]["identified"]]
    level = None
    if identified:
        index = [dimensions.index(n) for n in identified]
        z = ndtri(np.clip(points[:, index], 1e-12, 1 - 1e-12))
        level = _kde_level(z, w, ndtri(np.clip(u[index], 1e-12, 1 - 1e-12)))
    return {
        "trial": int(best["trial"]), "origin": str(best["origin"]),
        "distance": float(best["distance"]), "setups": int(len(trials)),
        "nearest_setup": {"trial": int(ranked.iloc[0]["trial"]),
                          "distance": float(ranked.iloc[0]["distance"]),
                          "origin": str(ranked.iloc[0]["origin"])},
        "within_epsilon": None if epsilon is None else bool(best["distance"] <= epsilon),
        "setups_within_epsilon": None if epsilon is None
        else int(np.sum(trials["distance"] <= epsilon)),
        "setups_within_posterior_best": int(np.sum(trials["distance"]
                                                   <= float(posterior["distance"].min()))),
        "factors": factors,
        "identified_level": level,
        "nearest_particle": {"key": int(posterior["key"].iloc[int(np.argmin(gap))]),
                             "rms_gap_u": float(np.min(gap)),
                             "particles_nearest_neighbour_rms_gap_u": float(np.median(own))},
    }


# --------------------------------------------------------------------------------- tables


def _num(value: float | None, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}g}"


def tables(document: Mapping[str, Any], cells: Mapping[tuple[str, str, str], float]) -> list[Any]:
    from stsmc.pipeline.report.tables import Table, paper_comparison_table

    metrics: dict[str, Any] = {"provenance": {}}
    for (metric, controller, condition), value in cells.items():
        metrics.setdefault(controller, {}).setdefault(condition, {})[metric] = value
    found = [
        paper_comparison_table(metrics, "rms_error_m", "table1_rms_error_inferred",
                               "Table 1 (RMS of e_p): the paper and the posterior's best setup", {}),
        paper_comparison_table(metrics, "average_error_m", "table2_average_error_inferred",
                               "Table 2 (average of e_p): the paper and the posterior's best setup", {}),
    ]
    header = ["generation", "ε", "proposed", "evaluated (past the population)", "runs",
              "runs saved", "simulated s saved", "particles", "acceptance rate", "n_eff",
              "wall [s]"]
    keys = ["generation", "epsilon", "proposed", "evaluated", "evaluated_past_population", "runs",
            "runs_saved", "runs_saved_share", "simulated_s", "saved_s", "saved_s_share",
            "particles", "acceptance_rate", "n_eff", "wall_s"]
    rows = [[str(r["generation"]), "any finished" if r["epsilon"] is None else f"{r['epsilon']:.4f}",
             str(r["proposed"]), f"{r['evaluated']} ({r['evaluated_past_population']})",
             str(r["runs"]), f"{r['runs_saved']} ({100 * r['runs_saved_share']:.0f} %)",
             "—" if r["simulated_s"] is None else f"{r['saved_s']:.0f} of "
             f"{r['saved_s'] + r['simulated_s']:.0f} ({100 * r['saved_s_share']:.0f} %)",
             str(r["particles"]), f"{r['acceptance_rate']:.3f}", f"{r['n_eff']:.1f}",
             "—" if r["wall_s"] is None else f"{r['wall_s']:.0f}"] for r in document["generations"]]
    csv_rows = [["" if r.get(k) is None else repr(r[k]) for k in keys] for r in document["generations"]]
    found.append(Table("generations", "ε and the runs spent per generation", header, rows, keys,
                       csv_rows, note="proposed: pyabc's count, up to the population's last "
                       "acceptance; evaluated: every setup run, in brackets those past the "
                       "population's last acceptance (the last batch's tail); runs: every run "
                       "started (6 a setup where the history records no evaluations); runs saved: "
                       "skipped by early rejection (of 6 a setup evaluated), simulated seconds "
                       "saved: those and the rest of the runs stopped within; wall: from the "
                       "previous generation's end or the session's start (— unknown)."))
    margins = document["marginals"]
    header = ["factor", "prior", "posterior", "D", "identified"]
    rows, csv_rows = [], []
    for name, entry in margins["factors"].items():
        prior = entry["prior"]
        if prior["distribution"] == "choice":
            prior_text = f"each of {', '.join(map(str, prior['values']))}: {entry['prior_probability']:.2f}"
            post = ", ".join(f"{k}: {v:.2f}" for k, v in entry["posterior"].items())
        else:
            q, p = entry["prior_quantiles"], entry["posterior_quantiles"]
            prior_text = f"{_num(q['q50'])} [{_num(q['q05'])}, {_num(q['q95'])}]"
            post = f"{_num(p['q50'])} [{_num(p['q05'])}, {_num(p['q95'])}]"
        rows.append([name, prior_text, post, f"{entry['ks_distance']:.3f}",
                     "yes" if entry["identified"] else
                     "— (the distance cannot depend on it)" if entry.get("inert") else "no"])
        csv_rows.append([name, prior_text, post, repr(entry["ks_distance"]), str(entry["identified"])])
    found.append(Table("marginals", "Each factor's posterior beside its prior", header, rows,
                       ["factor", "prior", "posterior", "ks_distance", "identified"], csv_rows,
                       note=f"Numbers: median [5 %, 95 %] (weighted); choices: each value's "
                            f"probability. Identified: {margins['criterion']} = "
                            f"{margins['threshold']:.3f} (n_eff {margins['n_eff']:.1f})."))
    header = ["claim", "P(holds | tables)", "± s.e.", "95 % (Wilson, n_eff)", "n_eff", "undecided weight"]
    rows, csv_rows = [], []
    for name, entry in document["claims"].items():
        p, ci = entry["probability"], entry["ci95"]
        rows.append([entry["text"], "—" if p is None else f"{p:.3f}",
                     "—" if p is None else f"{entry['standard_error']:.3f}",
                     "—" if ci is None else f"[{ci[0]:.3f}, {ci[1]:.3f}]", f"{entry['n_eff']:.1f}",
                     f"{entry['undecided_weight']:.3f}"])
        csv_rows.append([name, entry["text"], "" if p is None else repr(p),
                         "" if p is None else repr(entry["standard_error"]),
                         "" if ci is None else repr(ci[0]), "" if ci is None else repr(ci[1]),
                         repr(entry["n_eff"]), repr(entry["undecided_weight"])])
    found.append(Table("claims", "Each claim's posterior probability", header, rows,
                       ["claim", "text", "probability", "standard_error", "ci95_low", "ci95_high",
                        "n_eff", "undecided_weight"], csv_rows,
                       note="The weighted share of the posterior's particles where the claim holds, "
                            "among those where it is decided; its Monte Carlo error with n_eff "
                            "draws."))
    tightening = document.get("claims_as_epsilon_tightens")
    if tightening:
        limits = tightening["thresholds"]
        header = ["claim"] + [f"d ≤ {x:.3f}" for x in limits] + ["settled"]
        rows, csv_rows = [], []
        for name, entry in tightening["claims"].items():
            cells = []
            for step in entry["thresholds"]:
                p, ci = step["probability"], step["ci95"]
                cells.append("—" if p is None else f"{p:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]")
            settled = {None: "—", True: "yes", False: "no"}[entry["settled"]]
            rows.append([entry["text"], *cells, settled])
            csv_rows.append([name, *["" if x["probability"] is None else repr(x["probability"])
                                     for x in entry["thresholds"]], str(entry["settled"])])
        found.append(Table("claims_as_epsilon_tightens",
                           "The claims the tables do not fix, as the distance threshold tightens",
                           header, rows, ["claim", *[f"p_{i}" for i in range(len(limits))],
                                          "settled"], csv_rows,
                           note=f"P [Wilson 95 %] over the final population's particles within "
                                f"each threshold; {tightening['rule']}."))
    return found


# --------------------------------------------------------------------------------- writing


def write_inference(out: Path, params: Params, *, stop: str | None = None,
                    calibration: Path | None = None) -> dict[str, Any]:
    """inference.json, posterior.parquet, best.yaml, tables/ and figures/ from DIR's history.db
    and runs.parquet, staged and swapped in as a whole; returns inference.json's content and
    best.yaml's check (`calibrated.rerun_and_check`: "rerun", not written: its last bits
    depend on the CPU).
    `stop`: why the search stopped (the run knows; --analyse-only recomputes it from the
    database). `calibration`: a calibration's trials.parquet of the same space, whose best
    setup is placed in the posterior (`calibration_comparison`)."""
    import yaml

    from stsmc.pipeline.analysis.metrics import atomic_file, atomic_write_text, write_metrics_json
    from stsmc.pipeline.report.install import install_entries, staging
    from stsmc.pipeline.report.tables import write_tables
    from stsmc.pipeline.studies.calibrate.analysis import rerun_and_check
    from stsmc.pipeline.studies.calibrate.run import best_params
    from stsmc.pipeline.studies.infer.abc_smc import stop_reason
    from stsmc.pipeline.studies.infer.history import (
        evaluation_records,
        generation_records,
        sessions,
    )
    from stsmc.pipeline.studies.infer.run import abc_settings
    from stsmc.pipeline.studies.sweep.run import write_parquet

    out = Path(out)
    study = study_params(params)
    history = open_history(out / HISTORY_FILE)
    runs, metadata = read_runs(out / RUNS_FILE)
    expected = params_identity(params)
    if metadata.get("params_identity") != expected:
        raise StudyError(f"{out / RUNS_FILE}: an inference of other parameters (identity "
                         f"{metadata.get('params_identity')}, these give {expected}): run "
                         "`stsmc infer`")
    records = generation_records(out / HISTORY_FILE)
    if stop is None:
        stop = stop_reason(history, records, abc_settings(study))
    if int(metadata["generation"]) != int(history.max_t):
        raise StudyError(f"{out / RUNS_FILE}: the runs of generation {metadata['generation']}, the "
                         f"history's last is {history.max_t}: run `stsmc infer --resume`")
    dimensions = list(metadata["dimensions"])
    posterior = posterior_frame(history, runs, dimensions, metadata["factors"])
    margins = marginals(study, posterior, dimensions)
    best = best_row(posterior)
    best_file = best_params(study, {"trial": int(best["key"]),
                                    **{k: v for k, v in best.items() if k.startswith(COORDINATE_PREFIX)}})
    again = rerun_and_check(stored_cells(best), best_file, params.report,
                            engine=metadata.get("engine", "drake"), study="inference", unit="particle")
    weights = dict(zip(posterior["key"].astype(int), posterior["weight"].astype(float), strict=True))
    decided = claim_decisions(runs, list(weights), metadata["infer"]["versus"])
    claims = claims_probabilities(decided, weights)
    tightening = claims_as_epsilon_tightens(decided, posterior, history_epsilon(history))
    table = generation_table(history, records, evaluation_records(out / HISTORY_FILE),
                             sessions(out / HISTORY_FILE))
    placed = None if calibration is None else calibration_comparison(
        study, posterior, margins, dimensions, Path(calibration), history_epsilon(history))
    document = summary_document(params=params, metadata=metadata,
                                records=records, table=table, posterior=posterior, margins=margins,
                                best=best, claims=claims, stop=stop, tightening=tightening,
                                calibration=placed)
    header = (f"# stsmc infer: the posterior's setup nearest the paper's Tables 1–2 (particle "
              f"{int(best['key'])}, distance {best['distance']:.4f}).\n# A complete parameter file: "
              "`stsmc run --params` on this file gives its 12 cells (inference.json).\n")
    provenance = {"package_version": metadata["package_version"],
                  "git_revision": metadata["git_revision"],
                  "params_identity": document["provenance"]["params_identity"]}
    with staging(out) as folder:
        atomic_write_text(folder / BEST_FILE, header + yaml.safe_dump(
            best_file.to_dict(), sort_keys=False, allow_unicode=True))
        write_metrics_json(document, folder / SUMMARY_FILE)
        with atomic_file(folder / POSTERIOR_FILE, "wb") as stream:
            write_parquet(posterior, stream, {"params_identity": expected,
                                              "dimensions": dimensions}, key=b"stsmc.posterior")
        write_tables(tables(document, stored_cells(best)), folder / "tables", provenance)
        figures = folder / "figures"
        figures.mkdir()
        marginals_figure(study, posterior, margins, figures / "marginals.png")
        epsilon_figure(table, figures / "epsilon_by_generation.png")
        claims_figure(tightening, figures / "claims_as_epsilon_tightens.png")
        install_entries(folder, out, OWNED_ENTRIES)
    return {**document, "rerun": again["check"]}


# --------------------------------------------------------------------------------- report section


def read_summary(path: Path) -> dict[str, Any]:
    """inference.json; StudyError (one line) if unreadable or not one."""
    import json

    path = Path(path)
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise StudyError(f"{path}: not a readable inference summary ({exc})") from None
    if "posterior" not in document or "claims" not in document:
        raise StudyError(f"{path}: not a stsmc inference summary (no posterior)")
    return document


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
    return _num(value, 3) if isinstance(value, float) else str(value)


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
    length_text = (f"runs of {lengths['q05']:.1f}–{lengths['q95']:.1f} s in the posterior (5–95 %, "
                   f"median {lengths['q50']:.1f} s; the prior's {lengths['min']:.0f}–"
                   f"{lengths['max']:.0f} s range)" if lengths else
                   f"runs of {document['provenance']['duration_s']:g} s")
    saved = document.get("runs_saved", 0)
    last = generations[-1]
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
        f"ε = {_num(post['epsilon'], 3)} of the tables (a typical cell within "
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
        f"certain to exceed ε) saved {saved} runs; in the last generation "
        f"{last['runs_saved']} of {6 * last['evaluated']} "
        f"({100 * last['runs_saved_share']:.0f} %) and {100 * last['saved_s_share']:.0f} % of "
        f"the simulated seconds ([generations]({link}/tables/generations.md)).",
        "",
        "| generation | ε | acceptance rate | runs | runs saved | wall |",
        "|---|---|---|---|---|---|",
    ]
    for r in generations:
        epsilon = "any finished" if r["epsilon"] is None else f"{r['epsilon']:.3f}"
        wall = "—" if r.get("wall_s") is None else f"{r['wall_s'] / 60:.1f} min"
        lines.append(f"| {r['generation']} | {epsilon} | {r['acceptance_rate']:.3f} | "
                     f"{r['runs']} | {r['runs_saved']} | {wall} |")
    lines.append("")
    if identified:
        lines += ["| factor | prior | posterior |", "|---|---|---|"]
        for name in identified:
            entry = factors[name]
            if entry["prior"]["distribution"] == "choice":
                lines.append(f"| {name} | each {entry['prior_probability']:.2f} | "
                             + ", ".join(f"{k}: {v:.2f}" for k, v in entry["posterior"].items()) + " |")
            else:
                q, p = entry["prior_quantiles"], entry["posterior_quantiles"]
                lines.append(f"| {name} | {_num(q['q50'])} [{_num(q['q05'])}, {_num(q['q95'])}] | "
                             f"{_num(p['q50'])} [{_num(p['q05'])}, {_num(p['q95'])}] |")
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
    from stsmc.pipeline.studies.calibrate.analysis import cell_words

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
            summary = f"{_num(p['q50'])} [{_num(p['q05'])}, {_num(p['q95'])}]"
        else:
            summary = "—"
        mark = " (identified)" if entry["identified"] else ""
        lines.append(f"| {name}{mark} | {_value_text(entry['value'])} | "
                     f"{_value_text(best_values.get(name, '—'))} | {summary} | "
                     f"{entry['posterior_cdf']:.2f} | {entry['density_ratio']:.2f} |")
    return lines
