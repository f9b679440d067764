"""Resample-move: the final population rejuvenated by ABC-MCMC at its own ε (Del Moral, Doucet &
Jasra 2012; the moves of Drovandi & Pettitt 2011), so that its weights are not degenerate.

Why: each generation's importance weights prior/proposal vary with the acceptance probability
of the dimensions the kernel proposes from the prior, and n_eff falls as ε tightens (102, 76,
55 of 128 in generations 6–8; docs/design/abc-smc.md). Resampling the N particles by weight and
moving every copy by a Metropolis–Hastings kernel that leaves the ABC posterior at ε invariant
gives N equally weighted copies of that posterior; the copies that never moved stay duplicates,
so the stored population is the distinct particles weighted by their multiplicity, and its
n_eff = (Σw)²/Σw² counts them.

One move of a copy at z (the prior's probit coordinates, prior N(0, I)): z' = z + s·L·ξ, ξ ~ N(0,
I), L the Cholesky factor of the population's weighted covariance over every dimension; accepted
when u < φ(z')/φ(z) (the random walk is symmetric, so the prior ratio is the MH ratio) and then
only if the setup's distance is ≤ ε — the prior test first, so a proposal it rejects is never
simulated. Sweeps of every copy go on until `move_share` of the copies moved at least once
(Drovandi & Pettitt's criterion), at most `move_sweeps`. Every draw comes from
SeedSequence((seed, MOVE_STREAM, t)); a sweep's proposals are evaluated as one batch, in any
order: the population is the same bytes for any number of workers, in one go or resumed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from stsmc.pipeline.studies.infer.kernel import jittered_cholesky
from stsmc.pipeline.studies.infer.weighted import effective_size

MOVE_STREAM = 37  # SeedSequence((seed, MOVE_STREAM, t)): the resampling and moves of generation t


@dataclass(frozen=True)
class MoveSettings:
    sweeps: int  # -, sweeps of every copy at most (0: no resample-move)
    share: float  # -, stop once this share of the copies has moved at least once
    step: float  # -, s: the random walk's step as a multiple of the population's covariance factor


@dataclass(frozen=True)
class MovedPopulation:
    """The rejuvenated population, its distinct particles (ascending key) and what it took."""

    keys: list[int]  # each particle's evaluation key (an unmoved copy keeps its ancestor's)
    points: np.ndarray  # (particles, dimensions) probit coordinates
    distances: np.ndarray  # each particle's distance (≤ ε)
    weights: np.ndarray  # multiplicity / copies, summing to 1
    sweeps: int  # sweeps run
    evaluated: int  # proposals simulated (those past the prior test)
    prior_rejected: int  # proposals the prior test rejected (not simulated)
    accepted: int  # moves accepted
    moved_share: float  # share of the copies that moved at least once


def systematic_resample(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """n indices drawn by systematic resampling (one uniform offset): each particle i appears
    ⌊n·wᵢ⌋ or ⌈n·wᵢ⌉ times — the least added variance of the standard schemes."""
    cumulative = np.cumsum(np.asarray(weights, dtype=float) / np.sum(weights))
    cumulative[-1] = 1.0
    positions = (rng.random() + np.arange(n)) / n
    return np.searchsorted(cumulative, positions, side="right")


def move_key(t: int, sweep: int, copy: int, copies: int, stride: int) -> int:
    """The evaluation key of copy `copy`'s proposal in sweep `sweep` of move generation t."""
    j = sweep * copies + copy
    if not 0 <= j < stride:
        raise ValueError(f"move generation {t}: more than {stride} proposals")
    return t * stride + j


def rejuvenate(points: np.ndarray, weights: np.ndarray, distances: np.ndarray,
               keys: Sequence[int], epsilon: float, settings: MoveSettings, *, t: int, seed: int,
               copies: int, stride: int,
               evaluate: Callable[[list[tuple[int, np.ndarray]]], Mapping[int, float]],
               progress: Callable[[int, float], None] | None = None) -> MovedPopulation:
    """Resample `copies` copies of the weighted population (points, weights, distances, keys)
    and move them at `epsilon` (module docstring); `evaluate(batch)` gives each (key, z) of a
    batch its distance. Generation t is the stored generation the moves produce."""
    points = np.asarray(points, dtype=float)
    weights = np.asarray(weights, dtype=float) / np.sum(weights)
    rng = np.random.default_rng(np.random.SeedSequence((seed, MOVE_STREAM, t)))
    index = systematic_resample(weights, copies, rng)
    z = points[index].copy()
    d = np.asarray(distances, dtype=float)[index].copy()
    k = np.asarray(keys, dtype=np.int64)[index].copy()
    dimension = z.shape[1]
    centred = points - weights @ points
    covariance = (centred * weights[:, None]).T @ centred / (1.0 - np.sum(weights**2))
    factor = settings.step * jittered_cholesky(covariance)
    moved = np.zeros(copies, dtype=bool)
    evaluated = prior_rejected = accepted = sweeps = 0
    while sweeps < settings.sweeps and moved.mean() < settings.share:
        proposals = z + rng.standard_normal((copies, dimension)) @ factor.T
        log_ratio = -0.5 * (np.sum(proposals**2, axis=1) - np.sum(z**2, axis=1))
        passes = np.log(rng.random(copies)) < log_ratio
        batch = [(move_key(t, sweeps, i, copies, stride), proposals[i])
                 for i in np.flatnonzero(passes)]
        found = evaluate(batch) if batch else {}
        for i in np.flatnonzero(passes):
            key = move_key(t, sweeps, i, copies, stride)
            if found[key] <= epsilon:  # pyabc's UniformAcceptor: within ε
                z[i], d[i], k[i] = proposals[i], found[key], key
                moved[i] = True
                accepted += 1
        evaluated += len(batch)
        prior_rejected += copies - len(batch)
        sweeps += 1
        if progress:
            progress(sweeps, float(moved.mean()))
    distinct, first, counts = np.unique(k, return_index=True, return_counts=True)
    return MovedPopulation(keys=[int(key) for key in distinct], points=z[first],
                           distances=d[first], weights=counts / copies, sweeps=sweeps,
                           evaluated=evaluated, prior_rejected=prior_rejected, accepted=accepted,
                           moved_share=float(moved.mean()))


def summary(moved: MovedPopulation, settings: MoveSettings, copies: int) -> dict[str, Any]:
    """What inference.json and the report say of a move generation."""
    proposals = moved.sweeps * copies
    return {"sweeps": moved.sweeps, "max_sweeps": settings.sweeps, "target_share": settings.share,
            "step": settings.step, "copies": copies, "particles": len(moved.keys),
            "moved_share": moved.moved_share, "proposals": proposals,
            "prior_rejected": moved.prior_rejected, "simulated": moved.evaluated,
            "accepted": moved.accepted,
            "acceptance_rate": moved.accepted / proposals if proposals else math.nan,
            "effective_size": effective_size(moved.weights)}
