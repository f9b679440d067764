"""The posterior of an inference (`run`'s history.db and runs.parquet): its last
generation's particles with their setups (`posterior_frame`), and which factors the tables
identify (`marginals`). What the rest of the analysis reads.

The posterior is the last stored generation: its particles (setups) with pyabc's importance
weights w (Σw = 1), all within that generation's ε of Tables 1–2. Its effective sample size is
n_eff = (Σw)²/Σw².

Which factors the tables identify. In the unit cube every factor's prior is uniform, so a
factor's posterior marginal is compared with its prior by the weighted Kolmogorov–Smirnov
distance D = sup_u |F_w(u) − u| (F_w: the weighted empirical distribution of the particles'
coordinate; for a choice factor, and the initial error's sign, the supremum over its bins'
edges, i.e. the KS distance of its values). A factor is identified when D exceeds the
one-sample KS test's 95 % critical value at n_eff, KS_CRITICAL/√n_eff (KS_CRITICAL = 1.358:
√(ln(2/0.05)/2), the asymptotic one): its posterior differs from its prior by more than a
sample of n_eff prior draws would by chance. SMC particles are not independent draws (they
descend from resampled parents), so read it as a screening threshold, with D itself beside it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stsmc.pipeline.config import Params
from stsmc.pipeline.studies.calibrate.run import COORDINATE_PREFIX, DIRECTIONS
from stsmc.pipeline.studies.infer.run import RUNS_PER_SETUP
from stsmc.pipeline.studies.infer.weighted import (
    KS_CRITICAL,
    effective_size,
    ks_distance,
    ks_distances,
    weighted_quantiles,
)
from stsmc.pipeline.studies.parts import StudyError
from stsmc.pipeline.studies.values import plain_value

MARGINAL_BINS = 10  # bins of a numeric factor's marginal, equal in the unit cube (prior: 1/10 each)
SIGNS = ("−", "+")  # the initial error's direction on a joint: coordinate < ½, ≥ ½


# --------------------------------------------------------------------------------- reading


def open_history(path: Path):
    """The pyabc History of an inference's database, read-only in use; one line if it is not a
    readable history of `stsmc infer`."""
    import pyabc

    from stsmc.pipeline.studies.infer.history import database_url, read_identity

    path = Path(path)
    if not path.is_file():
        raise StudyError(f"{path}: no inference history (run `stsmc infer`)")
    if read_identity(path) is None:
        raise StudyError(f"{path}: not a history of `stsmc infer` (no stsmc_identity table)")
    try:
        return pyabc.History(database_url(path), create=False)
    except Exception as exc:  # sqlalchemy's / pyabc's errors for a broken file vary
        from stsmc.pipeline.studies.infer.history import damaged

        raise damaged(path, exc) from None


def posterior_frame(history, runs, dimensions: Sequence[str], factors: Sequence[str]):
    """The last generation's particles, by proposal key: key, weight, distance, coordinates,
    factor values and the per-joint initial error (from their runs), the 12 cells."""
    import pandas as pd
    from scipy.special import ndtr

    from stsmc.pipeline.interfaces import PAPER_CONTROLLER_NAMES
    from stsmc.pipeline.studies.calibrate.run import cell_column, evaluated
    from stsmc.pipeline.studies.sweep.paper_distance import PAPER_CELLS

    t = int(history.max_t)
    population = history.get_population(t)
    paper_runs = runs[runs["controller"].isin(PAPER_CONTROLLER_NAMES)]
    by_key = {int(key): rows.reset_index(drop=True)
              for key, rows in paper_runs.groupby("scenario", sort=True)}
    empty = paper_runs.iloc[:0]
    rows = []
    for particle in population.particles:
        key = int(particle.sum_stat["key"])
        # the history holds the probit coordinates z; the setup is at u = Φ(z) (abc_smc)
        coordinates = {n: float(ndtr(particle.parameter[n])) for n in dimensions}
        frame = by_key.get(key, empty)
        if len(frame) != RUNS_PER_SETUP:
            raise StudyError(f"runs.parquet: particle {key} has {len(frame)} of its six runs: run "
                             "`stsmc infer --resume`")
        entry = evaluated(key, "inference", coordinates, frame)
        if entry.distance != float(particle.distance):
            raise StudyError(f"runs.parquet: particle {key}'s runs give distance {entry.distance!r}, "
                             f"the history {float(particle.distance)!r}: not this inference's runs")
        first = frame.iloc[0]
        row = {"key": key, "generation": t, "weight": float(particle.weight),
               "distance": entry.distance}
        row.update({f"{COORDINATE_PREFIX}{n}": v for n, v in coordinates.items()})
        row.update({name: plain_value(first[name]) for name in factors})
        row.update({f"initial_error_j{j + 1}": float(first[f"initial_error_j{j + 1}"])
                    for j in range(6)})
        row["max_step_s"] = float(first["max_step_s"])
        row.update({cell_column(c): entry.cells.get(c, math.nan) for c in PAPER_CELLS})
        rows.append(row)
    return pd.DataFrame(rows).sort_values("key", kind="stable").reset_index(drop=True)


# --------------------------------------------------------------------------------- marginals


def dimension_spec(study: Params, name: str) -> dict[str, Any]:
    """A cube coordinate's prior as params.yaml writes a factor (a direction: a choice of signs)."""
    if name in DIRECTIONS:
        return {"distribution": "choice", "values": list(SIGNS)}
    return study.sweep.factors.spec(name).to_json()


def dimension_values(study: Params, name: str, u: np.ndarray) -> list[Any]:
    if name in DIRECTIONS:
        return [SIGNS[int(x >= 0.5)] for x in u]
    spec = study.sweep.factors.spec(name)
    return [spec.value_at(float(x)) for x in u]


NULL_DRAWS = 2000  # simulated sets of uninformative dimensions for the family-wise threshold
NULL_SEED = 38  # their seed (a fixed stream: the threshold is a function of the weights alone)
NULL_QUANTILE = 0.95
NULL_CHUNK_VALUES = 1 << 20  # points of the simulated draws held at once (8 MiB)


def dimension_bins(study: Params, name: str) -> int | None:
    """A coordinate's bins for the KS distance (a choice: its values; continuous: None)."""
    spec = dimension_spec(study, name)
    return len(spec["values"]) if spec["distribution"] == "choice" else None


def null_threshold(weights: np.ndarray, bins: Sequence[int | None], *, draws: int = NULL_DRAWS,
                   seed: int = NULL_SEED, quantile: float = NULL_QUANTILE) -> float:
    """The `quantile` of the largest weighted KS distance D among as many uninformative
    dimensions as `bins` (each uniform, independent of the particles, with its own bins) under
    the same `weights`, simulated: a factor whose D exceeds it is identified at 5 % for the
    whole family of tests, not 5 % each (34 tests at 5 % each flag ≈ 1.7 by chance)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    groups: dict[int | None, list[int]] = {}  # the dimensions of each bin count
    for k, b in enumerate(bins):
        groups.setdefault(b, []).append(k)
    n = len(weights)
    chunk = max(1, NULL_CHUNK_VALUES // max(1, len(bins) * n))
    largest = np.empty(draws)
    for start in range(0, draws, chunk):
        # the draws' points, consecutive in the stream: as drawn one (dims, n) array a draw
        u = rng.random((min(chunk, draws - start), len(bins), n))
        largest[start:start + len(u)] = np.max(
            [ks_distances(u[:, dims, :].reshape(-1, n), weights, b).reshape(len(u), len(dims))
             .max(axis=1) for b, dims in groups.items()], axis=0)
    return float(np.quantile(largest, quantile))


def inert_factors(dimensions: Sequence[str]) -> list[str]:
    """The coordinates the distance cannot depend on: a design factor that each of the paper's
    three controllers reads only through its own factor in the space (e.g. the shared
    sliding_slope when tsmc_, esmc_ and hostsmc_sliding_slope are all inferred: only the
    baselines read it, and they are not in the 12 cells)."""
    from stsmc.pipeline.interfaces import PAPER_CONTROLLER_NAMES

    names = set(dimensions)
    return [n for n in dimensions
            if all(f"{c}_{n}" in names for c in PAPER_CONTROLLER_NAMES)]


def marginals(study: Params, posterior, dimensions: Sequence[str]) -> dict[str, Any]:
    """Each coordinate's posterior beside its prior: D, identified or not (D beyond
    `null_threshold` of as many dimensions; an `inert_factors` one never), and a summary (5,
    50, 95 % weighted quantiles against the prior's, or each value's probability)."""
    weights = posterior["weight"].to_numpy()
    n_eff = effective_size(weights)
    single = KS_CRITICAL / math.sqrt(n_eff)
    threshold = null_threshold(weights, [dimension_bins(study, n) for n in dimensions])
    inert = set(inert_factors(dimensions))
    found = {}
    for name in dimensions:
        spec = dimension_spec(study, name)
        u = posterior[f"{COORDINATE_PREFIX}{name}"].to_numpy()
        choice = spec["distribution"] == "choice"
        d = ks_distance(u, weights, len(spec["values"]) if choice else None)
        entry: dict[str, Any] = {"prior": spec, "ks_distance": d,
                                 "identified": d > threshold and name not in inert,
                                 "beyond_single_test": d > single, "inert": name in inert}
        if choice:
            values = dimension_values(study, name, u)
            entry["posterior"] = {str(v): float(sum(w for w, x in zip(weights, values, strict=True)
                                                    if x == v)) for v in spec["values"]}
            entry["prior_probability"] = 1.0 / len(spec["values"])
        else:
            factor = study.sweep.factors.spec(name)
            values = np.array(dimension_values(study, name, u), dtype=float)
            entry["posterior_quantiles"] = dict(zip(("q05", "q50", "q95"),
                                                    weighted_quantiles(values, weights, (0.05, 0.5, 0.95)),
                                                    strict=True))
            entry["prior_quantiles"] = {"q05": factor.value_at(0.05), "q50": factor.value_at(0.5),
                                        "q95": factor.value_at(0.95)}
        found[name] = entry
    return {"criterion": f"weighted KS distance D to the prior beyond the 95th percentile of the "
                         f"largest D of {len(dimensions)} uninformative dimensions under the same "
                         f"weights (simulated, {NULL_DRAWS} draws)",
            "n_eff": n_eff, "threshold": threshold, "single_test_threshold": single,
            "single_test_criterion": f"{KS_CRITICAL}/√n_eff (one test at 5 %)",
            "factors": found, "inert": [n for n in dimensions if n in inert],
            "identified": [n for n in dimensions if found[n]["identified"]],
            "beyond_single_test": [n for n in dimensions if found[n]["beyond_single_test"]]}
