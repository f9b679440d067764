"""The seeded samples of `stsmc verify`: where each committed study is (`committed_paths`)
and, per study, the units to evaluate again with the current code on the study's engine, each
its task and the rows the study committed of it — a sweep's whole scenarios, a tune's single
trials, a calibration's setups and an inference's final-population particles — and the
summary values (a setup's distance and cells, a particle's distance) computed again from its
fresh rows. The sample is a function of (seed, the study's units) alone."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stsmc.pipeline.config import Params
from stsmc.pipeline.studies.parts import Task
from stsmc.pipeline.studies.values import plain_value
from stsmc.pipeline.studies.verification.compare import Unit, VerificationError, is_missing

STUDIES = ("sweep", "tune", "calibration", "inference")
SEED_TAG = 0x5E7F  # keeps the verification's sample apart from the studies' own seeds


def committed_paths(results: Path) -> dict[str, Path]:
    return {"sweep": results / "sweep" / "runs.parquet",
            "tune": results / "tune" / "trials.parquet",
            "calibration": results / "calibration",
            "inference": results / "inference"}


def sample_indices(seed: int, study: str, count: int, size: int) -> list[int]:
    """`count` distinct indices of `size` units, a function of (seed, study, count, size) alone."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, SEED_TAG, STUDIES.index(study)]))
    return sorted(int(i) for i in rng.choice(size, size=min(count, size), replace=False))


def study_engine(metadata: Mapping[str, Any]) -> str:
    """The engine a committed study ran on (its metadata's; a study made before the twin ran
    on Drake), so that its units are evaluated again on the same one."""
    return str(metadata.get("engine") or "drake")


def sweep_units(params: Params, runs_path: Path, count: int, seed: int) -> tuple[list[Unit], str]:
    from stsmc.pipeline.studies.scenarios import scenario_point
    from stsmc.pipeline.studies.sweep.run import ID_COLUMNS, run_scenario, with_overrides
    from stsmc.pipeline.studies.sweep.table import (
        SweepTableError,
        check_made_with,
        read_sweep_table,
    )

    try:
        table = read_sweep_table(runs_path)
        check_made_with(table, params)
    except SweepTableError as exc:
        raise VerificationError(str(exc)) from None
    frame, metadata = table.frame, table.metadata
    sweep_params = with_overrides(params, scenarios=int(metadata["sweep"]["scenarios"]),
                                  duration=float(metadata["sweep"]["duration"]))
    data, source = sweep_params.to_dict(), sweep_params.source or "<params>"
    scenarios = sorted(int(s) for s in frame["scenario"].unique())
    units = []
    for i in sample_indices(seed, "sweep", count, len(scenarios)):
        index = scenarios[i]
        rows = frame[frame["scenario"] == index]
        provenance = {k: str(rows.iloc[0][k]) for k in ("package_version", "git_revision", "sweep_hash")}
        units.append(Unit("sweep", f"sweep scenario {index}",
                          Task(index, run_scenario, (data, source, index, provenance, None,
                                                     study_engine(metadata), False, None,
                                                     scenario_point(sweep_params, index))),
                          rows, tuple(ID_COLUMNS)))
    return units, str(frame["git_revision"].iloc[0])


def trial_design(row: Mapping[str, Any], controller: str) -> dict[str, Any]:
    """The design a trials.parquet row was evaluated with (its controller's `design_*`)."""
    from stsmc.pipeline.studies.scenarios import controller_design_factors

    design = {}
    for name in controller_design_factors(controller):
        value = plain_value(row.get(f"design_{name}"))
        if not is_missing(value):
            design[name] = value
    return design


def tune_units(params: Params, trials_path: Path, count: int, seed: int) -> tuple[list[Unit], str]:
    from stsmc.pipeline.studies.tune.run import evaluate_trial, read_trials, setup_point, tune_hash

    frame, metadata = read_trials(trials_path)
    if metadata.get("tune_hash") != tune_hash(params, metadata["setups"]):
        raise VerificationError(f"{trials_path}: a tune study of other parameters: run `stsmc tune`")
    data, source = params.to_dict(), params.source or "<params>"
    records = frame.to_dict("records")
    units = []
    for i in sample_indices(seed, "tune", count, len(records)):
        row = records[i]
        setup, controller, condition = str(row["setup"]), str(row["controller"]), str(row["condition"])
        design = trial_design(row, controller)
        units.append(Unit("tune", f"tune trial {row['trial']} of {controller} on setup {setup} "
                          f"({condition})",
                          Task(i, evaluate_trial, (data, source, setup, controller, design, condition,
                                                   study_engine(metadata), False,
                                                   setup_point(params, setup))),
                          frame.iloc[[i]], ("condition",)))
    return units, str(metadata.get("git_revision"))


def calibration_units(params: Params, folder: Path, count: int, seed: int) -> tuple[list[Unit], str]:
    from stsmc.pipeline.studies.calibrate.run import (
        COORDINATE_PREFIX,
        RUNS_FILE,
        TRIALS_FILE,
        calibrate_hash,
        evaluate_setup,
        read_calibration_table,
        study_params,
    )
    from stsmc.pipeline.studies.sweep.run import ID_COLUMNS

    trials, metadata = read_calibration_table(folder / TRIALS_FILE)
    runs, _ = read_calibration_table(folder / RUNS_FILE)
    run_params = study_params(params)
    if metadata.get("params_identity") != calibrate_hash(run_params, []):
        raise VerificationError(f"{folder / TRIALS_FILE}: a calibration of other parameters: run "
                                "`stsmc calibrate`")
    data, source = run_params.to_dict(), run_params.source or "<params>"
    records = trials.to_dict("records")
    units = []
    for i in sample_indices(seed, "calibration", count, len(records)):
        row = records[i]
        trial = int(row["trial"])
        coordinates = {k.removeprefix(COORDINATE_PREFIX): float(v) for k, v in row.items()
                       if k.startswith(COORDINATE_PREFIX) and not is_missing(v)}
        committed = runs[runs["scenario"] == trial]
        provenance = {k: str(committed.iloc[0][k]) for k in ("package_version", "git_revision",
                                                             "sweep_hash")}
        units.append(Unit("calibration", f"calibration trial {trial} ({row['origin']})",
                          Task(trial, evaluate_setup, (data, source, trial, coordinates, provenance,
                                                       study_engine(metadata))),
                          committed, tuple(ID_COLUMNS), extra=row))
    return units, str(metadata.get("git_revision"))


def calibration_summary_rows(unit: Unit, fresh_rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The fresh setup's distance and cells beside the committed trial row's, as one row each
    (so `compare_rows` compares them like any other column)."""
    from stsmc.pipeline.studies.calibrate.run import cell_column, evaluated
    from stsmc.pipeline.studies.sweep.paper_distance import PAPER_CELLS

    entry = evaluated(int(unit.extra["trial"]), str(unit.extra["origin"]), {}, list(fresh_rows))
    fresh = {"status": entry.status, "distance": entry.distance,
             "worst_cell_factor": entry.worst_factor,
             **{cell_column(c): entry.cells.get(c, math.nan) for c in PAPER_CELLS}}
    return [fresh]


def inference_units(params: Params, folder: Path, count: int, seed: int) -> tuple[list[Unit], str]:
    """A seeded sample of the final population's particles (runs.parquet's scenarios): each
    unit the particle's setup run again on the inference's engine at its coordinates (the
    `u_<name>` columns of its rows) and infer.versus' runs on it as the inference made them,
    compared with every row runs.parquet holds of the particle; its distance to the paper is
    compared with the history's (`inference_summary_rows`)."""
    from stsmc.pipeline.interfaces import PAPER_CONTROLLER_NAMES
    from stsmc.pipeline.studies.calibrate.run import COORDINATE_PREFIX
    from stsmc.pipeline.studies.infer.posterior import open_history
    from stsmc.pipeline.studies.infer.run import (
        HISTORY_FILE,
        RUNS_FILE,
        evaluate_setup,
        params_identity,
        read_runs,
        study_params,
        versus_tasks,
    )
    from stsmc.pipeline.studies.sweep.run import ID_COLUMNS

    runs, metadata = read_runs(folder / RUNS_FILE)
    if metadata.get("params_identity") != params_identity(params):
        raise VerificationError(f"{folder / RUNS_FILE}: an inference of other parameters: run "
                                "`make infer`")
    history = open_history(folder / HISTORY_FILE)
    t = int(history.max_t)
    if int(metadata["generation"]) != t:
        raise VerificationError(f"{folder / RUNS_FILE}: the runs of generation "
                                f"{metadata['generation']}, the history's last is {t}: run "
                                "`make infer`")
    distances = {int(p.sum_stat["key"]): float(p.distance)
                 for p in history.get_population(t).particles}
    study = study_params(params)
    data, source = study.to_dict(), study.source or "<params>"
    engine = study_engine(metadata)
    keys = sorted(int(k) for k in runs["scenario"].unique())
    units = []
    for i in sample_indices(seed, "inference", count, len(keys)):
        key = keys[i]
        committed = runs[runs["scenario"] == key]
        paper = committed[committed["controller"].isin(PAPER_CONTROLLER_NAMES)]
        if paper.empty or key not in distances:
            raise VerificationError(f"{folder / RUNS_FILE}: particle {key} is not one of the "
                                    f"history's generation {t}: not this inference's runs")
        first = paper.iloc[0]
        coordinates = {name: float(first[COORDINATE_PREFIX + name])
                       for name in metadata["dimensions"]}
        provenance = {k: str(first[k]) for k in ("package_version", "git_revision", "sweep_hash")}
        units.append(Unit("inference", f"inference particle {key}",
                          Task(key, evaluate_setup, (data, source, key, coordinates, provenance,
                                                     engine)),
                          committed, tuple(ID_COLUMNS),
                          extra={"key": key, "distance": distances[key]},
                          more=tuple(versus_tasks(study, {key: coordinates}, provenance,
                                                  engine))))
    return units, str(metadata.get("git_revision"))


def inference_summary_rows(unit: Unit, fresh_rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The fresh setup's distance to the paper (from its six runs) beside the history's."""
    from stsmc.pipeline.interfaces import PAPER_CONTROLLER_NAMES
    from stsmc.pipeline.studies.calibrate.run import evaluated
    from stsmc.pipeline.studies.infer.run import ORIGIN

    paper = [row for row in fresh_rows if row.get("controller") in PAPER_CONTROLLER_NAMES]
    return [{"distance": evaluated(int(unit.extra["key"]), ORIGIN, {}, paper).distance}]
