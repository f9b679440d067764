"""`stsmc tune`: each controller tuned with the same budget (method §9), on the studies' engine.

Is it the controller or the tuning? For each setup (the parameter file's own, `default`, and
sweep scenarios' setups), each controller's own design factors (`scenarios.
CONTROLLER_DESIGN_FACTORS`, over the ranges of `sweep.factors`) are searched with the same
number of trials T, the same seeded sampler and the same two objectives, both minimised on
the uncertain condition: RMS e_p over the whole run (the paper's metric) and τ total
variation per second (chattering). A trial that diverged or failed has infinite objectives:
it is told to the search and kept in the table, never dropped.

Sampler: Optuna's TPE, multi-objective (MOTPE), multivariate, with the constant liar for the
trials asked together. At T ≈ 50 it is the sample-efficient choice: NSGA-II needs a
population times many generations, CMA-ES is single-objective and continuous (HOSTSMC's rule
is a choice), random search wastes the budget. The search only proposes and records; the
engine evaluates.

Batch-synchronous ask-and-tell: the searches advance in batches of `tune.batch` trials; every
search asks its batch with a sampler seeded by (seed, setup, controller, batch) alone, all
the batch's trials of every search run on Dask in any order, and each search is told its
results in trial order. So the trials are a function of the parameters alone — identical with
1 or N workers, in one go or resumed. The study's storage is DIR/parts (one JSON part per
evaluated trial, `parts.PartStore`): `--resume` rebuilds each search by asking and telling
the kept trials again (same seeds, same history: the same proposals, checked) and computes only
the missing ones, so Ctrl-C, SIGTERM or a crash loses at most the trials in flight.

After the search, every front point (and each controller's rule-designed point, the parameter
file's own margins) is run again in the certain condition, for the insensitivity claim.
DIR/trials.parquet holds one row per evaluated run; `tuned.py` makes the claims and figures.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stsmc.pipeline.config import SIMULATION_SECTIONS, Params, ParamsError
from stsmc.pipeline.control.registry import controller_names
from stsmc.pipeline.runtime.recent import Recent
from stsmc.pipeline.sim.engines import DEFAULT_ENGINE
from stsmc.pipeline.studies.engine import Session
from stsmc.pipeline.studies.parts import JsonFormat, PartStore, StudyError, Task, identity_hash
from stsmc.pipeline.studies.tune.fronts import front_mask

TRIALS_FILE = "trials.parquet"
PARTS_DIR = "parts"
OBJECTIVES = ("rms_error_m", "torque_total_variation_nm_per_s")
DEFAULT_SETUP = "default"
RULE_TRIAL = -1  # the trial index of a controller's rule-designed point (the file's own margins)
PARQUET_METADATA_KEY = b"stsmc.tune"


# --------------------------------------------------------------------------------- setups


def setup_names(params: Params) -> list[str]:
    """The tune section's setups: "default" and the sweep scenario indices, as strings."""
    names = [DEFAULT_SETUP] if params.tune.default_setup else []
    return names + [str(index) for index in params.tune.scenarios]


def parse_setup(name: str) -> str:
    """A `--scenario` value ("default" or a scenario index) checked; one line if wrong."""
    if name == DEFAULT_SETUP:
        return name
    if not name.isdigit():
        raise ParamsError(f"--scenario {name!r}: expected 'default' or a sweep scenario index")
    return str(int(name))


def setup_params(params: Params, name: str, point: Any = None) -> Params:
    """The parameters of a setup with the parameter file's own design (the rules with its
    margins): `default` is the file itself; scenario i has the sweep's setup i (reference,
    initial error, conditions, Ts, measurement, torque limit) and the file's controllers.
    `point`: scenario i's Sobol point if the caller has it (`setup_point`)."""
    from stsmc.pipeline.config import params_from_dict
    from stsmc.pipeline.studies.scenarios import scenario

    if name == DEFAULT_SETUP:
        return params
    data = scenario(params, int(name), point).params.to_dict()
    torque_limit = data["controllers"]["torque_limit"]  # a setup factor, the rest is design
    horizon = data["controllers"]["bounds"]["horizon"]  # follows a duration factor's run
    data["controllers"] = params.to_dict()["controllers"]
    data["controllers"]["torque_limit"] = torque_limit
    data["controllers"]["bounds"]["horizon"] = horizon
    return params_from_dict(data, source=f"{params.source or '<params>'} setup {name}")


def setup_point(params: Params, name: str) -> np.ndarray | None:
    """The Sobol point of setup `name` (scenario i's, `scenarios.scenario_point`; None for
    `default`): what the client hands `evaluate_trial`."""
    from stsmc.pipeline.studies.scenarios import scenario_point

    return None if name == DEFAULT_SETUP else scenario_point(params, int(name))


def with_design(params: Params, values: Mapping[str, Any],
                duration: float | None = None) -> Params:
    """`params` with the design factor values of one trial in its controllers section (and
    simulation.duration replaced, if given), checked like the file in one build."""
    from stsmc.pipeline.config import params_from_dict
    from stsmc.pipeline.studies.scenarios import apply_design

    data = params.to_dict()
    apply_design(data["controllers"], dict(values))
    source = params.source
    if duration is not None:
        data["simulation"]["duration"] = duration
        source = f"{params.source or '<params>'} with tune.duration {duration:g}"
    return dataclasses.replace(params_from_dict(data, source=source), source=params.source)


SETUP_CACHE_SIZE = 8  # the last few setups' parameters, per process (a batch spans a few setups)
_setup_cache: Recent[tuple[Params, Params | ParamsError]] = Recent(SETUP_CACHE_SIZE)


def study_and_setup_params(params_data: dict[str, Any], source: str, setup: str,
                           point: Any = None) -> tuple[Params, Params | ParamsError]:
    """(the study's parameters, `setup_params` of `setup` or the ParamsError it raised), built
    once per process for the same file and setup: every trial of a setup starts from them
    (≈ 0.14 s a trial otherwise, a third of a twin trial). The study's own ParamsError is
    raised, not cached. The cached values are frozen dataclasses, shared read-only. `point`
    (the setup's Sobol point, `setup_params`) is a function of the rest: not in the key."""
    from stsmc.pipeline.config import params_from_dict

    key = json.dumps([params_data, source, setup], sort_keys=True, default=str)

    def build() -> tuple[Params, Params | ParamsError]:
        params = params_from_dict(params_data, source=source)
        try:
            built: Params | ParamsError = setup_params(params, setup, point)
        except ParamsError as exc:  # the trial's error row, as often as it is asked
            built = exc
        return params, built

    return _setup_cache.get(key, build)


# --------------------------------------------------------------------------------- the search space


def search_space(params: Params, controller: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """(Optuna distributions of the controller's varying design factors, its fixed ones)."""
    from optuna.distributions import CategoricalDistribution, FloatDistribution

    from stsmc.pipeline.studies.scenarios import controller_design_factors, present_design_factors

    varying, fixed = {}, {}
    factors = params.sweep.factors
    names = controller_design_factors(controller)
    for name in present_design_factors(controller, factors):
        if name not in factors.names():  # a plugin's factor left out of the file: its config's
            continue
        spec = factors.spec(name)
        if spec.distribution == "fixed":
            fixed[name] = spec.values[0]
        elif spec.distribution == "choice":
            varying[name] = CategoricalDistribution(list(spec.values))
        else:
            varying[name] = FloatDistribution(spec.low, spec.high,
                                              log=spec.distribution == "log_uniform")
    if not varying:
        raise ParamsError(f"{params.source}: tune: {controller} has no varying design factor in "
                          f"sweep.factors ({', '.join(names) or 'it declares none'})")
    return varying, fixed


def rule_design(params: Params, controller: str) -> dict[str, Any]:
    """The controller's design factors as the parameter file sets them (its rule point)."""
    from stsmc.pipeline.control.design import controllers_section
    from stsmc.pipeline.studies.scenarios import (
        OWN_SLOPE_FACTORS,
        PER_JOINT_FACTORS,
        design_factor_paths,
        present_design_factors,
    )

    data = controllers_section(params)
    paths = design_factor_paths()
    values = {}
    for name in present_design_factors(controller, params.sweep.factors):
        section = data
        for key in paths[name][:-1]:
            section = section[key]
        last = paths[name][-1]  # an optional key at its neutral value is not in the dict
        section = section[last] if last in section or name not in OWN_SLOPE_FACTORS.values() else None
        values[name] = section[0] if name in PER_JOINT_FACTORS and section is not None else section
    return values


def sampler_seed(seed: int, setup: str, controller: str, batch: int) -> int:
    """The seed of one search's sampler for one batch: a function of these alone."""
    text = f"{seed}/{setup}/{controller}/{batch}".encode()
    return int.from_bytes(hashlib.sha256(text).digest()[:4], "little")


# --------------------------------------------------------------------------------- one task


def evaluate_trial(params_data: dict[str, Any], source: str, setup: str, controller: str,
                   design: dict[str, Any], condition: str, engine: str = DEFAULT_ENGINE,
                   against_twin: bool = False, point: Any = None) -> dict[str, Any]:
    """The Dask task: one run of `controller` in `condition` on `setup` with `design`, on
    `engine` (`simulators.ENGINES`) — status, message, the engine that ran it, every whole-run
    metric (`is_trial_metric`), every gain (JSON-able; a failed run has no metrics);
    `against_twin` (a Drake check's run): also the twin's agreement with it
    (`drake_check.twin_agreement`). `point`: the setup's Sobol point, given by the
    client (`setup_point`)."""
    from stsmc.pipeline.analysis.metrics import run_metrics
    from stsmc.pipeline.control.design import resolve_gains
    from stsmc.pipeline.sim.engines import simulate
    from stsmc.pipeline.studies.sweep.run import gain_columns

    params, setup_run = study_and_setup_params(params_data, source, setup, point)
    try:
        if isinstance(setup_run, ParamsError):
            raise setup_run
        keeps_duration = setup != DEFAULT_SETUP and "duration" in params.sweep.factors.names()
        run_params = with_design(setup_run, design,  # a duration factor: the setup's own
                                 duration=None if keeps_duration else params.tune.duration)
        gains = resolve_gains(run_params)
    except ParamsError as exc:
        return {"design": design, "status": "error", "message": f"{exc}"}
    run = dict(params=run_params, controller_name=controller, condition_name=condition,
               gains=gains, metadata={"gains": gains}, true_uncertainty=False)
    outcome, ran_on = simulate(engine, **run)
    row: dict[str, Any] = {"design": design, "status": outcome.status, "message": outcome.message,
                           "engine": ran_on, "max_step_s": run_params.simulation.max_step, **gain_columns(gains)}
    report = params.report

    def metrics_of(log):
        metrics = run_metrics(log, chattering_cutoff_hz=report.chattering_cutoff_hz,
                              reaching_band=report.reaching_band,
                              steady_state_from_s=report.steady_state_from_s)
        return {k: v for k, v in metrics.items() if is_trial_metric(k)}

    if against_twin:
        from stsmc.pipeline.studies.drake_check import twin_agreement

        row.update(twin_agreement(outcome, run, metrics_of))
    if len(outcome.log.t) >= 2:
        row.update(metrics_of(outcome.log))
    return row


PER_JOINT_METRIC = re.compile(r".+_j[0-9]+")


def is_trial_metric(name: str) -> bool:
    """A metric a trial's row keeps: the whole-run ones. Not the true λ's (the twin's trials do
    without it), nor the per-joint ones (…_j1 … _j6): no analysis of the tune reads them, and
    they were more than half of trials.parquet's bytes (the sweep's rows keep them)."""
    return not name.startswith("lambda_") and PER_JOINT_METRIC.fullmatch(name) is None


def objective_values(result: Mapping[str, Any]) -> tuple[float, float]:
    """The two objectives of a trial's result: +∞ unless it ran to the end with finite values."""
    if result.get("status") != "ok":
        return math.inf, math.inf
    values = [float(result.get(name, math.nan)) for name in OBJECTIVES]
    return tuple(v if math.isfinite(v) else math.inf for v in values)  # type: ignore[return-value]


# --------------------------------------------------------------------------------- identity


def tune_hash(params: Params, setups: Sequence[str]) -> str:
    """Everything the trials depend on: the simulation sections, report, the sweep's seed,
    factors and torque-limit sets (scenario setups and design ranges), the tune section, the
    setups chosen."""
    data = params.to_dict()
    identity = {key: data[key] for key in (*SIMULATION_SECTIONS, "report", "tune")}
    identity["sweep"] = {k: data["sweep"][k] for k in ("seed", "factors", "torque_limit_sets")}
    identity["setups"] = list(setups)
    return identity_hash(identity)


def store_identity(params: Params, setups: Sequence[str],
                   engine: str = DEFAULT_ENGINE) -> dict[str, Any]:
    import optuna

    from stsmc.pipeline.io.provenance import source_hash

    # the sampler's version too: another Optuna may propose other trials from the same seeds;
    # the engine: its last bits may steer the search elsewhere
    return {"tune_hash": tune_hash(params, setups), "source_hash": source_hash(),
            "optuna": optuna.__version__, "engine": engine}


def trial_key(slot: int, controller: int, trial: int, certain: bool, trials: int) -> int:
    """A trial's task key (and part file): setup slot, controller, trial (−1: the rule point),
    condition — distinct for every evaluated run of the study."""
    return ((slot * len(controller_names()) + controller) * (trials + 1) + trial + 1) * 2 + int(certain)


# --------------------------------------------------------------------------------- the study


@dataclass
class TuneResult:
    path: Path
    rows: int
    kept: int
    computed: int
    wall_s: float
    drake_check: Any = None  # drake_check.DrakeCheck; None on Drake


@dataclass
class _Search:
    slot: int
    setup: str
    controller: str
    study: Any  # optuna.Study
    space: dict[str, Any]
    fixed: dict[str, Any]
    trials: list[dict[str, Any]]  # {"trial", "design", "result"} in trial order


def _ask(search: _Search, params: Params, batch: int, count: int) -> list[Any]:
    import optuna

    search.study.sampler = optuna.samplers.TPESampler(
        seed=sampler_seed(params.tune.seed, search.setup, search.controller, batch),
        multivariate=True, constant_liar=True, n_startup_trials=min(10, params.tune.trials))
    return [search.study.ask(search.space) for _ in range(count)]


ENGINE_ARGUMENT = 6  # evaluate_trial's `engine`, by position (a Drake check's task sets it)


def run_tune(params: Params, *, out: Path, setups: Sequence[str], workers: int = 1,
             scheduler: str | None = None, connect_timeout_s: float = 10.0, resume: bool = False,
             progress: Callable[[int, int], None] | None = None, engine: str = DEFAULT_ENGINE,
             drake_check: int | None = None, tolerances: Mapping[str, Any] | None = None,
             ) -> TuneResult:
    """Run (or resume) the tune study into `out` on `engine`; returns where trials.parquet is.
    On the compiled twin, `drake_check` of the evaluated runs (None: the least,
    `drake_check.check_size`) run again on Drake, compared within `tolerances` (None:
    results/tolerances.yaml's): the check goes into the table's metadata, a difference beyond
    tolerance is a StudyError (the parts stay)."""
    import optuna

    from stsmc.pipeline.io.provenance import study_stamp
    from stsmc.pipeline.sim.engines import check_engine
    from stsmc.pipeline.studies import drake_check as check

    check_engine(engine)

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    start = time.perf_counter()
    stamp = study_stamp()  # the code this study runs, read now, not when its table is written
    tune = params.tune
    out = Path(out)
    controllers = [c for c in controller_names() if c in tune.controllers]
    spaces = {c: search_space(params, c) for c in controllers}
    rule_designs = {c: rule_design(params, c) for c in controllers}  # the same on every setup
    data, source = params.to_dict(), params.source or "<params>"
    store = PartStore(out / PARTS_DIR, store_identity(params, setups, engine), format=JsonFormat(),
                      task="trial", study="tune")
    names: dict[int, str] = {}  # task key → the trial in words (a Drake check's unit)
    batches = math.ceil(tune.trials / tune.batch)
    searches = [
        _Search(slot, setup, c, optuna.create_study(directions=["minimize", "minimize"]),
                spaces[c][0], spaces[c][1], [])
        for slot, setup in enumerate(setups) for c in controllers
    ]
    index = {c: controller_names().index(c) for c in controllers}
    setup_points = {setup: setup_point(params, setup) for setup in setups}

    def task(search: _Search, trial: int, design: dict[str, Any], condition: str) -> Task:
        key = trial_key(search.slot, index[search.controller], trial, condition == "certain",
                        tune.trials)
        names[key] = (f"{'the rule design' if trial == RULE_TRIAL else f'trial {trial}'} of "
                      f"{search.controller} on setup {search.setup} ({condition})")
        return Task(key, evaluate_trial, (data, source, search.setup, search.controller,
                                          design, condition, engine, False,
                                          setup_points[search.setup]))

    uncertain_total = len(searches) * (tune.trials + 1)
    with Session(store, scheduler=scheduler, workers=workers, connect_timeout_s=connect_timeout_s,
                 resume=resume, progress=progress, total=uncertain_total) as session:
        # the rule-designed point of every search first (the file's own margins)
        rule_tasks = {id(s): task(s, RULE_TRIAL, rule_designs[s.controller], "uncertain")
                      for s in searches}
        rule_results = session.run(list(rule_tasks.values()))
        rules = {id(s): rule_results[rule_tasks[id(s)].key] for s in searches}
        evaluated: dict[int, tuple[Task, dict[str, Any]]] = {}  # task key → (task, its result)
        for batch in range(batches):
            count = min(tune.batch, tune.trials - batch * tune.batch)
            asked = {id(s): _ask(s, params, batch, count) for s in searches}
            tasks = []
            for s in searches:
                for j, trial in enumerate(asked[id(s)]):
                    number = batch * tune.batch + j
                    tasks.append((s, trial, number, task(s, number, {**s.fixed, **trial.params},
                                                          "uncertain")))
            results = session.run([t for *_, t in tasks])
            for s, trial, number, t in tasks:  # told in trial order, search by search
                result = _checked(results[t.key], t, store)
                s.study.tell(trial, objective_values(result))
                s.trials.append({"trial": number, "design": {**s.fixed, **trial.params},
                                 "result": result})
                evaluated[t.key] = (t, result)
        # the fronts (and the rule points) again in the certain condition
        certain_tasks = []
        for s in searches:
            points = [objective_values(t["result"]) for t in s.trials]
            on_front = front_mask(points)
            for t, front in zip(s.trials, on_front):
                t["on_front"] = bool(front)
                if front:
                    certain_tasks.append((s, t["trial"], task(s, t["trial"], t["design"], "certain")))
            certain_tasks.append((s, RULE_TRIAL, task(s, RULE_TRIAL, rule_designs[s.controller],
                                                       "certain")))
        certain = session.run([t for *_, t in certain_tasks],
                              total=uncertain_total + len(certain_tasks))
        certain = {t.key: _checked(certain[t.key], t, store) for *_, t in certain_tasks}
        rules = {key: _checked(value, rule_tasks[key], store) for key, value in rules.items()}
        # every evaluated run (the Drake check's sample is drawn from them in key order)
        evaluated |= {rule_tasks[k].key: (rule_tasks[k], v) for k, v in rules.items()}
        evaluated |= {t.key: (t, certain[t.key]) for *_, t in certain_tasks}
        result_check = None
        kept, computed = session.kept, session.computed  # the study's runs, not the check's
        if engine != "drake":
            tolerances = check.default_tolerances() if tolerances is None else tolerances
            order = sorted(evaluated)
            positions = check.sample_positions(tune.seed, "tune",
                                               check.check_size(len(order), drake_check), len(order))
            units = [check.CheckUnit(names[order[i]], check.drake_task(evaluated[order[i]][0],
                                                                       ENGINE_ARGUMENT),
                                     [evaluated[order[i]][1]], ()) for i in positions]
            drake = session.run([u.task for u in units],
                                total=uncertain_total + len(certain_tasks) + len(units))
            drake = {u.task.key: _checked(drake[u.task.key], u.task, store) for u in units}
            result_check = check.compare_units("tune", units, {k: [v] for k, v in drake.items()},
                                               tolerances)
    if result_check is not None and result_check.failure is not None:
        raise result_check.failure
    rows = _rows(searches, rule_designs, rules, certain_tasks, certain)
    path = write_trials(out / TRIALS_FILE, rows, params, setups, stamp=stamp, engine=engine,
                        drake_check=None if result_check is None else result_check.provenance())
    store.remove()
    return TuneResult(path=path, rows=len(rows), kept=kept, computed=computed,
                      wall_s=time.perf_counter() - start, drake_check=result_check)


def _checked(result: Mapping[str, Any], task: Task, store: PartStore) -> dict[str, Any]:
    """A task's result without its echoed design, which must be the design asked for: a kept
    part made from other proposals (another sampler) cannot be reused."""
    # as a kept part reads it back (JSON, sorted keys): kept and computed give the same table
    result = json.loads(json.dumps(result, sort_keys=True))
    design = result.pop("design", None)
    if json.loads(json.dumps(design)) != json.loads(json.dumps(task.args[4])):
        raise StudyError(f"{store.path(task.key)}: --resume: this trial was proposed with "
                         f"another design ({design}); run without --resume to start over")
    return result


def _rows(searches: Sequence[_Search], rule_designs: Mapping[str, dict[str, Any]],
          rules: Mapping[int, Any], certain_tasks: Sequence[tuple[_Search, int, Task]],
          certain: Mapping[int, Any]):
    certain_by = {(id(s), trial): certain[t.key] for s, trial, t in certain_tasks}
    rows = []
    for s in searches:
        entries = [{"trial": RULE_TRIAL, "design": rule_designs[s.controller],
                    "result": rules[id(s)], "on_front": False}] + s.trials
        for entry in entries:
            base = {"setup": s.setup, "controller": s.controller, "trial": entry["trial"],
                    "rule_designed": entry["trial"] == RULE_TRIAL, "on_front": entry["on_front"],
                    **{f"design_{k}": v for k, v in sorted(entry["design"].items())}}
            rows.append({**base, "condition": "uncertain", **entry["result"]})
            again = certain_by.get((id(s), entry["trial"]))
            if again is not None:
                rows.append({**base, "condition": "certain", **again})
    return rows


def write_trials(path: Path, rows: list[dict[str, Any]], params: Params, setups: Sequence[str],
                 *, stamp: Mapping[str, str], engine: str = DEFAULT_ENGINE,
                 drake_check: Mapping[str, Any] | None = None) -> Path:
    """rows → trials.parquet (sorted, atomic), with the study's provenance as metadata: `stamp`
    (`provenance.study_stamp()` when the study started), the engine and its Drake check."""
    import pandas as pd

    from stsmc.pipeline.analysis.metrics import atomic_file
    from stsmc.pipeline.studies.sweep.run import write_parquet

    frame = pd.DataFrame(rows)
    order = {name: i for i, name in enumerate(setups)}
    frame["_setup_order"] = frame["setup"].map(order)
    frame["_controller_order"] = frame["controller"].map(controller_names().index)
    frame = frame.sort_values(["_setup_order", "_controller_order", "trial", "condition"],
                              kind="mergesort").drop(columns=["_setup_order", "_controller_order"])
    first = ["setup", "controller", "trial", "condition", "status", "message", "rule_designed",
             "on_front"]
    frame = frame[first + [c for c in frame.columns if c not in first]].reset_index(drop=True)
    metadata = {"tune_hash": tune_hash(params, setups),
                "package_version": stamp["package_version"],
                "git_revision": stamp["git_revision"], "setups": list(setups),
                "trials": params.tune.trials, "batch": params.tune.batch,
                "seed": params.tune.seed, "duration_s": params.tune.duration,
                "objectives": list(OBJECTIVES), "engine": engine, "drake_check": drake_check}
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(path, "wb") as stream:
        write_parquet(frame, stream, metadata, key=PARQUET_METADATA_KEY)
    return path


def read_trials(path: Path):
    """(frame, metadata) of a trials.parquet; StudyError (one line) if it is not one."""
    from stsmc.pipeline.studies.sweep.run import read_parquet_table

    return read_parquet_table(path, key=PARQUET_METADATA_KEY, what="tune")
