"""What a calibration found (`calibrate.py`'s tables → DIR/best.yaml, calibration.json,
claims.json, tables/, figures/), and its report section "Nearest the paper" (`markdown`).

The best setup is the nearest of the T trials of the search (warm start included; the samples
around it are for the claims). It is run again here, in this process (`rerun`), from best.yaml's
parameters: its 12 cells must equal the trial's (to `rerun.REPRODUCE_RTOL` relative: the same runs, summed in
the same order; a difference means best.yaml does not reproduce the trial, and nothing is
written). The claims near the paper are the sweep's (`studies.claims`, in its claims.json
format) over two sets of setups: every evaluated one within `calibrate.near_distance`, and the
`around` samples round the best.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stsmc.pipeline.analysis import paper
from stsmc.pipeline.config import Params
from stsmc.pipeline.studies.calibrate.rerun import REPRODUCE_RTOL, rerun_and_check
from stsmc.pipeline.studies.calibrate.run import (
    BEST_FILE,
    CLAIMS_FILE,
    DIRECTIONS,
    OWNED_ENTRIES,
    RUNS_FILE,
    SUMMARY_FILE,
    TRIALS_FILE,
    best_params,
    calibrate_hash,
    cell_column,
    read_calibration_table,
    study_params,
)
from stsmc.pipeline.studies.parts import StudyError
from stsmc.pipeline.studies.values import plain_value

SETS = {
    "near_paper": "every evaluated setup within the stated distance of Tables 1–2",
    "around_best": "the setups sampled in a box round the best one",
}


def params_identity(params: Params) -> str:
    """What a calibration's results depend on in a parameter file (the warm start aside)."""
    return calibrate_hash(study_params(params), [])


# --------------------------------------------------------------------------------- the best setup


def best_row(trials) -> Mapping[str, Any]:
    """The nearest of the search's trials (ties: the first)."""
    search = trials[trials["origin"] != "around"].sort_values(["distance", "trial"], kind="stable")
    return search.iloc[0].to_dict()


def setup_text(row: Mapping[str, Any]) -> str:
    """The setup in words: initial error, reference, Ts, payload, friction, disturbance,
    measurement, torque limit, design."""
    signs = "".join("+" if row[f"initial_error_j{j + 1}"] >= 0 else "−" for j in range(6))
    reference = (f"{row['reference_family']} reference" if row["reference_family"] == "setpoint"
                 else f"{row['reference_family']} reference at ×{row['amplitude_scale']:.2f} "
                      f"amplitude, {row['reference_frequency']:.3g} Hz")
    noise = "no noise" if row["noise_std"] == 0 else f"noise σ = {row['noise_std']:g} rad"
    limit = "no torque limit" if row["torque_limit"] == "none" else f"torque limit {row['torque_limit']}"
    slopes = [f"{name.upper()} {float(row[f'{name}_sliding_slope']):.3g}"
              for name in ("tsmc", "esmc", "hostsmc") if _given(row, f"{name}_sliding_slope")]
    slope = (f"α = {row['sliding_slope']:.3g} 1/s" if not slopes else
             f"α = {', '.join(slopes)} 1/s (the baselines' {row['sliding_slope']:.3g})")
    design = (f"{slope}, Γ and L margins {row['gamma_margin']:.2f} "
              f"and {row['rate_margin']:.2f}, gain margins TSMC ×{row['tsmc_gain_margin']:.2f}, "
              f"ESMC ×{row['esmc_gain_margin']:.3g}, HOSTSMC ×{row['hostsmc_gain_margin']:.2f} "
              f"({row['hostsmc_rule']}), observer μ = {row['observer_accuracy']:.3g}")
    # the mechanisms (method §13), when the setup has them as factors
    run = [f"{float(row['duration']):.3g} s runs"] if _given(row, "duration") else []
    if _given(row, "computation_delay"):
        run.append(f"computation delay {int(row['computation_delay'])} samples")
    if _given(row, "actuator_lag"):
        lag = float(row["actuator_lag"])
        run.append("no actuator lag" if lag < 1e-4 else f"actuator lag {1e3 * lag:.3g} ms")
    mechanisms = "".join(f"; {part}" for part in run)
    return (f"initial error {row['initial_error']:.3g} rad per joint (signs {signs}); {reference}; "
            f"Ts = {1e3 * row['control_period']:g} ms{mechanisms}; payload {row['payload_mass']:.2f} kg "
            f"(r = {100 * row['payload_radius']:.1f} cm), link masses ×{row['link_mass_scale']:.2f}; "
            f"friction ×{row['friction_scale']:.2f} (v_s = {row['coulomb_smoothing_velocity']:.3g} "
            f"rad/s), disturbance ×{row['disturbance_scale']:.2f}; {noise}, quantization "
            f"{row['quantization']}; {limit}; design: {design}")


def _given(row: Mapping[str, Any], name: str) -> bool:
    """`row` has a value of factor `name` (not absent, None or NaN: a factor the study lacks)."""
    value = row.get(name)
    if value is None:
        return False
    try:
        return not math.isnan(float(value))
    except (TypeError, ValueError):
        return True


# --------------------------------------------------------------------------------- claims near the paper


def _set_analysis(runs, metadata: Mapping[str, Any], trials: Sequence[int], path: Path,
                  steady_state_from_s: float):
    from stsmc.pipeline.studies.sweep.factors import analyse_sweep
    from stsmc.pipeline.studies.sweep.table import SweepTable

    if not trials:
        return None
    frame = runs[runs["scenario"].isin(list(trials))].reset_index(drop=True)
    table = SweepTable(frame=frame, metadata={"sweep": metadata["sweep"],
                                              "factors": metadata["factors"]}, path=path)
    return analyse_sweep(table, steady_state_from_s=steady_state_from_s)


def claims_near_paper(trials, runs, metadata: Mapping[str, Any], params: Params,
                      path: Path) -> dict[str, Any]:
    """claims.json: the sweep's claims document over each set of SETS (None for an empty set)."""
    from stsmc.pipeline.studies.sweep.tables import claims_document

    settings = metadata["calibrate"]
    near = sorted(int(t) for t in trials.loc[trials["distance"] <= settings["near_distance"], "trial"])
    around = sorted(int(t) for t in trials.loc[trials["origin"] == "around", "trial"])
    document: dict[str, Any] = {"near_distance": settings["near_distance"],
                                "around_radius": settings["around_radius"]}
    for name, members in (("near_paper", near), ("around_best", around)):
        analysis = _set_analysis(runs, metadata, members, path, params.report.steady_state_from_s)
        document[name] = {"definition": SETS[name], "trials": members,
                          **({} if analysis is None else claims_document(analysis))}
    return document


def paper_claim_shares(claims: Mapping[str, Any]) -> dict[str, Any]:
    """{set: {claim: {k, n, share, ci95}}} of the paper's three claims (whole run)."""
    from stsmc.pipeline.studies.sweep.claims import PAPER_CLAIMS

    return {name: {claim: {key: claims[name]["claims"][claim][key]
                           for key in ("k", "n", "share", "ci95")}
                   for claim in PAPER_CLAIMS} if "claims" in claims[name] else None
            for name in SETS}


# --------------------------------------------------------------------------------- tables, figures


def paper_tables(cells: Mapping[tuple[str, str, str], float]) -> list[Any]:
    """Tables 1–2's layout: per controller and condition, the paper's value, the calibrated
    setup's and their ratio."""
    from stsmc.pipeline.report.tables import paper_comparison_table

    metrics: dict[str, Any] = {"provenance": {}}
    for (metric, controller, condition), value in cells.items():
        metrics.setdefault(controller, {}).setdefault(condition, {})[metric] = value
    return [
        paper_comparison_table(metrics, "rms_error_m", "table1_rms_error_calibrated",
                               "Table 1 (RMS of e_p): the paper and the calibrated setup", {}),
        paper_comparison_table(metrics, "average_error_m", "table2_average_error_calibrated",
                               "Table 2 (average of e_p): the paper and the calibrated setup", {}),
    ]


def distance_figure(trials, document: Mapping[str, Any], path: Path) -> None:
    """Every trial's distance and the best so far against the trial number."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from stsmc.pipeline.report.figures import save_figure

    figure, axis = plt.subplots(figsize=(8, 4.5), layout="constrained")
    search = trials[trials["origin"] != "around"].sort_values("trial")
    for origin, marker in (("warm_start", "s"), ("search", "o"), ("around", "^")):
        rows = trials[(trials["origin"] == origin) & np.isfinite(trials["distance"])]
        axis.scatter(rows["trial"], rows["distance"], s=10, marker=marker, alpha=0.6,
                     label=origin.replace("_", " "))
    axis.step(search["trial"], np.minimum.accumulate(search["distance"].to_numpy()), where="post",
              color="black", lw=1.2, label="best so far")
    sweep = document.get("sweep_best")
    if sweep:
        axis.axhline(sweep["distance"], color="grey", ls="--", lw=0.9,
                     label=f"the sweep's best ({sweep['distance']:.2f})")
    axis.axhline(document["near_paper"]["distance"], color="tab:green", ls=":", lw=0.9,
                 label=f"near the paper (≤ {document['near_paper']['distance']:g})")
    axis.set_yscale("log")
    axis.set_xlabel("trial")
    axis.set_ylabel("distance to Tables 1–2 (RMS of ln ours/paper)")
    axis.set_title(f"Calibration ({document['provenance']['sampler']}): distance by trial")
    axis.grid(True, alpha=0.3, which="both")
    axis.legend(fontsize="small", loc="upper right")
    save_figure(figure, path)


def position_error_figures(logs: Mapping[str, Mapping[str, Any]], folder: Path) -> list[str]:
    """e_p(t) of the calibrated setup per condition, like the paper's Figures 8 and 11."""
    from stsmc.pipeline.report.figures import position_error_figure

    names = []
    for condition in ("certain", "uncertain"):
        runs = {c: by[condition] for c, by in logs.items() if condition in by}
        name = f"position_error_{condition}.png"
        position_error_figure(runs, condition, folder / name, setup="calibrated setup")
        names.append(name)
    return names


# --------------------------------------------------------------------------------- calibration.json


def _number(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def cells_beside_paper(row: Mapping[str, Any]) -> tuple[dict[str, dict[str, float]], list[str]]:
    """A setup's 12 cells (a calibration trial's or an inference particle's row) beside the
    paper's, {cell: {paper, ours, ratio}}, and the three farthest from it in log ratio."""
    from stsmc.pipeline.studies.sweep.paper_distance import PAPER_CELLS
    from stsmc.pipeline.studies.sweep.tables import cell_name

    cells = {}
    for cell in PAPER_CELLS:
        ours = float(row[cell_column(cell)])
        published = paper.PAPER_TABLES[cell[0]][cell[1]][cell[2]]
        cells[cell_name(cell)] = {"paper": published, "ours": ours, "ratio": ours / published}
    resisting = sorted(cells, key=lambda c: -abs(math.log(cells[c]["ratio"])))[:3]
    return cells, resisting


def summary_document(trials, metadata: Mapping[str, Any], row: Mapping[str, Any],
                     claims: Mapping[str, Any], params: Params) -> dict[str, Any]:
    settings = metadata["calibrate"]
    search = trials[trials["origin"] != "around"].sort_values("trial")
    around = trials[trials["origin"] == "around"]
    cells, resisting = cells_beside_paper(row)
    warm = metadata.get("warm_start") or []
    return {
        "provenance": {
            "package_version": metadata["package_version"], "git_revision": metadata["git_revision"],
            "calibrate_hash": metadata["calibrate_hash"], "params_identity": params_identity(params),
            "sampler": settings["sampler"], "seed": settings["seed"], "trials": settings["trials"],
            "batch": settings["batch"], "duration_s": settings["duration"],
            "warm_start": settings["warm_start"], "fixed": settings["fixed"],
            "dimensions": metadata["dimensions"], "space": settings.get("space", "sweep"),
            # the engine that ran the search (a table before the twin: Drake)
            "engine": metadata.get("engine", "drake"),
        },
        "distance": "RMS over the 12 cells of Tables 1–2 of ln(ours/paper) (method §10); +∞ for a "
                    "setup where any of its six runs did not finish",
        "best": {
            "trial": int(row["trial"]), "origin": row["origin"], "distance": float(row["distance"]),
            "worst_cell_factor": float(row["worst_cell_factor"]), "cells": cells,
            "resisting_cells": resisting,
            "error_shape": error_shape(cells),
            "factors": {name: plain_value(row[name]) for name in metadata["factors"]},
            "initial_error_rad": [float(row[f"initial_error_j{j + 1}"]) for j in range(6)],
            "directions": {d: float(row[f"u_{d}"]) for d in DIRECTIONS},
            "setup": setup_text(row), "params_file": BEST_FILE,
            "reproduced_within": REPRODUCE_RTOL,  # relative, every judged cell (`rerun_and_check`)
        },
        "sweep_best": ({"scenario": warm[0]["scenario"], "distance": warm[0]["sweep_distance"]}
                       if warm else None),
        "drake_check": metadata.get("drake_check"),  # as the tables record it (studies/drake_check/)
        "trials_used": int(len(search)),
        "finished_setups": int(np.isfinite(search["distance"]).sum()),
        "best_so_far": [_number(v) for v in np.minimum.accumulate(search["distance"].to_numpy())],
        "around": {"setups": int(len(around)), "radius": settings["around_radius"],
                   "best_distance": _number(float(around["distance"].min())) if len(around) else None,
                   "median_distance": (_number(float(around["distance"].median()))
                                       if len(around) else None)},
        "near_paper": {"distance": settings["near_distance"],
                       "setups": len(claims["near_paper"]["trials"])},
        "claims": paper_claim_shares(claims),
    }


def error_shape(cells: Mapping[str, Mapping[str, float]]) -> dict[str, Any]:
    """RMS/average of e_p per run, ours and the paper's, and the distance floor it implies.

    A run's two cells move together when a setup scales its error; what no scale changes is
    their ratio RMS/average (≈ 1 for an error constant over the run, ≫ 1 for a decaying
    transient). With d = ln(ours' ratio / the paper's) for a run, the nearest its two cells can
    both be is |ln| = |d|/2 each, so the distance is at least sqrt(mean over the runs of (d/2)²)."""
    runs, gaps = {}, []
    for controller in ("tsmc", "esmc", "hostsmc"):
        for condition in ("certain", "uncertain"):
            rms = cells[f"rms_error_m/{controller}/{condition}"]
            average = cells[f"average_error_m/{controller}/{condition}"]
            ours, published = rms["ours"] / average["ours"], rms["paper"] / average["paper"]
            runs[f"{controller}/{condition}"] = {"paper": published, "ours": ours}
            gaps.append(math.log(ours / published) / 2.0)
    return {"rms_over_average": runs, "distance_floor": float(np.sqrt(np.mean(np.square(gaps))))}


# --------------------------------------------------------------------------------- writing


def write_calibration(out: Path, params: Params, *, figures: bool = True) -> dict[str, Any]:
    """best.yaml, calibration.json, claims.json, tables/ and figures/ from DIR's tables,
    staged and swapped in as a whole; returns calibration.json's content. `figures` False:
    no figures/ (`stsmc verify` compares the documents only)."""
    import yaml

    from stsmc.pipeline.analysis.metrics import atomic_write_text, write_metrics_json
    from stsmc.pipeline.report.install import install_entries, owned, staging
    from stsmc.pipeline.report.tables import write_tables

    out = Path(out)
    trials, metadata = read_calibration_table(out / TRIALS_FILE)
    runs, _ = read_calibration_table(out / RUNS_FILE)
    expected = calibrate_hash(study_params(params), [])
    if metadata.get("params_identity", expected) != expected:
        raise StudyError(f"{out / TRIALS_FILE}: a calibration of other parameters: run "
                         "`stsmc calibrate`")
    row = best_row(trials)
    if not math.isfinite(row["distance"]):
        raise StudyError(f"{out / TRIALS_FILE}: no setup finished all six runs")
    best = best_params(study_params(params), row)
    from stsmc.pipeline.studies.sweep.paper_distance import PAPER_CELLS

    stored = {cell: float(row[cell_column(cell)]) for cell in PAPER_CELLS}
    again = rerun_and_check(stored, best, params.report, engine=metadata.get("engine", "drake"),
                            study="calibration", unit="trial")
    claims = claims_near_paper(trials, runs, metadata, params, out / RUNS_FILE)
    document = summary_document(trials, metadata, row, claims, params)
    header = (f"# stsmc calibrate: the setup nearest the paper's Tables 1–2 (trial {int(row['trial'])}, "
              f"distance {row['distance']:.4f}).\n# A complete parameter file: "
              f"`stsmc run --params {out / BEST_FILE}` gives its 12 cells (calibration.json).\n")
    with staging(out) as folder:
        atomic_write_text(folder / BEST_FILE,
                          header + yaml.safe_dump(best.to_dict(), sort_keys=False, allow_unicode=True))
        write_metrics_json(document, folder / SUMMARY_FILE)
        write_metrics_json(claims, folder / CLAIMS_FILE)
        write_tables(paper_tables(again["cells"]), folder / "tables", document["provenance"])
        if figures:
            (folder / "figures").mkdir()
            distance_figure(trials, document, folder / "figures" / "distance_by_trial.png")
            position_error_figures(again["logs"], folder / "figures")
        install_entries(folder, out, owned(OWNED_ENTRIES, figures))
    return {**document, "rerun": again["check"]}  # the check: not written (CPU-dependent bits)


# --------------------------------------------------------------------------------- report section


def read_summary(path: Path) -> dict[str, Any]:
    """calibration.json (and its claims.json beside it); StudyError (one line) if unreadable."""
    import json

    path = Path(path)
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
        document["claims_document"] = json.loads((path.parent / CLAIMS_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise StudyError(f"{path}: not a readable calibration summary ({exc})") from None
    if "best" not in document or "provenance" not in document:
        raise StudyError(f"{path}: not a stsmc calibration summary (no best setup)")
    return document
