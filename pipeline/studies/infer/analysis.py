"""What an inference says (`run`'s history.db and runs.parquet → DIR/inference.json,
posterior.parquet, best.yaml, tables/, figures/), and its report section "What the paper's tables
imply". Everything here is made from those two files alone (`stsmc infer --analyse-only`).

This module puts it together: inference.json's document (`summary_document`), the files
(`write_inference`) and the document read back (`read_summary`). The parts, each with its why:
the posterior and the factors the tables identify (`posterior`), the claims' probabilities
(`claims`), the generations (`generations`), the calibration's point search placed in the
posterior (`calibration`); what shows them: `tables`, `figures` and the report section
(`markdown`).

The best setup is the posterior's particle nearest the paper (smallest distance, ties: the
first proposed). best.yaml is its complete parameter file (`calibrate.best_params`, as the
calibration writes its own); its six runs are run again here, in this process, on Drake
(`calibrate.rerun.rerun`), and every cell must equal the particle's to `rerun.REPRODUCE_RTOL`
(the calibration's check; bit-identical on the machine that ran the inference), else nothing
is written. The largest relative difference found is recorded.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stsmc.pipeline.config import Params
from stsmc.pipeline.studies.calibrate.run import COORDINATE_PREFIX, DIRECTIONS
from stsmc.pipeline.studies.infer.calibration import calibration_comparison
from stsmc.pipeline.studies.infer.claims import (
    claim_decisions,
    claims_as_epsilon_tightens,
    claims_probabilities,
)
from stsmc.pipeline.studies.infer.figures import claims_figure, epsilon_figure, marginals_figure
from stsmc.pipeline.studies.infer.generations import generation_table, history_epsilon
from stsmc.pipeline.studies.infer.posterior import SIGNS, marginals, open_history, posterior_frame
from stsmc.pipeline.studies.infer.run import (
    HISTORY_FILE,
    RUNS_FILE,
    RUNS_PER_SETUP,
    params_identity,
    read_runs,
    study_params,
)
from stsmc.pipeline.studies.infer.tables import tables
from stsmc.pipeline.studies.infer.weighted import effective_size, weighted_quantiles
from stsmc.pipeline.studies.parts import StudyError
from stsmc.pipeline.studies.values import plain_value

SUMMARY_FILE = "inference.json"
POSTERIOR_FILE = "posterior.parquet"
BEST_FILE = "best.yaml"
OWNED_ENTRIES = (SUMMARY_FILE, POSTERIOR_FILE, BEST_FILE, "tables", "figures")


def best_row(posterior) -> dict[str, Any]:
    """The posterior's particle nearest the paper (ties: the first proposed)."""
    return posterior.sort_values(["distance", "key"], kind="stable").iloc[0].to_dict()


def stored_cells(row: Mapping[str, Any]) -> dict[tuple[str, str, str], float]:
    """A particle's 12 cells as the inference computed them (not the rerun's, whose last bits
    depend on the CPU)."""
    from stsmc.pipeline.studies.calibrate.run import cell_column
    from stsmc.pipeline.studies.sweep.paper_distance import PAPER_CELLS

    return {cell: float(row[cell_column(cell)]) for cell in PAPER_CELLS}


def summary_document(*, params: Params, metadata: Mapping[str, Any],
                     records, table, posterior, margins, best, claims: Mapping[str, Any],
                     stop: str | None, tightening: Mapping[str, Any] | None = None,
                     calibration: Mapping[str, Any] | None = None) -> dict[str, Any]:
    from stsmc.pipeline.studies.calibrate.analysis import (
        cells_beside_paper,
        error_shape,
        setup_text,
    )
    from stsmc.pipeline.studies.calibrate.rerun import REPRODUCE_RTOL
    from stsmc.pipeline.studies.infer.abc_smc import STOP_REASONS

    settings = metadata["infer"]
    cells, resisting = cells_beside_paper(best)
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


# --------------------------------------------------------------------------------- writing


def write_inference(out: Path, params: Params, *, stop: str | None = None,
                    calibration: Path | None = None, figures: bool = True) -> dict[str, Any]:
    """inference.json, posterior.parquet, best.yaml, tables/ and figures/ from DIR's history.db
    and runs.parquet, staged and swapped in as a whole; returns inference.json's content and
    best.yaml's check (`calibrate.rerun.rerun_and_check`: "rerun", not written: its last bits
    depend on the CPU).
    `stop`: why the search stopped (the run knows; --analyse-only recomputes it from the
    database). `calibration`: a calibration's trials.parquet of the same space, whose best
    setup is placed in the posterior (`calibration_comparison`). `figures` False: no figures/
    (`stsmc verify` compares the documents only)."""
    import yaml

    from stsmc.pipeline.analysis.metrics import atomic_file, atomic_write_text, write_metrics_json
    from stsmc.pipeline.report.install import install_entries, owned, staging
    from stsmc.pipeline.report.tables import write_tables
    from stsmc.pipeline.studies.calibrate.rerun import rerun_and_check
    from stsmc.pipeline.studies.calibrate.run import best_params
    from stsmc.pipeline.studies.infer.abc_smc import stop_reason
    from stsmc.pipeline.studies.infer.history import (
        evaluation_records,
        generation_records,
        move_records,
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
                             sessions(out / HISTORY_FILE), move_records(out / HISTORY_FILE))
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
        if figures:
            drawn = folder / "figures"
            drawn.mkdir()
            marginals_figure(study, posterior, margins, drawn / "marginals.png")
            epsilon_figure(table, drawn / "epsilon_by_generation.png")
            claims_figure(tightening, drawn / "claims_as_epsilon_tightens.png")
        install_entries(folder, out, owned(OWNED_ENTRIES, figures))
    return {**document, "rerun": again["check"]}


# --------------------------------------------------------------------------------- reading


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
