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
    return float(ks_distances(np.asarray(u)[None, :], weights, bins)[0])


def ks_distances(u: np.ndarray, weights: np.ndarray, bins: int | None = None) -> np.ndarray:
    """`ks_distance` of each row of `u` (rows, n) under the same `weights` (n,), in one array
    operation: the same sums in the same order as row by row (cumulative sums run along each
    row; a bin's share adds its row's weights in order), so the same values, bit for bit."""
    u = np.asarray(u, dtype=float)
    rows, n = u.shape
    w = np.asarray(weights, dtype=float) / np.sum(weights)
    if bins is not None:
        if bins <= 1:
            return np.zeros(rows)
        index = np.minimum((u * bins).astype(int), bins - 1) + bins * np.arange(rows)[:, None]
        shares = np.bincount(index.ravel(), weights=np.broadcast_to(w, u.shape).ravel(),
                             minlength=rows * bins).reshape(rows, bins)
        edges = np.arange(1, bins) / bins
        return np.max(np.abs(np.cumsum(shares, axis=1)[:, :-1] - edges), axis=1)
    order = np.argsort(u, axis=1, kind="stable")
    x, cumulative = np.take_along_axis(u, order, axis=1), np.cumsum(w[order], axis=1)
    before = np.concatenate([np.zeros((rows, 1)), cumulative[:, :-1]], axis=1)
    return np.maximum(np.max(np.abs(cumulative - x), axis=1), np.max(np.abs(before - x), axis=1))


def wilson(p: float, n: float, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a share p observed in n (here n_eff, not an integer); it
    holds p itself (at p = 0 or 1 the bound's rounding may fall an ulp on the wrong side)."""
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return min(p, max(0.0, centre - half)), max(p, min(1.0, centre + half))


