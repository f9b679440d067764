"""`stsmc infer` (method §13): ABC-SMC over the scenario space.

The ABC core (`abc_smc`) with an injected model — a plain function of θ — against a case whose
posterior is known exactly, its batching, interrupt and resume and budget rules; the weighted
statistics of the analysis against hand computations; then a tiny inference (2 generations of 4
setups, 1 s runs) on real Dask worker processes — the same posterior bytes with 1 and 2 workers
and after SIGINT then --resume — whose best.yaml `stsmc run` reruns to 1e-12, and the report's
section; bad input is one line, exit 2; a damaged history one line, exit 1."""

from __future__ import annotations

import json
import math
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.process_control import interrupt_then_resume

REPO = Path(__file__).resolve().parents[1]
STSMC = Path(sys.executable).with_name("stsmc")
# two generations, then 2 sweeps of the resample-move (the committed file's 100 would move the
# 4 copies until 99 % of them moved: all four)
TINY = {"population": 4, "max_generations": 2, "budget_runs": 600, "duration": 1.0,
        "minimum_epsilon": 0.0, "epsilon_drop": 0.0, "move_sweeps": 2}


def core_settings(**changes):
    from stsmc.pipeline.studies.infer.abc_smc import AbcSettings

    values = {"seed": 3, "population": 200, "max_generations": 3, "max_evaluations": 100_000,
              "minimum_epsilon": 0.0, "epsilon_drop": 0.0, "epsilon_quantile": 0.5, **changes}
    return AbcSettings(**values)


def distance_model(target: float, log: list[int] | None = None):
    """evaluate(batch) of the model |θ − target| on one coordinate `x`; `log` gets each batch's
    size."""

    def evaluate(batch, epsilon=None):
        if log is not None:
            log.append(len(batch))
        return {key: abs(theta["x"] - target) for key, theta in batch}

    return evaluate


def stored_populations(path: Path) -> list[tuple]:
    """Every stored generation's particles as (t, ε, samples, key, x, w, d), from the database."""
    import pyabc

    from stsmc.pipeline.studies.infer.history import database_url

    history = pyabc.History(database_url(path), create=False)
    found = []
    for row in history.get_all_populations().itertuples():
        if row.t < 0:
            continue
        for particle in history.get_population(int(row.t)).particles:
            found.append((int(row.t), float(row.epsilon), int(row.samples),
                          int(particle.sum_stat["key"]), tuple(sorted(particle.parameter.items())),
                          float(particle.weight), float(particle.distance)))
    return found


# --------------------------------------------------------------------------------- the ABC core


def test_posterior_is_the_exact_one_of_a_uniform_prior_and_a_distance(tmp_path) -> None:
    """Prior U(0, 1), distance |θ − θ*|: the ABC posterior within ε is exactly uniform on
    [θ* − ε, θ* + ε] ∩ [0, 1]. θ* = 0.05 puts the prior's edge inside that interval at every
    generation (ε_1 ≈ 0.24, ε_2 ≈ 0.12), and the proposals (a Gaussian kernel in the probit
    coordinates z = Φ⁻¹(θ)) are far from uniform in θ there: the importance weights must undo
    them. Tolerances: the weighted mean and variance within 4
    Monte Carlo standard errors of the truncated uniform's (n_eff draws: a 6·10⁻⁵ chance each to
    fail by chance), the weighted KS distance to its CDF within 2 × 1.36/√n_eff (the 95 % KS
    value, doubled for the particles' dependence through resampling)."""
    from stsmc.pipeline.studies.infer.abc_smc import run_abc
    from stsmc.pipeline.studies.infer.weighted import effective_size

    target = 0.05
    outcome = run_abc(["x"], core_settings(), distance_model(target), tmp_path / "h.db", {"case": 1})
    assert outcome.stop == "generations" and len(outcome.generations) == 3
    last = [p for p in stored_populations(tmp_path / "h.db") if p[0] == 2]
    epsilon = last[0][1]
    from scipy.special import ndtr

    x = ndtr(np.array([dict(p[4])["x"] for p in last]))  # the stored probit coordinate
    w = np.array([p[5] for p in last])
    assert len(x) == 200 and math.isclose(w.sum(), 1.0, rel_tol=1e-12)
    assert np.all(np.abs(x - target) <= epsilon)  # accepted within ε: exact
    low, high = max(0.0, target - epsilon), target + epsilon
    assert low == 0.0 and target + epsilon < 1.0  # the truncated case
    mean, variance = (low + high) / 2, (high - low) ** 2 / 12
    n_eff = effective_size(w)
    assert n_eff > 150
    found_mean = float(np.sum(w * x))
    found_variance = float(np.sum(w * (x - found_mean) ** 2))
    assert abs(found_mean - mean) < 4 * math.sqrt(variance / n_eff)
    # var of (x − μ)² for a uniform of width L: L⁴/80 − (L²/12)² = L⁴/180
    assert abs(found_variance - variance) < 4 * math.sqrt((high - low) ** 4 / 180 / n_eff)
    order = np.argsort(x)
    cumulative = np.cumsum(w[order])
    expected = (x[order] - low) / (high - low)
    assert np.max(np.abs(cumulative - expected)) < 2 * 1.36 / math.sqrt(n_eff)
    # and each weight is prior density / proposal density, the proposal computed here from its
    # definition (ScreenedShrinkageTransition) on the stored previous generation: the prior if
    # the KS test cannot tell that generation from its prior, else Liu & West's mixture
    # (relative 1e-9: the same formula summed in another order)
    populations = stored_populations(tmp_path / "h.db")
    branches = []
    for t in (1, 2):
        previous = [p for p in populations if p[0] == t - 1]
        z_prev = np.array([dict(p[4])["x"] for p in previous])
        w_prev = np.array([p[5] for p in previous])
        current = [p for p in populations if p[0] == t]
        z = np.array([dict(p[4])["x"] for p in current])
        n_prev = 1 / np.sum(w_prev**2)
        order = np.argsort(ndtr(z_prev))
        cdf = np.cumsum(w_prev[order])
        u_sorted = ndtr(z_prev)[order]
        ks = max(np.max(np.abs(cdf - u_sorted)), np.max(np.abs(cdf - w_prev[order] - u_sorted)))
        prior = np.exp(-z**2 / 2)
        branches.append("prior" if ks <= 1.358 / math.sqrt(n_prev) else "kernel")
        if branches[-1] == "prior":
            proposal = prior
        else:
            h = min((4 / (n_prev * 3)) ** (1 / 5), 0.95)  # Silverman in one dimension
            a = math.sqrt(1 - h * h)
            centres = a * z_prev + (1 - a) * np.sum(w_prev * z_prev)
            variance = h * h * np.cov(z_prev, aweights=w_prev)
            proposal = math.sqrt(2 * math.pi) * np.sum(
                w_prev * np.exp(-(z[:, None] - centres) ** 2 / (2 * variance)), axis=1
            ) / math.sqrt(2 * math.pi * variance)
        expected = prior / proposal
        found = np.array([p[5] for p in current])
        assert np.allclose(found, expected / expected.sum(), rtol=1e-9, atol=0), t
    assert branches == ["prior", "kernel"]  # generation 0 is a prior sample; 1 is not


def test_the_kernel_draws_what_its_density_says() -> None:
    """ScreenedShrinkageTransition on a population in 3 dimensions (two concentrated, one at its
    prior N(0, 1)): the screening keeps the prior-like dimension out of the kernel; its density
    integrates to 1 (E_f[q/f] over draws from a broader Gaussian f: q/f is bounded, so 20 000
    draws give the mean to ≈ 1 %; within 4 standard errors); its draws have the population's
    weighted mean and covariance in the kernel's block (Liu & West's shrinkage keeps both) and
    N(0, 1) in the other (within 4 standard errors of each mean, 10 % of each variance: 20 000
    draws give a variance to ≈ 1 %)."""
    import pandas as pd

    from stsmc.pipeline.studies.infer.kernel import ScreenedShrinkageTransition

    rng = np.random.default_rng(5)
    n = 300
    frame = pd.DataFrame({"a": rng.normal(0.8, 0.1, n), "b": rng.normal(-1.0, 0.3, n),
                          "c": rng.normal(0.0, 1.0, n)})
    weights = rng.random(n) + 0.5
    weights /= weights.sum()
    transition = ScreenedShrinkageTransition()
    transition.fit(frame, weights)
    assert transition.moved == ["a", "b"]
    centre = {"a": 0.8, "b": -1.0, "c": 0.0}
    width = {"a": 0.4, "b": 1.2, "c": 2.0}
    draws = {k: rng.normal(centre[k], width[k], 20_000) for k in centre}
    f = np.prod([np.exp(-0.5 * ((draws[k] - centre[k]) / width[k]) ** 2) / (math.sqrt(2 * math.pi)
                                                                            * width[k])
                 for k in centre], axis=0)
    q = np.array([transition.pdf({k: draws[k][i] for k in centre}) for i in range(20_000)])
    ratio = q / f
    assert abs(ratio.mean() - 1.0) < 4 * ratio.std() / math.sqrt(len(ratio))
    np.random.seed(11)  # the transition draws from numpy's global RNG, as pyabc's do
    sample = pd.DataFrame([transition.rvs_single() for _ in range(20_000)])
    for name in ("a", "b"):
        mean = float(np.sum(weights * frame[name]))
        variance = float(np.cov(frame[name], aweights=weights))
        assert abs(sample[name].mean() - mean) < 4 * math.sqrt(variance / len(sample)), name
        assert sample[name].var() == pytest.approx(variance, rel=0.1), name
    assert abs(sample["c"].mean()) < 4 / math.sqrt(len(sample))
    assert sample["c"].var() == pytest.approx(1.0, rel=0.1)


def test_batches_decide_nothing_but_the_wasted_tail(tmp_path) -> None:
    """The population is a function of (seed, generation) and the model alone: a first batch
    expected to hold every acceptance (the default) or one expected to hold a tenth of them give
    the same particles, weights and pyabc counts."""
    from stsmc.pipeline.studies.infer import abc_smc
    from stsmc.pipeline.studies.infer.abc_smc import run_abc

    settings = core_settings(population=50)
    run_abc(["x"], settings, distance_model(0.4), tmp_path / "a.db", {"case": 2})
    original = abc_smc.batch_size
    sizes: list[int] = []
    try:
        abc_smc.batch_size = lambda needed, *rest: max(1, original(needed, *rest) // 10)
        run_abc(["x"], settings, distance_model(0.4, sizes), tmp_path / "b.db", {"case": 2})
    finally:
        abc_smc.batch_size = original
    assert len(sizes) > 3 * 3  # many more, smaller batches
    assert stored_populations(tmp_path / "a.db") == stored_populations(tmp_path / "b.db")


def test_interrupted_then_resumed_gives_the_same_history(tmp_path) -> None:
    """An evaluation that raises (as Ctrl-C does) mid-generation 2, then the same analysis with
    resume and the evaluations kept: the same stored generations as in one go (the resumed ε is
    computed from the database, the proposals redrawn from the generation's seed)."""
    from stsmc.pipeline.studies.infer.abc_smc import run_abc

    settings = core_settings(population=60)
    run_abc(["x", "y"], settings, _two_factor_model({}), tmp_path / "once.db", {"case": 3})
    kept: dict[int, float] = {}
    with pytest.raises(KeyboardInterrupt):
        run_abc(["x", "y"], settings, _two_factor_model(kept, stop_after=260),
                tmp_path / "resumed.db", {"case": 3})
    interrupted = {t for t, *_ in stored_populations(tmp_path / "resumed.db")}
    assert interrupted == {0, 1}  # generations 0 and 1 stored, 2 in progress (60 + ≈120 + …)
    asked: list[int] = []
    run_abc(["x", "y"], settings, _two_factor_model(kept, asked=asked), tmp_path / "resumed.db",
            {"case": 3}, resume=True)
    assert stored_populations(tmp_path / "once.db") == stored_populations(tmp_path / "resumed.db")
    assert any(key in kept for key in asked)  # the kept evaluations were asked again, not lost


def _two_factor_model(kept: dict[int, float], *, stop_after: int | None = None,
                      asked: list[int] | None = None):
    """|x − 0.3| + 0.5·|y − 0.7|, remembering every evaluation in `kept` (the engine's parts);
    raising KeyboardInterrupt once `stop_after` evaluations were made."""

    def evaluate(batch, epsilon=None):
        found = {}
        for key, theta in batch:
            if asked is not None:
                asked.append(key)
            if key not in kept:
                if stop_after is not None and len(kept) >= stop_after:
                    raise KeyboardInterrupt
                kept[key] = abs(theta["x"] - 0.3) + 0.5 * abs(theta["y"] - 0.7)
            found[key] = kept[key]
        return found

    return evaluate


def test_a_resumed_run_with_a_larger_budget_goes_on_as_one_run(tmp_path) -> None:
    """The stopping rule is not part of the identity: 2 generations, then --resume with 3, is
    the 3-generation analysis."""
    from stsmc.pipeline.studies.infer.abc_smc import run_abc

    run_abc(["x"], core_settings(population=40), distance_model(0.6), tmp_path / "a.db", {"case": 4})
    first = run_abc(["x"], core_settings(population=40, max_generations=2), distance_model(0.6),
                    tmp_path / "b.db", {"case": 4})
    assert first.stop == "generations" and len(first.generations) == 2
    run_abc(["x"], core_settings(population=40), distance_model(0.6), tmp_path / "b.db",
            {"case": 4}, resume=True)
    assert stored_populations(tmp_path / "a.db") == stored_populations(tmp_path / "b.db")


def test_stopping_rules(tmp_path) -> None:
    """ε stops falling: with a model whose distance is never below 0.2, the next ε's drop below
    10 % stops it (before that generation runs); the budget: a generation expected not to fit is
    not started; one that does not fit anyway is abandoned, recorded, not stored; the minimum ε."""
    from stsmc.pipeline.studies.infer import abc_smc
    from stsmc.pipeline.studies.infer.abc_smc import run_abc
    from stsmc.pipeline.studies.infer.history import generation_records

    def floor(batch, epsilon=None):
        return {key: 0.2 + abs(theta["x"] - 0.5) ** 4 for key, theta in batch}

    stalled = run_abc(["x"], core_settings(population=40, max_generations=20, epsilon_drop=0.1),
                      floor, tmp_path / "stalled.db", {"case": 5})
    assert stalled.stop == "epsilon_stalled"
    epsilons = [g.epsilon for g in stalled.generations[1:]]
    assert all(b < a for a, b in zip(epsilons, epsilons[1:], strict=False))
    assert 1 < len(stalled.generations) < 20
    expected = run_abc(["x"], core_settings(population=40, max_generations=20,
                                            max_evaluations=150), distance_model(0.5),
                       tmp_path / "expected.db", {"case": 5})
    assert expected.stop == "budget_expected"  # 40 + 80 spent, the next one needs ≈ 80 more
    assert sum(r["evaluated"] for r in expected.records) <= 150
    # one expected to fit (the rate foreseen optimistically, 1) that does not: abandoned
    original = abc_smc.expected_rate
    try:
        abc_smc.expected_rate = lambda rates, quantile: 1.0
        abandoned = run_abc(["x"], core_settings(population=40, max_generations=20,
                                                 max_evaluations=85), distance_model(0.5),
                            tmp_path / "abandoned.db", {"case": 5})
    finally:
        abc_smc.expected_rate = original
    records = generation_records(tmp_path / "abandoned.db")
    assert abandoned.stop == "abandoned" and not records[-1]["complete"]
    assert len(abandoned.generations) == 1 and sum(r["evaluated"] for r in records) == 85
    small = run_abc(["x"], core_settings(population=40, max_generations=20, minimum_epsilon=0.1),
                    distance_model(0.5), tmp_path / "small.db", {"case": 5})
    assert small.stop == "minimum_epsilon" and small.generations[-1].epsilon <= 0.1
    assert small.generations[-2].epsilon > 0.1


def test_history_refusals(tmp_path) -> None:
    from stsmc.pipeline.studies.infer.abc_smc import run_abc
    from stsmc.pipeline.studies.infer.history import HistoryExists
    from stsmc.pipeline.studies.parts import StudyError

    path = tmp_path / "h.db"
    run_abc(["x"], core_settings(population=10, max_generations=1), distance_model(0.5), path,
            {"case": 6})
    with pytest.raises(HistoryExists, match="--resume to go on"):
        run_abc(["x"], core_settings(population=10), distance_model(0.5), path, {"case": 6})
    with pytest.raises(StudyError, match=r"another inference \(case differ\)"):
        run_abc(["x"], core_settings(population=10), distance_model(0.5), path, {"case": 7},
                resume=True)
    path.write_bytes(b"not a database at all, but long enough to look like a file" * 20)
    with pytest.raises(StudyError, match="damaged, cannot be read .*delete it"):
        run_abc(["x"], core_settings(population=10), distance_model(0.5), path, {"case": 6},
                resume=True)


# --------------------------------------------------------------------------------- statistics


def test_weighted_statistics_against_hand_computations() -> None:
    from stsmc.pipeline.studies.infer.claims import claim_probability
    from stsmc.pipeline.studies.infer.weighted import (
        effective_size,
        ks_distance,
        weighted_quantiles,
        wilson,
    )

    # equal weights: n_eff = n; a share 3/4 of 4 draws
    assert effective_size(np.ones(4)) == 4.0
    assert effective_size(np.array([1.0, 1.0, 2.0])) == pytest.approx(16 / 6, rel=1e-15)
    found = claim_probability({1: True, 2: True, 3: True, 4: False, 5: None},
                              {1: 0.2, 2: 0.2, 3: 0.2, 4: 0.2, 5: 0.2})
    # (three 0.2s summed over four: round-off, hence 1e-15)
    assert found["probability"] == pytest.approx(0.75, rel=1e-15)
    assert found["n_eff"] == pytest.approx(4.0, rel=1e-15)
    assert found["standard_error"] == pytest.approx(math.sqrt(0.75 * 0.25 / 4), rel=1e-14)
    assert found["undecided_weight"] == pytest.approx(0.2, rel=1e-12)
    # the Wilson interval of 3/4 at n = 4 (textbook value: [0.301, 0.954])
    low, high = wilson(0.75, 4)
    assert (round(low, 3), round(high, 3)) == (0.301, 0.954)
    # the interval holds the share itself, exactly, at the ends too (its bounds' rounding put
    # 1 above the upper one at n_eff = 1.02, 1.03, …; the claims figure's error bars failed)
    for n in np.linspace(1.0, 300.0, 2000):
        assert wilson(1.0, n)[1] == 1.0 and wilson(0.0, n)[0] == 0.0, n
    # KS: one particle at u = 0.25 → sup |F − u| = max(0.25, 0.75) = 0.75; a choice of 3 with
    # shares (1, 0, 0): |1 − 1/3| = 2/3
    assert ks_distance(np.array([0.25]), np.array([1.0])) == 0.75
    assert ks_distance(np.array([0.1, 0.2]), np.array([1.0, 1.0]), bins=3) == pytest.approx(2 / 3)
    # a perfectly uniform weighted grid: D = 1/(2n) at the midpoints
    grid = (np.arange(10) + 0.5) / 10
    assert ks_distance(grid, np.ones(10)) == pytest.approx(0.05, rel=1e-12)
    assert weighted_quantiles(np.array([3.0, 1.0, 2.0]), np.array([1.0, 1.0, 2.0]),
                              (0.1, 0.5, 0.9)) == [1.0, 2.0, 3.0]




def _ks_row(u: np.ndarray, w: np.ndarray, bins: int | None) -> float:
    """The KS distance of one coordinate written out: sorted points and their cumulative
    weight (continuous), or the cumulative shares of equal bins at their inner edges."""
    w = w / w.sum()
    if bins is not None:
        shares = np.zeros(bins)
        for x, weight in zip(u, w):
            shares[min(int(x * bins), bins - 1)] += weight
        return max((abs(c - e) for c, e in zip(np.cumsum(shares)[:-1], np.arange(1, bins) / bins)),
                   default=0.0)
    order = np.argsort(u, kind="stable")
    cumulative = np.cumsum(w[order])
    before = np.concatenate([[0.0], cumulative[:-1]])
    return max(np.max(np.abs(cumulative - u[order])), np.max(np.abs(before - u[order])))


def test_the_batched_ks_distances_are_the_row_by_row_ones_bit_for_bit() -> None:
    """`ks_distances` (every row in one array operation: the null threshold's 2 000 draws ×
    34 dimensions) against the distance written out row by row: atol = rtol = 0, ties, one
    particle, one bin and unequal weights included; then `null_threshold` against its loop
    over the draws, one (dimensions, n) array each from the same stream."""
    from stsmc.pipeline.studies.infer.posterior import null_threshold
    from stsmc.pipeline.studies.infer.weighted import ks_distance, ks_distances

    rng = np.random.default_rng(7)
    for n in (1, 2, 5, 17, 64):
        weights = rng.random(n) * rng.integers(1, 4, size=n)
        u = rng.random((6, n))
        u[:3] = np.round(u[:3], 1)  # ties, and points on the bins' edges
        for bins in (None, 1, 2, 3, 7):
            rows = [_ks_row(row, weights, bins) for row in u]
            assert ks_distances(u, weights, bins).tolist() == rows, (n, bins)
            assert [ks_distance(row, weights, bins) for row in u] == rows, (n, bins)
    weights, bins = rng.random(40), [None, 2, None, 3, 5] * 4
    stream = np.random.default_rng(np.random.SeedSequence(11))
    largest = [max(_ks_row(u[k], weights, b) for k, b in enumerate(bins))
               for u in (stream.random((len(bins), len(weights))) for _ in range(300))]
    assert null_threshold(weights, bins, draws=300, seed=11) == float(np.quantile(largest, 0.95))
# --------------------------------------------------------------------------------- the study


def tiny_params(folder: Path, **changes) -> Path:
    data = yaml.safe_load((REPO / "params.yaml").read_text(encoding="utf-8"))
    # 1 s runs (infer.duration): without the committed prior's duration (2–20 s)
    data["infer"]["priors"].pop("duration", None)
    data["infer"].update({**TINY, **changes})
    path = folder / "params.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False, allow_unicode=True), encoding="utf-8")
    return path


def infer_args(params: Path, out: Path, *extra: str | Path) -> list[str]:
    return [str(STSMC), "infer", "-p", str(params), "--out", str(out), "-q", *map(str, extra)]


def run_cli(*args: str | Path, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, cwd="/",
                          timeout=timeout, check=False)


def parts(out: Path) -> list[Path]:
    return sorted((out / "parts").glob("setup-*.parquet")) if (out / "parts").is_dir() else []


POSTERIOR_FILES = ("posterior.parquet", "runs.parquet", "inference.json", "best.yaml",
                   "tables/generations.csv", "tables/marginals.csv", "tables/claims.csv")


# the generations' wall times are read from the database's timestamps, which are the run's own
WALL_TIMED = ("inference.json", "tables/generations.csv")


def without_wall_times(path: Path) -> object:
    """The file's content with every generation's `wall_s` left out."""
    if path.suffix == ".csv":
        import pandas as pd

        return pd.read_csv(path, comment="#").drop(columns=["wall_s"]).to_csv(index=False)
    document = json.loads(path.read_text(encoding="utf-8"))
    for row in document.get("generations", []):
        row.pop("wall_s", None)
    return document


def same_posterior(a: Path, b: Path) -> None:
    """The same bytes of every file the posterior is in (the database's timestamps aside: its
    particles compared value by value, and the generations' wall times read from them left
    out)."""
    for name in POSTERIOR_FILES:
        if name in WALL_TIMED:
            assert without_wall_times(a / name) == without_wall_times(b / name), name
        else:
            assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert stored_populations(a / "history.db") == stored_populations(b / "history.db")


@pytest.fixture(scope="module")
def study(tmp_path_factory, shared_cluster) -> tuple[Path, Path]:
    """(params, out) of the uninterrupted tiny inference on 2 worker processes (the session's
    shared cluster)."""
    folder = tmp_path_factory.mktemp("infer")
    params = tiny_params(folder)
    out = folder / "two-workers"
    done = run_cli(*infer_args(params, out, *shared_cluster))
    assert done.returncode == 0, done.stderr
    return params, out


@pytest.mark.slow
def test_tiny_inference_writes_its_posterior_and_what_it_says(study) -> None:
    from stsmc.pipeline.studies.infer.run import read_runs

    _, out = study
    summary = json.loads((out / "inference.json").read_text())
    # generations 0 and 1, then the resample-move of generation 1's population (2 sweeps)
    assert [g["generation"] for g in summary["generations"]] == [0, 1, 2]
    move = summary["generations"][2]["move"]
    assert move["sweeps"] == 2 and move["proposals"] == 8 and move["copies"] == 4
    assert summary["generations"][2]["epsilon"] == summary["generations"][1]["epsilon"]
    assert summary["stop"]["reason"] == "generations"
    assert summary["generations"][0]["epsilon"] is None  # any finished setup
    # every run started: 6 a setup less those early rejection skipped
    assert summary["runs_spent"] == sum(6 * g["evaluated"] - g["runs_saved"]
                                        for g in summary["generations"])
    posterior = __import__("pandas").read_parquet(out / "posterior.parquet")
    assert len(posterior) == 4 and math.isclose(posterior.weight.sum(), 1.0, rel_tol=1e-12)
    assert (posterior.distance <= summary["posterior"]["epsilon"]).all()
    assert summary["best"]["distance"] == posterior.distance.min()
    # the paper's three and both baselines on every particle's setup, keyed by the particle
    runs, metadata = read_runs(out / "runs.parquet")
    assert len(runs) == 4 * 10 and set(runs.scenario) == set(posterior.key)
    # the search ran on the compiled twin, and 2 of the 4 particles' six runs again on Drake
    # (the least sample, drake_check.check_size) with nothing beyond tolerance
    assert set(runs.engine) == {"compiled"} and metadata["engine"] == "compiled"
    check = metadata["drake_check"]
    assert len(check["units"]) == 2 and check["values"] > 0 and check["beyond_tolerance"] == 0
    assert check["trajectories"]["runs"] == 2 * 6
    assert set(check["units"]) <= {f"particle {key}" for key in posterior.key}
    assert summary["provenance"]["engine"] == "compiled"
    assert summary["provenance"]["drake_check"] == check
    factors = summary["marginals"]["factors"]
    assert "sliding_slope" in factors and "direction_j6" in factors
    assert factors["sliding_slope"]["prior"]["low"] == 0.1  # infer.priors widened it
    claims = summary["claims"]
    assert {"paper/error_ranking", "versus/computed_torque/errors",
            "pairwise/hostsmc<esmc/rms_error_m/certain"} <= set(claims)
    for entry in claims.values():
        assert entry["probability"] is None or 0.0 <= entry["probability"] <= 1.0
    assert sorted(p.name for p in (out / "figures").iterdir()) == [
        "claims_as_epsilon_tightens.png", "epsilon_by_generation.png", "marginals.png"]
    assert not (out / "parts").exists()


@pytest.fixture(scope="module")
def without_early_rejection(study, tmp_path_factory, shared_cluster) -> Path:
    """The same tiny inference with --no-early-rejection: every run of every proposal to its
    end (tests/test_early_rejection.py compares it with `study`'s)."""
    params, _ = study
    out = tmp_path_factory.mktemp("infer-full") / "full"
    done = run_cli(*infer_args(params, out, *shared_cluster, "--no-early-rejection",
                               "--no-figures"))
    assert done.returncode == 0, done.stderr
    return out


@pytest.mark.slow  # two inferences on Dask (one the fixture's of the tests above)
def test_early_rejection_changes_nothing_but_the_cost(study, without_early_rejection) -> None:
    from tests.test_early_rejection import check_same_but_the_cost

    check_same_but_the_cost(study[1], without_early_rejection)


@pytest.mark.slow  # the inference with early rejection (the default)
def test_the_analysis_counts_the_runs_saved_and_tightens_the_claims(study) -> None:
    from tests.test_early_rejection import check_the_counts_and_the_tightening

    check_the_counts_and_the_tightening(study[1])


@pytest.mark.slow
def test_one_worker_sigint_then_resume_gives_the_same_posterior(study, tmp_path) -> None:
    """On 1 worker process, interrupted mid-generation 1 and resumed (on 1 worker again): the
    posterior bytes of the uninterrupted run on 2 workers — what a worker count and a resume
    leave the same, in one inference (each alone took a tiny inference of its own)."""
    params, reference = study
    out = tmp_path / "interrupted"

    def stopped(stderr: str) -> None:
        assert not (out / "posterior.parquet").exists()

    # generation 0's 4 setups and 2 of generation 1's first batch: mid-generation 1
    interrupt_then_resume(infer_args(params, out, "--workers", "1", "--no-figures"),
                          lambda: run_cli(*infer_args(params, out, "--workers", "1", "--resume",
                                                      "--no-figures")),
                          lambda: len(parts(out)), 6, "6 finished setups", stopped=stopped)
    same_posterior(out, reference)  # and without figures (--no-figures) the same files
    assert (reference / "figures").is_dir() and not (out / "figures").exists()


@pytest.mark.slow
def test_best_yaml_reruns_its_cells_through_stsmc_run(study, tmp_path) -> None:
    from stsmc.pipeline.analysis.metrics import run_metrics
    from stsmc.pipeline.io.logs import read_run_logs

    _, out = study
    summary = json.loads((out / "inference.json").read_text())
    logs = tmp_path / "logs"
    done = run_cli(STSMC, "run", "--params", out / "best.yaml", "--out", logs, "-q")
    assert done.returncode == 0, done.stderr
    params = yaml.safe_load((out / "best.yaml").read_text())
    found = 0
    for log in read_run_logs(logs):
        metrics = run_metrics(log, chattering_cutoff_hz=params["report"]["chattering_cutoff_hz"],
                              reaching_band=params["report"]["reaching_band"],
                              steady_state_from_s=params["report"]["steady_state_from_s"])
        controller, condition = log.metadata["controller"], log.metadata["condition"]
        for metric in ("rms_error_m", "average_error_m"):
            cell = summary["best"]["cells"][f"{metric}/{controller}/{condition}"]
            # the same runs on this machine (the logs' JSON floats read back exactly)
            assert metrics[metric] == pytest.approx(cell["ours"], rel=1e-12, abs=0)
            found += 1
    assert found == 12


@pytest.mark.slow
def test_analyse_only_remakes_the_same_files(study, tmp_path) -> None:
    import shutil

    params, reference = study
    copy = tmp_path / "copy"
    copy.mkdir()
    for name in ("history.db", "runs.parquet"):
        shutil.copy(reference / name, copy / name)
    done = run_cli(*infer_args(params, copy, "--analyse-only"))
    assert done.returncode == 0, done.stderr
    for name in POSTERIOR_FILES[:1] + POSTERIOR_FILES[2:]:
        assert (copy / name).read_bytes() == (reference / name).read_bytes(), name
    assert (copy / "figures" / "marginals.png").read_bytes() == (
        reference / "figures" / "marginals.png").read_bytes()


@pytest.mark.slow
def test_report_says_what_the_tables_imply(study, short_logs, tmp_path) -> None:
    params, out = study
    report = tmp_path / "report"
    done = run_cli(STSMC, "report", "-p", params, "--logs", short_logs, "--out", report,
                   "--inference", out / "inference.json", "--no-figures")  # report.md is read
    assert done.returncode == 0, done.stderr
    text = (report / "report.md").read_text()
    section = text[text.index("## What the paper's tables imply"):]
    summary = json.loads((out / "inference.json").read_text())
    assert f"**{summary['best']['distance']:.3f}**" in section
    assert "| (a) HOSTSMC < ESMC < TSMC: RMS and average error" in section
    assert "HOSTSMC < computed torque: RMS and average error" in section
    refused = run_cli(STSMC, "report", "-p", tiny_params(tmp_path, seed=99), "--logs", short_logs,
                      "--out", tmp_path / "other", "--inference", out / "inference.json")
    assert refused.returncode == 2 and "an inference of other parameters" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1


# --------------------------------------------------------------------------------- stsmc verify


def committed_results(out: Path, folder: Path) -> Path:
    """A results folder whose only study is the tiny inference `out` (a copy: a test may alter
    it)."""
    import shutil

    results = folder / "results"
    shutil.copytree(out, results / "inference")
    return results


def verify_args(params: Path, results: Path, *extra: str) -> list[str]:
    # the committed tolerances (results/tolerances.yaml): the errors' rtol 1e-3, atol 1e-9;
    # `extra` names the cluster (the session's shared one)
    return [str(STSMC), "verify", "-p", str(params), "--results", str(results), "--tolerances",
            str(REPO / "results" / "tolerances.yaml"), "--sweep", "0", "--tune", "0",
            "--calibration", "0", "--quiet", *extra]


def sampled_particles(results: Path, count: int) -> list[int]:
    import pandas as pd

    from stsmc.pipeline.studies.verification.units import sample_indices

    keys = sorted(int(k) for k in pd.read_parquet(results / "inference" / "runs.parquet")
                  ["scenario"].unique())
    return [keys[i] for i in sample_indices(0, "inference", count, len(keys))]


@pytest.mark.slow
def test_verify_finds_the_committed_inference_bit_identical(study, tmp_path,
                                                           shared_cluster) -> None:
    """`stsmc verify`'s inference unit: the default sample (2 of the 4 particles, seeded) run
    again on the inference's engine — each particle's six runs and its four baselines' — and
    its distance against the history's, then the analysis made again from copies of history.db
    and runs.parquet. The same code on the same machine: every value bit-identical (exact, no
    tolerance used)."""
    params, out = study
    results = committed_results(out, tmp_path)
    before = (results / "inference" / "history.db").read_bytes()
    files = sorted(p.relative_to(results) for p in results.rglob("*"))
    done = run_cli(*verify_args(params, results, *shared_cluster,
                                "--json", str(tmp_path / "verify.json")))
    assert done.returncode == 0, done.stdout + done.stderr
    assert "verify passed" in done.stdout
    reports = {r["study"]: r for r in json.loads((tmp_path / "verify.json").read_text())}
    assert set(reports) == {"inference", "inference analysis"}
    units = reports["inference"]
    assert units["units"] == [f"inference particle {k}" for k in sampled_particles(results, 2)]
    # 10 rows a particle (the paper's three and both baselines, both conditions), ≥ 40 columns
    assert units["values"] > 2 * 10 * 40 and units["identical"] == units["values"]
    analysis = reports["inference analysis"]
    assert analysis["units"] == ["inference.json", "posterior.parquet", "best.yaml"]
    assert analysis["values"] > 100 and analysis["identical"] == analysis["values"]
    assert "inference (computed at " in done.stdout and "every value bit-identical" in done.stdout
    # the committed history is read, never written, and nothing is left beside it (the
    # analysis is made from copies: its history holds pyabc's timestamps)
    assert (results / "inference" / "history.db").read_bytes() == before
    assert sorted(p.relative_to(results) for p in results.rglob("*")) == files


@pytest.mark.slow
def test_verify_names_a_changed_value_of_the_inference(study, tmp_path, shared_cluster) -> None:
    """One stored value of runs.parquet altered: HOSTSMC's uncertain RMS error of the sampled
    particle 1 % larger, ten times the committed tolerance (rtol 1e-3 + atol 1e-9). The unit's
    comparison names it in one line and exits 1 (the runs, `--units-only`); with the analyses,
    the inference's analysis refuses runs that no longer give the history's distance — one line
    naming the particle, exit 1."""
    from stsmc.pipeline.studies.infer.run import PARQUET_METADATA_KEY, RUNS_FILE, read_runs
    from stsmc.pipeline.studies.sweep.run import write_parquet

    params, out = study
    results = committed_results(out, tmp_path)
    [key] = sampled_particles(results, 1)
    path = results / "inference" / RUNS_FILE
    runs, metadata = read_runs(path)
    row = (runs["scenario"] == key) & (runs["controller"] == "hostsmc") & (
        runs["condition"] == "uncertain")
    assert row.sum() == 1
    committed = float(runs.loc[row, "rms_error_m"].iloc[0])
    runs.loc[row, "rms_error_m"] = committed * 1.01
    with path.open("wb") as stream:
        write_parquet(runs, stream, metadata, key=PARQUET_METADATA_KEY)

    done = run_cli(*verify_args(params, results, *shared_cluster,
                                "--inference", "1", "--units-only"))
    assert done.returncode == 1, done.stdout + done.stderr
    assert "inference (computed at " in done.stdout and "1 BEYOND TOLERANCE" in done.stdout
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 2 and "Traceback" not in done.stderr, lines
    assert lines[0].strip().startswith(
        f"inference particle {key}, {key}/hostsmc/uncertain, rms_error_m: committed "
        f"{committed * 1.01!r}, fresh {committed!r}, |difference| "), lines
    assert lines[1].startswith(f"error: verify: 1 values beyond tolerance, first in inference "
                               f"particle {key}: the committed results are stale"), lines
    assert "remove " in lines[1] and "then `make infer`" in lines[1]

    done = run_cli(*verify_args(params, results, *shared_cluster, "--inference", "1"))
    assert done.returncode == 1, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and f"particle {key}'s runs give distance" in lines[0], lines
    assert "not this inference's runs" in lines[0]


# --------------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("changes", "extra", "message"),
    [
        ({"population": 0}, (), "infer.population must be ≥ 1"),
        ({}, ("--population", "0"), "--population must be a positive number"),
        ({}, ("--fix", "alpha=3"), "infer.fixed.alpha: unknown factor"),
        ({"priors": {"alpha": {"distribution": "uniform", "low": 0, "high": 1}}}, (),
         "infer.priors.alpha: unknown factor"),
        ({"priors": {"sliding_slope": {"distribution": "log_uniform", "low": 5.0, "high": 5.0}}},
         (), "infer.priors.sliding_slope: the range is empty or inverted"),
        ({"priors": {"payload_mass": {"distribution": "uniform", "low": 3.0, "high": 1.0}}}, (),
         "infer.priors.payload_mass: the range is empty or inverted"),
        ({"priors": {"payload_mass": 2.0}}, (), "a prior is a distribution"),
        ({"fixed": {"control_period": 0.003}}, (), "infer.fixed.control_period: 0.003 is not one of"),
        ({"versus": ["tsmc"]}, (), "infer.versus: 'tsmc' is not a registered controller beside"),
        ({"budget": 5}, (), "unknown key 'infer.budget'"),
        ({}, ("--engine", "simulink"), "unknown engine 'simulink'"),
        ({}, ("--drake-check", "1"), "--drake-check must be at least 2"),
    ],
    ids=["population-0", "population-option-0", "unknown-fixed", "unknown-prior", "empty-range",
         "inverted-range", "prior-not-a-distribution", "fixed-not-a-choice", "versus-paper",
         "unknown-key", "unknown-engine", "drake-check-1"],
)
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, changes, extra, message) -> None:
    from typer.testing import CliRunner

    from stsmc.cli.main import app

    params = tiny_params(tmp_path, **changes)
    out = tmp_path / "out"
    done = CliRunner().invoke(app, ["infer", "-p", str(params), "--out", str(out), "-q", *extra])
    assert done.exit_code == 2 and isinstance(done.exception, SystemExit), done.output
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in done.output, done.output
    assert not out.exists()


def test_the_prior_widens_and_adds_factors_and_holds_others(tmp_path) -> None:
    """infer.priors replaces a factor's distribution (α from 0.1 1/s, Ts to 20 ms) and gives one
    the sweep holds fixed a distribution (reaching_time: then a dimension of the cube);
    infer.fixed holds one out of it; the sweep's own factors are untouched."""
    from stsmc.pipeline.config import load_params, prior_factors
    from stsmc.pipeline.studies.infer.run import dimensions, study_params

    params = load_params(tiny_params(tmp_path, priors={
        "sliding_slope": {"distribution": "log_uniform", "low": 0.1, "high": 50.0},
        "control_period": {"distribution": "choice", "values": [0.001, 0.02]},
        "reaching_time": {"distribution": "uniform", "low": 0.5, "high": 2.0}},
        fixed={"reference_family": "sinusoid"}))
    prior = prior_factors(params)
    assert (prior.sliding_slope.low, prior.control_period.values) == (0.1, (0.001, 0.02))
    assert params.sweep.factors.sliding_slope.low == 2.0 and not params.sweep.factors.reaching_time.varies
    study = study_params(params)
    names = dimensions(study)
    assert "reaching_time" in names and "reference_family" not in names
    assert study.sweep.factors.reaching_time.high == 2.0 and study.sweep.duration == TINY["duration"]
    assert names[-6:] == [f"direction_j{j}" for j in range(1, 7)]


def test_an_existing_history_is_refused_and_a_damaged_one_named(tmp_path) -> None:
    from typer.testing import CliRunner

    from stsmc.cli.main import app

    params = tiny_params(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "history.db").write_bytes(b"\x00garbage, not SQLite" * 64)
    refused = CliRunner().invoke(app, ["infer", "-p", str(params), "--out", str(out), "-q"])
    assert refused.exit_code == 2
    assert refused.stderr.strip().splitlines() == [
        f"error: {out / 'history.db'}: an inference is there already: run with --resume to go on "
        "with it, or delete it (or choose another --out) to start over"]
    for extra in (["--resume"], ["--analyse-only"]):
        damaged = CliRunner().invoke(app, ["infer", "-p", str(params), "--out", str(out), "-q",
                                           *extra])
        assert damaged.exit_code == 1 and isinstance(damaged.exception, SystemExit), damaged.output
        lines = damaged.stderr.strip().splitlines()
        assert len(lines) == 1 and "history.db: damaged, cannot be read" in lines[0], lines
        assert "delete it and the parts/ beside it to start over" in lines[0]
    # a readable SQLite file that is not an inference's history
    (out / "history.db").unlink()
    with sqlite3.connect(out / "history.db") as db:
        db.execute("CREATE TABLE other (x INTEGER)")
    other = CliRunner().invoke(app, ["infer", "-p", str(params), "--out", str(out), "-q",
                                     "--resume"])
    assert other.exit_code == 1 and "not a history of `stsmc infer`" in other.stderr
    assert len(other.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_the_table_is_stamped_with_the_code_it_ran_not_a_commit_made_meanwhile(
        monkeypatch, tmp_path, shared_cluster) -> None:
    """The source revision is read when the inference starts (as the tune's): a source commit
    made while its setups run (here: the revision changes once the first is done) must not
    stamp runs.parquet."""
    from stsmc.pipeline.config import load_params
    from stsmc.pipeline.io import provenance
    from stsmc.pipeline.studies.infer.run import RUNS_FILE, read_runs, run_inference

    current = {"revision": "the-code-it-ran"}
    monkeypatch.setattr(provenance, "source_revision", lambda: current["revision"])

    def progress(done: int, total: int) -> None:
        current["revision"] = "committed-meanwhile"

    params = load_params(tiny_params(tmp_path, max_generations=1))
    run_inference(params, out=tmp_path / "inference", scheduler=shared_cluster[1],
                  progress=progress, drake_check=2)
    assert current["revision"] == "committed-meanwhile"  # the setups did report progress
    _, metadata = read_runs(tmp_path / "inference" / RUNS_FILE)
    assert metadata["git_revision"] == "the-code-it-ran"
