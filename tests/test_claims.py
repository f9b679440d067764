"""The paper's claims over a sweep (pipeline/studies/: claims, factors, tables, figures, markdown) on hand-made tables: intervals
and bootstrap against known values, claim logic (ties, a diverged run, a missing controller,
an error run, a non-finite value), what decides a claim, and the distance to the paper."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stsmc.pipeline.analysis import paper
from stsmc.pipeline.analysis.metrics import metrics_json_text
from stsmc.pipeline.interfaces import CONDITION_NAMES, CONTROLLER_NAMES
from stsmc.pipeline.report.figures import save_figure
from stsmc.pipeline.studies.sweep.claims import PAIRS, clopper_pearson, share_of
from stsmc.pipeline.studies.sweep.factors import (
    DUMMY_FACTOR,
    KS_EXACT_MAX_N,
    analyse_sweep,
    dummy_values,
    ks_of_binary,
    noise_floor,
    pawn_of_binary,
    slice_count,
)
from stsmc.pipeline.studies.sweep.figures import (
    ClaimFigures,
    claim_figure,
    edge_labels,
    overlapping_texts,
    sensitivity_map,
    write_sweep_figures,
)
from stsmc.pipeline.studies.sweep.markdown import sweep_section_markdown, sweep_verdict
from stsmc.pipeline.studies.sweep.ratios import median_interval
from stsmc.pipeline.studies.sweep.table import CLAIM_METRICS, SweepTableError, sweep_table
from stsmc.pipeline.studies.sweep.tables import claims_document

SEED = 7
# Errors and chattering per controller where every claim holds: HOSTSMC < ESMC < TSMC, and
# HOSTSMC +1 % when uncertain (within the 5 % of "nearly insensitive"), the others +20 %.
GOOD = {"hostsmc": 1.0, "esmc": 2.0, "tsmc": 3.0}
UNCERTAIN = {"hostsmc": 1.01, "esmc": 1.2, "tsmc": 1.2}
FACTOR_SPECS = {
    "initial_error": {"distribution": "log_uniform", "low": 0.01, "high": 1.0},
    "control_period": {"distribution": "choice", "values": [0.0005, 0.001, 0.002]},
    "noise_std": 0.0,  # fixed: not a factor of the analysis
}


def scenario_rows(index, *, values=None, status=None, drop=(), factors=None):
    """The six runs of scenario `index`: GOOD values unless `values[(c, k)]` overrides some,
    `status[(c, k)]` marks a run, `drop` leaves runs out of the table."""
    factors = {"initial_error": 0.1, "control_period": 0.001, "noise_std": 0.0, **(factors or {})}
    rows = []
    for controller in CONTROLLER_NAMES:
        for condition in CONDITION_NAMES:
            key = (controller, condition)
            if key in drop:
                continue
            scale = GOOD[controller] * (UNCERTAIN[controller] if condition == "uncertain" else 1)
            metrics = dict.fromkeys(CLAIM_METRICS, scale)
            metrics.update((values or {}).get(key, {}))
            rows.append({
                "scenario": index, "controller": controller, "condition": condition,
                "status": (status or {}).get(key, "ok"), "message": "", "sweep_seed": SEED,
                **factors, **metrics, "package_version": "0.1.0", "git_revision": "abc",
                "sweep_hash": "hash",
            })  # fmt: skip
    return rows


def make_table(*scenarios: list[dict]):
    frame = pd.DataFrame([row for rows in scenarios for row in rows])
    metadata = {"factors": list(FACTOR_SPECS), "sweep": {"factors": FACTOR_SPECS, "duration": 2.0}}
    return sweep_table(frame, metadata, Path("hand-made.parquet"))


def analysis_of(*scenarios):
    return analyse_sweep(make_table(*scenarios), steady_state_from_s=1.0)


def shares(analysis) -> dict[str, tuple[int, int]]:
    return {r.claim.name: (r.share.k, r.share.n) for r in analysis.results}


# --------------------------------------------------------------------------------- intervals


def test_clopper_pearson_against_closed_forms_and_published_values():
    # k = 0 and k = n have closed forms: upper = 1 − (α/2)^(1/n), lower = (α/2)^(1/n).
    # scipy computes them from beta quantiles in double precision: 1e-12 is ~1000 ulp.
    assert clopper_pearson(0, 10) == (0.0, pytest.approx(1 - 0.025 ** (1 / 10), abs=1e-12))
    assert clopper_pearson(10, 10) == (pytest.approx(0.025 ** (1 / 10), abs=1e-12), 1.0)
    # k = n/2: R's binom.test(5, 10) prints [0.1870860, 0.8129140] (7 digits: tolerance half
    # a unit of the last printed digit), symmetric about ½ to double precision.
    low, high = clopper_pearson(5, 10)
    assert low == pytest.approx(0.1870860, abs=5e-8)
    assert high == pytest.approx(0.8129140, abs=5e-8)
    assert low + high == pytest.approx(1.0, abs=1e-12)
    # method §7: at N = 100 the exact interval around ½ is ≈ ±10 % (R: [0.3983, 0.6017]).
    low, high = clopper_pearson(50, 100)
    assert (low, high) == (pytest.approx(0.3983, abs=5e-5), pytest.approx(0.6017, abs=5e-5))


def test_share_without_usable_scenarios_has_no_interval():
    share = share_of({0: None, 1: None}, {"diverged": 2})
    assert (share.k, share.n, share.share, share.ci95) == (0, 0, None, None)
    assert share.scenarios == 2


def test_bootstrap_median_is_deterministic_and_known():
    data = list(np.random.default_rng(1).normal(size=40))
    first, second = median_interval(data, SEED), median_interval(data, SEED)
    assert first == second  # same data and seed: bit-identical (no global RNG)
    assert first[0] == float(np.median(data))
    # 1, 2, …, 101: median 51. The percentile interval of a median of n = 101 is close to the
    # order statistics n/2 ± 1.96·√n/2 ≈ 51 ± 10; ±3 covers bootstrap noise and discreteness.
    median, (low, high) = median_interval(list(range(1, 102)), SEED)
    assert median == 51.0
    assert low == pytest.approx(41, abs=3) and high == pytest.approx(61, abs=3)
    # identical values: every resample's median is that value, exactly
    assert median_interval([0.5] * 9, SEED) == (0.5, (0.5, 0.5))
    assert median_interval([0.5], SEED) == (0.5, None)


# --------------------------------------------------------------------------------- claim logic


def test_every_claim_holds_where_the_table_was_built_to_satisfy_them():
    found = shares(analysis_of(scenario_rows(0), scenario_rows(1)))
    assert len(found) == 74  # 37 claims, whole run and t ≥ T₀
    assert set(found.values()) == {(2, 2)}


def test_a_tie_refutes_the_ranking_and_only_the_tied_pair():
    tie = {("hostsmc", "certain"): {"rms_error_m": GOOD["esmc"]}}  # HOSTSMC = ESMC
    found = shares(analysis_of(scenario_rows(0, values=tie)))
    assert found["ranking/rms_error_m/certain"] == (0, 1)
    assert found["pairwise/hostsmc<esmc/rms_error_m/certain"] == (0, 1)
    assert found["pairwise/hostsmc<tsmc/rms_error_m/certain"] == (1, 1)
    assert found["pairwise/esmc<tsmc/rms_error_m/certain"] == (1, 1)
    assert found["ranking/rms_error_m/uncertain"] == (1, 1)
    assert found["paper/error_ranking"] == (0, 1)
    assert found["paper/error_ranking/steady"] == (1, 1)  # the tie is in the whole-run value


def test_a_diverged_run_counts_as_infinitely_bad_and_its_metrics_are_never_used():
    # The one rule (single run, sweep, tune): a diverged run is worse than any finished one,
    # +∞ on every metric, whatever its (truncated) metrics say: here small values that would
    # otherwise make HOSTSMC look best
    broken = {("hostsmc", "uncertain"): dict.fromkeys(CLAIM_METRICS, 1e-9)}
    diverged = {("hostsmc", "uncertain"): "diverged"}
    analysis = analysis_of(scenario_rows(0), scenario_rows(1, values=broken, status=diverged))
    found = shares(analysis)
    assert found["ranking/rms_error_m/certain"] == (2, 2)  # does not need the diverged run
    assert found["pairwise/esmc<tsmc/rms_error_m/uncertain"] == (2, 2)
    assert found["ranking/rms_error_m/uncertain"] == (1, 2)  # HOSTSMC ranks last there
    assert found["insensitivity/hostsmc/rms_error_m"] == (1, 2)  # +∞ is not insensitive
    excluded = analysis.result("ranking/rms_error_m/uncertain").share.excluded
    assert excluded == {"error": 0, "diverged": 0, "missing_run": 0, "no_finite_value": 0}
    assert analysis.statuses["hostsmc/uncertain"] == {"ok": 1, "diverged": 1, "error": 0}
    ratio = next(r for r in analysis.ratios if r.name == "hostsmc/uncertain/certain/rms_error_m")
    assert sorted(ratio.values) == [0]  # the diverged scenario has no ratio either


def test_a_missing_controller_an_error_run_and_a_nan_each_have_their_reason():
    no_esmc = scenario_rows(0, drop=(("esmc", "certain"), ("esmc", "uncertain")))
    errors = {(c, k): "error" for c in CONTROLLER_NAMES for k in CONDITION_NAMES}
    nan = {("tsmc", "certain"): {"rms_error_m": math.nan}}
    analysis = analysis_of(no_esmc, scenario_rows(1, status=errors), scenario_rows(2, values=nan))
    ranking = analysis.result("ranking/rms_error_m/certain").share
    assert (ranking.k, ranking.n) == (0, 0)
    assert ranking.excluded == {"error": 1, "diverged": 0, "missing_run": 1, "no_finite_value": 1}
    pair = analysis.result("pairwise/hostsmc<tsmc/rms_error_m/certain").share
    assert (pair.k, pair.n) == (1, 1)  # scenario 0 has both, scenario 2's TSMC value is NaN
    insensitive = analysis.result("insensitivity/hostsmc/rms_error_m").share
    assert (insensitive.k, insensitive.n) == (2, 2)  # needs HOSTSMC only


def test_the_ranking_holds_exactly_where_all_three_pairs_hold():
    rng = np.random.default_rng(3)
    scenarios = []
    for index in range(40):  # random errors: every order of the three controllers occurs
        values = {(c, k): {"rms_error_m": float(rng.uniform(1, 4))}
                  for c in CONTROLLER_NAMES for k in CONDITION_NAMES}
        scenarios.append(scenario_rows(index, values=values))
    analysis = analysis_of(*scenarios)
    for condition in CONDITION_NAMES:
        ranking = analysis.result(f"ranking/rms_error_m/{condition}").decisions
        pairs = [analysis.result(f"pairwise/{a}<{b}/rms_error_m/{condition}").decisions
                 for a, b in PAIRS]
        assert ranking == {i: all(p[i] for p in pairs) for i in ranking}
        assert 0 < sum(ranking.values()) < len(ranking)  # both outcomes occur


def test_a_table_without_a_needed_column_or_with_duplicate_rows_is_refused():
    frame = pd.DataFrame(scenario_rows(0)).drop(columns=["rms_error_m"])
    metadata = {"factors": list(FACTOR_SPECS), "sweep": {"factors": FACTOR_SPECS}}
    with pytest.raises(SweepTableError, match="no column rms_error_m"):
        sweep_table(frame, metadata, Path("t.parquet"))
    doubled = pd.DataFrame(scenario_rows(0) + scenario_rows(0))
    with pytest.raises(SweepTableError, match="two rows of scenario 0"):
        sweep_table(doubled, metadata, Path("t.parquet"))


# --------------------------------------------------------------------------------- what decides


def test_the_deciding_factor_is_found_from_the_bins():
    # 32 scenarios, initial error log-spaced over 0.01–1 rad; HOSTSMC beats ESMC (certain, RMS)
    # only below 0.1 rad, the first 16; Ts cycles through its values regardless of the outcome.
    scenarios = []
    for index in range(32):
        error = 10 ** (-2 + 2 * (index + 0.5) / 32)
        worse = {} if index < 16 else {("hostsmc", "certain"): {"rms_error_m": 5.0}}
        factors = {"initial_error": error, "control_period": [0.0005, 0.001, 0.002][index % 3]}
        scenarios.append(scenario_rows(index, values=worse, factors=factors))
    analysis = analysis_of(*scenarios)
    decided = analysis.factors["pairwise/hostsmc<esmc/rms_error_m/certain"]
    effects = {e.factor: e for e in decided.effects}
    assert set(effects) == {"initial_error", "control_period"}  # the fixed factor is left out
    assert slice_count(32) == 2
    # two pure slices of a 50 % claim: each slice's KS distance is |1 − ½| = |0 − ½| = ½, exact
    # in binary floating point
    assert effects["initial_error"].pawn_median == 0.5
    assert [(b.k, b.n) for b in effects["initial_error"].bins] == [(16, 16), (0, 16)]
    assert [b.n for b in effects["control_period"].bins] == [11, 11, 10]
    assert effects["control_period"].pawn_median < 0.1  # ≈ |6/11 − ½|: Ts does not decide it
    assert decided.dummy.factor == DUMMY_FACTOR and len(decided.dummy.bins) == 2
    assert effects["initial_error"].pawn_median > decided.dummy.pawn_median  # above the floor
    assert decided.standing_out[0].factor == "initial_error"
    assert decided.sentence.startswith("depends most on initial_error")
    assert "100 % (16/16) with initial_error in [0.0107" in decided.sentence
    assert "0 % (0/16) with initial_error in [0.1" in decided.sentence
    assert "overlap" not in decided.sentence  # [79, 100] % vs [0, 21] %: resolved
    always = analysis.factors["pairwise/esmc<tsmc/rms_error_m/certain"]
    assert always.sentence == ("holds in every usable scenario (32/32): no factor changes it "
                               "here")


# ------------------------------------------------------------- PAWN: the twin of SALib's

# pawn_of_binary and ks_of_binary are SALib's PAWN and scipy's ks_2samp statistic in closed form
# for a 0/1 outcome: equal, not close (atol = rtol = 0), since they stand in for the libraries


def binary_cases(n: int, count: int):
    """Seeded (x, y): continuous or tied factor values (SALib's empty slices), shares 2–98 %."""
    rng = np.random.default_rng(np.random.SeedSequence(39, spawn_key=(n,)))
    for trial in range(count):
        x = rng.random(n) if trial % 3 else rng.integers(0, 1 + trial % 7, n).astype(float)
        y = (rng.random(n) < rng.uniform(0.02, 0.98)).astype(int)
        if x.min() < x.max() and y.min() < y.max():
            yield trial, x, y


def salib_loop(x: np.ndarray, y: np.ndarray, slices: int) -> tuple[float, float]:
    """SALib.analyze.pawn's loop as it is written (one ks_2samp per slice), on the S + 1
    quantile levels it reads (SALib itself asks numpy for all of its arange's, which at S = 6
    and 9 include one above 1: a ValueError)."""
    from scipy.stats import ks_2samp

    levels = np.arange(0, 1 + 1 / slices, 1 / slices)[:slices + 1]
    edges = np.nanquantile(x, levels)
    distances = np.full(slices, np.nan)
    for s in range(slices):
        inside = y[(x >= edges[s]) & (x < edges[s + 1])]
        if len(inside):
            distances[s] = ks_2samp(inside, y).statistic
    return float(np.nanmedian(distances)), float(np.nanmax(distances))


@pytest.mark.parametrize("n", [3, 17, 37, 100, 128, 150, 512])  # 100, 150: S = 6, 9 in the sweep
def test_pawn_of_a_binary_outcome_is_salibs_bit_for_bit(n):
    from SALib.analyze import pawn

    checked = 0
    for trial, x, y in binary_cases(n, 24):
        slices = int(2 + trial % 9) if n >= 17 else 2
        expected = salib_loop(x, y, slices)
        assert pawn_of_binary(x, y, slices) == expected, (n, trial, slices)
        if slices not in (6, 9):  # and SALib's own call, where it runs
            problem = {"num_vars": 1, "names": ["x"],
                       "bounds": [[float(x.min()), float(x.max())]]}
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # its nanmean of empty slices
                result = pawn.analyze(problem, x[:, None], y.astype(float), S=slices)
            assert expected == (float(result["median"][0]), float(result["maximum"][0]))
        checked += 1
    assert checked >= 12


def test_a_claim_of_96_to_111_or_144_to_159_usable_scenarios_has_its_pawn():
    # slice_count gives S = 6 and 9 there, where SALib 1.6's own call raises
    from SALib.analyze import pawn

    for n in (96, 111, 144, 159):
        _, x, y = next(binary_cases(n, 3))
        slices = slice_count(n)
        assert slices in (6, 9)
        problem = {"num_vars": 1, "names": ["x"], "bounds": [[0.0, 1.0]]}
        with pytest.raises(ValueError, match="Quantiles must be in the range"):
            pawn.analyze(problem, x[:, None], y.astype(float), S=slices)
        median, largest = pawn_of_binary(x, y, slices)
        assert 0.0 <= median <= largest <= 1.0


@pytest.mark.parametrize("n", [2, 51, 512, KS_EXACT_MAX_N + 1])  # the last: scipy's asymptotic mode
def test_ks_of_a_binary_subsample_is_scipys_bit_for_bit(n):
    from scipy.stats import ks_2samp

    for trial, _, y in binary_cases(n, 6 if n > KS_EXACT_MAX_N else 24):
        rng = np.random.default_rng(trial)
        for size in sorted({1, max(1, n // 7), max(1, n // 2), n}):
            part = y[rng.permutation(n)[:size]]
            expected = float(ks_2samp(part, y).statistic)
            found = ks_of_binary(np.array([(part == 0).sum()]), np.array([size]),
                                 int((y == 0).sum()), n)
            assert float(found[0]) == expected, (n, trial, size)


# --------------------------------------------------------------------------------- noise floor

# The dummy's bound: at N = 128 (8 slices of m = 16) its PAWN median stays below twice the
# chance distance of one slice, 2·sqrt(p(1 − p)/m), p the claim's share — at most 0.25, at
# p = ½. A slice's |share − p| has standard deviation ≈ sqrt(p(1 − p)/m); the median of 8
# exceeds 2 of them only if ≈ 4 slices do at once (each ≈ 5 %: ≈ 1e-4 together). These 600
# seeded random claims come to at most 0.68 of the bound, 0.34 on average.
FLOOR_SCENARIOS = 128


def random_decisions(trial: int, share: float) -> dict[int, bool]:
    rng = np.random.default_rng(np.random.SeedSequence(2020, spawn_key=(trial,)))
    return {i: bool(v) for i, v in enumerate(rng.random(FLOOR_SCENARIOS) < share)}


@pytest.mark.parametrize("share", [0.05, 0.2, 0.5])
def test_a_dummy_factors_pawn_on_random_claims_stays_below_twice_the_chance_level(share):
    floors, chance = [], []
    for trial in range(200):
        decisions = random_decisions(trial, share)
        p = sum(decisions.values()) / FLOOR_SCENARIOS
        if p in (0.0, 1.0):
            continue
        dummy = noise_floor(decisions, seed=trial)
        assert [b.n for b in dummy.bins] == [16] * slice_count(FLOOR_SCENARIOS) == [16] * 8
        level = math.sqrt(p * (1 - p) / 16)  # chance distance of a slice of 16
        assert dummy.pawn_median <= 2 * level <= 0.25, (trial, p)
        floors.append(dummy.pawn_median)
        chance.append(level)
    # and it is a floor, not a ceiling: typically ≈ 0.67 of the chance level (|N(0, σ)|'s median)
    assert 0.4 < np.mean(floors) / np.mean(chance) < 1.0


def test_the_dummy_is_drawn_per_scenario_from_the_seed_alone():
    everything = dummy_values(range(128), seed=2018)
    assert np.array_equal(dummy_values(range(128), seed=2018), everything)  # run to run
    assert np.array_equal(dummy_values([5, 99, 3], seed=2018), everything[[5, 99, 3]])
    assert not np.array_equal(dummy_values(range(128), seed=2019), everything)
    assert 0.0 <= everything.min() and everything.max() < 1.0
    decisions = random_decisions(0, 0.5)
    assert noise_floor(decisions, 2018) == noise_floor(dict(reversed(decisions.items())), 2018)


def test_no_factor_is_named_when_none_exceeds_the_noise_floor():
    # 32 scenarios, the claim true in every third; the initial error ordered as the dummy
    # itself (so sliced alike: the same PAWN, a tie, which is noise), Ts one value (PAWN 0)
    dummy = dummy_values(range(32), SEED)
    scenarios = []
    for index in range(32):
        worse = {} if index % 3 == 0 else {("hostsmc", "certain"): {"rms_error_m": 5.0}}
        factors = {"initial_error": 0.01 + 0.9 * dummy[index], "control_period": 0.001}
        scenarios.append(scenario_rows(index, values=worse, factors=factors))
    found = analysis_of(*scenarios).factors["pairwise/hostsmc<esmc/rms_error_m/certain"]
    effects = {e.factor: e for e in found.effects}
    assert effects["initial_error"].pawn_median == found.dummy.pawn_median > 0.0
    assert effects["control_period"].pawn_median == 0.0
    assert found.standing_out == []
    assert found.sentence.startswith("no factor stands out at this N: the largest PAWN median "
                                     "(initial_error, ")


# --------------------------------------------------------------------------------- figures


def test_bin_edges_read_to_two_significant_digits_unless_neighbours_would_coincide():
    assert edge_labels([0.0101, 0.0183, 0.0322, 0.0565, 0.1, 0.99]) == [
        "0.01", "0.018", "0.032", "0.057", "0.1", "0.99"]
    assert edge_labels([0.803, 1.17, 1.24, 1.3]) == ["0.8", "1.17", "1.24", "1.3"]
    assert edge_labels([2.03, 19.6, 49.9, 123.4]) == ["2", "20", "50", "120"]


def sweep_like_analysis(count: int = 128):
    """`count` scenarios (128) over the sweep's own factors (params.yaml's ranges and values), the
    paper's three controllers with random errors: HOSTSMC's 3× when the initial error is large."""
    from stsmc.pipeline.config import load_params

    specs = {name: spec for name, spec in
             load_params(Path(__file__).parents[1] / "params.yaml").to_dict()["sweep"]["factors"]
             .items() if isinstance(spec, dict) and name not in ADDED_ONLY}
    rng = np.random.default_rng(28)
    scenarios = []
    for index in range(count):
        factors = {}
        for name, spec in specs.items():
            if spec["distribution"] == "choice":
                factors[name] = spec["values"][int(rng.integers(len(spec["values"])))]
            elif spec["distribution"] == "log_uniform":
                factors[name] = float(np.exp(rng.uniform(np.log(spec["low"]),
                                                         np.log(spec["high"]))))
            else:
                factors[name] = float(rng.uniform(spec["low"], spec["high"]))
        values = {(c, k): {m: float(GOOD[c] * rng.lognormal(0.0, 0.5)) for m in CLAIM_METRICS}
                  for c in CONTROLLER_NAMES for k in CONDITION_NAMES}
        if factors["initial_error"] > 0.1:
            values[("hostsmc", "certain")] = {m: 3 * v for m, v in
                                              values[("hostsmc", "certain")].items()}
        rows = scenario_rows(index, values=values, factors=factors)
        scenarios.append(rows)
    frame = pd.DataFrame([row for rows in scenarios for row in rows])
    metadata = {"factors": list(specs), "sweep": {"factors": specs, "duration": 2.0}}
    return analyse_sweep(sweep_table(frame, metadata, Path("like-the-sweep.parquet")),
                         steady_state_from_s=1.0)


ADDED_ONLY = ("computed_torque_bandwidth", "boundary_layer_gain_margin", "boundary_layer_width")


@pytest.mark.slow  # two 23-panel claim figures and a map, every text box measured
def test_no_text_of_a_claim_figure_or_the_map_overlaps_another():
    import matplotlib.style

    analysis = sweep_like_analysis()
    with matplotlib.style.context("default"):
        for name in ("paper/error_ranking", "ranking/rms_error_m/certain"):
            factors = analysis.factors[name]
            assert len(factors.effects) == 22  # the paper's factors, and the dummy drawn last
            figure = claim_figure(analysis.result(name), factors)
            assert overlapping_texts(figure) == [], name
            labels = [t.get_text() for axis in figure.axes for t in axis.get_xticklabels()]
            assert not any("n=" in label or "[" in label for label in labels)  # edges, no n
            titles = [axis.get_title() for axis in figure.axes if axis.get_visible()]
            assert len(titles) == 23 and titles[-1].startswith("dummy: no run uses it")
            assert all(title.count("per bin") == 1 for title in titles)  # n once per panel
            legend = [t.get_text() for t in figure.legends[0].get_texts()]
            assert sum(text.startswith("holds overall") for text in legend) == 1  # labelled once
        chosen = [r for r in analysis.results if not r.claim.steady_state]
        figure = sensitivity_map(chosen, analysis, "What decides each claim (whole run)")
        assert overlapping_texts(figure) == []
        assert figure.axes[0].get_xticklabels()[-1].get_text() == "dummy (noise floor)"


@pytest.mark.slow  # five 23-panel figures
def test_a_claim_figure_drawn_into_the_shared_one_is_the_figure_drawn_alone(tmp_path):
    # write_sweep_figures draws every claim into one ClaimFigures: a claim's PNG must not depend
    # on the claims before it — here 8 bins per numeric factor, then 2 (40 scenarios), then 8
    import matplotlib.style

    many, few = sweep_like_analysis(), sweep_like_analysis(40)
    sequence = [(many, "paper/error_ranking"), (few, "ranking/rms_error_m/certain"),
                (many, "ranking/rms_error_m/certain")]
    shared = ClaimFigures()
    with matplotlib.style.context("default"):
        for index, (analysis, name) in enumerate(sequence):
            result, factors = analysis.result(name), analysis.factors[name]
            save_figure(shared.figure(result, factors), tmp_path / f"shared-{index}.png")
            if index:  # the first is drawn into a new grid: claim_figure's own making
                save_figure(claim_figure(result, factors), tmp_path / f"alone-{index}.png")
                assert ((tmp_path / f"alone-{index}.png").read_bytes()
                        == (tmp_path / f"shared-{index}.png").read_bytes()), (index, name)
    assert [len(few.factors[sequence[1][1]].effects[0].bins),
            len(many.factors[sequence[2][1]].effects[0].bins)] == [2, 8]


def test_overlapping_texts_finds_labels_drawn_into_each_other():
    from matplotlib.figure import Figure

    figure = Figure(figsize=(2, 1))
    axis = figure.subplots()
    axis.set_xticks(range(5), [f"[0.0{i}01, 0.0{i}83)" for i in range(5)], fontsize=8)
    assert any("overlaps" in text for text in overlapping_texts(figure))


# --------------------------------------------------------------------------------- the paper


def paper_values(scale: float) -> dict:
    """Run values that are the paper's Tables 1–2 × `scale` in every cell."""
    return {(c, k): {m: scale * paper.PAPER_TABLES[m][c][k] for m in paper.PAPER_TABLES}
            for c in CONTROLLER_NAMES for k in CONDITION_NAMES}


def test_a_scenario_with_the_papers_numbers_is_at_distance_zero():
    diverged = {("tsmc", "certain"): "diverged"}
    analysis = analysis_of(
        scenario_rows(0, values=paper_values(3.0)),
        scenario_rows(1, values=paper_values(1.0)),
        scenario_rows(2, values=paper_values(1.0), status=diverged),  # not ranked
    )
    nearest, second = analysis.distances
    assert (nearest.scenario, second.scenario) == (1, 0)
    assert nearest.distance == 0.0 and nearest.worst_factor == 1.0  # ln(x/x) = 0 exactly
    # ×3 in every cell: ln 3 each; 1e-12 relative covers the log and the division's rounding
    assert second.distance == pytest.approx(math.log(3.0), rel=1e-12)
    assert second.worst_factor == pytest.approx(3.0, rel=1e-12)
    document = claims_document(analysis)
    assert document["nearest_to_paper"]["within_factor_2"] == 1
    assert document["nearest_to_paper"]["scenarios_with_all_cells"] == 2
    first = document["nearest_to_paper"]["nearest"][0]
    assert first["cells"]["rms_error_m/tsmc/certain"] == paper.PAPER_RMS_ERROR_M["tsmc"]["certain"]
    assert first["verdicts"]["paper/error_ranking"] is True  # the paper's numbers rank as it says


# --------------------------------------------------------------------------------- outputs


@pytest.mark.slow  # every sweep figure rendered twice (28 × 2)
def test_document_figures_and_section_are_deterministic(tmp_path):
    scenarios = [scenario_rows(i, factors={"initial_error": 0.01 * (i + 1)}) for i in range(4)]
    tie = {("hostsmc", "certain"): {"rms_error_m": GOOD["esmc"]}}
    scenarios.append(scenario_rows(4, values=tie))
    first, second = analysis_of(*scenarios), analysis_of(*scenarios)
    assert metrics_json_text(claims_document(first)) == metrics_json_text(claims_document(second))
    names = write_sweep_figures(first, tmp_path / "a")
    write_sweep_figures(second, tmp_path / "b")
    assert len(names) == 28  # 13 claims × 2 windows, and 2 sensitivity maps
    for name in names.values():
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    section = "\n".join(sweep_section_markdown(first))
    assert section.startswith("## Over the scenario space")
    assert "4/5 = 80.0 % [28.4, 99.5] %" in section  # the paper's ranking: scenario 4 ties


def test_a_verdict_survives_only_when_the_interval_is_on_its_side_of_a_half():
    assert sweep_verdict(share_of(dict.fromkeys(range(10), True), {})) is True  # [69, 100] %
    assert sweep_verdict(share_of(dict.fromkeys(range(10), False), {})) is False  # [0, 31] %
    half = {i: i < 5 for i in range(10)}
    assert sweep_verdict(share_of(half, {})) is None  # [19, 81] % contains ½
    assert sweep_verdict(share_of({}, {})) is None
