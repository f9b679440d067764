"""What decides each claim over the sweep: its share per bin of each factor, a global
sensitivity index from the same samples, and one sentence per claim computed from them.

Bins. A numeric factor is cut at the quantiles of its values over the claim's usable
scenarios into `slice_count(n)` bins of (nearly) equal count; a categorical factor (a
`choice`, encoded as the index of its value) has one bin per value. Each bin's share carries
its Clopper–Pearson interval, so a difference between bins can be judged against the noise.

Sensitivity: PAWN (Pianosi & Wagener 2015, `SALib.analyze.pawn`), a moment-independent,
given-data index: the Kolmogorov–Smirnov distance between the distribution of the outcome
conditioned on a slice of the factor and its unconditional distribution, summarised over the
slices (median: the usual PAWN index; max: the most telling slice). The outcome here is
whether the claim holds (0/1), for which the KS distance of a slice is exactly |share in the
slice − share over all scenarios|: PAWN median 0.2 means the claim's share in a typical slice
of that factor is 20 points away from the overall share. 0 means no slice differs. At n usable
scenarios, slices of m scenarios differ by chance by ≈ sqrt(p(1 − p)/m); read PAWN against that.
SALib's equal-count slices [q_s, q_{s+1}) are for continuous factors: with the ties of a
categorical factor they would leave out its last value, so a categorical factor is conditioned
on each of its values with the same statistic (`scipy.stats.ks_2samp`, as SALib uses).

The indices are SALib's and scipy's to the last bit, computed in closed form (`pawn_of_binary`,
`ks_of_binary`): for a 0/1 outcome every ECDF is a step at 0, so ks_2samp's statistic is
|zeros₁/n₁ − zeros₂/n₂| on the grid 1/lcm(n₁, n₂) it rounds to for an exact p-value, and PAWN
is its median and max over SALib's slices. They are a twin of the libraries, not a second
definition: test_claims compares them value for value with `SALib.analyze.pawn` and
`scipy.stats.ks_2samp` (the libraries also compute an exact p-value per slice, which PAWN
never reads and which was most of a sweep analysis' time).

Noise floor: a dummy factor (`DUMMY_FACTOR`) that no run uses — uniform on [0, 1), drawn per
scenario from `SeedSequence((sweep seed, DUMMY_STREAM), spawn_key=(i,))`, so scenario i's value
depends on the seed and i alone — is sliced and scored by the very computation of a numeric
factor (`_numeric_effect`). Its PAWN median is what chance alone gives at this N (the
dummy-parameter threshold: Khorashadi Zadeh et al. 2017, Environ. Model. Softw. 91; Puy, Lo
Piano & Saltelli 2020, ibid. 127, on how often PAWN screens wrongly at small N). A factor stands
out only when its median exceeds the dummy's (`above_floor`); "what decides it" names none
otherwise. One dummy is one draw of that noise: on seeded random claims at N = 128 a second
factor no run uses exceeds it 28–47 % of the time (share 0.05–0.5), and one of 22 such factors
does in 43–91 % of claims. Above the floor is thus necessary for a factor to matter, not
sufficient — the bins' intervals say the rest. A categorical factor of v values is conditioned
on v ≤ S larger slices, whose chance distances are smaller: against the numeric dummy it is
judged conservatively.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from stsmc.pipeline.studies.sweep.claims import (
    ClaimResult,
    added_controllers,
    claim_catalogue,
    clopper_pearson,
    decide_over_sweep,
)
from stsmc.pipeline.studies.sweep.paper_distance import PaperDistance, paper_distances
from stsmc.pipeline.studies.sweep.ratios import Ratio, paired_ratios
from stsmc.pipeline.studies.sweep.table import SweepTable, run_status_counts, scenario_runs

MIN_PER_SLICE = 16  # scenarios per slice of a numeric factor: a share to ≈ ±25 % (95 %)
MAX_SLICES = 10  # SALib's default number of PAWN slices, reached at n ≥ 160
MIN_SLICES = 2  # below 2·MIN_PER_SLICE usable scenarios: halves, however noisy
DUMMY_FACTOR = "dummy"  # the noise floor's factor: no run uses it (module docstring)
DUMMY_STREAM = 28  # SeedSequence((sweep seed, DUMMY_STREAM), spawn_key=(i,)): scenario i's dummy


def slice_count(n: int) -> int:
    """Bins of a numeric factor for n usable scenarios: ≥ MIN_PER_SLICE each, 2–10."""
    return int(min(MAX_SLICES, max(MIN_SLICES, n // MIN_PER_SLICE)))


def varying_factor_specs(table: SweepTable) -> dict[str, Any]:
    """The factors that vary in the sweep (a distribution, not a fixed value), with specs."""
    return {name: spec for name, spec in table.factor_specs().items() if isinstance(spec, Mapping)}


def is_categorical(spec: Mapping[str, Any]) -> bool:
    return spec.get("distribution") == "choice"


@dataclass(frozen=True)
class FactorBin:
    label: str  # e.g. "[0.01, 0.04)" or "van_script"
    k: int
    n: int
    edges: tuple[float, float] | None = None  # a numeric factor's [low, high); None: a value

    @property
    def share(self) -> float | None:
        return self.k / self.n if self.n else None

    @property
    def ci95(self) -> tuple[float, float] | None:
        return clopper_pearson(self.k, self.n) if self.n else None


@dataclass(frozen=True)
class FactorEffect:
    factor: str
    bins: list[FactorBin]
    pawn_median: float | None  # None: fewer than two usable scenarios
    pawn_max: float | None


def _edge(value: float) -> str:
    return f"{value:.3g}"


def _value_text(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def factor_columns(table: SweepTable) -> dict[str, dict[int, Any]]:
    """{factor: {scenario: value}} of the varying factors (one value per scenario)."""
    frame = table.frame.drop_duplicates("scenario").set_index("scenario")
    return {name: {int(i): v for i, v in frame[name].items()}
            for name in varying_factor_specs(table)}


KS_EXACT_MAX_N = 10_000  # scipy's MAX_AUTO_N: up to it ks_2samp's 'auto' mode is 'exact'


def ks_of_binary(zeros: np.ndarray, n: np.ndarray, zeros_all: int, n_all: int) -> np.ndarray:
    """`scipy.stats.ks_2samp(a, b).statistic` of 0/1 samples a (`zeros` of `n`, per entry) and
    b (`zeros_all` of `n_all`), bit for bit: both ECDFs step only at 0, so the statistic is
    |zeros/n − zeros_all/n_all|, which scipy's exact mode then rounds to a multiple of
    1/lcm(n, n_all) (its `_attempt_exact_2kssamp`). n ≥ 1."""
    zeros, n = np.asarray(zeros, dtype=np.int64), np.asarray(n, dtype=np.int64)
    distance = np.abs(zeros / n - zeros_all / n_all)
    if max(int(n.max(initial=0)), n_all) > KS_EXACT_MAX_N:
        return distance  # scipy's asymptotic mode: the distance as it is
    lcm = (n // np.gcd(n, n_all)) * n_all
    return np.round(distance * lcm).astype(np.int64) * 1.0 / lcm


def pawn_of_binary(x: np.ndarray, y: np.ndarray, slices: int) -> tuple[float, float]:
    """(median, max) of `SALib.analyze.pawn.analyze(problem, x[:, None], y, S=slices)` for a
    0/1 outcome `y`, bit for bit: SALib's slices [q_s, q_{s+1}) at the quantiles
    `np.arange(0, 1 + 1/S, 1/S)` of x (its last value in none), ks_2samp of each non-empty
    slice's outcomes against all of them, NaN for an empty one, then nanmedian and nanmax.
    Only the S + 1 levels SALib reads are asked for: at S = 6 and 9 that arange overshoots to
    a level above 1, on which SALib 1.6 raises (numpy: "Quantiles must be in the range
    [0, 1]"), so that a claim of 96–111 or 144–159 usable scenarios had no analysis."""
    step = 1 / slices
    levels = np.clip(np.arange(0, 1 + step, step)[:slices + 1], 0.0, 1.0)
    edges = np.nanquantile(x, levels)
    inside = (x >= edges[:slices, None]) & (x < edges[1:slices + 1, None])  # slice × scenario
    counts = inside.sum(axis=1)
    zeros = (inside & (y == 0)).sum(axis=1)
    distances = np.full(slices, np.nan)
    filled = counts > 0
    distances[filled] = ks_of_binary(zeros[filled], counts[filled], int((y == 0).sum()), len(y))
    return float(np.nanmedian(distances)), float(np.nanmax(distances))


def _numeric_effect(name: str, x: np.ndarray, y: np.ndarray) -> FactorEffect:
    slices = slice_count(len(y))
    edges = np.quantile(x, np.linspace(0.0, 1.0, slices + 1))
    bins = []
    for s in range(slices):
        last = s == slices - 1
        inside = (x >= edges[s]) & ((x <= edges[s + 1]) if last else (x < edges[s + 1]))
        label = f"[{_edge(edges[s])}, {_edge(edges[s + 1])}{']' if last else ')'}"
        bins.append(FactorBin(label, int(y[inside].sum()), int(inside.sum()),
                              (float(edges[s]), float(edges[s + 1]))))
    if np.all(y == y[0]) or x.min() == x.max():
        return FactorEffect(name, bins, 0.0, 0.0)  # one outcome or one value: nothing to split
    return FactorEffect(name, bins, *pawn_of_binary(x, y, slices))


def _categorical_effect(
    name: str, x: np.ndarray, y: np.ndarray, values: Sequence[Any]
) -> FactorEffect:
    bins, zeros, counts = [], [], []
    for index, value in enumerate(values):
        inside = x == index
        bins.append(FactorBin(_value_text(value), int(y[inside].sum()), int(inside.sum())))
        if inside.any():
            zeros.append(int((y[inside] == 0).sum()))
            counts.append(int(inside.sum()))
    distances = ks_of_binary(np.array(zeros), np.array(counts), int((y == 0).sum()), len(y))
    return FactorEffect(name, bins, float(np.median(distances)), float(np.max(distances)))


def _usable_outcomes(decisions: Mapping[int, bool | None]) -> tuple[list[int], np.ndarray]:
    """The usable scenarios in order and the claim's 0/1 outcome in each."""
    usable = sorted(i for i, d in decisions.items() if d is not None)
    return usable, np.array([bool(decisions[i]) for i in usable], dtype=int)


def dummy_values(scenarios: Sequence[int], seed: int) -> np.ndarray:
    """The dummy factor's value in each scenario: uniform on [0, 1), from scenario i's own
    SeedSequence((seed, DUMMY_STREAM), spawn_key=(i,)) — the same (seed, i) gives the same
    value whatever the other scenarios, their order or the worker count."""
    return np.array([_dummy_value(int(seed), int(i)) for i in scenarios])


@cache
def _dummy_value(seed: int, scenario: int) -> float:
    sequence = np.random.SeedSequence((seed, DUMMY_STREAM), spawn_key=(scenario,))
    return float(np.random.default_rng(sequence).random())


def noise_floor(decisions: Mapping[int, bool | None], seed: int) -> FactorEffect:
    """The dummy factor's bins and PAWN over the usable scenarios of `decisions`, computed as
    a numeric factor's (`_numeric_effect`): what chance alone gives at this N."""
    usable, y = _usable_outcomes(decisions)
    if len(usable) < 2:
        return FactorEffect(DUMMY_FACTOR, [], None, None)
    return _numeric_effect(DUMMY_FACTOR, dummy_values(usable, seed), y)


def above_floor(effect: FactorEffect, floor: FactorEffect | None) -> bool:
    """Whether a factor's PAWN median exceeds the dummy's (strictly: a tie is noise)."""
    if effect.pawn_median is None or not effect.pawn_median:
        return False
    return floor is None or floor.pawn_median is None or effect.pawn_median > floor.pawn_median


def _choice_index(values: list[Any], value: Any) -> int:
    """The index of a table's value among a choice's values; a null value (a controller's own α
    left to the shared one) reads back from Parquet as None or NaN."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return values.index(None)
    return values.index(value)


def factor_effects(
    result: ClaimResult, columns: Mapping[str, Mapping[int, Any]], specs: Mapping[str, Any]
) -> list[FactorEffect]:
    """Per varying factor: the claim's share per bin and PAWN, over its usable scenarios."""
    usable, y = _usable_outcomes(result.decisions)
    effects = []
    for name, spec in specs.items():
        if len(usable) < 2:
            effects.append(FactorEffect(name, [], None, None))
            continue
        if is_categorical(spec):
            values = list(spec["values"])
            x = np.array([_choice_index(values, columns[name][i]) for i in usable])
            effects.append(_categorical_effect(name, x, y, values))
        else:
            x = np.array([float(columns[name][i]) for i in usable])
            effects.append(_numeric_effect(name, x, y))
    return effects


def factor_kind(factor: str) -> str:
    """"design" for the designer's choices (method §9), "setup" for the paper's unknowns."""
    from stsmc.pipeline.studies.scenarios import design_factor_paths

    return "design" if factor in design_factor_paths() else "setup"


def added_only_factors(controllers: Sequence[str]) -> dict[str, set[str]]:
    """The design factors owned only by controllers beside the paper's three (the baselines',
    plugins'), each with its owners: they cannot change a run of anyone else."""
    from stsmc.pipeline.analysis.claims import RANKING_ORDER
    from stsmc.pipeline.studies.scenarios import controller_design_factors

    owners: dict[str, set[str]] = {}
    for controller in {*RANKING_ORDER, *controllers}:
        try:
            names = controller_design_factors(controller)
        except Exception:  # a plugin not installed here: its factors are its own anyway
            names = ()
        for name in names:
            owners.setdefault(name, set()).add(controller)
    return {name: who for name, who in owners.items() if not who & set(RANKING_ORDER)}


def relevant_specs(result: ClaimResult, specs: Mapping[str, Any],
                   added_only: Mapping[str, set[str]]) -> dict[str, Any]:
    """The factors that can change a claim's runs: all but the design factors of added
    controllers the claim does not involve (so the paper's claims are analysed on the factors
    they always were)."""
    involved = {controller for controller, _ in result.claim.claim.runs()}
    return {name: spec for name, spec in specs.items()
            if name not in added_only or added_only[name] & involved}


def deciding_factor(factors: ClaimFactors) -> FactorEffect | None:
    """The factor with the largest PAWN index, if it exceeds the dummy's (else None)."""
    order = ranked(factors.effects)
    return order[0] if order and above_floor(order[0], factors.dummy) else None


def ranked(effects: Sequence[FactorEffect]) -> list[FactorEffect]:
    """Most influential first: PAWN median, then max, then name (deterministic ties)."""
    scored = [e for e in effects if e.pawn_median is not None]
    return sorted(scored, key=lambda e: (-e.pawn_median, -e.pawn_max, e.factor))


def _bin_text(factor: str, item: FactorBin, categorical: bool) -> str:
    where = f"{factor} = {item.label}" if categorical else f"{factor} in {item.label}"
    return f"{100 * item.share:.0f} % ({item.k}/{item.n}) with {where}"


def pawn_pair(value: float, floor: float) -> tuple[str, str]:
    """Two PAWN indices as text, to 2 decimals or as many more (up to 4) as tell apart two
    that differ."""
    for digits in (2, 3, 4):
        texts = f"{value:.{digits}f}", f"{floor:.{digits}f}"
        if texts[0] != texts[1] or value == floor:
            break
    return texts


def deciding_sentence(
    result: ClaimResult, effects: Sequence[FactorEffect], specs: Mapping[str, Any],
    dummy: FactorEffect | None = None,
) -> str:
    """What decides the claim, from the bins of the factor with the largest PAWN index when it
    exceeds the dummy's (the noise floor): its best and worst bins' shares, and whether their
    intervals separate them at this N; otherwise that no factor stands out at this N."""
    share = result.share
    if share.n == 0:
        return "no usable scenario"
    if share.k in (0, share.n):
        which = "every" if share.k else "no"
        return f"holds in {which} usable scenario ({share.k}/{share.n}): no factor changes it here"
    order = ranked(effects)
    if not order or order[0].pawn_median == 0.0:
        return "no factor's bins differ"
    top = order[0]
    floor = None if dummy is None else dummy.pawn_median
    if not above_floor(top, dummy):
        value, noise = pawn_pair(top.pawn_median, floor)
        return (f"no factor stands out at this N: the largest PAWN median ({top.factor}, {value}) "
                f"is not above the noise floor, a dummy factor's {noise}")
    filled = [b for b in top.bins if b.n]
    best = max(filled, key=lambda b: (b.share, b.n))
    worst = min(filled, key=lambda b: (b.share, -b.n))
    categorical = is_categorical(specs[top.factor])
    if floor is None:
        median, against = f"{top.pawn_median:.2f}", ""
    else:
        median, noise = pawn_pair(top.pawn_median, floor)
        against = f" > noise floor {noise}"
    text = (f"depends most on {top.factor}, a {factor_kind(top.factor)} factor (PAWN median "
            f"{median}{against}, max "
            f"{top.pawn_max:.2f}): holds in {_bin_text(top.factor, best, categorical)} vs "
            f"{_bin_text(top.factor, worst, categorical)}")
    if best.ci95[0] <= worst.ci95[1]:
        text += " — their 95 % intervals overlap: not resolved at this N"
    if len(order) > 1 and above_floor(order[1], dummy):
        text += f"; next: {order[1].factor} ({order[1].pawn_median:.2f})"
    return text


@dataclass(frozen=True)
class ClaimFactors:
    effects: list[FactorEffect]  # in the sweep's factor order
    sentence: str
    dummy: FactorEffect | None = None  # the noise floor (`noise_floor`)

    def above_floor(self, effect: FactorEffect) -> bool:
        return above_floor(effect, self.dummy)

    @property
    def standing_out(self) -> list[FactorEffect]:
        """The factors whose PAWN median exceeds the dummy's, most influential first."""
        return [e for e in ranked(self.effects) if self.above_floor(e)]


def claims_factors(
    table: SweepTable, results: Sequence[ClaimResult]
) -> dict[str, ClaimFactors]:
    """Per claim name: its factor effects and the sentence saying what decides it."""
    specs = varying_factor_specs(table)
    columns = factor_columns(table)
    added_only = added_only_factors(list(table.frame["controller"].unique()))
    if DUMMY_FACTOR in specs:
        raise ValueError(f"a sweep factor is named {DUMMY_FACTOR!r}, the noise floor's name")
    found = {}
    for result in results:
        effects = factor_effects(result, columns, relevant_specs(result, specs, added_only))
        dummy = noise_floor(result.decisions, table.seed)
        found[result.claim.name] = ClaimFactors(
            effects, deciding_sentence(result, effects, specs, dummy), dummy)
    return found



@dataclass(frozen=True)
class SweepAnalysis:
    """Everything the sweep's claims.json, tables, figures and report section say."""

    table: SweepTable
    steady_state_from_s: float | None  # T₀ of the `_steady` metrics [s]
    results: list[ClaimResult]  # claim_catalogue(added) order
    factors: dict[str, ClaimFactors]  # claim name → what decides it
    ratios: list[Ratio]
    distances: list[PaperDistance]  # scenarios with all 12 cells, nearest first
    statuses: dict[str, dict[str, int]]  # "controller/condition" → {status: scenarios}

    def result(self, name: str) -> ClaimResult:
        return next(r for r in self.results if r.claim.name == name)


def analyse_sweep(table: SweepTable, *, steady_state_from_s: float | None) -> SweepAnalysis:
    """Decide every claim in every scenario and summarise (deterministic: seeded by the
    sweep's own seed)."""
    runs = scenario_runs(table)
    added = added_controllers(table.frame["controller"].unique())
    results = decide_over_sweep(runs, claim_catalogue(added))
    return SweepAnalysis(
        table=table,
        steady_state_from_s=steady_state_from_s,
        results=results,
        factors=claims_factors(table, results),
        ratios=paired_ratios(runs, table.seed, added),
        distances=paper_distances(runs),
        statuses=run_status_counts(runs),
    )
