"""`stsmc drake-check`: a committed study's Drake check made again, without the study.

A study on the twin records its Drake check in its tables' metadata (`drake_check/`). When
the check's rule changes and the study's values do not, re-running the study (the tune: ≈ 20
min) only to re-record its check is waste: this re-runs the units the committed record names
(the same sample) on Drake beside the twin and its twin′ ensemble, compares them with the
committed rows by `drake_check.compare_units`, and writes the new record into the tables'
metadata in place — the Arrow data as it was, bit for bit (`rewrite_metadata`), so the
study's values cannot move. A check that fails writes nothing (one line, exit 1).

Each study's units are rebuilt from its committed table as the study built them:
- sweep: "scenario N" → `sweep.run_scenario` (the claims' flips too, `drake_check.claim_flips`);
- tune: "trial T of C on setup S (condition)" → `tune.evaluate_trial` with the row's design;
- calibration: "setup T (origin)" → `calibrate.evaluate_setup` at the trial's coordinates;
- inference: "particle K" → `infer.evaluate_setup` at the particle's coordinates.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from stsmc.pipeline.config import Params
from stsmc.pipeline.studies.engine import Session
from stsmc.pipeline.studies.parts import JsonFormat, PartStore, StudyError, Task
from stsmc.pipeline.studies.verification.units import STUDIES, committed_paths

TUNE_UNIT = re.compile(r"^(?:trial (?P<trial>-?\d+)|the rule design) of (?P<controller>\S+) on "
                       r"setup (?P<setup>.+) \((?P<condition>\w+)\)$")


def _json_rows(value: Any) -> list[dict[str, Any]]:
    rows = value if isinstance(value, list) else [value]
    return json.loads(json.dumps(rows, sort_keys=True, default=str))


def sweep_units(params: Params, results: Path):
    from stsmc.pipeline.studies import drake_check as check
    from stsmc.pipeline.studies.scenarios import scenario_point
    from stsmc.pipeline.studies.sweep.run import (
        ENGINE_ARGUMENT,
        ID_COLUMNS,
        run_scenario,
        with_overrides,
    )
    from stsmc.pipeline.studies.sweep.table import read_sweep_table

    path = committed_paths(results)["sweep"]
    table = read_sweep_table(path)
    frame, metadata = table.frame, table.metadata
    sweep = with_overrides(params, scenarios=int(metadata["sweep"]["scenarios"]),
                           duration=float(metadata["sweep"]["duration"]))
    data, source = sweep.to_dict(), sweep.source or "<params>"
    units = []
    for name in _recorded(metadata, path):
        index = int(name.split()[-1])
        rows = frame[frame["scenario"] == index]
        provenance = {k: str(rows.iloc[0][k]) for k in ("package_version", "git_revision",
                                                        "sweep_hash")}
        task = check.drake_task(Task(index, run_scenario, (data, source, index, provenance, None,
                                                           "compiled", True, False,
                                                           scenario_point(sweep, index))),
                                ENGINE_ARGUMENT)
        units.append(check.CheckUnit(name, task, _own(rows), tuple(ID_COLUMNS)))
    return units, [path], metadata, None


def _own(rows: Any) -> Any:
    """A unit's committed rows with the columns only other units have (all missing here)
    dropped: the columns the study compared, so the counts are the study's."""
    return rows.dropna(axis=1, how="all")


def tune_units(params: Params, results: Path):
    from stsmc.pipeline.studies import drake_check as check
    from stsmc.pipeline.studies.tune.run import (
        ENGINE_ARGUMENT,
        RULE_TRIAL,
        evaluate_trial,
        read_trials,
        setup_point,
    )
    from stsmc.pipeline.studies.verification.units import trial_design

    path = committed_paths(results)["tune"]
    frame, metadata = read_trials(path)
    data, source = params.to_dict(), params.source or "<params>"
    units = []
    for key, name in enumerate(_recorded(metadata, path)):
        match = TUNE_UNIT.match(name)
        if match is None:
            raise StudyError(f"{path}: its Drake check names a unit {name!r} that is not a trial")
        trial = RULE_TRIAL if match["trial"] is None else int(match["trial"])
        rows = frame[(frame["setup"].astype(str) == match["setup"])
                     & (frame["controller"] == match["controller"])
                     & (frame["trial"] == trial) & (frame["condition"] == match["condition"])]
        if len(rows) != 1:
            raise StudyError(f"{path}: its Drake check's unit {name!r} is not one of its rows")
        design = trial_design(rows.iloc[0].to_dict(), match["controller"])
        task = check.drake_task(Task(key, evaluate_trial, (data, source, match["setup"],
                                                           match["controller"], design,
                                                           match["condition"], "compiled", False,
                                                           setup_point(params, match["setup"]))),
                                ENGINE_ARGUMENT)
        units.append(check.CheckUnit(name, task, _own(rows.drop(columns=["condition"])), ()))

    def fresh(unit, result):  # as the study reads a result (`tune._checked`)
        return [{k: v for k, v in _json_rows(result)[0].items() if k != "design"}]

    return units, [path], metadata, fresh


def calibration_units(params: Params, results: Path):
    from stsmc.pipeline.studies import drake_check as check
    from stsmc.pipeline.studies.calibrate.run import (
        COORDINATE_PREFIX,
        ENGINE_ARGUMENT,
        RUNS_FILE,
        TRIALS_FILE,
        evaluate_setup,
        read_calibration_table,
        study_params,
    )
    from stsmc.pipeline.studies.sweep.run import ID_COLUMNS

    folder = committed_paths(results)["calibration"]
    trials, metadata = read_calibration_table(folder / TRIALS_FILE)
    runs, _ = read_calibration_table(folder / RUNS_FILE)
    run_params = study_params(params)
    data, source = run_params.to_dict(), run_params.source or "<params>"
    units = []
    for name in _recorded(metadata, folder / TRIALS_FILE):
        trial = int(name.split()[1])
        row = trials[trials["trial"] == trial].iloc[0].to_dict()
        coordinates = {k.removeprefix(COORDINATE_PREFIX): float(v) for k, v in row.items()
                       if k.startswith(COORDINATE_PREFIX) and v == v}
        committed = runs[runs["scenario"] == trial]
        provenance = {k: str(committed.iloc[0][k]) for k in ("package_version", "git_revision",
                                                             "sweep_hash")}
        task = check.drake_task(Task(trial, evaluate_setup, (data, source, trial, coordinates,
                                                             provenance, "compiled")),
                                ENGINE_ARGUMENT)
        units.append(check.CheckUnit(name, task, _own(committed.drop(columns=["origin"])),
                                     tuple(ID_COLUMNS)))
    return units, [folder / TRIALS_FILE, folder / RUNS_FILE], metadata, None


def inference_units(params: Params, results: Path):
    from stsmc.pipeline.studies import drake_check as check
    from stsmc.pipeline.studies.calibrate.run import COORDINATE_PREFIX
    from stsmc.pipeline.studies.infer.run import (
        DRAKE_CHECK_OFFSET,
        ENGINE_ARGUMENT,
        RUNS_FILE,
        evaluate_setup,
        read_runs,
        study_params,
    )
    from stsmc.pipeline.studies.sweep.run import ID_COLUMNS

    path = committed_paths(results)["inference"] / RUNS_FILE
    runs, metadata = read_runs(path)
    study = study_params(params)
    data, source = study.to_dict(), study.source or "<params>"
    versus = set(study.infer.versus or ())
    units = []
    for name in _recorded(metadata, path):
        key = int(name.split()[-1])
        committed = runs[(runs["scenario"] == key) & ~runs["controller"].isin(versus)]
        first = committed.iloc[0]
        coordinates = {n: float(first[COORDINATE_PREFIX + n]) for n in metadata["dimensions"]}
        provenance = {k: str(first[k]) for k in ("package_version", "git_revision", "sweep_hash")}
        task = check.drake_task(Task(key, evaluate_setup, (data, source, key, coordinates,
                                                           provenance, "compiled")),
                                ENGINE_ARGUMENT, DRAKE_CHECK_OFFSET)
        units.append(check.CheckUnit(name, task, _own(committed), tuple(ID_COLUMNS)))
    return units, [path], metadata, None


BUILDERS: dict[str, Callable[[Params, Path], Any]] = {
    "sweep": sweep_units, "tune": tune_units, "calibration": calibration_units,
    "inference": inference_units}


def _recorded(metadata: Mapping[str, Any], path: Path) -> list[str]:
    record = metadata.get("drake_check")
    if not record or not record.get("units"):
        raise StudyError(f"{path}: no Drake check recorded (a study on Drake, or made before "
                         "the check): nothing to make again")
    return list(record["units"])


def recheck(params: Params, study: str, *, results: Path, workers: int = 1,
            scheduler: str | None = None, connect_timeout_s: float = 10.0, scratch: Path,
            tolerances: Mapping[str, Any] | None = None,
            progress: Callable[[int, int], None] | None = None, write: bool = True,
            keep: Path | None = None):
    """The committed `study`'s Drake check made again on the units its record names; unless
    it fails (a StudyError, one line, nothing written) or not `write`, its record replaces the
    old one in the study's tables (`rewrite_metadata`). Returns the `DrakeCheck`. `keep`: a
    folder that keeps the runs' results (DIR/<study>/), and reuses those already there."""
    import dataclasses

    import pandas as pd

    from stsmc.pipeline.studies import drake_check as check

    if study not in STUDIES:
        raise StudyError(f"unknown study {study!r}: choose one of {', '.join(STUDIES)}")
    tolerances = check.default_tolerances() if tolerances is None else tolerances
    units, paths, metadata, fresh = BUILDERS[study](params, Path(results))
    folder = Path(scratch) / "parts" if keep is None else Path(keep) / study
    store = PartStore(folder, {"drake-check": study}, format=JsonFormat(), task="unit",
                      study="drake check")
    tasks = [u.task for u in units]
    with Session(store, scheduler=scheduler, workers=workers, connect_timeout_s=connect_timeout_s,
                 progress=progress, total=len(tasks), resume=keep is not None) as session:
        done = session.run(tasks)
    if keep is None:
        store.remove()
    drake = {u.task.key: _json_rows(done[u.task.key]) for u in units}
    result = check.compare_units(study, units, drake, tolerances, fresh_rows=fresh)
    if study == "sweep":
        from stsmc.pipeline.studies.sweep.run import added_controllers, rows_frame
        from stsmc.pipeline.studies.sweep.table import read_sweep_table

        factors = list(metadata["factors"])
        rows = [r for u in units for r in drake[u.task.key]]
        table = read_sweep_table(paths[0]).frame  # every column the claims read
        scenarios = [int(u.name.split()[-1]) for u in units]
        compiled = rows_frame(table[table["scenario"].isin(scenarios)].to_dict("records"), factors)
        plain = [{k: v for k, v in r.items() if k != check.TWIN_PRIME_COLUMN} for r in rows]
        result = dataclasses.replace(result, claims=check.claim_flips(
            compiled, rows_frame(pd.DataFrame(plain).to_dict("records"), factors), metadata,
            added_controllers(params.sweep.controllers),
            rows_frame(check.twin_prime_frame_rows(rows), factors)))
    if result.failure is not None:
        raise result.failure
    if write:
        record = result.provenance()
        for path in paths:
            rewrite_metadata(path, {"drake_check": record})
    return result


def rewrite_metadata(path: Path, changes: Mapping[str, Any]) -> None:
    """Set `changes` in the stsmc metadata of the Parquet table `path`, atomically, its Arrow
    data and every other metadata key as they were (the same writer options as
    `sweep.write_parquet`: the studies' tables are written without page checksums)."""
    import pyarrow.parquet as pq

    from stsmc.pipeline.analysis.metrics import atomic_file

    table = pq.read_table(path)
    metadata = dict(table.schema.metadata or {})
    keys = [k for k in metadata if k.startswith(b"stsmc.")]
    if len(keys) != 1:
        raise StudyError(f"{path}: not one stsmc study table ({len(keys)} stsmc metadata keys)")
    document = {**json.loads(metadata[keys[0]]), **changes}
    metadata[keys[0]] = json.dumps(document, sort_keys=True).encode()
    with atomic_file(path, "wb") as stream:
        pq.write_table(table.replace_schema_metadata(metadata), stream, compression="zstd")
