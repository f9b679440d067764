"""Pareto fronts and front dominance on hand-made trials (method §9): ties, diverged trials
(infinite or NaN objectives), empty fronts. Exact answers: no tolerance (comparisons only)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stsmc.pipeline.studies.tune.fronts import (
    best_within,
    calmest_within,
    dominates,
    front_dominates,
    front_mask,
)

INF = math.inf


def test_front_of_a_small_set():
    points = [(1.0, 5.0), (2.0, 2.0), (3.0, 3.0), (5.0, 1.0), (2.0, 2.0), (INF, INF)]
    # (3, 3) is dominated by (2, 2); the two equal (2, 2) both stay; the diverged trial goes
    assert front_mask(points).tolist() == [True, True, False, True, True, False]


def test_all_diverged_is_a_front_of_infinite_points():
    assert front_mask([(INF, INF), (np.nan, np.nan)]).tolist() == [True, True]  # NaN counts as +∞
    assert front_mask([(INF, INF), (1.0, INF)]).tolist() == [False, True]


@pytest.mark.parametrize("block", [7, 1024])  # several blocks of points, and one
def test_the_front_is_every_point_no_other_dominates(monkeypatch, block):
    from stsmc.pipeline.studies.tune import fronts

    monkeypatch.setattr(fronts, "FRONT_BLOCK", block)
    rng = np.random.default_rng(9)
    points = rng.integers(0, 6, (60, 2)).astype(float)  # ties on a coarse grid
    points[rng.random(60) < 0.1] = INF
    points[rng.random(60) < 0.05, 0] = np.nan
    clean = np.where(np.isnan(points), INF, points)
    expected = [not any(dominates(clean[j], clean[i]) for j in range(60) if j != i)
                for i in range(60)]
    assert front_mask(points).tolist() == expected
    assert 0 < sum(expected) < 60


def test_point_dominance_needs_one_strict_improvement():
    assert dominates(np.array([1.0, 1.0]), np.array([1.0, 2.0]))
    assert not dominates(np.array([1.0, 1.0]), np.array([1.0, 1.0]))  # a tie
    assert not dominates(np.array([0.5, 3.0]), np.array([1.0, 2.0]))  # a trade-off


def test_front_dominance():
    a = [(1.0, 2.0), (2.0, 1.0)]
    assert front_dominates(a, [(1.5, 2.5), (3.0, 1.0)])
    assert not front_dominates(a, a)  # equal fronts: nothing strictly better
    assert not front_dominates(a, [(0.5, 5.0)])  # B's point is better in RMS: not covered
    assert front_dominates(a, [(INF, INF)])  # any finite front beats an all-diverged one
    assert not front_dominates([(INF, INF)], [(INF, INF)])
    assert not front_dominates(a, [])  # no points: nothing to dominate
    # weakly covered everywhere, strictly at one point
    assert front_dominates(a, [(1.0, 2.0), (2.0, 1.5)])


def test_best_within_a_chattering_budget():
    points = [(3.0, 1.0), (1.0, 4.0), (2.0, 2.0), (INF, INF)]
    assert best_within(points, 2.0) == 2.0
    assert best_within(points, 10.0) == 1.0
    assert best_within(points, 0.5) == INF


def test_calmest_within_an_rms_budget():
    # the dual of best_within: the least chattering among points with RMS ≤ the budget
    points = [(3.0, 1.0), (1.0, 4.0), (2.0, 2.0), (INF, INF)]
    assert calmest_within(points, 2.0) == 2.0
    assert calmest_within(points, 10.0) == 1.0
    assert calmest_within(points, 0.5) == INF
