"""`stsmc sweep`: many scenarios (`scenarios`) on the studies' engine (`engine`), one Parquet table.

A task is one scenario: it takes plain parameters (the parameter file as a dict, the scenario
index, the provenance), builds Drake inside the worker, runs every controller × condition of
the scenario and returns plain metric rows.

Results. Each finished scenario is written at once, atomically, as `DIR/parts/scenario-NNNNNN.parquet`
(`parts.PartStore`); at the end the parts of scenarios 0 … N−1 become `DIR/runs.parquet` (atomic
rename) and the parts are removed. `--resume` keeps every finished scenario (from runs.parquet
and the parts) of the same sweep — same parameters apart from N, same code (`store_identity`)
— and computes only the rest, so a sweep stopped by Ctrl-C, SIGTERM or a crash loses at most
the scenarios in flight and never duplicates a row. Rows are sorted (scenario, controller,
condition) and every value is a pure function of (parameters, scenario index): the table is
bit-identical with 1 or N workers, in one go or resumed. A diverged run is a row with status
"diverged"; a scenario whose gains cannot be designed is rows with status "error" — none is
dropped.

Metrics are `stsmc.pipeline.analysis.metrics.run_metrics`, the very function behind `stsmc report`, under
the same names as metrics.json. Without `--logs` a sweep writes no MCAP logs and skips the
true λ of uncertain runs (≈ 0.16 s each), so their λ-based metrics (`lambda_*`) are absent.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from stsmc.pipeline.config import SIMULATION_SECTIONS, Params, ParamsError
from stsmc.pipeline.control.registry import controller_names
from stsmc.pipeline.interfaces import CONDITION_NAMES
from stsmc.pipeline.sim.engines import DEFAULT_ENGINE
from stsmc.pipeline.studies.engine import Session
from stsmc.pipeline.studies.parts import PartStore, StudyError, Task, identity_hash
from stsmc.pipeline.studies.sweep.claims import added_controllers

RUNS_FILE = "runs.parquet"
PARTS_DIR = "parts"
ID_COLUMNS = ("scenario", "controller", "condition")
PROVENANCE_COLUMNS = ("package_version", "git_revision", "params_hash", "sweep_hash")
PARQUET_METADATA_KEY = b"stsmc.sweep"

# --------------------------------------------------------------------------------- identity


def sweep_hash(params: Params) -> str:
    """sha256 (16 hex digits) of everything a sweep's rows depend on except N: the simulation
    sections, `report` (the metrics' settings) and `sweep` without `scenarios`."""
    data = params.to_dict()
    identity = {key: data[key] for key in (*SIMULATION_SECTIONS, "report", "sweep")}
    identity["sweep"] = {k: v for k, v in identity["sweep"].items() if k != "scenarios"}
    return identity_hash(identity)


def sweep_provenance(params: Params) -> dict[str, str]:
    """What every row records of its origin (computed once, by the client: a remote worker
    may have no git checkout)."""
    from stsmc.pipeline.io.provenance import study_stamp

    return {**study_stamp(), "sweep_hash": sweep_hash(params)}


def store_identity(params: Params, *, true_lambda: bool,
                   engine: str = DEFAULT_ENGINE) -> dict[str, Any]:
    """What decides whether finished scenarios can be kept by --resume: the sweep (all its
    parameters but N), the code that computed them (the files' hash, not the git revision,
    which reads '+dirty' for any uncommitted edit), whether the true λ was computed
    (--logs: it adds the λ metrics of uncertain runs) and the engine (their last bits)."""
    from stsmc.pipeline.io.provenance import source_hash

    return {"sweep_hash": sweep_hash(params), "source_hash": source_hash(),
            "true_lambda": true_lambda, "engine": engine}


# --------------------------------------------------------------------------------- one task


def _per_joint(prefix: str, values: Any) -> dict[str, float]:
    return {f"{prefix}_j{j + 1}": float(v) for j, v in enumerate(values)}


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def gain_columns(gains: Mapping[str, Any]) -> dict[str, float]:
    """Every numeric gain and bound, `gain_<group>_<name>[_j<i>]` (rules are in the logs)."""
    columns: dict[str, float] = {}
    for group, values in sorted(gains.items()):
        if group == "rules":
            continue
        items = values.items() if isinstance(values, Mapping) else [("", values)]
        for name, value in sorted(items):
            key = "_".join(part for part in ("gain", group, name) if part)
            if isinstance(value, list | tuple):
                if all(_is_number(v) for v in value):
                    columns.update(_per_joint(key, value))
            elif _is_number(value):  # a plugin's config may hold strings or nested sections
                columns[key] = float(value)
    return columns


def _scenario_columns(scenario: Any, params: Params) -> dict[str, Any]:
    sim = scenario.params.simulation
    return {
        "sweep_seed": params.sweep.seed,
        "scenario_seed": scenario.seed,
        **scenario.factors,
        **_per_joint("initial_error", scenario.params.reference.initial_error),
        "max_step_s": sim.max_step,
    }


def run_scenario(
    params_data: dict[str, Any],
    source: str,
    index: int,
    provenance: dict[str, str],
    logs_dir: str | None = None,
    engine: str = DEFAULT_ENGINE,
    against_twin: bool = False,
    true_lambda: bool | None = None,
    point: Any = None,
) -> list[dict[str, Any]]:
    """The Dask task: every controller × condition of scenario `index`, as table rows, on
    `engine` (`simulators.ENGINES`); `against_twin`, `true_lambda`: see `scenario_rows`.
    `point`: the scenario's Sobol point (`scenarios.scenario_point`), given by the client;
    None: drawn here."""
    from stsmc.pipeline.config import params_from_dict
    from stsmc.pipeline.studies.scenarios import scenario as make_scenario

    params = params_from_dict(params_data, source=source)
    return scenario_rows(params, make_scenario(params, index, point), provenance, logs_dir,
                         engine=engine, against_twin=against_twin, true_lambda=true_lambda)


ENGINE_ARGUMENT = 5  # run_scenario's `engine`, by position (a Drake check's task sets it)


def scenario_rows(params: Params, scenario: Any, provenance: dict[str, str],
                  logs_dir: str | None = None, *, engine: str = DEFAULT_ENGINE,
                  against_twin: bool = False, true_lambda: bool | None = None,
                  early: Any = None) -> list[dict[str, Any]]:
    """Every controller × condition of one `scenarios.Scenario`, as table rows (its index in
    the `scenario` column), each run on `engine` (the `engine` column says which simulator ran
    it). `against_twin` (a Drake check's runs, `drake_check`): each Drake run is also run on
    the twin and its row gets the two trajectories' agreement (`drake_check.twin_agreement`).
    `true_lambda`: compute the true λ of uncertain runs (None: exactly when writing logs).
    `early` (`early.EarlyRejection`, an inference's): the runs in `early.RUN_ORDER`, each
    bounded within (`early.RunBound`), and once the setup cannot be accepted the run that
    proved it "stopped" (its bounds, the time it reached) and the rest "skipped"."""
    from stsmc.pipeline.analysis.metrics import run_metrics
    from stsmc.pipeline.control.design import resolve_gains
    from stsmc.pipeline.sim.engines import simulate

    sweep, report = params.sweep, params.report
    index = scenario.index
    common = {"scenario": index, **_scenario_columns(scenario, params), **provenance,
              "params_hash": scenario.params.hash()}
    runs = [(c, k) for c in controller_names() if c in sweep.controllers
            for k in CONDITION_NAMES if k in sweep.conditions]
    try:
        gains = resolve_gains(scenario.params)
    except ParamsError as exc:
        return [{**common, "controller": c, "condition": k, "status": "error",
                 "message": f"gains: {exc}"} for c, k in runs]
    common.update(gain_columns(gains))
    with_lambda = logs_dir is not None if true_lambda is None else true_lambda
    rows = []
    if early is not None:
        from stsmc.pipeline.studies.infer import early as bounds

        runs = bounds.ordered(runs)
    # the same for every run of the scenario (a run's log copies it): built once
    metadata = {"params": scenario.params.simulation_dict(), "gains": gains,
                **{k: provenance[k] for k in ("package_version", "git_revision")},
                "params_hash": common["params_hash"], "scenario": index,
                "factors": scenario.factors}
    for controller, condition in runs:
        if early is not None and early.rejected:
            rows.append({**common, "controller": controller, "condition": condition,
                         "status": bounds.SKIPPED, "message": "skipped: cannot be accepted",
                         "engine": engine,
                         bounds.LENGTH_COLUMN: scenario.params.simulation.duration})
            continue
        run = dict(params=scenario.params, controller_name=controller, condition_name=condition,
                   gains=gains, metadata=metadata, true_uncertainty=with_lambda)
        if early is not None:
            run["error_bound"] = early.run_bound(controller, condition)
        outcome, ran_on = simulate(engine, **run)
        row = {**common, "controller": controller, "condition": condition,
               "status": outcome.status, "message": outcome.message, "engine": ran_on}
        if outcome.status == "stopped":
            bound = run["error_bound"]
            row.update({bounds.BOUND_COLUMNS[m]: b for m, b in bound.bounds.items()})
            row.update({bounds.SIMULATED_COLUMN: float(len(outcome.log.t))
                        * scenario.params.simulation.control_period,
                        bounds.LENGTH_COLUMN: scenario.params.simulation.duration})
            early.stopped = True
            rows.append(row)
            continue

        def metrics_of(log, condition=condition):
            metrics = run_metrics(log, chattering_cutoff_hz=report.chattering_cutoff_hz,
                                  reaching_band=report.reaching_band,
                                  steady_state_from_s=report.steady_state_from_s)
            if not with_lambda and condition != "certain":
                metrics = {k: v for k, v in metrics.items() if not k.startswith("lambda_")}
            return metrics

        if against_twin:
            from stsmc.pipeline.studies.drake_check import twin_agreement

            row.update(twin_agreement(outcome, run, metrics_of))
        if len(outcome.log.t) >= 2:  # a run that diverged at its first step has no metrics
            row.update(metrics_of(outcome.log))
        if early is not None:
            early.add_run(controller, condition, outcome.status, row)
        if logs_dir is not None:
            from stsmc.pipeline.io.logs import log_file_name, write_run_log

            folder = Path(logs_dir) / f"scenario-{index:06d}"
            write_run_log(folder / log_file_name(controller, condition), outcome.log)
        rows.append(row)
    return rows


# --------------------------------------------------------------------------------- the table


def _column_order(columns: list[str], factors: list[str]) -> list[str]:
    first = [*ID_COLUMNS, "status", "message", "engine", "sweep_seed", "scenario_seed", *factors]
    first += sorted(c for c in columns if c.startswith("initial_error_j")) + ["max_step_s"]
    first = [c for c in first if c in columns]
    gains = sorted(c for c in columns if c.startswith("gain_"))
    tail = [c for c in PROVENANCE_COLUMNS if c in columns]
    metrics = sorted(set(columns) - set(first) - set(gains) - set(tail))
    return first + gains + metrics + tail


def rows_frame(rows: list[dict[str, Any]], factors: list[str]):
    """The rows as a DataFrame in the table's order: sorted rows, fixed column order."""
    import pandas as pd

    frame = pd.DataFrame(rows)
    order = {name: i for i, name in enumerate(controller_names())}
    conditions = {name: i for i, name in enumerate(CONDITION_NAMES)}
    frame = frame.assign(_c=frame["controller"].map(order), _k=frame["condition"].map(conditions))
    frame = frame.sort_values(["scenario", "_c", "_k"], kind="stable").drop(columns=["_c", "_k"])
    return frame[_column_order(list(frame.columns), factors)].reset_index(drop=True)


def write_parquet(frame, stream: IO[bytes], metadata: Mapping[str, Any], *,
                  key: bytes = PARQUET_METADATA_KEY, checksums: bool = False) -> None:
    """Write `frame` with a study's `metadata` (JSON under `key`: the sweep's by default) to
    `stream`; `checksums`: a CRC per page, so damaged data is refused on reading, never read
    as values."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(frame, preserve_index=False)
    table = table.replace_schema_metadata({
        **(table.schema.metadata or {}),
        key: json.dumps(metadata, sort_keys=True).encode(),
    })
    pq.write_table(table, stream, compression="zstd", write_page_checksum=checksums)


def read_parquet_metadata(path: Path, *, key: bytes = PARQUET_METADATA_KEY,
                          what: str = "sweep") -> dict[str, Any]:
    """A study's own metadata (JSON under `key`) stored in one of its Parquet files; a file
    that is not one is a StudyError (one line)."""
    import pyarrow.parquet as pq

    try:
        metadata = pq.read_schema(path).metadata or {}
    except Exception as exc:  # pyarrow raises ArrowInvalid / OSError for a broken file
        raise StudyError(f"{path}: not a readable Parquet file ({exc})") from None
    if key not in metadata:
        raise StudyError(f"{path}: not a stsmc {what} table (no {key.decode()} metadata)")
    return json.loads(metadata[key])


def read_parquet_table(path: Path, *, key: bytes, what: str):
    """(frame, metadata) of one of a study's Parquet files (its metadata under `key`); a file
    that is not one, or cannot be read, is a StudyError (one line) naming `what` it should be."""
    import pandas as pd

    metadata = read_parquet_metadata(path, key=key, what=what)
    try:
        return pd.read_parquet(path), metadata
    except (OSError, ValueError) as exc:
        raise StudyError(f"{path}: not a readable {what} table ({type(exc).__name__})") from None


def read_sweep_metadata(path: Path) -> dict[str, Any]:
    """The sweep's own metadata stored in a runs/part file (sweep section, factors, identity)."""
    return read_parquet_metadata(path)


@dataclass(frozen=True)
class RowsParquet:
    """The engine's PartFormat of a sweep: a scenario's rows (`run_scenario`) as a Parquet
    table in the table's order (`rows_frame`) with page checksums, read back (and verified)
    as a DataFrame."""

    factors: tuple[str, ...]
    suffix: str = ".parquet"

    def write(self, value: Any, stream: IO[bytes], stamp: Mapping[str, Any]) -> None:
        write_parquet(rows_frame(value, list(self.factors)), stream, stamp, checksums=True)

    def read_stamp(self, path: Path) -> Mapping[str, Any]:
        return read_sweep_metadata(path)

    def read(self, path: Path) -> Any:
        import pandas as pd

        return pd.read_parquet(path, page_checksum_verification=True)


class SweepStore(PartStore):
    """The finished scenarios of one sweep in `out_dir`: the engine's parts (DIR/parts/) as they
    complete, runs.parquet at the end. `identity` (`store_identity`) decides which files
    belong to this sweep; a scenario's rows are kept as a DataFrame."""

    def __init__(self, out_dir: Path, params: Params, provenance: Mapping[str, str],
                 identity: Mapping[str, Any]):
        from stsmc.pipeline.studies.scenarios import factor_names

        self.out_dir = Path(out_dir)
        self.factors = factor_names(params.sweep.factors)
        self.metadata = {**identity, **provenance, "sweep": params.to_dict()["sweep"],
                         "factors": self.factors}
        super().__init__(self.out_dir / PARTS_DIR, identity, format=RowsParquet(tuple(self.factors)),
                         task="scenario", study="sweep", stamp=self.metadata, describe=_describe)
        self.notes: list[str] = []  # what the user should know (e.g. a runs.parquet not kept)

    def finished(self, *, resume: bool) -> dict[int, Any]:
        """Finished scenarios to keep (index → its rows); reads, never deletes. Besides the
        parts (`PartStore.finished`: another sweep's are refused), runs.parquet if it is this
        sweep's (a table of another sweep, e.g. the committed one made by older code, is
        recomputed and replaced at the end, with a note)."""
        if not resume:
            return {}
        kept: dict[int, Any] = {}
        runs = self.out_dir / RUNS_FILE
        if runs.is_file():
            theirs, table = self.read(runs, what=f"its {self.task}s")
            if table is not None:
                for index, rows in table.groupby("scenario", sort=True):
                    kept[int(index)] = rows
            else:
                self.notes.append(f"{runs}: {self.foreign(theirs, 'table')}: not kept, replaced")
        return {**kept, **super().finished(resume=resume)}

    def finish(self, frames: list[Any]) -> Path:
        """Write runs.parquet from every scenario's rows, then remove the parts."""
        import pandas as pd

        from stsmc.pipeline.analysis.metrics import atomic_file

        rows = pd.concat(frames, ignore_index=True).to_dict("records")
        path = self.out_dir / RUNS_FILE
        with atomic_file(path, "wb") as stream:
            write_parquet(rows_frame(rows, self.factors), stream, self.metadata)
        self.remove()
        return path


def _describe(identity: Mapping[str, Any]) -> str:
    return (f"sweep hash {identity.get('sweep_hash')}, source hash {identity.get('source_hash')}, "
            f"true λ {'yes' if identity.get('true_lambda') else 'no'}")


# --------------------------------------------------------------------------------- the sweep


@dataclass(frozen=True)
class SweepResult:
    path: Path  # runs.parquet
    scenarios: int  # N
    computed: int  # scenarios computed by this call (the rest were kept by --resume)
    rows: int
    diverged: int  # rows with status "diverged"
    errors: int  # rows with status "error"
    wall_s: float
    notes: tuple[str, ...] = ()  # what the user should know (e.g. a runs.parquet not kept)
    drake_check: Any = None  # drake_check.DrakeCheck, None on Drake
    check_wall_s: float = 0.0  # of wall_s, the Drake check's runs


def run_sweep(
    *,
    params: Params,
    out_dir: Path,
    workers: int,
    scheduler: str | None = None,
    resume: bool = False,
    logs_dir: Path | None = None,
    connect_timeout_s: float = 10.0,
    progress: Callable[[int, int], None] | None = None,
    engine: str = DEFAULT_ENGINE,
    drake_check: int | None = None,
    tolerances: Mapping[str, Any] | None = None,
) -> SweepResult:
    """Run scenarios 0 … N−1 of `params.sweep` (N = sweep.scenarios) on `engine` and write
    runs.parquet. On the compiled twin, `drake_check` scenarios (None: the least,
    `drake_check.check_size`) are run again on Drake and compared within `tolerances`
    (None: results/tolerances.yaml's; `check.load_tolerances`); the check goes into the table's metadata, and a
    difference beyond tolerance is a StudyError (the parts stay).

    `progress(done, total)` after each finished scenario (kept ones count as done)."""
    import pandas as pd

    from stsmc.pipeline.sim.engines import check_engine
    from stsmc.pipeline.studies import drake_check as check
    from stsmc.pipeline.studies.scenarios import unit_points

    start = time.perf_counter()
    check_engine(engine)
    total = params.sweep.scenarios
    positions = []
    if engine != "drake":
        tolerances = check.default_tolerances() if tolerances is None else tolerances
        positions = check.sample_positions(params.sweep.seed, "sweep",
                                           check.check_size(total, drake_check), total)
    provenance = sweep_provenance(params)
    identity = store_identity(params, true_lambda=logs_dir is not None, engine=engine)
    store = SweepStore(out_dir, params, provenance, identity)
    data, source = params.to_dict(), params.source or "<params>"
    logs = None if logs_dir is None else str(Path(logs_dir).resolve())
    points = unit_points(params, total)  # every scenario's, as scenario(params, i) draws it
    tasks = [Task(i, run_scenario, (data, source, i, provenance, logs, engine, False, None,
                                    points[i])) for i in range(total)]
    # the check's Drake runs: no logs, the same λ metrics as the study's, each against the twin
    checks = [check.drake_task(Task(i, run_scenario, (data, source, i, provenance, None, engine,
                                                      True, logs is not None, points[i])),
                               ENGINE_ARGUMENT)
              for i in positions]
    with Session(store, scheduler=scheduler, workers=workers, connect_timeout_s=connect_timeout_s,
                 resume=resume, progress=progress, total=total) as session:
        rows = session.run(tasks)
        computed = session.computed  # the study's scenarios, not the check's Drake runs
        check_start = time.perf_counter()
        drake = session.run(checks, total=total + len(checks)) if checks else {}
        check_wall_s = time.perf_counter() - check_start
    frames = [pd.DataFrame(rows[i]) for i in range(total)]
    result_check = None
    if checks:
        units = [check.CheckUnit(f"scenario {i}", t, frames[i], tuple(ID_COLUMNS))
                 for i, t in zip(positions, checks, strict=True)]
        result_check = check.compare_units("sweep", units, drake, tolerances)
        drake_rows = [row for t in checks for row in _records(drake[t.key])]
        compiled = rows_frame([r for i in positions for r in _records(frames[i])], store.factors)
        result_check = dataclasses.replace(result_check, claims=check.claim_flips(
            compiled, rows_frame([{k: v for k, v in r.items() if k != check.TWIN_PRIME_COLUMN}
                                  for r in drake_rows], store.factors),
            store.metadata, added_controllers(params.sweep.controllers),
            rows_frame(check.twin_prime_frame_rows(drake_rows), store.factors)))
        store.metadata["drake_check"] = result_check.provenance()
        if result_check.failure is not None:
            raise result_check.failure
    else:
        store.metadata["drake_check"] = None  # the study ran on Drake itself
    path = store.finish(frames)
    status = pd.read_parquet(path, columns=["status"])["status"]
    return SweepResult(path=path, scenarios=total, computed=computed, rows=len(status),
                       diverged=int((status == "diverged").sum()),
                       errors=int((status == "error").sum()),
                       wall_s=time.perf_counter() - start, notes=tuple(store.notes),
                       drake_check=result_check, check_wall_s=check_wall_s)


def _records(rows: Any) -> list[dict[str, Any]]:
    """A scenario's rows as dicts, whether computed (a list) or kept (a DataFrame)."""
    return rows.to_dict("records") if hasattr(rows, "to_dict") else [dict(r) for r in rows]


def with_overrides(params: Params, *, scenarios: int | None = None,
                   duration: float | None = None) -> Params:
    """`params` with sweep.scenarios / sweep.duration replaced (command-line options), checked
    like the file."""
    from stsmc.pipeline.config import with_values

    values, options = {}, []
    if scenarios is not None:
        values["sweep.scenarios"] = scenarios
        options.append(f"--scenarios {scenarios}")
    if duration is not None:
        values["sweep.duration"] = duration
        options.append(f"--duration {duration:g}")
    return with_values(params, values, " ".join(options)) if values else params
