"""Statistics of a weighted sample (an ABC-SMC population: particles with importance weights),
shared by the ABC core (its kernel: `kernel`) and what an inference says (`posterior`, `claims`,
`analysis`)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

KS_CRITICAL = 1.358  # the one-sample KS test's asymptotic 95 % critical value × √n: √(ln(2/0.05)/2)
Z95 = 1.959964  # the standard normal's 97.5 % quantile: the Wilson interval's


def effective_size(weights: np.ndarray) -> float:
    weights = np.asarray(weights, dtype=float)
    return float(weights.sum() ** 2 / np.square(weights).sum()) if weights.size else 0.0


def weighted_quantiles(values: np.ndarray, weights: np.ndarray, levels: Sequence[float]) -> list[float]:
    """Quantiles of a weighted sample: the smallest value whose cumulative weight reaches each
    level (no interpolation: a value some particle has)."""
    order = np.argsort(values, kind="stable")
    values, weights = np.asarray(values)[order], np.asarray(weights, dtype=float)[order]
    cumulative = np.cumsum(weights) / weights.sum()
    return [float(values[min(int(np.searchsorted(cumulative, q)), len(values) - 1)]) for q in levels]


def ks_distance(u: np.ndarray, weights: np.ndarray, bins: int | None = None) -> float:
    """The weighted Kolmogorov–Smirnov distance between coordinates `u` of the unit cube and
    their uniform prior: sup_u |F_w(u) − u| over every coordinate (continuous), or over the
    edges of `bins` equal bins (a choice factor: the KS distance of its values)."""
    w = np.asarray(weights, dtype=float) / np.sum(weights)
    if bins is not None:
        index = np.minimum((np.asarray(u) * bins).astype(int), bins - 1)
        shares = np.bincount(index, weights=w, minlength=bins)
        edges = np.arange(1, bins) / bins
        return float(np.max(np.abs(np.cumsum(shares)[:-1] - edges))) if bins > 1 else 0.0
    order = np.argsort(u, kind="stable")
    x, cumulative = np.asarray(u)[order], np.cumsum(w[order])
    before = np.concatenate([[0.0], cumulative[:-1]])
    return float(max(np.max(np.abs(cumulative - x)), np.max(np.abs(before - x))))


def wilson(p: float, n: float, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a share p observed in n (here n_eff, not an integer); it
    holds p itself (at p = 0 or 1 the bound's rounding may fall an ulp on the wrong side)."""
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return min(p, max(0.0, centre - half)), max(p, min(1.0, centre + half))


