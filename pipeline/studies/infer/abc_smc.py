"""ABC-SMC on the studies' engine, deterministic: pyabc's algorithm with a sampler of our own.

pyabc holds the algorithm (proposals from a kernel fitted to the last population, acceptance
within ε_t, importance weights, the ε schedule, its SQLite history). This module works in the
prior's probit coordinates with a screened shrinkage kernel, and replaces pyabc's parallel
samplers, which accept the first proposals to finish and reseed numpy per worker, by one that
seeds each generation by (seed, t), evaluates a batch in any order and accepts it in proposal
order: the posterior is the same bytes for any number of workers, in one go or resumed. Early
rejection, resume and stopping are decided from the database alone. The kernel, prior and ε:
`kernel`; the database's own tables: `history`. The design in full: docs/design/abc-smc.md.
"""

from __future__ import annotations

import hashlib
import logging
import math
import sqlite3
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import pyabc
from pyabc.weighted_statistics import weighted_quantile
from scipy.special import ndtr

from stsmc.pipeline.studies.infer.history import (
    damaged,
    database_url,
    generation_records,
    move_records,
    open_history,
    record_evaluations,
    record_generation,
    record_moves,
    record_session,
    write_identity,
)
from stsmc.pipeline.studies.infer.kernel import (
    ResumableQuantileEpsilon,
    ScreenedShrinkageTransition,
    StandardNormalPrior,
)
from stsmc.pipeline.studies.infer.moves import MoveSettings, rejuvenate, summary
from stsmc.pipeline.studies.parts import StudyError

INITIAL_EPSILON = sys.float_info.max  # generation 0's ε: every finite distance is accepted
KEY_STRIDE = 10_000_000  # key of proposal j of generation t: t·KEY_STRIDE + j (j < KEY_STRIDE)
ABC_ID = 1  # the one analysis in a history database
STOP_REASONS = {
    "generations": "the maximum number of generations",
    "minimum_epsilon": "ε at or below the minimum",
    "epsilon_stalled": "ε stopped falling",
    "budget": "the budget of evaluations spent",
    "budget_expected": "the next generation would not fit in what is left of the budget",
    "abandoned": "a generation reached the budget and was abandoned",
}

NO_MOVES = MoveSettings(sweeps=0, share=1.0, step=0.0)


@dataclass(frozen=True)
class Evaluation:
    """A proposal's evaluation: its distance — a lower bound when `bound` (the evaluation
    stopped once the distance was certain to exceed ε_t: an exact rejection) — and what it cost
    (the study's counts, e.g. runs and simulated seconds run and saved)."""

    distance: float
    bound: bool = False
    costs: Mapping[str, float] | None = None


# evaluate(batch, ε_t): each (key, θ) of the batch → its distance (a float or an Evaluation);
# ε_t lets a study stop an evaluation that cannot be accepted (its distance then a lower bound)
Evaluate = Callable[[Sequence[tuple[int, dict[str, float]]], float],
                    Mapping[int, "float | Evaluation"]]

for _name in ("ABC", "ABC.History", "ABC.Sampler", "ABC.Epsilon", "ABC.Distance",
              "ABC.Transition", "ABC.Acceptor", "ABC.Population"):
    logging.getLogger(_name).setLevel(logging.WARNING)  # its per-generation INFO lines


@dataclass(frozen=True)
class AbcSettings:
    seed: int  # -, with the generation index, seeds its proposals
    population: int  # -, accepted particles per generation
    max_generations: int  # -, generations at most (0 is the prior's)
    max_evaluations: int  # -, budget: evaluations at most, every one evaluated counted
    minimum_epsilon: float  # -, stop once a generation's ε is at or below this distance
    epsilon_drop: float  # -, stop when the next ε would be less than this fraction below the last
    epsilon_quantile: float  # -, the next ε: this weighted quantile of the last distances
    moves: MoveSettings = NO_MOVES  # the final population's resample-move (`moves`)


def generation_seed(seed: int, t: int) -> int:
    """The seed of numpy's global RandomState at the start of generation t (< 2³²)."""
    text = f"infer/{seed}/{t}".encode()
    return int.from_bytes(hashlib.sha256(text).digest()[:4], "little")


def proposal_key(t: int, j: int) -> int:
    if not 0 <= j < KEY_STRIDE:
        raise StudyError(f"generation {t}: more than {KEY_STRIDE} proposals")
    return t * KEY_STRIDE + j


def unit_coordinates(names: Sequence[str], z: Sequence[float]) -> dict[str, float]:
    """A point of the probit space as the unit cube's coordinates u = Φ(z)."""
    return {name: float(ndtr(value)) for name, value in zip(names, z, strict=True)}


def distance_of(x: Mapping[str, Any], x_0: Mapping[str, Any]) -> float:
    """pyabc's distance: the model's own (its summary statistics carry it)."""
    return float(x["distance"])


class _Proposed(Exception):
    """Raised by the model in propose mode: the proposal has been drawn."""

    def __init__(self, theta: tuple[float, ...]):
        super().__init__("proposed")
        self.theta = theta


class ReplayModel(pyabc.Model):
    """pyabc's model: in "propose" mode it raises with the proposal it is called at; in "replay"
    mode it returns the evaluated distance of the proposal set by `replay` (and its key), after
    checking that pyabc drew that very proposal again."""

    def __init__(self, dimensions: Sequence[str]):
        super().__init__(name="setup")
        self.dimensions = tuple(dimensions)
        self._replay: tuple[tuple[float, ...], int, float] | None = None

    def theta(self, pars: Mapping[str, float]) -> tuple[float, ...]:
        return tuple(float(pars[name]) for name in self.dimensions)

    def replay(self, theta: tuple[float, ...], key: int, distance: float) -> None:
        self._replay = (theta, key, distance)

    def sample(self, pars):
        theta = self.theta(pars)
        if self._replay is None:
            raise _Proposed(theta)
        expected, key, distance = self._replay
        self._replay = None
        if theta != expected:  # a bug: the RNG state did not give the same proposal back
            raise AssertionError(f"proposal {key} drawn again differs: {theta} vs {expected}")
        return {"distance": float(distance), "key": int(key)}


def expected_rate(rates: Sequence[float], quantile: float) -> float:
    """The next generation's expected acceptance rate from the stored ones (oldest first): the
    last one's — for generation 1 the quantile times generation 0's, whose ε accepted every
    finished setup while generation 1's keeps about that share of them."""
    if not rates:
        return 1.0
    return max(rates[-1] * (quantile if len(rates) == 1 else 1.0), 1.0e-6)


BATCH_SHARE = 0.5  # a batch is expected to hold this share of the acceptances still needed
MIN_BATCH = 4  # proposals at least a batch (work for 2 workers and more while the last ends)


def batch_size(needed: int, accepted: int, evaluated: int, first_rate: float) -> int:
    """Proposals of the next batch: BATCH_SHARE of the acceptances still `needed` over the rate
    seen so far in the generation (`first_rate` before any evaluation), at least MIN_BATCH;
    doubling the evaluations when none was accepted yet. Expecting half of what is needed keeps
    the tail evaluated past the n-th acceptance to about half a batch of the last few needed
    (≈ 1/rate proposals) at the cost of ≈ log₂ n batches a generation, each a wait for its
    slowest setup."""
    if evaluated and not accepted:
        return max(MIN_BATCH, evaluated)
    rate = accepted / evaluated if evaluated else first_rate
    return max(MIN_BATCH, math.ceil(BATCH_SHARE * needed / rate))


class EngineSampler(pyabc.sampler.Sampler):
    """pyabc's sampler on an `evaluate` of batches (module docstring, steps 1–4). Before each
    generation the driver sets `first_rate` (the expected acceptance rate) and `left` (the
    evaluations left in the budget); after it, `proposed` (pyabc's count) and `evaluated`."""

    def __init__(self, evaluate: Evaluate, model: ReplayModel, seed: int,
                 path: Path | None = None):
        super().__init__()
        self.evaluate, self.model, self.seed, self.path = evaluate, model, seed, path
        self.first_rate, self.left, self.epsilon = 1.0, 0, INITIAL_EPSILON
        self.proposed = self.evaluated = 0

    def _evaluate(self, t: int, batch: list[tuple[int, dict[str, float]]]) -> dict[int, float]:
        """The batch's distances; every evaluation recorded in the history's
        stsmc_evaluations (`record_evaluations`) when the sampler has a path."""
        found = self.evaluate(batch, self.epsilon)
        evaluations = {key: value if isinstance(value, Evaluation) else Evaluation(float(value))
                       for key, value in ((key, found[key]) for key, _ in batch)}
        if self.path is not None:
            record_evaluations(self.path, t, evaluations)
        return {key: float(e.distance) for key, e in evaluations.items()}

    def _propose(self, simulate_one: Callable[[], Any]) -> tuple[float, ...]:
        try:
            simulate_one()
        except _Proposed as proposal:
            return proposal.theta
        raise AssertionError("pyabc's simulate_one did not call the model")

    def sample_until_n_accepted(self, n, simulate_one, t, *, max_eval=np.inf, all_accepted=False,
                                ana_vars=None):
        if t < 0:  # ResumableQuantileEpsilon needs no calibration sample from the prior
            raise AssertionError("pyabc asked for a calibration sample")
        np.random.seed(generation_seed(self.seed, t))
        sample = self._create_empty_sample()
        names = self.model.dimensions
        accepted = evaluated = 0
        proposed = None
        while proposed is None and evaluated < self.left:
            size = min(batch_size(n - accepted, accepted, evaluated, self.first_rate),
                       self.left - evaluated)
            batch = []
            for j in range(evaluated, evaluated + size):
                before = np.random.get_state()
                batch.append((proposal_key(t, j), self._propose(simulate_one), before))
            after = np.random.get_state()
            distances = self._evaluate(t, [(key, unit_coordinates(names, theta))
                                           for key, theta, _ in batch])
            for position, (key, theta, before) in enumerate(batch):
                np.random.set_state(before)
                self.model.replay(theta, key, distances[key])
                particle = simulate_one()
                sample.append(particle)
                if particle.accepted:
                    accepted += 1
                    if accepted == n:
                        proposed = evaluated + position + 1
                        break
            evaluated += size
            if proposed is None:
                np.random.set_state(after)
        if proposed is None:  # the budget ran out first: pyabc stores nothing of it
            sample.ok = False
            proposed = evaluated
        self.nr_evaluations_ = self.proposed = proposed
        self.evaluated = evaluated
        return sample


TRANSITION = ScreenedShrinkageTransition  # (the alternatives measured: module docstring)


# --------------------------------------------------------------------------------- the stored generations


@dataclass(frozen=True)
class Generation:
    t: int
    epsilon: float  # the threshold its particles are within
    proposed: int  # pyabc's count: proposals up to the population's last acceptance
    particles: int
    acceptance_rate: float  # particles / proposed
    effective_size: float  # (Σw)²/Σw²


def generations(history: Any) -> list[Generation]:
    """The stored generations, oldest first."""
    frame = history.get_all_populations()
    frame = frame[frame["t"] >= 0].sort_values("t")
    found = []
    for row in frame.itertuples():
        w = np.asarray(history.get_weighted_distances(int(row.t))["w"], dtype=float)
        found.append(Generation(int(row.t), float(row.epsilon), int(row.samples), int(row.particles),
                                int(row.particles) / int(row.samples),
                                float(w.sum() ** 2 / np.square(w).sum())))
    return found


def next_epsilon(history: Any, t: int, quantile: float) -> float:
    """The ε pyabc gives generation t+1: the weighted quantile of generation t's distances
    (`QuantileEpsilon._update`'s computation)."""
    frame = history.get_weighted_distances(t)
    weights = frame["w"].to_numpy(dtype=float)
    return float(weighted_quantile(points=frame["distance"].to_numpy(), weights=weights / weights.sum(),
                                   alpha=quantile))


def stop_reason(history: Any, records: Sequence[Mapping[str, int]],
                settings: AbcSettings) -> str | None:
    """Why no further generation is run (a key of STOP_REASONS), or None; from the database."""
    stored = generations(history)
    spent = sum(r["evaluated"] for r in records)
    if records and not records[-1]["complete"] and spent >= settings.max_evaluations:
        return "abandoned"
    if len(stored) >= settings.max_generations:
        return "generations"
    if spent >= settings.max_evaluations:
        return "budget"
    if stored:
        last = stored[-1]
        if last.epsilon <= settings.minimum_epsilon:
            return "minimum_epsilon"
        drop = (last.epsilon - next_epsilon(history, last.t, settings.epsilon_quantile)) / last.epsilon
        if drop < settings.epsilon_drop:
            return "epsilon_stalled"
    rate = expected_rate([g.acceptance_rate for g in stored], settings.epsilon_quantile)
    if settings.population / rate > settings.max_evaluations - spent:
        return "budget_expected"
    return None


# --------------------------------------------------------------------------------- the driver


def move_final_population(history: Any, path: Path, dimensions: Sequence[str],
                          settings: AbcSettings, sampler: EngineSampler) -> None:
    """Generation max_t + 1: the last stored generation resampled and moved at its ε
    (`moves.rejuvenate`), stored in pyabc's history with its particles' multiplicities as
    weights, its attempt in stsmc_generations and what it took in stsmc_moves."""
    from pyabc.population import Particle, Population

    last = int(history.max_t)
    epsilon = float(history.get_all_populations().set_index("t").loc[last, "epsilon"])
    particles = history.get_population(last).particles
    points = np.array([[float(p.parameter[name]) for name in dimensions] for p in particles])
    t = last + 1
    sampler.epsilon = epsilon  # early rejection at the population's own ε

    def evaluate(batch):
        return sampler._evaluate(t, [(key, unit_coordinates(dimensions, z)) for key, z in batch])

    moved = rejuvenate(points, np.array([p.weight for p in particles]),
                       np.array([p.distance for p in particles]),
                       [int(p.sum_stat["key"]) for p in particles], epsilon, settings.moves, t=t,
                       seed=settings.seed, copies=settings.population, stride=KEY_STRIDE,
                       evaluate=evaluate)
    population = Population([
        Particle(m=0, parameter=pyabc.Parameter(dict(zip(dimensions, map(float, point), strict=True))),
                 weight=float(weight), sum_stat={"distance": float(distance), "key": key},
                 distance=float(distance))
        for key, point, distance, weight in zip(moved.keys, moved.points, moved.distances,
                                                moved.weights, strict=True)])
    history.append_population(t, epsilon, population, nr_simulations=moved.evaluated,
                              model_names=["setup"])
    record_generation(path, t, moved.sweeps * settings.population, moved.evaluated, True)
    record_moves(path, t, summary(moved, settings.moves, settings.population))


def move_due(history: Any, path: Path, settings: AbcSettings) -> bool:
    """Whether the final population is still to be moved: moves asked for, a generation stored
    and the last one not made by a move."""
    return bool(settings.moves.sweeps) and int(history.max_t) >= 0 and (
        int(history.max_t) not in move_records(path))


@dataclass(frozen=True)
class AbcOutcome:
    generations: list[Generation]  # every stored one
    stop: str  # a key of STOP_REASONS
    records: list[dict[str, int]]  # every generation's attempt (generation_records)


def run_abc(dimensions: Sequence[str], settings: AbcSettings, evaluate: Evaluate, path: Path,
            identity: Mapping[str, Any], *, resume: bool = False,
            across_code: bool = False) -> AbcOutcome:
    """Run (or go on with) the analysis in the SQLite file `path` (module docstring)."""
    import sqlalchemy

    path = Path(path)
    existing = open_history(path, identity, resume=resume, across_code=across_code)
    model = ReplayModel(dimensions)
    sampler = EngineSampler(evaluate, model, settings.seed, path)
    # the probit coordinates z = Φ⁻¹(u): a standard normal prior is the unit cube's uniform one
    prior = StandardNormalPrior(dimensions)
    abc = pyabc.ABCSMC(model, prior, distance_of, population_size=settings.population,
                       transitions=TRANSITION(),
                       eps=ResumableQuantileEpsilon(INITIAL_EPSILON, settings.epsilon_quantile),
                       sampler=sampler, acceptor=pyabc.UniformAcceptor())
    try:
        if existing:
            history = abc.load(database_url(path), ABC_ID)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            history = abc.new(database_url(path), {})
            write_identity(path, identity)
        stop = stop_reason(history, generation_records(path), settings)
        if stop is None or move_due(history, path, settings):
            record_session(path, datetime.now())  # pyabc's clock: its generations' end times
        if stop is None:
            t = abc.initialize_components_before_run(
                minimum_epsilon=settings.minimum_epsilon, max_nr_populations=settings.max_generations,
                min_acceptance_rate=0.0, max_total_nr_simulations=np.inf, max_walltime=None,
                min_eps_diff=0.0)
        while stop is None:
            records = generation_records(path)
            stored = generations(history)
            sampler.first_rate = expected_rate([g.acceptance_rate for g in stored],
                                               settings.epsilon_quantile)
            sampler.left = settings.max_evaluations - sum(r["evaluated"] for r in records)
            sampler.epsilon = float(abc.eps(t))  # what pyabc's acceptor compares with
            done = abc.run_generation(t=t)
            record_generation(path, t, sampler.proposed, sampler.evaluated, done["successful"])
            stop = stop_reason(history, generation_records(path), settings)
            t += 1
        if move_due(history, path, settings):
            move_final_population(history, path, dimensions, settings, sampler)
        history.done(end_time=datetime.now())
        return AbcOutcome(generations(history), stop, generation_records(path))
    except (sqlalchemy.exc.SQLAlchemyError, sqlite3.Error) as exc:
        raise damaged(path, exc) from None
