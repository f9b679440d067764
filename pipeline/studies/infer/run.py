"""`stsmc infer`: which setups give the paper's Tables 1–2? ABC-SMC (method §13) on the studies'
engine.

The space and the prior. A setup is what a calibration trial is (calibrate.py): every factor
the sweep varies, setup and design, plus the initial error's sign on each joint — here with
`infer.priors` replacing the sweep's distribution of the factors it names (the space widened
where the paper's error shape lies, method §8) and `infer.fixed` holding factors out of it
(`study_params`). Its coordinates are the calibration's unit cube (`calibrate.dimensions`), each
mapped by its factor's `FactorSpec.value_at` (a choice: equal bins; a direction: + at ≥ ½), so
pyabc's prior — uniform on [0, 1] in every coordinate — is exactly the factors' distributions
and ½ for each sign. The baselines' and plugins' design factors are not in it: the 12 cells are
the paper's three's.

The discrepancy is the calibration's: a setup's six paired runs (`evaluate_setup`, the Dask
task, which calls `calibrate.evaluate_setup`: the one place to thread an engine through) read
by `calibrate.evaluated` — method §10's distance (`sweep.paper_distance`), +∞ when one of the six
did not finish. Every setup shares the calibration's measurement-noise realisation (seeded by
calibrate.seed: common random numbers), so a setup has the same distance in both studies.

The sampler is `abc_smc`'s: generation t's proposals drawn from an RNG seeded by (infer.seed, t),
evaluated in batches on the engine's `Session` in any order, accepted in proposal order — the
posterior is the same bytes for any number of workers, in one go or resumed. Proposal j of
generation t is the task t·KEY_STRIDE + j; its six rows are a part in DIR/parts/ (the sweep's
Parquet rows with page checksums), so an interrupted or killed run goes on with `--resume` from
the database and the parts, losing at most the setups in flight.

After the search, the controllers of `infer.versus` (the textbook baselines) run on the final
population's setups, for the claims of HOSTSMC against them. Their own design factors do not
enter the distance, so their posterior is their prior: drawn per particle from
`SeedSequence((infer.seed, VERSUS_STREAM), spawn_key=(key,))`; each such task is keyed
VERSUS_OFFSET + the particle's key. These runs (4 per particle) are outside the budget.

Files: DIR/history.db — pyabc's SQLite history (every generation's particles, weights,
distances, ε) with this study's identity and each generation's evaluations in tables of its own
(`history`) — and DIR/runs.parquet: every run of the final population's setups (the paper's
three and `versus`), the sweep's columns, `scenario` = the particle's proposal key. The
analysis (`analysis.py`) reads these two alone. Without `--resume` an existing history is
refused; with it, the same parameters (budget, generations and stopping thresholds may change:
they are not part of the identity) go on from it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stsmc.pipeline.config import SIMULATION_SECTIONS, Params
from stsmc.pipeline.sim.engines import DEFAULT_ENGINE
from stsmc.pipeline.studies.engine import Session
from stsmc.pipeline.studies.parts import PartStore, StudyError, Task, identity_hash

HISTORY_FILE = "history.db"
RUNS_FILE = "runs.parquet"
PARTS_DIR = "parts"
PARQUET_METADATA_KEY = b"stsmc.infer"
RUNS_PER_SETUP = 6  # the paper's three × certain/uncertain: what budget_runs counts
ORIGIN = "inference"  # calibrate.evaluated's origin of every setup here
VERSUS_STREAM = 29  # SeedSequence((infer.seed, VERSUS_STREAM), spawn_key=(key,)): a particle's
# baseline design factors
VERSUS_OFFSET = 10**15  # task key of the baselines' runs on particle `key`: VERSUS_OFFSET + key
# task key of a Drake check's run of particle `key`: DRAKE_CHECK_OFFSET + key (the proposals' keys
# t·KEY_STRIDE + j pass drake_check.sampling.KEY_OFFSET from the second generation on)
DRAKE_CHECK_OFFSET = 2 * 10**15
STOPPING_KEYS = ("max_generations", "budget_runs", "minimum_epsilon", "epsilon_drop")  # not in
# the identity: `--resume` with a larger budget or more generations goes on from the history
MOVE_KEYS = ("move_sweeps", "move_share", "move_step")  # not in the identity either: the
# resample-move acts on the population the SMC ends with, and a stored move generation records
# its own settings (stsmc_moves)


# --------------------------------------------------------------------------------- the space


def study_params(params: Params) -> Params:
    """`params` as every setup of the inference reads them: sweep.factors with infer.priors in
    place, calibrate.fixed = infer.fixed (what `calibrate.setup_values` holds), sweep.duration =
    infer.duration, the paper's three in both conditions."""
    from stsmc.pipeline.config import with_values
    from stsmc.pipeline.interfaces import CONDITION_NAMES, PAPER_CONTROLLER_NAMES

    settings = params.infer
    values: dict[str, Any] = {"sweep.duration": settings.duration,
                              "sweep.controllers": list(PAPER_CONTROLLER_NAMES),
                              "sweep.conditions": list(CONDITION_NAMES),
                              "calibrate.fixed": dict(settings.fixed)}
    values.update({f"sweep.factors.{name}": prior for name, prior in settings.priors.items()})
    return with_values(params, values, "the infer section")


def dimensions(study: Params) -> list[str]:
    """The unit cube's coordinates (`study`: `study_params`' output): the calibration's."""
    from stsmc.pipeline.studies.calibrate.run import dimensions as calibration_dimensions

    return calibration_dimensions(study)


def versus_params(study: Params) -> Params:
    """`study` running the controllers of infer.versus instead of the paper's three."""
    from stsmc.pipeline.config import with_values

    return with_values(study, {"sweep.controllers": list(study.infer.versus)}, "infer.versus")


def versus_factors(study: Params) -> list[str]:
    """The design factors of infer.versus' controllers that the prior varies and the particles
    do not carry (e.g. the boundary layer's width, not its α), in the file's order."""
    from stsmc.pipeline.studies.scenarios import controller_design_factors, varying_factors

    carried = set(dimensions(study)) | set(study.calibrate.fixed)
    wanted = {f for c in study.infer.versus for f in controller_design_factors(c)}
    return [n for n in varying_factors(study.sweep.factors) if n in wanted and n not in carried]


def versus_coordinates(study: Params, key: int, names: list[str]) -> dict[str, float]:
    """Particle `key`'s coordinates of the baselines' design factors `names`: drawn from their
    prior (uniform in the cube), seeded by (infer.seed, VERSUS_STREAM) and the key alone."""
    seed = np.random.SeedSequence((study.infer.seed, VERSUS_STREAM), spawn_key=(int(key),))
    draws = np.random.default_rng(seed).random(len(names))
    return {name: float(u) for name, u in zip(names, draws, strict=True)}


# --------------------------------------------------------------------------------- the task


def evaluate_setup(params_data: dict[str, Any], source: str, key: int,
                   coordinates: dict[str, float], provenance: dict[str, str],
                   engine: str = DEFAULT_ENGINE, against_twin: bool = False) -> list[dict[str, Any]]:
    """The Dask task: one setup's runs (those of the parameters' sweep.controllers, both
    conditions) at `coordinates` of the cube on `engine`, as the sweep's rows with `scenario` =
    `key`: the calibration's evaluation of a setup (`against_twin`: see `drake_check`)."""
    from stsmc.pipeline.studies.calibrate.run import evaluate_setup as calibration_evaluation

    return calibration_evaluation(params_data, source, key, coordinates, provenance, engine,
                                  against_twin)


ENGINE_ARGUMENT = 5  # evaluate_setup's `engine`, by position (a Drake check's task sets it)


def evaluate_proposal(params_data: dict[str, Any], source: str, key: int,
                      coordinates: dict[str, float], provenance: dict[str, str],
                      engine: str = DEFAULT_ENGINE, limit: float | None = None
                      ) -> list[dict[str, Any]]:
    """The search's Dask task: `evaluate_setup`'s rows, with exact early rejection against
    `limit` (`early.threshold(ε_t)`; None: every run to its end) — the runs in early.RUN_ORDER,
    those after the proof that the setup cannot be within ε_t "skipped", the one that proved
    it within its run "stopped" (`early`)."""
    from stsmc.pipeline.config import params_from_dict
    from stsmc.pipeline.studies.calibrate.run import COORDINATE_PREFIX, calibration_scenario
    from stsmc.pipeline.studies.infer.early import EarlyRejection
    from stsmc.pipeline.studies.sweep.run import scenario_rows

    if limit is None:
        return evaluate_setup(params_data, source, key, coordinates, provenance, engine)
    params = params_from_dict(params_data, source=source)
    rows = scenario_rows(params, calibration_scenario(params, key, coordinates), provenance,
                         engine=engine, early=EarlyRejection(limit))
    point = {f"{COORDINATE_PREFIX}{name}": float(value) for name, value in coordinates.items()}
    return [{**row, **point} for row in rows]


# --------------------------------------------------------------------------------- identity


def infer_hash(study: Params) -> str:
    """Everything the history and the runs depend on but the stopping rule (`study`:
    `study_params`' output): the simulation sections, report, the sweep's seed, factors (the
    prior) and torque-limit sets, the calibration's seed (the noise) and the infer section."""
    data = study.to_dict()
    identity = {key: data[key] for key in (*SIMULATION_SECTIONS, "report")}
    identity["sweep"] = {k: data["sweep"][k] for k in ("seed", "factors", "torque_limit_sets")}
    identity["noise_seed"] = data["calibrate"]["seed"]
    identity["infer"] = {k: v for k, v in data["infer"].items() if k not in (*STOPPING_KEYS, *MOVE_KEYS)}
    return identity_hash(identity)


def params_identity(params: Params) -> str:
    """What an inference's results depend on in a parameter file (the code aside)."""
    return infer_hash(study_params(params))


def store_identity(study: Params, engine: str = DEFAULT_ENGINE) -> dict[str, Any]:
    """The history's and the parts' identity: the parameters, the code (the files' hash), the
    versions of what draws the proposals (pyabc, numpy's RNG and LAPACK, scipy) and the engine
    (its last bits may steer the search elsewhere)."""
    import numpy
    import pyabc
    import scipy

    from stsmc.pipeline.io.provenance import source_hash

    return {"infer_hash": infer_hash(study), "source_hash": source_hash(),
            "pyabc": pyabc.__version__, "numpy": numpy.__version__, "scipy": scipy.__version__,
            "engine": engine}


def abc_settings(params: Params):
    from stsmc.pipeline.studies.infer.abc_smc import AbcSettings
    from stsmc.pipeline.studies.infer.moves import MoveSettings

    settings = params.infer
    return AbcSettings(seed=settings.seed, population=settings.population,
                       max_generations=settings.max_generations,
                       max_evaluations=settings.budget_runs // RUNS_PER_SETUP,
                       minimum_epsilon=settings.minimum_epsilon,
                       epsilon_drop=settings.epsilon_drop,
                       epsilon_quantile=settings.epsilon_quantile,
                       moves=MoveSettings(sweeps=settings.move_sweeps, share=settings.move_share,
                                          step=settings.move_step))


# --------------------------------------------------------------------------------- the study


@dataclass
class InferenceResult:
    out: Path
    outcome: Any  # abc_smc.AbcOutcome
    particles: int  # of the final population
    kept: int  # tasks kept from before: the parts found on resuming, and the particles' runs
    # taken from a finished inference's runs.parquet
    computed: int  # tasks computed by this call
    wall_s: float
    drake_check: Any = None  # drake_check.DrakeCheck; None on Drake


def final_population(history_path: Path) -> tuple[int, list[int]]:
    """(t, the particles' proposal keys, ascending) of the last stored generation."""
    import pyabc

    from stsmc.pipeline.studies.infer.history import database_url

    history = pyabc.History(database_url(history_path), create=False)
    t = int(history.max_t)
    if t < 0:
        raise StudyError(f"{history_path}: no generation finished (nothing to analyse)")
    _, statistics = history.get_weighted_sum_stats(t)
    return t, sorted(int(s["key"]) for s in statistics)


def run_inference(params: Params, *, out: Path, workers: int = 1, scheduler: str | None = None,
                  connect_timeout_s: float = 10.0, resume: bool = False,
                  progress: Callable[[int, int], None] | None = None,
                  engine: str = DEFAULT_ENGINE, drake_check: int | None = None,
                  tolerances: Mapping[str, Any] | None = None, early_rejection: bool = True,
                  across_code: bool = False) -> InferenceResult:
    """Run (or go on with) the inference into `out` on `engine`: history.db and runs.parquet.
    On the compiled twin, `drake_check` of the final population's setups (None: the least,
    `drake_check.check_size`) run again on Drake, compared within `tolerances` (None:
    results/tolerances.yaml's): the check goes into runs.parquet's metadata, a difference
    beyond tolerance is a StudyError (the history and the parts stay).

    `early_rejection` (`early`): stop a proposal's runs once it cannot be within ε_t — exact,
    the same history's particles, weights and ε with it or without. `across_code`: --resume a
    history made by other code (`history.open_history`)."""
    from stsmc.pipeline.sim.engines import check_engine
    from stsmc.pipeline.studies import drake_check as check
    from stsmc.pipeline.studies.calibrate.run import check_coordinates, evaluated
    from stsmc.pipeline.studies.infer import abc_smc, early
    from stsmc.pipeline.studies.infer.history import CODE_KEY, open_history
    from stsmc.pipeline.studies.scenarios import factor_names
    from stsmc.pipeline.studies.sweep.run import RowsParquet, sweep_provenance

    check_engine(engine)
    start = time.perf_counter()
    study = study_params(params)
    out = Path(out)
    history_path = out / HISTORY_FILE
    identity = store_identity(study, engine)
    open_history(history_path, identity, resume=resume,  # refuse before connecting
                 across_code=across_code, check_only=True)
    settings = abc_settings(study)
    names = dimensions(study)
    factors = factor_names(study.sweep.factors)
    provenance = sweep_provenance(study)
    store = PartStore(out / PARTS_DIR, identity, format=RowsParquet(tuple(factors)), task="setup",
                      study="inference")
    if across_code:
        store.across_code = CODE_KEY  # the parts of the code the history was made with
    data, source = study.to_dict(), study.source or "<params>"
    asked: set[int] = set()
    kept_parts = len(store.parts()) if resume else 0

    with Session(store, scheduler=scheduler, workers=workers, connect_timeout_s=connect_timeout_s,
                 resume=resume, progress=progress, total=settings.max_evaluations) as session:

        def evaluate(batch, epsilon: float) -> dict[int, Any]:
            limit = early.threshold(epsilon) if early_rejection else None
            tasks = [Task(key, evaluate_proposal, (data, source, key, dict(theta), provenance,
                                                   engine, limit))
                     for key, theta in batch]
            results = session.run(tasks)
            asked.update(results)
            distances = {}
            for key, theta in batch:
                entry = evaluated(key, ORIGIN, theta, results[key])
                check_coordinates(entry, store)  # a kept part must be this proposal's
                distance, bound = entry.distance, False
                if entry.frame["status"].isin(early.BOUND_STATUSES).any():
                    distance, bound = early.distance_bound(entry.frame)
                distances[key] = abc_smc.Evaluation(distance, bound, early.costs(entry.frame))
            return distances

        outcome = abc_smc.run_abc(names, settings, evaluate, history_path, identity, resume=resume,
                                  across_code=across_code)
        t, keys = final_population(history_path)
        kept_table = _kept_runs(out / RUNS_FILE, identity) if resume else {}
        frames, from_table = _particle_runs(session, store, asked, keys, kept_table, data, source,
                                            provenance, engine)
        versus, from_table_versus = _versus_runs(session, study, keys, kept_table, provenance,
                                                 engine)
        computed = session.computed  # the study's setups, not the check's
        result_check = None
        if engine != "drake":
            result_check = _drake_check(session, keys, frames, names, data, source, provenance,
                                        engine, settings.seed, drake_check,
                                        check.default_tolerances() if tolerances is None
                                        else tolerances)
    if result_check is not None and result_check.failure is not None:
        raise result_check.failure
    write_runs(out / RUNS_FILE, frames + versus, study, identity, t, stamp=provenance,
               engine=engine,
               drake_check=None if result_check is None else result_check.provenance())
    store.remove()
    return InferenceResult(out=out, outcome=outcome, particles=len(keys),
                           kept=kept_parts + from_table + from_table_versus, computed=computed,
                           wall_s=time.perf_counter() - start, drake_check=result_check)


def _drake_check(session: Session, keys: list[int], frames: list[Any],
                 names: list[str], data: dict[str, Any], source: str,
                 provenance: dict[str, str], engine: str, seed: int, requested: int | None,
                 tolerances: Mapping[str, Any]) -> Any:
    """A seeded sample of the final population's setups run again on Drake beside the twin
    (`drake_check`), each at the coordinates its rows were run with."""

    from stsmc.pipeline.studies import drake_check as check
    from stsmc.pipeline.studies.calibrate.run import COORDINATE_PREFIX
    from stsmc.pipeline.studies.sweep.run import ID_COLUMNS

    positions = check.sample_positions(seed, "inference", check.check_size(len(keys), requested),
                                       len(keys))
    units = []
    for i in positions:
        frame = frames[i]
        coordinates = {name: float(frame[COORDINATE_PREFIX + name].iloc[0]) for name in names}
        task = Task(keys[i], evaluate_setup, (data, source, keys[i], coordinates, provenance,
                                              engine))
        units.append(check.CheckUnit(f"particle {keys[i]}",
                                     check.drake_task(task, ENGINE_ARGUMENT, DRAKE_CHECK_OFFSET),
                                     frame,
                                     tuple(ID_COLUMNS)))
    done = session.kept + session.computed
    drake = session.run([u.task for u in units], total=done + len(units))
    return check.compare_units("inference", units, drake, tolerances)


def _kept_runs(path: Path, identity: Mapping[str, Any]) -> dict[int, Any]:
    """{key: its rows} of a runs.parquet this inference wrote (a resumed, finished one)."""
    if not path.is_file():
        return {}
    frame, metadata = read_runs(path)
    if metadata.get("identity") != dict(identity):
        return {}
    return {int(key): rows for key, rows in frame.groupby("scenario", sort=True)}


def _particle_runs(session: Session, store: PartStore, asked: set[int], keys: list[int],
                   kept_table: Mapping[int, Any], data: dict[str, Any], source: str,
                   provenance: dict[str, str], engine: str) -> tuple[list[Any], int]:
    """The six rows of each particle — from runs.parquet (a finished inference resumed), from
    its part when this session evaluated it (a task is asked once a session), else from the
    session (kept parts given back, the rest computed) — and how many came from runs.parquet."""
    import pandas as pd

    from stsmc.pipeline.interfaces import PAPER_CONTROLLER_NAMES

    frames: dict[int, Any] = {}
    todo = []
    for key in keys:
        rows = kept_table.get(key)
        if rows is not None and set(rows["controller"]) >= set(PAPER_CONTROLLER_NAMES):
            frames[key] = rows[rows["controller"].isin(PAPER_CONTROLLER_NAMES)]
        elif key in asked:
            _, frames[key] = store.read(store.path(key))
        else:
            todo.append(key)
    if todo:
        # the coordinates are the stored particle's; the task recomputes the six runs exactly
        coordinates = _particle_coordinates(store.folder.parent / HISTORY_FILE)
        results = session.run([Task(k, evaluate_setup, (data, source, k, coordinates[k], provenance,
                                                        engine)) for k in todo])
        frames.update({k: pd.DataFrame(results[k]) for k in todo})
    from_table = sum(1 for key in keys if key in kept_table)
    return [frames[key] for key in keys], from_table


def _particle_coordinates(history_path: Path) -> dict[int, dict[str, float]]:
    """{key: its unit-cube coordinates} of the last stored generation's particles (the history
    holds their probit coordinates)."""
    import pyabc

    from stsmc.pipeline.studies.infer.abc_smc import unit_coordinates
    from stsmc.pipeline.studies.infer.history import database_url

    history = pyabc.History(database_url(history_path), create=False)
    population = history.get_population(int(history.max_t))
    return {int(p.sum_stat["key"]): unit_coordinates(list(p.parameter), list(p.parameter.values()))
            for p in population.particles}


def versus_tasks(study: Params, coordinates: Mapping[int, Mapping[str, float]],
                 provenance: dict[str, str], engine: str = DEFAULT_ENGINE) -> list[Task]:
    """The tasks of infer.versus' runs on the particles `coordinates` ({key: its cube
    coordinates}) on `engine`: each the particle's setup with its baselines' design draws
    (`versus_coordinates`), keyed VERSUS_OFFSET + key (`stsmc verify` runs them again)."""
    if not study.infer.versus:
        return []
    versus = versus_params(study)
    data, source = versus.to_dict(), versus.source or "<params>"
    extra = versus_factors(study)
    return [Task(VERSUS_OFFSET + k, evaluate_setup,
                 (data, source, k, {**point, **versus_coordinates(study, k, extra)}, provenance,
                  engine))
            for k, point in coordinates.items()]


def _versus_runs(session: Session, study: Params, keys: list[int], kept_table: Mapping[int, Any],
                 provenance: dict[str, str], engine: str) -> tuple[list[Any], int]:
    """infer.versus' runs on every particle's setup (module docstring), and how many came from
    runs.parquet."""
    import pandas as pd

    if not study.infer.versus:
        return [], 0
    coordinates = _particle_coordinates(session.store.folder.parent / HISTORY_FILE)
    frames, todo = {}, []
    for key in keys:
        rows = kept_table.get(key)
        if rows is not None and set(rows["controller"]) >= set(study.infer.versus):
            frames[key] = rows[rows["controller"].isin(study.infer.versus)]
        else:
            todo.append(key)
    tasks = versus_tasks(study, {k: coordinates[k] for k in todo}, provenance, engine)
    done = session.kept + session.computed
    results = session.run(tasks, total=done + len(tasks)) if tasks else {}
    frames.update({k: pd.DataFrame(results[VERSUS_OFFSET + k]) for k in todo})
    return [frames[key] for key in keys], len(keys) - len(todo)


# --------------------------------------------------------------------------------- runs.parquet


def runs_metadata(study: Params, identity: Mapping[str, Any], t: int, *,
                  stamp: Mapping[str, Any], engine: str = DEFAULT_ENGINE,
                  drake_check: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """runs.parquet's provenance; `stamp`: the code the study ran (`provenance.study_stamp()`
    read when it started, as the tune's: a commit made meanwhile must not stamp its table)."""
    from stsmc.pipeline.studies.scenarios import factor_names

    data = study.to_dict()
    return {"identity": dict(identity), "params_identity": infer_hash(study),
            "package_version": stamp["package_version"], "git_revision": stamp["git_revision"],
            "infer": data["infer"], "sweep": data["sweep"],
            "factors": factor_names(study.sweep.factors), "dimensions": dimensions(study),
            "versus_factors": versus_factors(study), "generation": t, "engine": engine,
            "drake_check": None if drake_check is None else dict(drake_check)}


def write_runs(path: Path, frames: list[Any], study: Params, identity: Mapping[str, Any],
               t: int, *, stamp: Mapping[str, Any], engine: str = DEFAULT_ENGINE,
               drake_check: Mapping[str, Any] | None = None) -> None:
    """runs.parquet (atomic): every run of the final population, in the sweep's row order, with
    the engine and its Drake check in the metadata."""
    import pandas as pd

    from stsmc.pipeline.analysis.metrics import atomic_file
    from stsmc.pipeline.studies.scenarios import factor_names
    from stsmc.pipeline.studies.sweep.run import rows_frame, write_parquet

    rows = pd.concat(frames, ignore_index=True).to_dict("records")
    frame = rows_frame(rows, factor_names(study.sweep.factors))
    with atomic_file(path, "wb") as stream:
        write_parquet(frame, stream, runs_metadata(study, identity, t, stamp=stamp, engine=engine,
                                                   drake_check=drake_check),
                      key=PARQUET_METADATA_KEY)


def read_runs(path: Path):
    """(frame, metadata) of an inference's runs.parquet; StudyError (one line) if not one."""
    from stsmc.pipeline.studies.sweep.run import read_parquet_table

    return read_parquet_table(path, key=PARQUET_METADATA_KEY, what="inference")


def with_overrides(params: Params, *, population: int | None = None,
                   generations: int | None = None, budget_runs: int | None = None,
                   duration: float | None = None, fixed: Mapping[str, Any] | None = None) -> Params:
    """`params` with the command line's overrides of the infer section, checked like the file."""
    from stsmc.pipeline.config import with_values

    values, options = {}, []
    for key, value, option in (("population", population, "--population"),
                               ("max_generations", generations, "--generations"),
                               ("budget_runs", budget_runs, "--budget"),
                               ("duration", duration, "--duration")):
        if value is not None:
            values[f"infer.{key}"] = value
            options.append(f"{option} {value:g}")
    if fixed:
        values["infer.fixed"] = {**params.infer.fixed, **fixed}
        options.append("--fix")
    return with_values(params, values, " ".join(options)) if values else params
