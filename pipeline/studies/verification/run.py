"""`verify_studies`, what `stsmc verify` runs: every chosen study's sample (`units`)
evaluated in one Dask session (one key space for all their tasks), each unit's fresh rows (and
summary values) compared with the committed ones (`compare`), one report a study; then the
analyses made again (`analyses`)."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from stsmc.pipeline.config import Params
from stsmc.pipeline.studies.engine import Session
from stsmc.pipeline.studies.parts import JsonFormat, PartStore, Task
from stsmc.pipeline.studies.verification.analyses import analysis_reports
from stsmc.pipeline.studies.verification.compare import (
    Difference,
    StudyReport,
    Unit,
    VerificationError,
    compare_rows,
    study_report,
)
from stsmc.pipeline.studies.verification.units import (
    STUDIES,
    calibration_summary_rows,
    calibration_units,
    committed_paths,
    inference_summary_rows,
    inference_units,
    sweep_units,
    tune_units,
)


def verify_studies(params: Params, *, results: Path, samples: Mapping[str, int], seed: int,
                   tolerances: Mapping[str, Any], workers: int = 1, scheduler: str | None = None,
                   connect_timeout_s: float = 10.0, scratch: Path, analyses: bool = True,
                   progress: Callable[[int, int], None] | None = None) -> list[StudyReport]:
    """Evaluate every study's sample (one Dask session for all) and compare, then (unless not
    `analyses`) the tune's, the calibration's and the inference's analyses; a study whose
    committed files are absent is a VerificationError naming them."""
    import pandas as pd

    paths = committed_paths(results)
    builders = {"sweep": sweep_units, "tune": tune_units, "calibration": calibration_units,
                "inference": inference_units}
    summaries = {"calibration": calibration_summary_rows, "inference": inference_summary_rows}
    chosen = [s for s in STUDIES if samples.get(s, 0) > 0]
    units: dict[str, list[Unit]] = {}
    revisions: dict[str, str] = {}
    for study in chosen:
        path = paths[study]
        if not path.exists():
            raise VerificationError(f"{path}: the committed {study} is not there (nothing to verify; "
                                    f"--{study} 0 leaves it out)")
        units[study], revisions[study] = builders[study](params, path, samples[study], seed)
    # one key space for all the units' tasks of the session
    tasks: list[Task] = []
    owners: list[tuple[Unit, list[int]]] = []
    for study in chosen:
        for unit in units[study]:
            keys = []
            for task in (unit.task, *unit.more):
                keys.append(len(tasks))
                tasks.append(Task(len(tasks), task.function, task.args))
            owners.append((unit, keys))
    store = PartStore(Path(scratch) / "parts", {"verify": seed}, format=JsonFormat(), task="unit",
                      study="verification")
    start = time.perf_counter()
    with Session(store, scheduler=scheduler, workers=workers, connect_timeout_s=connect_timeout_s,
                 progress=progress, total=len(tasks)) as session:
        results_by_key = session.run(tasks)
    store.remove()
    wall = time.perf_counter() - start
    reports = []
    for study in chosen:
        compared = identical = 0
        differences: list[Difference] = []
        for unit, keys in owners:
            if unit.study != study:
                continue
            fresh_rows = []
            for key in keys:
                value = results_by_key[key]
                fresh_rows += [value] if isinstance(value, Mapping) else list(value)
            if study == "tune":
                fresh_rows = [{k: v for k, v in fresh_rows[0].items() if k != "design"}
                              | {"condition": unit.committed.iloc[0]["condition"]}]
            n, same, found = compare_rows(unit, fresh_rows, tolerances)
            if study in summaries:
                fresh_summary = summaries[study](unit, fresh_rows)
                summary = Unit(study, unit.name, unit.task,
                               pd.DataFrame([{k: unit.extra.get(k) for k in fresh_summary[0]}]), ())
                m, same2, found2 = compare_rows(summary, fresh_summary, tolerances)
                n, same, found = n + m, same + same2, found + found2
            compared, identical = compared + n, identical + same
            differences += found
        reports.append(study_report(study, [u.name for u in units[study]], compared, identical,
                                    differences, revisions[study], wall))
    if not analyses:
        return reports
    return reports + analysis_reports(params, results, tolerances, Path(scratch) / "analyses",
                                      chosen)
