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

from stsmc.pipeline import paper
from stsmc.pipeline.config import Params
from stsmc.pipeline.studies.calibrate import COORDINATE_PREFIX, DIRECTIONS
from stsmc.pipeline.studies.engine import StudyError
from stsmc.pipeline.studies.infer import (
    HISTORY_FILE,
    RUNS_FILE,
    RUNS_PER_SETUP,
    params_identity,
    read_runs,
    study_params,
)
from stsmc.pipeline.studies.weighted import (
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

    from stsmc.pipeline.studies.abc_smc import database_url, read_identity

    path = Path(path)
    if not path.is_file():
        raise StudyError(f"{path}: no inference history (run `stsmc infer`)")
    if read_identity(path) is None:
        raise StudyError(f"{path}: not a history of `stsmc infer` (no stsmc_identity table)")
    try:
        return pyabc.History(database_url(path), create=False)
    except Exception as exc:  # sqlalchemy's / pyabc's errors for a broken file vary
        from stsmc.pipeline.studies.abc_smc import damaged

        raise damaged(path, exc) from None


def _plain(value: Any) -> Any:
    return value.item() if isinstance(value, np.generic) else value


def posterior_frame(history, runs, dimensions: Sequence[str], factors: Sequence[str]):
    """The last generation's particles, by proposal key: key, weight, distance, coordinates,
    factor values and the per-joint initial error (from their runs), the 12 cells."""
    import pandas as pd
    from scipy.special import ndtr

    from stsmc.pipeline.interfaces import PAPER_CONTROLLER_NAMES
    from stsmc.pipeline.studies.calibrate import cell_column, evaluated
    from stsmc.pipeline.studies.claims import PAPER_CELLS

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
        row.update({name: _plain(first[name]) for name in factors})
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


def marginals(study: Params, posterior, dimensions: Sequence[str]) -> dict[str, Any]:
    """Each coordinate's posterior beside its prior: D, identified or not, and a summary (5, 50,
    95 % weighted quantiles against the prior's, or each value's probability)."""
    weights = posterior["weight"].to_numpy()
    n_eff = effective_size(weights)
    threshold = KS_CRITICAL / math.sqrt(n_eff)
    found = {}
    for name in dimensions:
        spec = dimension_spec(study, name)
        u = posterior[f"{COORDINATE_PREFIX}{name}"].to_numpy()
        choice = spec["distribution"] == "choice"
        d = ks_distance(u, weights, len(spec["values"]) if choice else None)
        entry: dict[str, Any] = {"prior": spec, "ks_distance": d, "identified": d > threshold}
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
    return {"criterion": f"weighted KS distance D to the prior > {KS_CRITICAL}/√n_eff "
                         "(the one-sample KS test's 95 % critical value at n_eff)",
            "n_eff": n_eff, "threshold": threshold, "factors": found,
            "identified": [n for n in dimensions if found[n]["identified"]]}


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
        mark = " — identified" if entry["identified"] else ""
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
    axis.set_xlabel("runs spent (6 per setup evaluated)")
    axis.set_ylabel("ε: distance to Tables 1–2")
    axis.grid(True, which="both", alpha=0.3)
    figure.suptitle("ABC-SMC: ε by generation (labels: generation)")
    save_figure(figure, path)


# --------------------------------------------------------------------------------- the document


def generation_table(history, records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per stored generation: ε (None for generation 0: any finished setup), pyabc's proposals,
    the setups evaluated and their runs, the particles, acceptance rate and n_eff."""
    from stsmc.pipeline.studies.abc_smc import generations

    complete = {r["t"]: r for r in records if r["complete"]}
    table = []
    for g in generations(history):
        evaluated = complete[g.t]["evaluated"] if g.t in complete else g.proposed
        table.append({"generation": g.t, "epsilon": None if g.t == 0 else g.epsilon,
                      "proposed": g.proposed, "evaluated": evaluated,
                      "runs": RUNS_PER_SETUP * evaluated, "particles": g.particles,
                      "acceptance_rate": g.acceptance_rate, "n_eff": g.effective_size})
    return table


def claims_probabilities(runs, weights: Mapping[int, float], versus: Sequence[str]) -> dict[str, Any]:
    """Every claim of `claims.claim_catalogue(versus)` decided per particle and weighted."""
    from stsmc.pipeline.studies.claims import (
        SweepTable,
        claim_catalogue,
        decide_over_sweep,
        scenario_runs,
    )

    table = SweepTable(frame=runs[runs["scenario"].isin(list(weights))].reset_index(drop=True),
                       metadata={}, path=Path(RUNS_FILE))
    results = decide_over_sweep(scenario_runs(table), claim_catalogue(list(versus)))
    return {r.claim.name: {"text": r.claim.text, "steady_state": r.claim.steady_state,
                           **claim_probability(r.decisions, weights)} for r in results}


def best_row(posterior) -> dict[str, Any]:
    """The posterior's particle nearest the paper (ties: the first proposed)."""
    return posterior.sort_values(["distance", "key"], kind="stable").iloc[0].to_dict()


def stored_cells(row: Mapping[str, Any]) -> dict[tuple[str, str, str], float]:
    """A particle's 12 cells as the inference computed them (not the rerun's, whose last bits
    depend on the CPU)."""
    from stsmc.pipeline.studies.calibrate import cell_column
    from stsmc.pipeline.studies.claims import PAPER_CELLS

    return {cell: float(row[cell_column(cell)]) for cell in PAPER_CELLS}


def summary_document(*, params: Params, metadata: Mapping[str, Any],
                     records, table, posterior, margins, best, claims: Mapping[str, Any], stop: str | None) -> dict[str, Any]:
    from stsmc.pipeline.studies.abc_smc import STOP_REASONS
    from stsmc.pipeline.studies.calibrate import cell_column
    from stsmc.pipeline.studies.calibrated import REPRODUCE_RTOL, error_shape, setup_text
    from stsmc.pipeline.studies.claims import PAPER_CELLS
    from stsmc.pipeline.studies.tables import cell_name

    settings = metadata["infer"]
    cells = {}
    for cell in PAPER_CELLS:
        ours = float(best[cell_column(cell)])
        published = paper.PAPER_TABLES[cell[0]][cell[1]][cell[2]]
        cells[cell_name(cell)] = {"paper": published, "ours": ours, "ratio": ours / published}
    resisting = sorted(cells, key=lambda c: -abs(math.log(cells[c]["ratio"])))[:3]
    weights = posterior["weight"].to_numpy()
    distances = posterior["distance"].to_numpy()
    spent = RUNS_PER_SETUP * sum(r["evaluated"] for r in records)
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
                  "ln(ours/paper), SPEC §10), ε_{t+1} = the weighted quantile of generation t's "
                  "distances; generation 0 keeps every setup whose six runs finish",
        "stop": {"rule": {"max_generations": settings["max_generations"],
                          "budget_runs": settings["budget_runs"],
                          "minimum_epsilon": settings["minimum_epsilon"],
                          "epsilon_drop": settings["epsilon_drop"]},
                 "reason": stop, "text": STOP_REASONS.get(stop, "—") if stop else "—"},
        "generations": table,
        "abandoned": [r for r in records if not r["complete"]],
        "runs_spent": spent,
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
            "factors": {name: _plain(best[name]) for name in metadata["factors"]},
            "initial_error_rad": [float(best[f"initial_error_j{j + 1}"]) for j in range(6)],
            "setup": setup_text(best), "params_file": BEST_FILE,
            "reproduced_within": REPRODUCE_RTOL,  # relative, every cell (the rerun's own
            # difference depends on the CPU: `stsmc infer` prints it)
        },
        "claims": claims,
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
    header = ["generation", "ε", "proposed", "evaluated", "runs", "particles", "acceptance rate",
              "n_eff"]
    keys = ["generation", "epsilon", "proposed", "evaluated", "runs", "particles",
            "acceptance_rate", "n_eff"]
    rows = [[str(r["generation"]), "any finished" if r["epsilon"] is None else f"{r['epsilon']:.4f}",
             str(r["proposed"]), str(r["evaluated"]), str(r["runs"]), str(r["particles"]),
             f"{r['acceptance_rate']:.3f}", f"{r['n_eff']:.1f}"] for r in document["generations"]]
    csv_rows = [["" if r[k] is None else repr(r[k]) for k in keys] for r in document["generations"]]
    found.append(Table("generations", "ε and the runs spent per generation", header, rows, keys,
                       csv_rows, note="proposed: pyabc's count, up to the population's last "
                       "acceptance; evaluated: every setup run (the last batch's tail included); "
                       "runs = 6 × evaluated."))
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
                     "yes" if entry["identified"] else "no"])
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
    return found


# --------------------------------------------------------------------------------- writing


def write_inference(out: Path, params: Params, *, stop: str | None = None) -> dict[str, Any]:
    """inference.json, posterior.parquet, best.yaml, tables/ and figures/ from DIR's history.db
    and runs.parquet, staged and swapped in as a whole; returns inference.json's content and
    best.yaml's check (`calibrated.rerun_and_check`: "rerun", not written: its last bits
    depend on the CPU).
    `stop`: why the search stopped (the run knows; --analyse-only recomputes it from the
    database)."""
    import yaml

    from stsmc.pipeline.metrics import atomic_file, atomic_write_text, write_metrics_json
    from stsmc.pipeline.report.install import install_entries, staging
    from stsmc.pipeline.report.tables import write_tables
    from stsmc.pipeline.studies.abc_smc import generation_records, stop_reason
    from stsmc.pipeline.studies.calibrate import best_params
    from stsmc.pipeline.studies.calibrated import rerun_and_check
    from stsmc.pipeline.studies.infer import abc_settings
    from stsmc.pipeline.studies.sweep import write_parquet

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
    claims = claims_probabilities(runs, weights, metadata["infer"]["versus"])
    table = generation_table(history, records)
    document = summary_document(params=params, metadata=metadata,
                                records=records, table=table, posterior=posterior, margins=margins,
                                best=best, claims=claims, stop=stop)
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


def inference_section_markdown(document: Mapping[str, Any], link: str) -> str:
    """The report's "What the paper's tables imply" section from inference.json."""
    from stsmc.pipeline.controllers.registry import label
    from stsmc.pipeline.studies.claims import PAPER_CLAIMS

    post, best, margins = document["posterior"], document["best"], document["marginals"]
    generations = document["generations"]
    identified = margins["identified"]
    factors = margins["factors"]
    stop = document["stop"]
    lines = [
        "## What the paper's tables imply",
        "",
        f"Which setups could the paper have used? ABC-SMC (pyabc, {len(generations)} generations of "
        f"{document['provenance']['population']} setups, {document['runs_spent']} runs of "
        f"{document['provenance']['duration_s']:g} s; stopped: {stop['text']}) treated the "
        "scenario space's distributions as the prior and the distance to Tables 1–2 as the "
        f"discrepancy. The posterior's setups are within ε = {_num(post['epsilon'], 3)} of the "
        f"tables (a typical cell within ×{math.exp(post['epsilon']):.2f}; median distance "
        f"{post['distance_quantiles']['q50']:.3f}; n_eff = {post['n_eff']:.0f}); the nearest is at "
        f"**{best['distance']:.3f}** ([best.yaml]({link}/best.yaml): `stsmc run --params "
        f"results/{link}/best.yaml` reruns it). "
        + (f"The tables identify {len(identified)} of the {len(factors)} factors — "
           f"{', '.join(identified)} — " if identified else "The tables identify none of the factors ")
        + f"({margins['criterion']}; [marginals]({link}/figures/marginals.png), "
        f"[inference.json]({link}/inference.json)); the others' posteriors are not that far from "
        "their priors.",
        "",
    ]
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
    lines += [
        "Given those setups, how likely is each claim? The weighted share of the posterior's "
        "setups where it holds, ± its Monte Carlo standard error with n_eff draws and a Wilson 95 % "
        "interval:",
        "",
        "| claim | P(claim holds given the paper's tables) |",
        "|---|---|",
    ]
    claims = document["claims"]
    for name, (_, text) in PAPER_CLAIMS.items():
        lines.append(f"| {text} | {_probability_text(claims.get(name))} |")
    for other in document["provenance"]["versus"]:
        for group, words in (("errors", "RMS and average error"), ("chattering", "chattering")):
            lines.append(f"| HOSTSMC < {label(other)}: {words}, both conditions | "
                         f"{_probability_text(claims.get(f'versus/{other}/{group}'))} |")
    from stsmc.pipeline.studies.calibrated import _cell_words

    resisting = ", ".join(f"{_cell_words(c)} (ours/paper {best['cells'][c]['ratio']:.2f})"
                          for c in best["resisting_cells"])
    lines += ["", f"The cells that resist most at the best setup: {resisting}; its error-shape "
              f"floor (calibration.json's `error_shape`) is "
              f"{best['error_shape']['distance_floor']:.2f}. Every claim's part "
              f"is in [claims]({link}/tables/claims.md); ε per generation in "
              f"[generations]({link}/tables/generations.md)."]
    return "\n".join(lines)
