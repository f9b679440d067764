"""`stsmc calibrate`: the setup nearest the paper's Tables 1–2 (method §10), on the studies' engine.

Can any setup give the paper's numbers? A setup is what a sweep scenario is (`scenarios.
setup_scenario`): every factor of `sweep.factors` — initial error, reference family, amplitude
and frequency, payload, link masses, friction, disturbance, Ts, measurement, torque limit, and
the design factors (method §9) — plus the initial error's direction (its sign on each joint),
which a sweep draws at random and a calibration searches. Its distance to the paper is method
§10's: the RMS over the 12 cells of Tables 1–2 (RMS and average e_p, three controllers, two
conditions) of ln(ours/paper), from the setup's six paired runs (`sweep.paper_distance`, the
sweep's own); a setup where any of the six did not finish is at +∞ (the one rule for unusable
runs), told to the search and kept in the table.

The search space is the unit cube of the sweep's varying factors (each coordinate mapped by its
factor's own distribution, `FactorSpec.value_at`, as the sweep's Sobol points are; a choice
factor is a coordinate cut into equal bins) and one coordinate per joint for the direction
(sign + at ≥ ½); `calibrate.fixed` holds factors out of it. Both samplers see the same cube:
Optuna's TPE (multivariate, constant liar for the trials asked together) or CMA-ES (the
population is the batch, started at the best warm-start setup with step `cmaes_sigma`).

Warm start: the committed sweep's `warm_start` setups nearest the paper — their Sobol points and
drawn directions — are the first trials (added to the study as evaluated trials). All trials
share one measurement-noise realisation (seeded by calibrate.seed): setups differ by their
factors, not by noise.

Batch-synchronous ask-and-tell, as `stsmc tune`: the sampler of batch b is seeded by (seed, b)
alone, a batch's trials run on Dask in any order and are told in trial order, so the trials are
a function of the parameters alone — identical with 1 or N workers, in one go or resumed (parts
in DIR/parts, one per evaluated setup: `--resume` asks and tells the kept ones again and checks
each proposal). After the T trials, `around` setups sampled in a box of half-width
`around_radius` round the best (a scrambled Sobol sample; the best's direction kept) give the
claims near the paper with those of every evaluated setup within `near_distance`.

DIR/trials.parquet (one row per setup), DIR/runs.parquet (one per run, the sweep's columns),
DIR/best.yaml (the best setup as a complete parameter file: `stsmc run --params DIR/best.yaml`
gives its cells), DIR/calibration.json, DIR/claims.json, DIR/tables/, DIR/figures/.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stsmc.pipeline.config import SIMULATION_SECTIONS, Params, ParamsError
from stsmc.pipeline.sim.engines import DEFAULT_ENGINE
from stsmc.pipeline.studies.engine import Session
from stsmc.pipeline.studies.parts import PartStore, StudyError, Task, identity_hash

TRIALS_FILE = "trials.parquet"
RUNS_FILE = "runs.parquet"
PARTS_DIR = "parts"
BEST_FILE = "best.yaml"
SUMMARY_FILE = "calibration.json"
CLAIMS_FILE = "claims.json"
OWNED_ENTRIES = (SUMMARY_FILE, CLAIMS_FILE, BEST_FILE, "tables", "figures")
DIRECTIONS = tuple(f"direction_j{j + 1}" for j in range(6))  # the initial error's sign per joint
COORDINATE_PREFIX = "u_"  # a trial's unit-cube coordinates, as columns
ORIGINS = ("warm_start", "search", "around")
PARQUET_METADATA_KEY = b"stsmc.calibrate"


# --------------------------------------------------------------------------------- the space


def searched_factors(params: Params) -> list[str]:
    """The sweep's varying factors the search moves, in the file's order: not those in
    calibrate.fixed, nor the design factors of controllers beside the paper's three (the
    baselines', plugins': a calibration runs the paper's three only)."""
    from stsmc.pipeline.studies.scenarios import added_controller_factors, varying_factors

    factors = params.sweep.factors
    held = set(params.calibrate.fixed) | added_controller_factors(factors)
    return [n for n in varying_factors(factors) if n not in held]


def dimensions(params: Params) -> list[str]:
    """The unit cube's coordinates: the searched factors, then the direction per joint."""
    return [*searched_factors(params), *DIRECTIONS]


def study_params(params: Params) -> Params:
    """`params` with sweep.duration = calibrate.duration and sweep.controllers = the paper's
    three (the 12 cells are theirs), both conditions, and with calibrate.space "infer" each of
    infer.priors in place of its sweep factor: what every trial's runs read."""
    from stsmc.pipeline.analysis.paper import PAPER_CONTROLLER_NAMES
    from stsmc.pipeline.config import with_values
    from stsmc.pipeline.interfaces import CONDITION_NAMES

    values: dict[str, Any] = {"sweep.duration": params.calibrate.duration,
                              "sweep.controllers": list(PAPER_CONTROLLER_NAMES),
                              "sweep.conditions": list(CONDITION_NAMES)}
    if params.calibrate.space == "infer":
        values.update({f"sweep.factors.{name}": prior
                       for name, prior in params.infer.priors.items()})
    return with_values(params, values, "calibrate")


def noise_seed(params: Params) -> int:
    """The one measurement-noise seed of every trial (common random numbers)."""
    return int(np.random.SeedSequence(params.calibrate.seed).generate_state(1)[0])


def setup_values(params: Params, coordinates: Mapping[str, float]) -> tuple[dict[str, Any], np.ndarray]:
    """(every factor's value, the initial error's signs) at a point of the cube."""
    from stsmc.pipeline.studies.scenarios import factor_names

    factors, fixed = params.sweep.factors, params.calibrate.fixed
    values = {}
    for name in factor_names(factors):
        spec = factors.spec(name)
        values[name] = fixed[name] if name in fixed else spec.value_at(float(coordinates.get(name, 0.0)))
    signs = np.array([1.0 if coordinates[d] >= 0.5 else -1.0 for d in DIRECTIONS])
    return values, signs


def calibration_scenario(params: Params, trial: int, coordinates: Mapping[str, float]):
    """The `scenarios.Scenario` of one trial (`params`: `study_params`' output)."""
    from stsmc.pipeline.studies.scenarios import setup_scenario

    values, signs = setup_values(params, coordinates)
    return setup_scenario(params, trial, values, signs=signs, noise_seed=noise_seed(params))


def evaluate_setup(params_data: dict[str, Any], source: str, trial: int,
                   coordinates: dict[str, float], provenance: dict[str, str],
                   engine: str = DEFAULT_ENGINE, against_twin: bool = False) -> list[dict[str, Any]]:
    """The Dask task: the six paired runs of one setup on `engine` (`simulators.ENGINES`), as
    the sweep's rows with the trial's coordinates (`u_<name>`); `against_twin`: see
    `sweep.scenario_rows`."""
    from stsmc.pipeline.config import params_from_dict
    from stsmc.pipeline.studies.sweep.run import scenario_rows

    params = params_from_dict(params_data, source=source)
    rows = scenario_rows(params, calibration_scenario(params, trial, coordinates), provenance,
                         engine=engine, against_twin=against_twin)
    point = {f"{COORDINATE_PREFIX}{name}": float(value) for name, value in coordinates.items()}
    return [{**row, **point} for row in rows]


# --------------------------------------------------------------------------------- a trial's distance


@dataclass(frozen=True)
class Evaluated:
    trial: int
    origin: str  # one of ORIGINS
    coordinates: dict[str, float]
    frame: Any  # its six rows (pandas.DataFrame)
    status: str  # "ok", or the worst run's: "error" before "diverged"
    message: str
    distance: float  # +∞ unless all 12 cells are finished runs
    worst_factor: float  # max over the cells of exp|ln(ours/paper)|, +∞ likewise
    cells: dict[tuple[str, str, str], float]


def evaluated(trial: int, origin: str, coordinates: Mapping[str, float], rows: Any) -> Evaluated:
    """A trial's result (its rows, computed or kept) with its distance to the paper."""
    import pandas as pd

    from stsmc.pipeline.studies.sweep.paper_distance import paper_distance
    from stsmc.pipeline.studies.sweep.table import SweepTable, scenario_runs

    frame = rows if isinstance(rows, pd.DataFrame) else pd.DataFrame(rows)
    frame = frame.reset_index(drop=True)
    statuses = list(frame["status"])
    status = next((s for s in ("error", "diverged") if s in statuses), "ok")
    messages = [m for s, m in zip(statuses, frame["message"]) if s != "ok" and isinstance(m, str)]
    runs = scenario_runs(SweepTable(frame=frame, metadata={}, path=Path(f"trial {trial}")))
    found = paper_distance(runs[trial], trial) if trial in runs else None
    return Evaluated(trial, origin, dict(coordinates), frame, status, messages[0] if messages else "",
                     math.inf if found is None else found.distance,
                     math.inf if found is None else found.worst_factor,
                     {} if found is None else dict(found.cells))


# --------------------------------------------------------------------------------- warm start


@dataclass(frozen=True)
class WarmStart:
    scenario: int  # the sweep's scenario index
    sweep_distance: float  # its distance in the sweep (its own noise and duration)
    coordinates: dict[str, float]


def warm_start_points(params: Params, runs_path: Path | None) -> list[WarmStart]:
    """The sweep's `warm_start` setups nearest the paper, nearest first; the table must be a
    sweep of this scenario space (one line if not)."""
    from stsmc.pipeline.studies.scenarios import unit_points, varying_factors
    from stsmc.pipeline.studies.sweep.paper_distance import paper_distances
    from stsmc.pipeline.studies.sweep.table import (
        SweepTableError,
        check_made_with,
        read_sweep_table,
        scenario_runs,
    )

    count = params.calibrate.warm_start
    if count == 0:
        return []
    if runs_path is None or not Path(runs_path).is_file():
        raise ParamsError(f"{runs_path}: no sweep table for the warm start (run `stsmc sweep`, "
                          "or set calibrate.warm_start to 0)")
    try:
        table = read_sweep_table(Path(runs_path))
        check_made_with(table, params)
    except SweepTableError as exc:
        raise ParamsError(f"warm start: {exc}") from None
    ours = params.to_dict()["sweep"]
    theirs = table.metadata.get("sweep", {})
    for key in ("seed", "factors", "torque_limit_sets"):
        if theirs.get(key) != ours[key]:
            raise ParamsError(f"{runs_path}: a sweep of another scenario space (its sweep.{key} "
                              "differs from these parameters'): its setups cannot start the search")
    names = varying_factors(params.sweep.factors)
    searched = set(searched_factors(params))
    frame = table.frame
    points = []
    for distance in paper_distances(scenario_runs(table))[:count]:
        point = unit_points(params, 1, start=distance.scenario)[0]
        coordinates = {n: float(u) for n, u in zip(names, point, strict=True) if n in searched}
        row = frame[frame["scenario"] == distance.scenario].iloc[0]
        for j, name in enumerate(DIRECTIONS):  # the drawn (and limit-flipped) signs
            coordinates[name] = 0.75 if float(row[f"initial_error_j{j + 1}"]) >= 0.0 else 0.25
        points.append(WarmStart(distance.scenario, distance.distance, coordinates))
    return points


# --------------------------------------------------------------------------------- identity


def calibrate_hash(params: Params, warm: Sequence[WarmStart]) -> str:
    """Everything the trials depend on: the simulation sections, report, the sweep's seed,
    factors and torque-limit sets, the calibrate section and the warm-start points."""
    data = params.to_dict()
    identity = {key: data[key] for key in (*SIMULATION_SECTIONS, "report", "calibrate")}
    identity["sweep"] = {k: data["sweep"][k] for k in ("seed", "factors", "torque_limit_sets")}
    identity["warm_start"] = [[w.scenario, w.coordinates] for w in warm]
    return identity_hash(identity)


ENGINE_ARGUMENT = 5  # evaluate_setup's `engine`, by position (a Drake check's task sets it)


def store_identity(params: Params, warm: Sequence[WarmStart],
                   engine: str = DEFAULT_ENGINE) -> dict[str, Any]:
    import optuna

    from stsmc.pipeline.io.provenance import source_hash

    # the samplers' versions too: another Optuna (or cmaes) may propose other trials; the
    # engine: its last bits may steer the search elsewhere
    identity = {"calibrate_hash": calibrate_hash(params, warm), "source_hash": source_hash(),
                "optuna": optuna.__version__, "engine": engine}
    if params.calibrate.sampler == "cmaes":
        import cmaes

        identity["cmaes"] = cmaes.__version__
    return identity


def sampler_seed(seed: int, batch: int) -> int:
    """The seed of the sampler that asks batch `batch`: a function of these alone."""
    text = f"calibrate/{seed}/{batch}".encode()
    return int.from_bytes(hashlib.sha256(text).digest()[:4], "little")


def make_sampler(params: Params, batch: int, start: Mapping[str, float] | None):
    """The sampler of one batch (`start`: CMA-ES's mean, the best warm-start setup)."""
    import optuna

    settings = params.calibrate
    seed = sampler_seed(settings.seed, batch)
    if settings.sampler == "tpe":
        return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True,
                                          n_startup_trials=min(10, settings.trials))
    import warnings

    with warnings.catch_warnings():  # x0 and sigma0: deprecated in Optuna 4.9, kept until 6
        warnings.simplefilter("ignore", FutureWarning)
        return optuna.samplers.CmaEsSampler(x0=dict(start) if start else None,
                                            sigma0=settings.cmaes_sigma, seed=seed,
                                            n_startup_trials=0, popsize=max(4, settings.batch),
                                            warn_independent_sampling=False)


def around_points(params: Params, best: Mapping[str, float]) -> list[dict[str, float]]:
    """`around` points in the box of half-width `around_radius` round the best (clipped to
    the cube; a scrambled Sobol sample seeded by calibrate.seed); the best's direction kept."""
    import warnings

    from scipy.stats import qmc

    settings = params.calibrate
    names = searched_factors(params)
    if settings.around == 0 or not names:
        return []
    sobol = qmc.Sobol(d=len(names), scramble=True, rng=np.random.default_rng(settings.seed))
    with warnings.catch_warnings():  # not a power of 2: balance is not claimed
        warnings.simplefilter("ignore", UserWarning)
        sample = sobol.random(settings.around)
    centre = np.array([best[n] for n in names])
    points = np.clip(centre + settings.around_radius * (2.0 * sample - 1.0), 0.0, 1.0)
    return [{**dict(zip(names, map(float, p), strict=True)), **{d: best[d] for d in DIRECTIONS}}
            for p in points]


# --------------------------------------------------------------------------------- the study


@dataclass
class CalibrationResult:
    out: Path
    trials: list[Evaluated]  # trial order: warm start, search, around
    best: Evaluated
    kept: int
    computed: int
    wall_s: float
    drake_check: Any = None  # drake_check.DrakeCheck; None on Drake


def run_calibration(params: Params, *, out: Path, sweep_runs: Path | None, workers: int = 1,
                    scheduler: str | None = None, connect_timeout_s: float = 10.0,
                    resume: bool = False,
                    progress: Callable[[int, int], None] | None = None,
                    engine: str = DEFAULT_ENGINE, drake_check: int | None = None,
                    tolerances: Mapping[str, Any] | None = None) -> CalibrationResult:
    """Run (or resume) the calibration into `out` on `engine`: trials.parquet and runs.parquet
    (the rest is `write_calibration`'s). On the compiled twin, `drake_check` of the evaluated
    setups (None: the least, `drake_check.check_size`) run again on Drake, compared within
    `tolerances` (None: results/tolerances.yaml's): the check goes into the tables' metadata,
    a difference beyond tolerance is a StudyError (the parts stay)."""
    import optuna
    from optuna.distributions import FloatDistribution

    from stsmc.pipeline.sim.engines import check_engine
    from stsmc.pipeline.studies import drake_check as check

    check_engine(engine)
    from stsmc.pipeline.studies.scenarios import factor_names
    from stsmc.pipeline.studies.sweep.run import ID_COLUMNS, RowsParquet, sweep_provenance

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    start = time.perf_counter()
    params = study_params(params)
    settings = params.calibrate
    out = Path(out)
    warm = warm_start_points(params, sweep_runs)[: settings.trials]
    provenance = sweep_provenance(params)
    store = PartStore(out / PARTS_DIR, store_identity(params, warm, engine),
                      format=RowsParquet(tuple(factor_names(params.sweep.factors))), task="trial",
                      study="calibration")
    data, source = params.to_dict(), params.source or "<params>"
    space = {name: FloatDistribution(0.0, 1.0) for name in dimensions(params)}
    study = optuna.create_study(direction="minimize")
    trials: list[Evaluated] = []

    def task(trial: int, coordinates: Mapping[str, float]) -> Task:
        return Task(trial, evaluate_setup, (data, source, trial, dict(coordinates), provenance,
                                            engine))

    def evaluate(session: Session, points: Sequence[tuple[int, str, Mapping[str, float]]]) -> list[Evaluated]:
        results = session.run([task(trial, point) for trial, _, point in points])
        found = [evaluated(trial, origin, point, results[trial]) for trial, origin, point in points]
        for entry in found:
            check_coordinates(entry, store)
        return found

    with Session(store, scheduler=scheduler, workers=workers, connect_timeout_s=connect_timeout_s,
                 resume=resume, progress=progress, total=settings.trials + settings.around) as session:
        first = evaluate(session, [(i, "warm_start", w.coordinates) for i, w in enumerate(warm)])
        for entry in first:  # evaluated trials the sampler learns from, not asked by it
            study.add_trial(optuna.trial.create_trial(params=entry.coordinates, distributions=space,
                                                      value=entry.distance))
        trials += first
        best_warm = min(first, key=lambda e: (e.distance, e.trial)).coordinates if first else None
        number, batch = len(trials), 0
        while number < settings.trials:
            count = min(settings.batch, settings.trials - number)
            study.sampler = make_sampler(params, batch, best_warm)
            asked = [study.ask(space) for _ in range(count)]
            found = evaluate(session, [(number + j, "search", t.params) for j, t in enumerate(asked)])
            for trial, entry in zip(asked, found, strict=True):  # told in trial order
                study.tell(trial, entry.distance)
            trials += found
            number, batch = number + count, batch + 1
        best = min(trials, key=lambda e: (e.distance, e.trial))
        if not math.isfinite(best.distance):
            raise StudyError(f"calibration: none of the {len(trials)} setups finished all six runs "
                             "(every distance is +∞); see the trials' messages with --resume")
        near = around_points(params, best.coordinates)
        trials += evaluate(session, [(settings.trials + j, "around", p) for j, p in enumerate(near)])
        result_check = None
        kept, computed = session.kept, session.computed  # the study's setups, not the check's
        if engine != "drake":
            tolerances = check.default_tolerances() if tolerances is None else tolerances
            positions = check.sample_positions(settings.seed, "calibration",
                                               check.check_size(len(trials), drake_check),
                                               len(trials))
            units = [check.CheckUnit(f"setup {trials[i].trial} ({trials[i].origin})",
                                     check.drake_task(task(trials[i].trial, trials[i].coordinates),
                                                      ENGINE_ARGUMENT),
                                     trials[i].frame, tuple(ID_COLUMNS)) for i in positions]
            drake = session.run([u.task for u in units],
                                total=settings.trials + settings.around + len(units))
            result_check = check.compare_units("calibration", units, drake, tolerances)
    if result_check is not None and result_check.failure is not None:
        raise result_check.failure
    write_tables_of_trials(out, params, trials, warm, stamp=provenance, engine=engine,
                           drake_check=None if result_check is None else result_check.provenance())
    store.remove()
    return CalibrationResult(out=out, trials=trials, best=best, kept=kept, computed=computed,
                             wall_s=time.perf_counter() - start, drake_check=result_check)


def check_coordinates(entry: Evaluated, store: PartStore) -> None:
    """A kept part must hold the setup asked for (a part made from other proposals, e.g. by
    another sampler, cannot be reused)."""
    column = entry.frame.get(f"{COORDINATE_PREFIX}{DIRECTIONS[0]}")
    stored = {name.removeprefix(COORDINATE_PREFIX): float(entry.frame[name].iloc[0])
              for name in entry.frame.columns if name.startswith(COORDINATE_PREFIX)}
    if column is None or stored != {k: float(v) for k, v in entry.coordinates.items()}:
        raise StudyError(f"{store.path(entry.trial)}: --resume: this trial was evaluated at "
                         "another setup; run without --resume to start over")


# --------------------------------------------------------------------------------- the tables


def cell_column(cell: tuple[str, str, str]) -> str:
    return "_".join(cell)  # e.g. rms_error_m_tsmc_certain


def trial_rows(params: Params, trials: Sequence[Evaluated]) -> list[dict[str, Any]]:
    """One row per evaluated setup: trial, origin, status, distance, the 12 cells, the factors,
    the direction and the coordinates."""
    from stsmc.pipeline.studies.scenarios import factor_names
    from stsmc.pipeline.studies.sweep.paper_distance import PAPER_CELLS

    names = factor_names(params.sweep.factors)
    rows = []
    for entry in trials:
        first = entry.frame.iloc[0]
        row = {"trial": entry.trial, "origin": entry.origin, "status": entry.status,
               "message": entry.message, "distance": entry.distance,
               "worst_cell_factor": entry.worst_factor}
        row.update({cell_column(c): entry.cells.get(c, math.nan) for c in PAPER_CELLS})
        row.update({name: first[name] for name in names})
        row.update({f"initial_error_j{j + 1}": float(first[f"initial_error_j{j + 1}"])
                    for j in range(6)})
        row["max_step_s"] = float(first["max_step_s"])
        row.update({f"{COORDINATE_PREFIX}{k}": float(v) for k, v in entry.coordinates.items()})
        rows.append(row)
    return rows


def table_metadata(params: Params, warm: Sequence[WarmStart], *, stamp: Mapping[str, Any],
                   engine: str = DEFAULT_ENGINE,
                   drake_check: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The tables' provenance; `stamp`: the code the study ran (`provenance.study_stamp()` read
    when it started, as the tune's: a commit made meanwhile must not stamp its tables)."""
    from stsmc.pipeline.studies.scenarios import factor_names

    data = params.to_dict()
    return {"calibrate_hash": calibrate_hash(params, warm),
            "params_identity": calibrate_hash(params, []),
            "package_version": stamp["package_version"], "git_revision": stamp["git_revision"],
            "calibrate": data["calibrate"], "sweep": data["sweep"],
            "factors": factor_names(params.sweep.factors),
            "dimensions": dimensions(params),
            "warm_start": [{"scenario": w.scenario, "sweep_distance": w.sweep_distance}
                           for w in warm],
            "engine": engine, "drake_check": drake_check}


def write_tables_of_trials(out: Path, params: Params, trials: Sequence[Evaluated],
                           warm: Sequence[WarmStart], *, stamp: Mapping[str, Any],
                           engine: str = DEFAULT_ENGINE,
                           drake_check: Mapping[str, Any] | None = None) -> None:
    """trials.parquet and runs.parquet (atomic), with the study's provenance (`stamp`, the
    engine and its Drake check among it) as metadata."""
    import pandas as pd

    from stsmc.pipeline.analysis.metrics import atomic_file
    from stsmc.pipeline.studies.scenarios import factor_names
    from stsmc.pipeline.studies.sweep.run import rows_frame, write_parquet

    metadata = table_metadata(params, warm, stamp=stamp, engine=engine, drake_check=drake_check)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_file(out / TRIALS_FILE, "wb") as stream:
        write_parquet(pd.DataFrame(trial_rows(params, trials)), stream, metadata,
                      key=PARQUET_METADATA_KEY)
    runs = pd.concat([e.frame.assign(origin=e.origin) for e in trials], ignore_index=True)
    frame = rows_frame(runs.to_dict("records"), factor_names(params.sweep.factors))
    with atomic_file(out / RUNS_FILE, "wb") as stream:
        write_parquet(frame, stream, metadata, key=PARQUET_METADATA_KEY)


def read_calibration_table(path: Path):
    """(frame, metadata) of trials.parquet or runs.parquet; StudyError (one line) if not one."""
    from stsmc.pipeline.studies.sweep.run import read_parquet_table

    return read_parquet_table(path, key=PARQUET_METADATA_KEY, what="calibration")


def best_params(params: Params, trial_row: Mapping[str, Any]) -> Params:
    """The best setup as a complete parameter file's Params (`params`: `study_params`')."""
    from stsmc.pipeline.analysis.paper import PAPER_CONTROLLER_NAMES
    from stsmc.pipeline.config import with_values

    coordinates = {k.removeprefix(COORDINATE_PREFIX): float(v) for k, v in trial_row.items()
                   if k.startswith(COORDINATE_PREFIX)}
    best = calibration_scenario(params, int(trial_row["trial"]), coordinates).params
    # `stsmc run --params best.yaml` runs the 12 cells' controllers, the paper's three
    return with_values(best, {"run.controllers": list(PAPER_CONTROLLER_NAMES)}, "best.yaml")

