"""The resample-move of the final population (`infer.moves`): ABC-MCMC at ε leaves the ABC
posterior invariant, on a case whose posterior is known exactly; its weights are multiplicities;
it is deterministic and runs once; a wrong kernel is caught by the same checks."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from scipy.special import ndtr

from tests.test_infer import core_settings, distance_model, stored_populations


def _truncated_uniform_checks(x: np.ndarray, w: np.ndarray, low: float, high: float) -> list[str]:
    """What differs from U(low, high): the weighted mean and variance beyond 4 Monte Carlo
    standard errors at n_eff (a 6·10⁻⁵ chance each by chance), the weighted KS distance beyond
    2 × 1.36/√n_eff (the 95 % value doubled for the copies' dependence through the moves)."""
    n_eff = w.sum() ** 2 / np.square(w).sum()
    w = w / w.sum()
    mean, variance = (low + high) / 2, (high - low) ** 2 / 12
    found_mean = float(np.sum(w * x))
    found_variance = float(np.sum(w * (x - found_mean) ** 2))
    problems = []
    if abs(found_mean - mean) >= 4 * math.sqrt(variance / n_eff):
        problems.append(f"mean {found_mean:.4f} vs {mean:.4f}")
    if abs(found_variance - variance) >= 4 * math.sqrt((high - low) ** 4 / 180 / n_eff):
        problems.append(f"variance {found_variance:.5f} vs {variance:.5f}")
    order = np.argsort(x)
    ks = float(np.max(np.abs(np.cumsum(w[order]) - (x[order] - low) / (high - low))))
    if ks >= 2 * 1.36 / math.sqrt(n_eff):
        problems.append(f"KS {ks:.3f}")
    return problems


def _moved_case(tmp_path, **moves):
    """The exact case of test_infer (prior U(0, 1), distance |θ − 0.05|): 3 generations of 200,
    then the resample-move at the last ε."""
    from stsmc.pipeline.studies.infer.abc_smc import run_abc
    from stsmc.pipeline.studies.infer.moves import MoveSettings

    settings = core_settings(moves=MoveSettings(**{"sweeps": 30, "share": 0.99, "step": 1.0,
                                                   **moves}))
    path = tmp_path / "h.db"
    outcome = run_abc(["x"], settings, distance_model(0.05), path, {"case": 1})
    return outcome, path


def test_the_moves_keep_the_exact_posterior_and_restore_the_weights(tmp_path) -> None:
    from stsmc.pipeline.studies.infer.history import move_records
    from stsmc.pipeline.studies.infer.weighted import effective_size

    outcome, path = _moved_case(tmp_path)
    assert outcome.stop == "generations" and [g.t for g in outcome.generations] == [0, 1, 2, 3]
    populations = stored_populations(path)
    last, moved = ([p for p in populations if p[0] == t] for t in (2, 3))
    epsilon = last[0][1]
    assert moved[0][1] == epsilon  # the moves keep the population's ε
    x = ndtr(np.array([dict(p[4])["x"] for p in moved]))
    w = np.array([p[5] for p in moved])
    assert np.all(np.abs(x - 0.05) <= epsilon)
    assert _truncated_uniform_checks(x, w, 0.0, 0.05 + epsilon) == []
    record = move_records(path)[3]
    # Drovandi & Pettitt's criterion reached: ≥ 99 % of the copies moved, so few duplicates
    assert record["moved_share"] >= 0.99 and record["sweeps"] < 30
    # the weights are multiplicities of 200 copies: n_eff counts the distinct particles
    assert np.allclose(w * 200, np.round(w * 200), atol=1e-9)
    assert effective_size(w) >= 0.95 * 200
    # the keys: an unmoved copy keeps its ancestor's, a moved one its proposal's (generation 3)
    keys = [p[3] for p in moved]
    assert len(set(keys)) == len(keys) and sum(k >= 3 * 10_000_000 for k in keys) >= 0.99 * len(keys)


def test_a_wrong_move_is_caught(tmp_path, monkeypatch) -> None:
    """The same checks fail when the Metropolis–Hastings ratio leaves out the prior (a kernel
    whose invariant law is then uniform in the probit coordinate z, not in θ = Φ(z))."""
    from stsmc.pipeline.studies.infer import moves

    original = moves.rejuvenate

    def without_prior(points, *args, **kwargs):
        # z² scaled to nothing: the prior ratio φ(z')/φ(z) is then 1 for every proposal
        scale = 1e-9
        evaluate = kwargs["evaluate"]
        kwargs["evaluate"] = lambda batch: evaluate([(k, z / scale) for k, z in batch])
        result = original(points * scale, *args, **kwargs)
        return moves.MovedPopulation(**{**result.__dict__, "points": result.points / scale})

    monkeypatch.setattr("stsmc.pipeline.studies.infer.abc_smc.rejuvenate", without_prior)
    _, path = _moved_case(tmp_path, sweeps=60)
    moved = [p for p in stored_populations(path) if p[0] == 3]
    epsilon = moved[0][1]
    x = ndtr(np.array([dict(p[4])["x"] for p in moved]))
    w = np.array([p[5] for p in moved])
    assert _truncated_uniform_checks(x, w, 0.0, 0.05 + epsilon) != []


def test_the_moves_are_deterministic_and_run_once(tmp_path) -> None:
    """The same seed, in one go or resumed, and the same again: the same bytes; a resume of a
    moved history does not move it again."""
    from stsmc.pipeline.studies.infer.abc_smc import run_abc
    from stsmc.pipeline.studies.infer.generations import generation_walls
    from stsmc.pipeline.studies.infer.history import sessions
    from stsmc.pipeline.studies.infer.moves import MoveSettings
    from stsmc.pipeline.studies.infer.posterior import open_history

    _, path = _moved_case(tmp_path)
    (tmp_path / "b").mkdir()
    _, again = _moved_case(tmp_path / "b")
    assert stored_populations(path) == stored_populations(again)
    # resumed: 3 generations without moves, then a resume with them
    (tmp_path / "c").mkdir()
    run_abc(["x"], core_settings(), distance_model(0.05), tmp_path / "c" / "h.db", {"case": 1})
    settings = core_settings(moves=MoveSettings(sweeps=30, share=0.99, step=1.0))
    resumed = tmp_path / "c" / "h.db"
    before = sessions(resumed)
    time.sleep(1.5)  # a gap between the last generation and the session that moves it
    run_abc(["x"], settings, distance_model(0.05), resumed, {"case": 1}, resume=True)
    assert stored_populations(resumed) == stored_populations(path)
    # the session that only moves is recorded: the move's wall time starts there, not at the
    # last generation's end (a gap of 1.5 s here, a day for the committed inference's move)
    assert len(sessions(resumed)) == len(before) + 1
    walls = generation_walls(open_history(resumed), sessions(resumed))
    assert walls[3] < 1.0, walls
    run_abc(["x"], settings, distance_model(0.05), path, {"case": 1}, resume=True)
    assert stored_populations(path) == stored_populations(again)


@pytest.mark.parametrize(("weights", "expected"), [
    ([0.5, 0.5], [0, 0, 1, 1]),
    ([1.0, 0.0, 0.0], [0, 0, 0, 0]),
    ([0.25, 0.25, 0.25, 0.25], [0, 1, 2, 3]),
])
def test_systematic_resampling_keeps_each_count_within_one(weights, expected) -> None:
    from stsmc.pipeline.studies.infer.moves import systematic_resample

    rng = np.random.default_rng(0)
    assert systematic_resample(np.array(weights), 4, rng).tolist() == expected
    w = rng.random(50)
    counts = np.bincount(systematic_resample(w, 1000, rng), minlength=50)
    assert np.all(np.abs(counts - 1000 * w / w.sum()) < 1.0)


def test_the_generations_table_shows_the_move(tmp_path) -> None:
    """The move generation's row: its proposals are sweeps × copies (pyabc counts only the
    simulated ones), its acceptance the accepted moves of them, its n_eff by multiplicity; the
    report says whether the moved share reached its target."""
    from stsmc.pipeline.studies.infer.generations import generation_table
    from stsmc.pipeline.studies.infer.history import (
        evaluation_records,
        generation_records,
        move_records,
    )
    from stsmc.pipeline.studies.infer.markdown import move_text
    from stsmc.pipeline.studies.infer.posterior import open_history
    from stsmc.pipeline.studies.infer.tables import generation_label

    _, path = _moved_case(tmp_path)
    moves = move_records(path)
    table = generation_table(open_history(path), generation_records(path),
                             evaluation_records(path), (), moves)
    before, row = table[-2], table[-1]
    move = moves[3]
    assert "move" not in before and row["move"] == move
    assert row["proposed"] == move["sweeps"] * 200 == move["proposals"]
    assert row["evaluated"] == move["simulated"] < row["proposed"]
    # exact: both are counts' ratios
    assert row["acceptance_rate"] == move["accepted"] / move["proposals"]
    assert row["n_eff"] == pytest.approx(move["effective_size"], rel=1e-12)  # float sums
    assert row["epsilon"] == before["epsilon"]
    assert generation_label(row) == "3 (resample-move)" and generation_label(before) == "2"
    text = move_text(move, before["n_eff"])
    assert "(the target, 99 %)" in text and f"{move['particles']} distinct particles" in text
    short = move_text({**move, "moved_share": 0.5}, before["n_eff"])
    assert "short of the target 99 %, at the cap of 30 sweeps" in short
