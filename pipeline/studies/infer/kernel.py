"""The ABC-SMC's proposal side in pyabc's terms: the perturbation kernel
(`ScreenedShrinkageTransition`), the prior over the probit coordinates (`StandardNormalPrior`) and
the ε schedule that resumes (`ResumableQuantileEpsilon`). Apart from the sampler and its driver
(`abc_smc`), which pass them to pyabc; the measurements behind the kernel's choice:
docs/design/abc-smc.md ("The kernel").
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pyabc
from pyabc.epsilon import QuantileEpsilon
from pyabc.transition import Transition
from pyabc.transition.multivariatenormal import silverman_rule_of_thumb
from pyabc.transition.util import smart_cov
from scipy.linalg import solve_triangular
from scipy.special import ndtr

from stsmc.pipeline.studies.infer.weighted import KS_CRITICAL, ks_distance

MAX_BANDWIDTH = 0.95  # Silverman's factor is < 1 but for a handful of particles in 1-D; the
# shrinkage √(1 − h²) needs h < 1


def jittered_cholesky(covariance: np.ndarray) -> np.ndarray:
    """The lower Cholesky factor of `covariance` + a jitter of 1e-12 of its mean diagonal: a
    population collapsed onto a lower-dimensional set (or of one particle) has a singular
    covariance, and the jitter keeps its factor."""
    dimension = covariance.shape[0]
    jitter = 1e-12 * max(float(np.trace(covariance)), 1e-300) / dimension
    return np.linalg.cholesky(covariance + jitter * np.eye(dimension))


class ScreenedShrinkageTransition(Transition):
    """The perturbation kernel, in two blocks. A dimension whose weighted marginal the KS test
    cannot tell from its prior (D ≤ KS_CRITICAL/√n_eff, `ks_distance` of Φ(z)) is proposed from
    the prior, N(0, 1), independently of the particle; the others, jointly, from Liu & West's
    (2001) shrinkage kernel density: a mixture of Gaussians N(a·z_j + (1 − a)·z̄, h²·Σ) weighted
    like the particles (z̄, Σ: the population's weighted mean and covariance over those
    dimensions, h Silverman's factor at n_eff, a = √(1 − h²)), which has exactly the
    population's mean and covariance. The importance weight prior/proposal is then the ratio
    over the second block only: each prior-like dimension contributes exactly 1.

    Why (measured, module docstring): a kernel density over all ≈ 28 dimensions of this study
    — pyabc's MultivariateNormalTransition, or the shrinkage kernel alone — approximates the
    prior of the ≈ 25 dimensions the tables leave at their prior by a mixture of a few hundred
    Gaussians, whose density ratio to the prior varies by orders of magnitude in 28 dimensions,
    and the weights degenerate (n_eff a few particles of 100). Proposing those dimensions from
    the prior is a valid importance-sampling proposal whatever the screening decides (its
    support is the prior's); screening only decides its efficiency, e.g. two dimensions that
    matter only jointly and look like the prior one by one are proposed independently."""

    def __init__(self, bandwidth_selector=silverman_rule_of_thumb):
        self.bandwidth_selector = bandwidth_selector

    def fit(self, X, w) -> None:
        points = X.to_numpy(dtype=float)
        weights = np.asarray(w, dtype=float)
        n_eff = 1.0 / np.sum(weights**2)
        threshold = KS_CRITICAL / math.sqrt(n_eff)
        self._moved = np.array([ks_distance(ndtr(points[:, k]), weights) > threshold
                                for k in range(points.shape[1])], dtype=bool)
        self._log_weights = np.log(weights)
        self._names = list(X.columns)
        moved = points[:, self._moved]
        dimension = moved.shape[1]
        if not dimension:
            return
        bandwidth = min(self.bandwidth_selector(n_eff, dimension), MAX_BANDWIDTH)
        shrink = math.sqrt(1.0 - bandwidth**2)
        mean = weights @ moved
        covariance = np.atleast_2d(smart_cov(moved, weights)) * bandwidth**2
        self._locations = shrink * moved + (1.0 - shrink) * mean
        self._cholesky = jittered_cholesky(covariance)
        # L⁻¹ once: pdf is called at every proposal (pyabc's weight), so a product, not a solve
        self._inverse = solve_triangular(self._cholesky, np.eye(dimension), lower=True)
        self._log_norm = (-0.5 * dimension * math.log(2.0 * math.pi)
                          - float(np.sum(np.log(np.diag(self._cholesky)))))

    @property
    def moved(self) -> list[str]:
        """The dimensions proposed by the kernel (the rest: from the prior)."""
        return [name for name, m in zip(self.X.columns, self._moved, strict=True) if m]

    def rvs_single(self):
        point = np.empty(len(self._moved))
        if self._moved.any():
            index = np.random.choice(len(self._locations), p=self.w)
            point[self._moved] = self._locations[index] + self._cholesky @ np.random.standard_normal(
                int(self._moved.sum()))
        point[~self._moved] = np.random.standard_normal(int((~self._moved).sum()))
        return pyabc.Parameter(dict(zip(self.X.columns, map(float, point), strict=True)))

    def pdf(self, x):
        import pandas as pd

        if isinstance(x, pd.DataFrame):
            return np.array([self.pdf(row) for _, row in x[self._names].iterrows()])
        point = np.array([float(x[name]) for name in self._names])
        prior_part = point[~self._moved]
        log_density = float(-0.5 * np.sum(prior_part**2) - 0.5 * prior_part.size * math.log(2 * math.pi))
        if self._moved.any():
            scaled = self._inverse @ (point[self._moved] - self._locations).T
            mixture = self._log_norm - 0.5 * np.sum(scaled**2, axis=0) + self._log_weights
            top = float(np.max(mixture))  # log Σ exp, shifted by the largest term
            log_density += top + math.log(float(np.sum(np.exp(mixture - top))))
        return float(np.exp(log_density))


class StandardNormalPrior(pyabc.Distribution):
    """pyabc's prior over the probit coordinates, N(0, 1) in each: a Distribution of named
    RVs, whose density and draws are computed at once instead of one scipy call per dimension
    (pyabc evaluates the prior density three times a proposal: 28 scipy pdfs were half of this
    study's own time per proposal, measured with cProfile)."""

    def __init__(self, names: Sequence[str]):
        super().__init__(**{name: pyabc.RV("norm", 0.0, 1.0) for name in names})
        self._names = list(names)

    def copy(self) -> StandardNormalPrior:
        return StandardNormalPrior(self._names)

    def rvs(self, *args, **kwargs):
        values = np.random.standard_normal(len(self._names))  # numpy's global RNG, as pyabc's
        return pyabc.Parameter(dict(zip(self._names, map(float, values), strict=True)))

    def pdf(self, x) -> float:
        z = np.array([float(x[name]) for name in self._names])
        return float(np.exp(-0.5 * (z @ z) - 0.5 * len(z) * math.log(2.0 * math.pi)))


class ResumableQuantileEpsilon(QuantileEpsilon):
    """pyabc's weighted-quantile ε whose `initialize` at a resumed generation t > 0 computes ε_t
    from the stored generation t−1, as `update` does in one go (module docstring)."""

    def __init__(self, initial_epsilon: float, alpha: float):
        super().__init__(initial_epsilon=initial_epsilon, alpha=alpha, weighted=True)

    def initialize(self, t, get_weighted_distances, get_all_records, max_nr_populations,
                   acceptor_config):
        if t > 0:
            self._update(t, get_weighted_distances())
