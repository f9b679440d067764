"""`stsmc verify`: do the committed studies still hold with the current code?

A change to the source that moves no number (a refactor) should not cost the 30–40 min of
regenerating every study. This re-evaluates a seeded sample of each committed study's units
with the current code, on the studies' engine, and compares each fresh value with the row the
study committed:

- sweep (results/sweep/runs.parquet): whole scenarios (every controller × condition), each
  by the sweep's own task (`sweep.run_scenario`);
- tune (results/tune/trials.parquet): single trials (one controller, one condition, one
  design), by the study's own task (`tune.evaluate_trial`);
- calibration (results/calibration/trials.parquet + runs.parquet): whole setups (the six
  paired runs, by `calibrate.evaluate_setup`), their rows and their distance to the paper and
  12 cells;
- inference (results/inference/runs.parquet + history.db): particles of the final population,
  each with every run runs.parquet holds of it — its setup's six runs (`infer.evaluate_setup`)
  and the baselines' (`infer.versus_tasks`) — and its distance to the paper against the
  history's.

The sample is a function of (seed, the study's units) alone. Every column the study wrote is
compared but the provenance stamps (package version, source revision): strings (status,
message, hashes) must be equal, numbers within `results/tolerances.yaml` (looked up by the
column's metric name, `check.tolerance_for`), a missing value only with a missing value. On
the machine that made the studies the values are bit-identical; on another CPU they differ in
the last bits (the logs' floating point, method §12), which the tolerances are there to absorb.

What a sample cannot see: the searches' proposals (tune, calibrate, infer: which setups a
search evaluated and kept) and the analyses of the tables are not re-run here — a change there
shows as a changed committed file when the cheap stages (claims, report) run again after `dvc
commit`, which `make verify-results` does.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from stsmc.pipeline.config import Params
from stsmc.pipeline.studies.engine import JsonFormat, PartStore, Session, StudyError, Task
from stsmc.pipeline.studies.values import plain_value

STUDIES = ("sweep", "tune", "calibration", "inference")
# where and how, not what, was computed (the engine: a row's simulator, `simulators.ENGINES`)
STAMP_COLUMNS = frozenset({"package_version", "git_revision", "engine"})
# columns a study adds when it writes its table, which its units' results lack by construction:
# where the unit sits in the study (the tune's design is compared as the trial's input)
WRITTEN_COLUMNS = {"calibration": frozenset({"origin"}),
                   "tune": frozenset({"setup", "controller", "trial", "rule_designed", "on_front"})}
WRITTEN_PREFIXES = {"tune": ("design_",)}
SEED_TAG = 0x5E7F  # keeps the verification's sample apart from the studies' own seeds


class VerificationError(StudyError):
    """A committed study that cannot be verified (missing or unreadable table)."""


@dataclass(frozen=True)
class Unit:
    """One unit of a committed study to evaluate again: its task and its committed rows."""

    study: str  # one of STUDIES
    name: str  # e.g. "scenario 17", "trial 3 of hostsmc on setup 9 (certain)"
    task: Task | None  # None: a table an analysis wrote (compared, not run)
    committed: Any  # DataFrame: the unit's rows as the study wrote them
    keys: tuple[str, ...]  # columns that pair fresh rows with committed ones
    extra: Mapping[str, Any] = field(default_factory=dict)  # committed summary values (calibration,
    # inference)
    more: tuple[Task, ...] = ()  # further tasks whose rows are the unit's too (an inference
    # particle's baselines)


@dataclass(frozen=True)
class Difference:
    unit: str
    row: str
    column: str
    committed: Any
    fresh: Any
    allowed: float | None  # atol + rtol·|committed|; None for non-numbers
    beyond: bool  # outside the tolerance (or unequal, for non-numbers)
    # outside it, but a switching-sensitive metric of a run that differs in the last bits (another
    # CPU's trajectory): reported, not judged (results/tolerances.yaml's switching_sensitive)
    sensitive: bool = False

    @property
    def absolute(self) -> float:
        try:
            return abs(float(self.fresh) - float(self.committed))
        except (TypeError, ValueError):
            return math.inf

    @property
    def relative(self) -> float:
        try:
            scale = abs(float(self.committed))
        except (TypeError, ValueError):
            return math.inf
        return self.absolute / scale if scale > 0 else (0.0 if self.absolute == 0 else math.inf)

    def __str__(self) -> str:
        return self.describe()

    def describe(self, reference: str = "committed", candidate: str = "fresh") -> str:
        """One line naming the two values as `reference` and `candidate` (a Drake check's: the
        twin's and Drake's)."""
        line = (f"{self.unit}, {self.row}, {self.column}: {reference} {self.committed!r}, "
                f"{candidate} {self.fresh!r}")
        if self.allowed is None:
            return line
        return f"{line}, |difference| {self.absolute:.3g} > allowed {self.allowed:.3g}"


@dataclass(frozen=True)
class StudyReport:
    study: str
    units: tuple[str, ...]
    values: int  # values compared
    identical: int  # of which bit-identical
    largest_absolute: Difference | None  # the largest numeric difference, by its share of the tolerance
    beyond: tuple[Difference, ...]
    revision: str  # the source revision the study was computed at
    wall_s: float
    sensitive: tuple[Difference, ...] = ()  # beyond tolerance, not judged (Difference.sensitive)

    @property
    def passed(self) -> bool:
        return not self.beyond


# --------------------------------------------------------------------------------- comparing


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def compare_rows(unit: Unit, fresh_rows: Sequence[Mapping[str, Any]], tolerances: Mapping[str, Any],
                 ) -> tuple[int, int, list[Difference]]:
    """(values compared, identical, every difference) between a unit's committed rows and its
    fresh ones, paired on `unit.keys`. A row or column on one side only is a difference. In a
    row whose metrics other than the switching-sensitive ones are not all bit-identical (a
    trajectory that differs in the last bits: another CPU), a switching-sensitive metric beyond
    tolerance is marked `sensitive` instead of `beyond`."""
    from stsmc.pipeline.analysis.regression import is_switching_sensitive, tolerance_for

    skipped = STAMP_COLUMNS | WRITTEN_COLUMNS.get(unit.study, frozenset())
    committed = {tuple(plain_value(row[k]) for k in unit.keys): row
                 for row in unit.committed.to_dict("records")}
    fresh = {tuple(plain_value(row.get(k)) for k in unit.keys): row for row in fresh_rows}
    compared = identical = 0
    differences: list[Difference] = []
    for key in sorted(set(committed) | set(fresh), key=str):
        label = "/".join(str(k) for k in key)
        if key not in fresh or key not in committed:
            differences.append(Difference(unit.name, label, "*", "present" if key in committed
                                          else "absent", "present" if key in fresh else "absent",
                                          None, True))
            continue
        ours, theirs = committed[key], fresh[key]
        # a committed table holds the union of its units' columns: a column missing from this
        # fresh row must be missing (NaN) in the committed one too
        prefixes = WRITTEN_PREFIXES.get(unit.study, ())
        columns = (set(ours) | set(theirs)) - skipped - set(unit.keys)
        columns = sorted(c for c in columns if not c.startswith(prefixes))
        perturbed = any(
            plain_value(ours.get(c)) != plain_value(theirs.get(c)) for c in columns
            if not is_switching_sensitive(tolerances, c)
            and not (_missing(plain_value(ours.get(c))) and _missing(plain_value(theirs.get(c)))))
        for column in columns:
            a, b = plain_value(ours.get(column)), plain_value(theirs.get(column))
            compared += 1
            if _missing(a) and _missing(b):
                identical += 1
                continue
            numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in (a, b))
            if numeric:
                if a == b:
                    identical += 1
                    continue
                controller, condition = (str(ours.get("controller", "")), str(ours.get("condition", "")))
                tol = tolerance_for(tolerances, controller, condition, column)
                allowed = tol["atol"] + tol["rtol"] * abs(a)
                beyond = not (abs(b - a) <= allowed if math.isfinite(a) and math.isfinite(b)
                              else a == b)
                sensitive = beyond and perturbed and is_switching_sensitive(tolerances, column)
                differences.append(Difference(unit.name, label, column, a, b, allowed,
                                              beyond and not sensitive, sensitive))
            elif a == b:
                identical += 1
            else:
                differences.append(Difference(unit.name, label, column, a, b, None, True))
    return compared, identical, differences


# --------------------------------------------------------------------------------- the samples


def sample_indices(seed: int, study: str, count: int, size: int) -> list[int]:
    """`count` distinct indices of `size` units, a function of (seed, study, count, size) alone."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, SEED_TAG, STUDIES.index(study)]))
    return sorted(int(i) for i in rng.choice(size, size=min(count, size), replace=False))


def study_engine(metadata: Mapping[str, Any]) -> str:
    """The engine a committed study ran on (its metadata's; a study made before the twin ran
    on Drake), so that its units are evaluated again on the same one."""
    return str(metadata.get("engine") or "drake")


def sweep_units(params: Params, runs_path: Path, count: int, seed: int) -> tuple[list[Unit], str]:
    from stsmc.pipeline.studies.sweep.claims import (
        SweepTableError,
        check_made_with,
        read_sweep_table,
    )
    from stsmc.pipeline.studies.sweep.run import ID_COLUMNS, run_scenario, with_overrides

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
                                                     study_engine(metadata))),
                          rows, tuple(ID_COLUMNS)))
    return units, str(frame["git_revision"].iloc[0])


def trial_design(row: Mapping[str, Any], controller: str) -> dict[str, Any]:
    """The design a trials.parquet row was evaluated with (its controller's `design_*`)."""
    from stsmc.pipeline.studies.scenarios import controller_design_factors

    design = {}
    for name in controller_design_factors(controller):
        value = plain_value(row.get(f"design_{name}"))
        if not _missing(value):
            design[name] = value
    return design


def tune_units(params: Params, trials_path: Path, count: int, seed: int) -> tuple[list[Unit], str]:
    from stsmc.pipeline.studies.tune.run import evaluate_trial, read_trials, tune_hash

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
                                                   study_engine(metadata))),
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
                       if k.startswith(COORDINATE_PREFIX) and not _missing(v)}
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
    from stsmc.pipeline.studies.sweep.claims import PAPER_CELLS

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
    from stsmc.pipeline.studies.infer.analysis import open_history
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


# --------------------------------------------------------------------------------- the analyses


def flatten(document: Any, prefix: str = "") -> dict[str, Any]:
    """A JSON document as {"a/b/0/c": leaf}."""
    if isinstance(document, Mapping):
        items = document.items()
    elif isinstance(document, list):
        items = enumerate(document)
    else:
        return {prefix: document}
    flat: dict[str, Any] = {}
    for key, value in items:
        flat.update(flatten(value, f"{prefix}/{key}" if prefix else str(key)))
    return flat


def compare_documents(name: str, committed: Any, fresh: Any, tolerances: Mapping[str, Any],
                      ) -> tuple[int, int, list[Difference]]:
    """(values, identical, differences) of two JSON documents, leaf by leaf: numbers within
    the tolerance of their last key (as a metric name), anything else equal once the
    revision stamps are masked."""
    from stsmc.pipeline.analysis.regression import tolerance_for

    ours, theirs = flatten(committed), flatten(fresh)
    compared = identical = 0
    differences = []
    for path in sorted(set(ours) | set(theirs)):
        if path.rsplit("/", 1)[-1] in STAMP_COLUMNS:
            continue
        compared += 1
        a, b = ours.get(path), theirs.get(path)
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in (a, b))
        if numeric and a != b:
            tol = tolerance_for(tolerances, "", "", path.rsplit("/", 1)[-1])
            allowed = tol["atol"] + tol["rtol"] * abs(a)
            differences.append(Difference(name, path, path.rsplit("/", 1)[-1], a, b, allowed,
                                          not abs(b - a) <= allowed))
        elif not numeric and (REVISION_STAMP.sub("", str(a)) != REVISION_STAMP.sub("", str(b))
                              or (path in ours) != (path in theirs)):
            differences.append(Difference(name, path, path.rsplit("/", 1)[-1], a, b, None, True))
        else:
            identical += 1
    return compared, identical, differences


def analysis_reports(params: Params, results: Path, tolerances: Mapping[str, Any],
                     scratch: Path, studies: Sequence[str]) -> list[StudyReport]:
    """The tune study's claims (from its trials.parquet), the calibration's summary and
    claims (from its tables, its best setup run again) and the inference's summary, posterior
    and best.yaml (from copies of its history.db and runs.parquet, its best setup run again),
    made again with the current code into `scratch` and compared with the committed files
    (history.db itself, which holds pyabc's timestamps, only read). Figures are drawn but not
    compared: their pixels follow the logs' last bits on another CPU; the tables are the
    documents' numbers as text (`stsmc verify --against-head` after `dvc repro` compares them)."""
    import json
    import shutil

    from stsmc.pipeline.studies.calibrate.analysis import (
        CLAIMS_FILE,
        SUMMARY_FILE,
        write_calibration,
    )
    from stsmc.pipeline.studies.calibrate.run import RUNS_FILE, TRIALS_FILE
    from stsmc.pipeline.studies.tune.analysis import write_tuned

    paths = committed_paths(results)
    reports = []
    if "tune" in studies:
        start = time.perf_counter()
        fresh = write_tuned(paths["tune"], Path(scratch) / "tune")
        committed = json.loads((paths["tune"].parent / "claims.json").read_text(encoding="utf-8"))
        n, same, found = compare_documents("tune claims.json", committed, fresh, tolerances)
        reports.append(_report("tune analysis", ("claims.json",), n, same, found,
                               str(committed.get("provenance", {}).get("git_revision")),
                               time.perf_counter() - start))
    if "calibration" in studies:
        start = time.perf_counter()
        folder = Path(scratch) / "calibration"
        folder.mkdir(parents=True, exist_ok=True)
        for name in (TRIALS_FILE, RUNS_FILE):
            shutil.copyfile(paths["calibration"] / name, folder / name)
        write_calibration(folder, params)
        n = same = 0
        found: list[Difference] = []
        committed = {name: json.loads((paths["calibration"] / name).read_text(encoding="utf-8"))
                     for name in (SUMMARY_FILE, CLAIMS_FILE)}
        for name, document in committed.items():
            fresh = json.loads((folder / name).read_text(encoding="utf-8"))
            m, s, f = compare_documents(f"calibration {name}", document, fresh, tolerances)
            n, same, found = n + m, same + s, found + f
        revision = committed[SUMMARY_FILE].get("provenance", {}).get("git_revision")
        reports.append(_report("calibration analysis", (SUMMARY_FILE, CLAIMS_FILE), n, same, found,
                               str(revision), time.perf_counter() - start))
    if "inference" in studies:
        reports.append(inference_analysis_report(params, paths["inference"], tolerances,
                                                 Path(scratch) / "inference"))
    return reports


def inference_analysis_report(params: Params, committed: Path, tolerances: Mapping[str, Any],
                              folder: Path) -> StudyReport:
    """`inferred.write_inference` made again into `folder` from copies of the committed
    history.db and runs.parquet; inference.json and best.yaml compared leaf by leaf,
    posterior.parquet row by row (paired on the particle's key)."""
    import json
    import shutil

    import pandas as pd

    from stsmc.pipeline.studies.infer.analysis import (
        BEST_FILE,
        POSTERIOR_FILE,
        SUMMARY_FILE,
        write_inference,
    )
    from stsmc.pipeline.studies.infer.run import HISTORY_FILE, RUNS_FILE

    start = time.perf_counter()
    for name in (SUMMARY_FILE, POSTERIOR_FILE, BEST_FILE):
        if not (committed / name).is_file():
            raise VerificationError(f"{committed / name}: the committed inference's analysis is "
                                    "not there (`dvc repro infer_report`; --units-only leaves the "
                                    "analyses out)")
    folder.mkdir(parents=True, exist_ok=True)
    for name in (HISTORY_FILE, RUNS_FILE):
        shutil.copyfile(committed / name, folder / name)
    trials = committed.parent / "calibration" / "trials.parquet"  # as dvc.yaml's infer_report
    write_inference(folder, params, calibration=trials if trials.is_file() else None)
    summary = json.loads((committed / SUMMARY_FILE).read_text(encoding="utf-8"))
    n, same, found = compare_documents(f"inference {SUMMARY_FILE}", summary, json.loads(
        (folder / SUMMARY_FILE).read_text(encoding="utf-8")), tolerances)
    m, s, f = compare_documents(
        f"inference {BEST_FILE}", yaml.safe_load((committed / BEST_FILE).read_text(encoding="utf-8")),
        yaml.safe_load((folder / BEST_FILE).read_text(encoding="utf-8")), tolerances)
    n, same, found = n + m, same + s, found + f
    posterior = Unit("inference analysis", f"inference {POSTERIOR_FILE}", None,
                     pd.read_parquet(committed / POSTERIOR_FILE), ("key",))
    m, s, f = compare_rows(posterior, pd.read_parquet(folder / POSTERIOR_FILE).to_dict("records"),
                           tolerances)
    n, same, found = n + m, same + s, found + f
    return _report("inference analysis", (SUMMARY_FILE, POSTERIOR_FILE, BEST_FILE), n, same,
                   found, str(summary.get("provenance", {}).get("git_revision")),
                   time.perf_counter() - start)


def _report(study: str, units: Sequence[str], compared: int, identical: int,
            differences: Sequence[Difference], revision: str, wall_s: float) -> StudyReport:
    numeric = [d for d in differences if d.allowed is not None and math.isfinite(d.absolute)
               and not d.sensitive]
    largest = max(numeric, key=lambda d: (d.absolute / d.allowed if d.allowed else math.inf),
                  default=None)
    return StudyReport(study, tuple(units), compared, identical, largest,
                       tuple(d for d in differences if d.beyond), revision, wall_s,
                       tuple(d for d in differences if d.sensitive))


# --------------------------------------------------------------------------------- the run


def committed_paths(results: Path) -> dict[str, Path]:
    return {"sweep": results / "sweep" / "runs.parquet",
            "tune": results / "tune" / "trials.parquet",
            "calibration": results / "calibration",
            "inference": results / "inference"}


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
        reports.append(_report(study, [u.name for u in units[study]], compared, identical,
                               differences, revisions[study], wall))
    if not analyses:
        return reports
    return reports + analysis_reports(params, results, tolerances, Path(scratch) / "analyses",
                                      chosen)


# --------------------------------------------------------------------------------- committed files

# A source revision as the results stamp it (provenance.source_revision: 12 hex digits, maybe
# "+dirty"); the 16-digit parameter and study hashes are not stamps but identities.
REVISION_STAMP = re.compile(r"(?<![0-9a-f])[0-9a-f]{12}(\+dirty)?(?![0-9a-f])")
TEXT_SUFFIXES = (".json", ".md", ".csv", ".yaml", ".yml", ".txt")
# dvc.lock entries whose hashes are the machine's, not the results': the logs and replays hold
# full-precision floating point, whose last bits depend on the CPU (pipeline/analysis/metrics.py's
# TEXT_SIGNIFICANT_DIGITS), and are git-ignored
MACHINE_OUTPUTS = ("results/logs/", "results/replays/")


def _git(repo: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, check=False)


def _masked_lock(text: str) -> Any:
    """dvc.lock without the hashes of MACHINE_OUTPUTS entries."""
    data = yaml.safe_load(text) or {}

    def strip(value: Any) -> Any:
        if isinstance(value, dict):
            if str(value.get("path", "")).startswith(MACHINE_OUTPUTS):
                return {"path": value["path"]}
            return {k: strip(v) for k, v in value.items()}
        if isinstance(value, list):
            return [strip(v) for v in value]
        return value

    return strip(data)


# what stamps a study's table with the code that computed it (a column of its rows, a key of
# its metadata): a study computed again at another revision differs in these alone
STAMP_KEYS = frozenset({"git_revision", "source_hash"})


def _same_table(old: bytes, new: bytes) -> bool:
    """Two Parquet tables (a study's, as committed and as computed again) with the same columns
    in the same order and types, every value the same (NaN where NaN), and the same metadata,
    but for STAMP_KEYS: the `git_revision` column and the stamp keys of each JSON metadata
    entry, at any depth."""
    import io

    import pyarrow.parquet as pq

    tables = [pq.read_table(io.BytesIO(data)) for data in (old, new)]
    if tables[0].schema.remove_metadata() != tables[1].schema.remove_metadata():
        return False
    frames = [table.to_pandas() for table in tables]
    if any(not frames[0][c].equals(frames[1][c]) for c in frames[0].columns if c not in STAMP_KEYS):
        return False

    def unstamped(value: Any) -> Any:
        if isinstance(value, dict):
            return {k: unstamped(v) for k, v in value.items() if k not in STAMP_KEYS}
        if isinstance(value, list):
            return [unstamped(v) for v in value]
        return value

    def entry(value: bytes) -> Any:
        try:
            return unstamped(json.loads(value))
        except ValueError:  # not JSON: as it is
            return value

    metadata = [{key: entry(value) for key, value in (table.schema.metadata or {}).items()}
                for table in tables]
    return metadata[0] == metadata[1]


def changes_beyond_stamps(repo: Path, paths: Sequence[str] = ("results", "dvc.lock")) -> list[str]:
    """The committed files under `paths` of the git checkout `repo` that differ from HEAD in
    more than the source-revision stamps (a new file counts too): what `stsmc reproduce`,
    `dvc repro` or `make results` must leave empty on any machine. A study's Parquet table is
    compared as a table (`_same_table`: its values, not its bytes), so a study computed again
    at another revision passes if it gives the same numbers; dvc.lock is compared without the
    machine's hashes of the logs and replays."""
    status = _git(repo, "status", "--porcelain", "--untracked-files=all", "--", *paths)
    if status.returncode != 0:
        raise VerificationError(f"{repo}: git status failed: {status.stderr.decode().strip()}")
    changed = []
    for line in status.stdout.decode().splitlines():
        code, path = line[:2], line[3:].strip().strip('"')
        if "?" in code or "A" in code or "D" in code or "R" in code:
            changed.append(f"{path} ({code.strip()})")
            continue
        old = _git(repo, "show", f"HEAD:{path}").stdout
        new = (Path(repo) / path).read_bytes()
        if path == "dvc.lock":
            same = _masked_lock(old.decode()) == _masked_lock(new.decode())
        elif path.endswith(TEXT_SUFFIXES):
            same = REVISION_STAMP.sub("<revision>", old.decode()) == REVISION_STAMP.sub(
                "<revision>", new.decode())
        elif path.endswith(".parquet"):
            same = _same_table(old, new)
        else:
            same = old == new
        if not same:
            changed.append(path)
    return changed
