"""The calibration's point search placed in an inference's posterior (`stsmc infer
--calibration`): where its best setup lies — within ε or not, the posterior's CDF and density
ratio at each of its coordinates, its highest-density level over the identified ones, its
nearest particle (inference.json's "calibration")."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stsmc.pipeline.config import Params
from stsmc.pipeline.studies.calibrate.run import COORDINATE_PREFIX
from stsmc.pipeline.studies.infer.posterior import MARGINAL_BINS, dimension_values


def _kde_level(points: np.ndarray, weights: np.ndarray, at: np.ndarray) -> float:
    """The posterior weight of the particles whose weighted Gaussian kernel density (Silverman's
    bandwidth, over these coordinates) is below the density at `at`: 0 outside the bulk, ≈ 1 at
    its mode (`at` is inside the highest-density region of mass 1 − this)."""
    w = weights / weights.sum()
    n_eff, d = 1.0 / np.sum(w**2), points.shape[1]
    scale = np.sqrt(np.maximum(np.cov(points.T, aweights=w).reshape(d, d).diagonal(), 1e-12))
    h = (4.0 / (n_eff * (d + 2))) ** (1.0 / (d + 4)) * scale

    def density(x: np.ndarray) -> float:
        return float(np.sum(w * np.exp(-0.5 * np.sum(((points - x) / h) ** 2, axis=1))))

    level = density(at)
    return float(np.sum(w[[density(p) < level for p in points]]))


def calibration_comparison(study: Params, posterior, margins: Mapping[str, Any],
                           dimensions: Sequence[str], trials_path: Path,
                           epsilon: float | None) -> dict[str, Any]:
    """The point search's best (the calibration's trials.parquet, the same space: its search's
    best, calibration.json's) beside the posterior: its distance and factors, whether it is within the posterior's ε (the ABC
    posterior's support: the prior restricted to distance ≤ ε), the posterior's weighted CDF
    and density ratio to the prior (its marginal bin) at each of its identified coordinates,
    its highest-density level over them (`_kde_level`, in the probit coordinates), its nearest
    particle in the unit cube against the particles' own nearest neighbours, and how many of
    the calibration's setups are within ε and within the posterior's best distance. A
    calibration of another space (no coordinate of one of these dimensions) is only said to be
    not comparable."""
    import pandas as pd
    from scipy.special import ndtri

    trials = pd.read_parquet(trials_path)
    trials = trials[np.isfinite(trials["distance"])]
    # the search's best, as calibration.json's (`calibrate.analysis.best_row`: the samples round it aside)
    ranked = trials.sort_values(["distance", "trial"], kind="stable")
    search = ranked[ranked["origin"] != "around"]
    columns = [f"{COORDINATE_PREFIX}{n}" for n in dimensions]
    missing = [c for c in columns if c not in trials]
    if missing or not len(search):  # e.g. `calibrate.space: sweep`: nothing to place
        return {"not_comparable": f"the calibration is not of this space (no {missing[0]})"
                if missing else "the calibration's search has no finished setup"}
    best = search.iloc[0]
    u = best[columns].to_numpy(dtype=float)
    points = posterior[columns].to_numpy(dtype=float)
    w = posterior["weight"].to_numpy()
    gap = np.sqrt(np.mean((points - u) ** 2, axis=1))
    pairwise = np.sqrt(np.mean((points[:, None, :] - points[None, :, :]) ** 2, axis=2))
    np.fill_diagonal(pairwise, np.inf)
    own = np.min(pairwise, axis=1)
    factors = {}
    for name, x in zip(dimensions, u, strict=True):
        entry = margins["factors"][name]
        column = posterior[f"{COORDINATE_PREFIX}{name}"].to_numpy()
        bin_of = min(int(x * MARGINAL_BINS), MARGINAL_BINS - 1)
        share = float(np.sum(w[np.minimum((column * MARGINAL_BINS).astype(int),
                                          MARGINAL_BINS - 1) == bin_of]) / np.sum(w))
        factors[name] = {"u": float(x), "value": dimension_values(study, name, np.array([x]))[0],
                         "posterior_cdf": float(np.sum(w[column <= x]) / np.sum(w)),
                         "density_ratio": share * MARGINAL_BINS,
                         "identified": bool(entry["identified"])}
    identified = [n for n in dimensions if margins["factors"][n]["identified"]]
    level = None
    if identified:
        index = [dimensions.index(n) for n in identified]
        z = ndtri(np.clip(points[:, index], 1e-12, 1 - 1e-12))
        level = _kde_level(z, w, ndtri(np.clip(u[index], 1e-12, 1 - 1e-12)))
    return {
        "trial": int(best["trial"]), "origin": str(best["origin"]),
        "distance": float(best["distance"]), "setups": int(len(trials)),
        "nearest_setup": {"trial": int(ranked.iloc[0]["trial"]),
                          "distance": float(ranked.iloc[0]["distance"]),
                          "origin": str(ranked.iloc[0]["origin"])},
        "within_epsilon": None if epsilon is None else bool(best["distance"] <= epsilon),
        "setups_within_epsilon": None if epsilon is None
        else int(np.sum(trials["distance"] <= epsilon)),
        "setups_within_posterior_best": int(np.sum(trials["distance"]
                                                   <= float(posterior["distance"].min()))),
        "factors": factors,
        "identified_level": level,
        "nearest_particle": {"key": int(posterior["key"].iloc[int(np.argmin(gap))]),
                             "rms_gap_u": float(np.min(gap)),
                             "particles_nearest_neighbour_rms_gap_u": float(np.median(own))},
    }
