"""Pareto fronts of tuned controllers and the claims over them (method §9), on plain arrays.

Both objectives are minimised: the paper's metric (RMS e_p over the whole run) and chattering
(τ total variation per second), on the uncertain condition. A trial that diverged or failed has
infinite objectives: it is never dropped, it is dominated by every finite trial, and a
controller all of whose trials diverged has a front of infinite points only (which any finite
front dominates). NaN counts as +∞.

    dominates(a, b)   a ≤ b in both objectives and a < b in one (points)
    front_mask(P)     the points of P no other point of P dominates (ties: all kept)
    front_dominates   front A dominates front B: every point of B is weakly dominated by a
                      point of A, and at least one of them strictly (method §9)
    best_within       the lowest RMS a controller reaches with chattering ≤ a budget
    calmest_within    its dual: the lowest chattering it reaches with RMS ≤ a budget
"""

from __future__ import annotations

import numpy as np


def objectives(values) -> np.ndarray:
    """(n, 2) float array, NaN replaced by +∞."""
    points = np.array(values, dtype=float).reshape(-1, 2)
    points[np.isnan(points)] = np.inf
    return points


def dominates(a: np.ndarray, b: np.ndarray) -> bool:
    """a Pareto-dominates b (minimisation): no worse in both, better in one."""
    return bool(np.all(a <= b) and np.any(a < b))


FRONT_BLOCK = 1024  # points compared with all others at once (memory: n × FRONT_BLOCK pairs)


def front_mask(points) -> np.ndarray:
    """Boolean mask of the non-dominated points (a point equal to another stays on the front)."""
    points = objectives(points)
    mask = np.ones(len(points), dtype=bool)
    for start in range(0, len(points), FRONT_BLOCK):  # a block of points against all of them
        block = points[start:start + FRONT_BLOCK]
        weakly = np.all(points[:, None, :] <= block[None, :, :], axis=2)  # [j, i]: p_j ≤ p_i
        strictly = np.any(points[:, None, :] < block[None, :, :], axis=2)
        mask[start:start + FRONT_BLOCK] = ~np.any(weakly & strictly, axis=0)  # no p_j dominates
    return mask  # (p_i never dominates itself: it is not strictly below itself anywhere)


def front_dominates(front_a, front_b) -> bool:
    """Front A dominates front B: every point of B is weakly dominated by some point of A, and
    some point of B is strictly dominated by some point of A. An empty B is never dominated."""
    a, b = objectives(front_a), objectives(front_b)
    if len(a) == 0 or len(b) == 0:
        return False
    weakly = np.all(a[:, None, :] <= b[None, :, :], axis=2)  # weakly[i, j]: a_i ≤ b_j
    strictly = weakly & np.any(a[:, None, :] < b[None, :, :], axis=2)
    return bool(weakly.any(axis=0).all() and strictly.any())


def best_within(points, budget: float) -> float:
    """The lowest first objective among points whose second is ≤ budget (+∞ if none)."""
    points = objectives(points)
    inside = points[:, 1] <= budget
    return float(points[inside, 0].min()) if inside.any() else float("inf")


def calmest_within(points, budget: float) -> float:
    """The lowest second objective among points whose first is ≤ budget (+∞ if none): the
    least chattering a controller reaches within an RMS budget."""
    points = objectives(points)
    inside = points[:, 0] <= budget
    return float(points[inside, 1].min()) if inside.any() else float("inf")
