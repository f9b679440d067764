"""Every study checks a sample of itself on Drake (method §12: a fast path is a twin of its
reference, never a second truth).

A study on the compiled twin (`simulators`, engine "compiled") re-runs a seeded sample of its
units on Drake — at least `DRAKE_SHARE` of them and at least `DRAKE_MINIMUM` (more on request) —
in the same Dask session. Each Drake run is run beside the twin's (`twin_agreement`: when and
whether the trajectories separate) and TWIN_PRIME_RUNS twin′ runs, the twin under a one-ulp
perturbation after every RK3 step, whose spread is the chaos floor (docs/design/drake-check.md).
Every value is judged (`compare_units`): on the twin's trajectory by `verify.compare_rows` and
`results/tolerances.yaml`, the rule `stsmc verify` uses for another CPU's last bits; off it, a
whole-run metric against FLOOR_FACTOR × the twin′ spread; and per metric over the sample by a
two-sample test and a bias test against twin′ (`metric_tests`, Holm). Drake must leave the
twin's trajectory no more often than twin′ does (`floor_summary`), and a sweep's claims flip
between the engines no more often than between twin and twin′ (`claim_flips`). A failure ends
the study in one line naming the metric, the unit and the value or statistic
(`DrakeCheck.failure`); its parts stay for `--resume` or a rerun with `--engine drake`.

The sample is a function of (the study's check seed, the study, the unit count) alone, and its
result goes into the study's provenance (`DrakeCheck.provenance`): a study's table is
byte-identical for any number of workers, in one go or resumed. `recheck.py` makes a committed
study's check again without the study.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from stsmc.pipeline.config import ParamsError
from stsmc.pipeline.studies.engine import StudyError, Task

DRAKE_SHARE = 0.02  # -, the least share of a study's units re-run on Drake
DRAKE_MINIMUM = 2  # -, and at least this many units
KEY_OFFSET = 10_000_000  # a check task's key = KEY_OFFSET + the unit's key (no study has 10⁷ units)
SEED_TAG = 0xD4A6E  # keeps the check's sample apart from `stsmc verify`'s and the studies' seeds
STUDY_TAGS = {"sweep": 0, "tune": 1, "calibration": 2, "inference": 3}
TWIN_AGREEMENT_COLUMNS = ("twin_position_difference_rad", "twin_first_sign_difference_s",
                          "twin_separation_s")
# round-off alone keeps the twin's q within this of Drake's until the trajectories separate
# (tests/test_twin.py); a run whose q leaves it has separated from Drake's trajectory
TRAJECTORY_ATOL = 1e-9  # rad
TWIN_PRIME_COLUMN = "twin_prime"  # a check row's twin′ ensemble (JSON: `twin_prime_runs`)
# The chaos floor (docs/design/drake-check.md): each checked run is also run TWIN_PRIME_RUNS
# times on the twin with a round-off-level perturbation of the state after every RK3 step
# (Monte Carlo arithmetic, `twin.simulate_run_twin(perturbation=…)`), seeds 1 … TWIN_PRIME_RUNS.
TWIN_PRIME_RUNS = 6  # -, the ensemble's size per checked run
TWIN_PRIME_EPSILON = 2.0 ** -52  # -, relative: a change of at most about one ulp a step
# A whole-run metric of a separated run (and a switching-sensitive one of a run on the twin's
# trajectory) is within the floor if |Drake − twin| is within its tolerance or FLOOR_FACTOR ×
# max over the ensemble of |twin′ − twin|; a separated run's values beyond it are counted
# against twin′'s own (`floor_exceedances`), a run on the trajectory's fail. Chosen by leave-one-out on the ensembles of 15 sweep
# scenarios at 10 s (each separated twin′ judged against the other five, 14 413 values):
# 12 beyond at a factor 3, 2 at 5, 1 at 10 (7e-5 a value); Drake's 2 160: 1, 0, 0.
FLOOR_FACTOR = 10.0  # -
# Metrics of a single sample (a maximum), like the switching-sensitive ones (results/
# tolerances.yaml), have no per-run floor in a separated run (the other runs' maxima need not
# come near it): there they are judged over the sample, by the tests, only.
SINGLE_SAMPLE_METRICS = ("max_*", "*_max*")
# Over the sample, per metric, on the runs where Drake or the first twin′ left the twin's
# trajectory: Mann–Whitney U (one-sided: |Drake − twin| larger than |twin′₁ − twin|) and the
# Wilcoxon signed-rank test of Drake − twin′₁ (two-sided: a bias), Holm's step-down over every
# test at family-wise level TEST_ALPHA; a metric is tested with at least TEST_MINIMUM runs.
TEST_ALPHA = 0.01  # -
TEST_MINIMUM = 10  # runs


def default_tolerances_path():
    """The repository's results/tolerances.yaml (what `stsmc verify` and the regression
    checks use)."""
    from stsmc.pipeline.io.provenance import REPO_ROOT

    return REPO_ROOT / "results" / "tolerances.yaml"


def default_tolerances() -> dict[str, Any]:
    """`default_tolerances_path()`'s tolerances, normalised."""
    from stsmc.pipeline.analysis.regression import load_tolerances

    return load_tolerances(default_tolerances_path())


def check_requested(requested: int | None) -> None:
    """A requested sample size (--drake-check) is at least DRAKE_MINIMUM (ParamsError)."""
    if requested is not None and requested < DRAKE_MINIMUM:
        raise ParamsError(f"--drake-check must be at least {DRAKE_MINIMUM} units, got {requested}")


def check_size(units: int, requested: int | None = None) -> int:
    """How many of `units` to re-run on Drake: at least max(DRAKE_MINIMUM, ⌈DRAKE_SHARE·units⌉),
    more if `requested`, never more than `units`."""
    check_requested(requested)
    least = max(DRAKE_MINIMUM, math.ceil(DRAKE_SHARE * units))
    return min(units, max(least, requested or 0))


def sample_positions(seed: int, study: str, count: int, size: int) -> list[int]:
    """`count` distinct positions among `size` units, a function of these alone."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, SEED_TAG, STUDY_TAGS[study]]))
    return sorted(int(i) for i in rng.choice(size, size=min(count, size), replace=False))


def drake_task(task: Task, engine_argument: int, key_offset: int = KEY_OFFSET) -> Task:
    """The unit's task on Drake: the same function and arguments, its `engine` argument
    (position `engine_argument`) "drake" and the next one, `against_twin`, True (each Drake
    run also run on the twin, its row with `TWIN_AGREEMENT_COLUMNS`), under a key of its own:
    `key_offset` + the unit's (a study whose keys reach KEY_OFFSET gives an offset above them)."""
    args = list(task.args)
    args[engine_argument] = "drake"
    args[engine_argument + 1: engine_argument + 2] = [True]
    return Task(key_offset + task.key, task.function, tuple(args))


# --------------------------------------------------------------------------------- trajectories


def twin_agreement(drake_outcome: Any, run: Mapping[str, Any],
                   metrics_of: Callable[[Any], Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """The Drake run `drake_outcome` (of `simulate_run(**run)`) beside the twin's of the same
    run: the largest |q_twin − q_drake| [rad] before the first sample where sgn S of some joint
    differs, that sample's time [s] (+∞: none in the run), and the first sample's time where
    |Δq| > TRAJECTORY_ATOL on some joint (+∞: they stay together); and, when `metrics_of`
    (a log → the row's metrics, as the study scores its runs) is given, the chaos floor's
    ensemble in TWIN_PRIME_COLUMN (`twin_prime_runs`). NaN for a run the twin refuses."""
    from stsmc.pipeline.sim.twin import TwinUnsupported, simulate_run_twin

    try:
        twin = simulate_run_twin(**run)
    except TwinUnsupported:
        return dict.fromkeys(TWIN_AGREEMENT_COLUMNS, math.nan)
    gap, first = trajectory_agreement(drake_outcome.log, twin.log)
    row: dict[str, Any] = dict(zip(TWIN_AGREEMENT_COLUMNS,
                                   (gap, first, separation_time(drake_outcome.log, twin.log)),
                                   strict=True))
    if metrics_of is not None:
        row[TWIN_PRIME_COLUMN] = json.dumps(twin_prime_runs(run, twin, metrics_of))
    return row


def twin_prime_runs(run: Mapping[str, Any], twin: Any, metrics_of: Callable[[Any], Mapping[str, Any]],
                    count: int = TWIN_PRIME_RUNS) -> list[dict[str, Any]]:
    """`count` twin′ runs of `run` (seeds 1 … count, TWIN_PRIME_EPSILON): each one's status,
    its separation from the twin's trajectory `twin` (`separation_time`, +∞: none), its first
    sign difference of S from it and its metrics (`metrics_of(log)`, {} for a run without)."""
    from stsmc.pipeline.sim.twin import simulate_run_twin

    ensemble = []
    for seed in range(1, count + 1):
        prime = simulate_run_twin(**run, perturbation=TWIN_PRIME_EPSILON, perturbation_seed=seed)
        metrics = dict(metrics_of(prime.log)) if len(prime.log.t) >= 2 else {}
        ensemble.append({"status": prime.status,
                         "separation_s": separation_time(twin.log, prime.log),
                         "first_sign_difference_s": trajectory_agreement(twin.log, prime.log)[1],
                         "metrics": {k: _number(v) for k, v in metrics.items()}})
    return ensemble


def _number(value: Any) -> Any:
    value = value.item() if isinstance(value, np.generic) else value
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else value


def separation_time(reference: Any, candidate: Any) -> float:
    """The first sample's time [s] where |q_candidate − q_reference| > TRAJECTORY_ATOL on some
    joint, over their common samples (+∞: never; a run that stopped earlier on one side
    separates where it stopped)."""
    samples = min(len(reference.t), len(candidate.t))
    apart = np.any(np.abs(reference.q[:samples] - candidate.q[:samples]) > TRAJECTORY_ATOL, axis=1)
    if apart.any():
        return float(reference.t[int(np.argmax(apart))])
    if len(reference.t) != len(candidate.t) and samples:
        return float(reference.t[samples - 1])
    return math.inf


def separated_rows(rows: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> set[str]:
    """The `compare_rows` labels of the Drake rows whose run left the twin's trajectory."""
    from stsmc.pipeline.studies.values import plain_value

    found = set()
    for row in rows:
        value = row.get(TWIN_AGREEMENT_COLUMNS[2])
        if value is not None and not math.isnan(float(value)) and math.isfinite(float(value)):
            found.add("/".join(str(plain_value(row.get(k))) for k in keys))
    return found



def trajectory_agreement(reference: Any, candidate: Any) -> tuple[float, float]:
    """(max |Δq| [rad] before the first sample where sgn S differs, that sample's time [s], +∞
    if none) of two RunLogs over their common samples."""
    samples = min(len(reference.t), len(candidate.t))
    differs = np.any(np.sign(reference.sliding[:samples]) != np.sign(candidate.sliding[:samples]),
                     axis=1)
    first = int(np.argmax(differs)) if differs.any() else samples
    gap = float(np.abs(reference.q[:first] - candidate.q[:first]).max()) if first else 0.0
    return gap, (float(reference.t[first]) if first < samples else math.inf)


# --------------------------------------------------------------------------------- the check


@dataclass(frozen=True)
class CheckUnit:
    """One unit of a study to re-run on Drake: its name, its Drake task and the twin's rows."""

    name: str  # e.g. "scenario 17"
    task: Task  # on Drake (`drake_task`)
    compiled: Sequence[Mapping[str, Any]]  # the unit's rows as the study computed them
    keys: tuple[str, ...]  # the columns that pair rows (e.g. controller, condition)


@dataclass(frozen=True)
class Judged:
    """One value of a checked run that is not bit-identical, and how it was judged: by its
    tolerance (`basis` "tolerance"), against the chaos floor (`basis` "floor": allowed is
    max(tolerance, FLOOR_FACTOR × `spread`), the largest |twin′ − twin| of the unit's run), or
    by equality (a string, a missing row or column: `allowed` None)."""

    unit: str
    row: str
    column: str
    twin: Any
    drake: Any
    allowed: float | None
    basis: str  # "tolerance", "floor" or "equal"
    beyond: bool
    spread: float | None = None  # the floor's: max over the ensemble of |twin′ − twin|

    @property
    def absolute(self) -> float:
        try:
            return abs(float(self.drake) - float(self.twin))
        except (TypeError, ValueError):
            return math.inf

    @property
    def share(self) -> float:
        """|difference| / allowed (+∞ where nothing is allowed, or it is not a number)."""
        if not self.allowed:
            return 0.0 if self.absolute == 0 else math.inf
        return self.absolute / self.allowed

    def describe(self) -> str:
        where = f"{self.unit}, {self.row}" if self.row else self.unit
        line = f"{where}, {self.column}: twin {self.twin!r}, Drake {self.drake!r}"
        if self.allowed is None:
            return line
        if self.basis == "floor" and self.spread is None:
            return f"{line}, and no twin′ run has {self.drake!r}"
        if self.basis == "floor":
            return (f"{line}, |difference| {self.absolute:.3g} > allowed {self.allowed:.3g} (its "
                    f"tolerance, or {FLOOR_FACTOR:g} × the spread {self.spread:.3g} of "
                    f"{TWIN_PRIME_RUNS} twin′ runs)")
        return f"{line}, |difference| {self.absolute:.3g} > allowed {self.allowed:.3g}"

    def record(self) -> dict[str, Any]:
        return {"unit": self.unit, "row": self.row, "column": self.column, "compiled": self.twin,
                "drake": self.drake, "absolute": self.absolute, "allowed": self.allowed,
                "basis": self.basis, "twin_prime_spread": self.spread,
                "share_of_allowed": self.share if self.allowed else None}


@dataclass(frozen=True)
class DrakeCheck:
    study: str
    units: tuple[str, ...]
    values: int  # values compared
    identical: int  # of which bit-identical
    largest: Judged | None  # the largest judged numeric difference, by its share of its allowed
    against_floor: int  # values beyond their tolerance judged against the chaos floor instead
    # (a run that left the twin's trajectory, a switching-sensitive metric)
    beyond: tuple[Judged, ...]  # beyond their tolerance (or the floor): the study fails
    trajectories: Mapping[str, Any] | None = None  # twin_agreement over the sample
    claims: Mapping[str, Any] | None = None  # a sweep's: claim_flips over the sample
    floor: Mapping[str, Any] | None = None  # the ensemble's separations beside Drake's
    tests: Mapping[str, Any] | None = None  # the per-metric tests over the sample
    rejected: tuple[Mapping[str, Any], ...] = ()  # the tests Holm's procedure rejects
    over_sample: int = 0  # values beyond their tolerance in a separated run that only the
    # tests judge (switching-sensitive metrics, maxima: `whole_run`)

    @property
    def failure(self) -> StudyError | None:
        """The one line a failed check ends the study with (None if it passed): a value beyond
        tolerance (or, of a run on the twin's trajectory, the floor), separated runs' whole-run
        values beyond the floor more often than twin′'s own (`floor_exceedances`), a metric
        whose test over the sample rejects, more claim
        verdicts flipped by Drake than by twin′, or Drake leaving the twin's trajectory in more
        runs than twin′ does (each by its exact test at TEST_ALPHA)."""
        def fail(text: str) -> StudyError:
            return StudyError(f"{self.study}: the compiled twin differs from Drake {text}: rerun "
                              "with --engine drake, and report it")

        if self.beyond:
            first = self.beyond[0]
            more = f" (and {len(self.beyond) - 1} more values)" if len(self.beyond) > 1 else ""
            basis = "the chaos floor" if first.basis == "floor" else "tolerance"
            return fail(f"beyond {basis} in {first.describe()}{more}")
        floor = self.floor or {}
        if floor.get("fisher_p", 1.0) < TEST_ALPHA:
            return fail(f"beyond the chaos floor in {floor['beyond_the_floor']} of "
                        f"{floor['whole_run_values_separated']} whole-run values of separated "
                        f"runs, twin′ left out in {floor['twin_prime_beyond_the_floor_left_out']} "
                        f"of {floor['twin_prime_values_left_out']} (Fisher's exact test, "
                        f"one-sided, p = {floor['fisher_p']:.3g} < {TEST_ALPHA:g}); the largest: "
                        f"{floor['largest_beyond_text']}")
        if self.rejected:
            t = self.rejected[0]
            more = f" (and {len(self.rejected) - 1} more tests)" if len(self.rejected) > 1 else ""
            return fail(f"in {t['metric']} over {t['runs']} runs (largest in {t['largest_in']}): "
                        f"{t['test']} {t['statistic']:.4g}, p = {t['p']:.3g}, Holm-adjusted "
                        f"{t['p_holm']:.3g} < {TEST_ALPHA:g}{more}")
        claims = self.claims or {}
        if claims.get("fisher_p") is not None and claims["fisher_p"] < TEST_ALPHA:
            return fail(f"in the claims' verdicts: {claims['flipped_decisions']} of "
                        f"{claims['decisions']} flip between the engines, "
                        f"{claims['flipped_decisions_twin_prime']} between twin and twin′ "
                        f"(Fisher's exact test, one-sided, p = {claims['fisher_p']:.3g} < "
                        f"{TEST_ALPHA:g})")
        if floor.get("mcnemar_exact_p", 1.0) < TEST_ALPHA:
            return fail(f"in how often it leaves the twin's trajectory (|Δq| > "
                        f"{TRAJECTORY_ATOL:g} rad): Drake in {floor['separated_drake']} of "
                        f"{floor['runs']} runs, twin′₁ in {floor['separated_twin_prime_1']} "
                        f"(McNemar's exact test, one-sided, p = {floor['mcnemar_exact_p']:.3g} "
                        f"< {TEST_ALPHA:g})")
        return None

    def provenance(self) -> dict[str, Any]:
        """What the study's provenance records of the check (JSON; no wall times, so the table
        is the same however it was computed): the sample, its runs on and off the twin's
        trajectory, how its values were judged, the largest judged difference, the chaos floor
        and the tests."""
        trajectories = dict(self.trajectories or {})
        return {"engine": "drake", "units": list(self.units), "values": self.values,
                "identical": self.identical,
                "runs": trajectories.get("runs"),
                "runs_on_the_twins_trajectory": trajectories.get("following"),
                "runs_separated": trajectories.get("separated"),
                "largest_difference": None if self.largest is None else self.largest.record(),
                "judged_against_the_floor": self.against_floor,
                "judged_over_the_sample_only": self.over_sample,
                "beyond_tolerance": len(self.beyond),
                "rule": {"floor_factor": FLOOR_FACTOR, "twin_prime_runs": TWIN_PRIME_RUNS,
                         "twin_prime_epsilon": TWIN_PRIME_EPSILON, "test_alpha": TEST_ALPHA,
                         "tests": "Mann–Whitney U (one-sided) of |Drake − twin| vs |twin′₁ − "
                                  "twin|, Wilcoxon signed-rank (two-sided) of Drake − twin′₁, "
                                  "per metric, Holm over all"},
                **({"trajectories": trajectories} if trajectories else {}),
                **({"floor": dict(self.floor)} if self.floor else {}),
                **({"tests": dict(self.tests)} if self.tests else {}),
                **({"claims": dict(self.claims)} if self.claims else {})}

    def summary(self) -> str:
        """One line for the terminal."""
        line = (f"Drake check of {len(self.units)} {self.study} units: {self.values} values, "
                f"{self.identical} bit-identical")
        trajectories = self.trajectories or {}
        if trajectories.get("runs"):
            line += (f"; {trajectories['following']} of {trajectories['runs']} runs on the twin's "
                     f"trajectory, {trajectories['separated']} separated")
        if self.against_floor or self.over_sample:
            line += (f"; {self.against_floor} values judged against the chaos floor, "
                     f"{self.over_sample} over the sample only")
        if self.largest is not None and self.largest.allowed:
            d = self.largest
            where = f"{d.unit} ({d.row})" if d.row else d.unit
            line += (f"; largest difference {d.column} of {where} at {d.share:.2g} of its "
                     f"{'floor' if d.basis == 'floor' else 'tolerance'}")
        tests = self.tests or {}
        if tests.get("tests"):
            line += (f"; {tests['tests']} tests over {tests['metrics']} metrics, smallest "
                     f"Holm-adjusted p {tests['smallest_p_holm']:.2g}")
        if self.claims:
            line += (f"; claims' k/n the same on both engines for {self.claims['same_share']} of "
                     f"{self.claims['claims']} claims")
        if self.beyond:
            line += f"; {len(self.beyond)} BEYOND tolerance"
        return line


def compare_units(study: str, units: Sequence[CheckUnit], drake: Mapping[int, Any],
                  tolerances: Mapping[str, Any],
                  fresh_rows: Callable[[CheckUnit, Any], list[Mapping[str, Any]]] | None = None,
                  ) -> DrakeCheck:
    """Each unit's twin rows against its Drake result (`drake`: task key → the task's result;
    `fresh_rows` turns one into rows, default: the result as a list of rows), every value
    judged: within `tolerances` on the twin's trajectory, against the chaos floor off it (and
    for a switching-sensitive metric), and per metric over the sample by the tests."""

    from stsmc.pipeline.studies.values import plain_value
    from stsmc.pipeline.studies.verification.compare import Unit, compare_rows

    compared = identical = 0
    judged: list[Judged] = []
    samples: dict[str, list[tuple[str, float, float, float]]] = {}  # metric → (run, D, T, T′₁)
    exceeding: list[Judged] = []  # whole-run values of separated runs beyond the floor
    counts = [0, 0, 0, 0]  # Drake's values, beyond the floor; twin′ left out, beyond it
    agreement: list[tuple[str, Mapping[str, Any]]] = []
    floor_runs: list[tuple[float, list[float]]] = []
    for unit in units:
        result = drake[unit.task.key]
        rows = fresh_rows(unit, result) if fresh_rows else _frame(result).to_dict("records")
        labels = ["/".join(str(plain_value(row.get(k))) for k in unit.keys) for row in rows]
        apart = separated_rows(rows, unit.keys)
        ensembles = {label: _ensemble(row) for label, row in zip(labels, rows, strict=True)}
        for label, row in zip(labels, rows, strict=True):
            agreement.append((f"{unit.name} ({label})" if label else unit.name, row))
            if ensembles[label] is not None:
                floor_runs.append((_float(row.get(TWIN_AGREEMENT_COLUMNS[2])),
                                   [_float(p.get("separation_s")) for p in ensembles[label]]))
        # both sides as one frame each: the same columns whether a side was computed now (a
        # list of rows) or kept (read back from its part), so the counts do not depend on it
        rows = _frame([{k: v for k, v in row.items()
                        if k not in TWIN_AGREEMENT_COLUMNS and k != TWIN_PRIME_COLUMN}
                       for row in rows]).to_dict("records")
        committed = _frame(unit.compiled)
        n, same, found = compare_rows(Unit(study, unit.name, unit.task, committed, unit.keys), rows,
                                      tolerances)
        compared, identical = compared + n, identical + same
        twin_rows = {"/".join(str(plain_value(row.get(k))) for k in unit.keys): row
                     for row in committed.to_dict("records")}
        for d in found:
            if d.allowed is None:
                judged.append(Judged(d.unit, d.row, d.column, d.committed, d.fresh, None, "equal",
                                     d.beyond))
            elif not d.beyond and not d.sensitive:
                judged.append(Judged(d.unit, d.row, d.column, d.committed, d.fresh, d.allowed,
                                     "tolerance", False))
            elif d.row not in apart and not d.sensitive:
                judged.append(Judged(d.unit, d.row, d.column, d.committed, d.fresh, d.allowed,
                                     "tolerance", True))
            elif d.row in apart and not whole_run(tolerances, d.column):
                judged.append(Judged(d.unit, d.row, d.column, d.committed, d.fresh, d.allowed,
                                     "sample", False))
            else:
                duration = _float(twin_rows.get(d.row, {}).get("duration_s"))
                found_floor = _against_floor(d, ensembles.get(d.row), duration)
                if d.row in apart and found_floor.spread is not None:
                    # a whole-run value of a separated run: counted against the floor's own
                    # rate (`floor_counts`), not failed alone
                    if found_floor.beyond:
                        exceeding.append(found_floor)
                    found_floor = dataclasses.replace(found_floor, beyond=False)
                judged.append(found_floor)
        for label, row in zip(labels, rows, strict=True):
            ensemble, twin = ensembles.get(label), twin_rows.get(label)
            if not ensemble or twin is None:
                continue
            if label in apart:
                counts = [a + b for a, b in zip(counts, floor_counts(row, twin, ensemble,
                                                                     tolerances), strict=True)]
            if label not in apart and not math.isfinite(_float(ensemble[0].get("separation_s"))):
                continue  # neither Drake nor twin′₁ left the twin's trajectory
            name = f"{unit.name} ({label})" if label else unit.name
            for metric, prime in ensemble[0]["metrics"].items():
                values = (_float(row.get(metric)), _float(twin.get(metric)), _float(prime))
                if all(math.isfinite(v) for v in values):
                    samples.setdefault(metric, []).append((name, *values))
    numeric = [j for j in judged if j.allowed is not None and math.isfinite(j.absolute)
               and j.basis != "sample"]
    largest = max(numeric, key=lambda j: j.share, default=None)
    tests, rejected = metric_tests(samples)
    return DrakeCheck(study, tuple(u.name for u in units), compared, identical, largest,
                      sum(j.basis == "floor" for j in judged),
                      tuple(j for j in judged if j.beyond),
                      over_sample=sum(j.basis == "sample" for j in judged),
                      trajectories=trajectory_summary([r for _, r in agreement],
                                                      [n for n, _ in agreement]),
                      floor={**floor_summary(floor_runs), **floor_exceedances(counts, exceeding)}
                      if floor_runs else None,
                      tests=tests, rejected=rejected)


def floor_counts(row: Mapping[str, Any], twin: Mapping[str, Any],
                 ensemble: Sequence[Mapping[str, Any]], tolerances: Mapping[str, Any]) -> list[int]:
    """Over the whole-run metrics of one separated run: (values of Drake, how many beyond
    max(tolerance, FLOOR_FACTOR × the ensemble's spread), values of twin′ left out, how many
    beyond the same rule with the other twin′ as the ensemble)."""
    from stsmc.pipeline.analysis.regression import tolerance_for

    counts = [0, 0, 0, 0]
    controller, condition = str(twin.get("controller", "")), str(twin.get("condition", ""))
    for metric in ensemble[0]["metrics"]:
        if not whole_run(tolerances, metric):
            continue
        t, d = _float(twin.get(metric)), _float(row.get(metric))
        primes = [_float(p["metrics"].get(metric)) for p in ensemble]
        if not all(math.isfinite(v) for v in (t, d, *primes)):
            continue
        tol = tolerance_for(tolerances, controller, condition, metric)
        allowed = tol["atol"] + tol["rtol"] * abs(t)
        deviations = [abs(v - t) for v in primes]
        counts[0] += 1
        counts[1] += abs(d - t) > max(allowed, FLOOR_FACTOR * max(deviations))
        for k, own in enumerate(deviations):
            others = deviations[:k] + deviations[k + 1:]
            counts[2] += 1
            counts[3] += own > max(allowed, FLOOR_FACTOR * max(others, default=0.0))
    return counts


def floor_exceedances(counts: Sequence[int], exceeding: Sequence[Judged]) -> dict[str, Any]:
    """How often Drake's whole-run values of separated runs exceed the floor, beside how often
    a twin′ does when judged against the other twin′ (the floor's own tail: the outcomes of a
    chaotic run can be a few discrete branches that six runs need not all reach), and Fisher's
    exact test, one-sided, of the two rates; the largest exceedance named."""
    from scipy.stats import fisher_exact

    drake, beyond, left_out, beyond_left_out = counts
    table = [[beyond, drake - beyond], [beyond_left_out, left_out - beyond_left_out]]
    largest = max(exceeding, key=lambda j: j.share, default=None)
    return {"whole_run_values_separated": drake, "beyond_the_floor": beyond,
            "twin_prime_values_left_out": left_out,
            "twin_prime_beyond_the_floor_left_out": beyond_left_out,
            "fisher_p": float(fisher_exact(table, alternative="greater").pvalue)
            if drake and left_out else 1.0,
            "largest_beyond": None if largest is None else largest.record(),
            "largest_beyond_text": None if largest is None else largest.describe()}


def whole_run(tolerances: Mapping[str, Any], column: str) -> bool:
    """A metric of the whole run: neither switching-sensitive (tolerances.yaml) nor of a
    single sample (SINGLE_SAMPLE_METRICS)."""
    import fnmatch

    from stsmc.pipeline.analysis.regression import is_switching_sensitive

    return not (is_switching_sensitive(tolerances, column)
                or any(fnmatch.fnmatchcase(column, p) for p in SINGLE_SAMPLE_METRICS))


def _float(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _ensemble(row: Mapping[str, Any]) -> list[dict[str, Any]] | None:
    text = row.get(TWIN_PRIME_COLUMN)
    return json.loads(text) if isinstance(text, str) and text else None


def _against_floor(d: Any, ensemble: Sequence[Mapping[str, Any]] | None,
                   duration: float = math.nan) -> Judged:
    """A numeric value beyond its tolerance in a separated run (or a switching-sensitive one),
    judged against the unit's twin′ ensemble: within max(tolerance, FLOOR_FACTOR × the largest
    |twin′ − twin|); a non-finite Drake value passes if some twin′ has the same. An instant
    never reached (a `*_time_s*` of +∞) counts as the run's end, `duration` [s]."""
    def value(v: Any) -> float:
        v = _float(v)
        return duration if v == math.inf and "_time_s" in d.column and duration > 0 else v

    primes = [value(p["metrics"].get(d.column)) for p in ensemble or ()
              if d.column in p.get("metrics", {})]
    twin, fresh = value(d.committed), value(d.fresh)
    if not (math.isfinite(twin) and math.isfinite(fresh)):
        like = any((math.isnan(v) and math.isnan(fresh)) or v == fresh for v in primes)
        return Judged(d.unit, d.row, d.column, d.committed, d.fresh, d.allowed, "floor",
                      not like, None)
    spread = max((abs(v - twin) for v in primes if math.isfinite(v)), default=0.0)
    allowed = max(d.allowed, FLOOR_FACTOR * spread)
    return Judged(d.unit, d.row, d.column, twin, fresh, allowed, "floor",
                  abs(fresh - twin) > allowed, spread)


def metric_tests(samples: Mapping[str, Sequence[tuple[str, float, float, float]]]
                 ) -> tuple[dict[str, Any], tuple[dict[str, Any], ...]]:
    """Per metric, over its (run, Drake, twin, twin′₁) samples: Mann–Whitney U, one-sided, of
    |Drake − twin| against |twin′₁ − twin| (the engines' spread no larger than round-off's),
    and the Wilcoxon signed-rank test, two-sided, of Drake − twin′₁ (no bias); Holm's step-down
    over every test at TEST_ALPHA. (summary, the rejected tests, most significant first)."""
    from scipy.stats import mannwhitneyu, wilcoxon

    found = []
    for metric in sorted(samples):
        entries = samples[metric]
        if len(entries) < TEST_MINIMUM:
            continue
        drake = np.array([abs(d - t) for _, d, t, _ in entries])
        prime = np.array([abs(p - t) for _, _, t, p in entries])
        signed = np.array([d - p for _, d, _, p in entries])
        largest_in = entries[int(np.argmax(drake))][0]
        base = {"metric": metric, "runs": len(entries), "largest_in": largest_in}
        if drake.any() or prime.any():
            u = mannwhitneyu(drake, prime, alternative="greater")
            found.append({**base, "test": "Mann–Whitney U", "statistic": float(u.statistic),
                          "p": float(u.pvalue)})
        if np.count_nonzero(signed) >= TEST_MINIMUM:
            w = wilcoxon(signed, alternative="two-sided", zero_method="wilcox")
            found.append({**base, "test": "Wilcoxon signed-rank W", "statistic": float(w.statistic),
                          "p": float(w.pvalue)})
    order = sorted(range(len(found)), key=lambda i: found[i]["p"])
    adjusted, running = [0.0] * len(found), 0.0
    for rank, i in enumerate(order):  # Holm: p_(r)·(m − r), made monotone
        running = max(running, min(1.0, found[i]["p"] * (len(found) - rank)))
        adjusted[i] = running
    for entry, p in zip(found, adjusted, strict=True):
        entry["p_holm"] = p
    rejected = tuple(found[i] for i in order if adjusted[i] < TEST_ALPHA)
    smallest = [found[i] for i in order[:5]]
    summary = {"metrics": len({e["metric"] for e in found}), "tests": len(found),
               "rejected": len(rejected),
               "smallest_p_holm": min(adjusted, default=None),
               "smallest": smallest}
    return summary, rejected


def floor_summary(runs: Sequence[tuple[float, Sequence[float]]]) -> dict[str, Any]:
    """Over the checked runs, each (Drake's separation from the twin [s], each twin′'s): how
    many runs Drake and the floor (some twin′; the first twin′) separate, and how early; and
    McNemar's exact test, one-sided, of Drake's separations against twin′₁'s (binomial on the
    runs only one of them separates: does Drake leave the twin's trajectory more often?)."""
    from scipy.stats import binomtest

    drake = [math.isfinite(d) for d, _ in runs]
    some = [any(math.isfinite(t) for t in primes) for _, primes in runs]
    first = [bool(primes) and math.isfinite(primes[0]) for _, primes in runs]
    drake_only = sum(a and not b for a, b in zip(drake, first))
    prime_only = sum(b and not a for a, b in zip(drake, first))
    earliest = [min(primes) for _, primes in runs if primes and math.isfinite(min(primes))]
    drake_times = [d for d, _ in runs if math.isfinite(d)]
    both = [(d, min(p)) for d, p in runs if math.isfinite(d) and p and math.isfinite(min(p))]
    return {"runs": len(runs), "separated_drake": sum(drake),
            "separated_some_twin_prime": sum(some), "separated_twin_prime_1": sum(first),
            "separated_drake_not_floor": sum(a and not b for a, b in zip(drake, some)),
            "separated_drake_not_twin_prime_1": drake_only,
            "separated_twin_prime_1_not_drake": prime_only,
            "mcnemar_exact_p": float(binomtest(drake_only, drake_only + prime_only,
                                               alternative="greater").pvalue)
            if drake_only + prime_only else 1.0,
            "median_separation_drake_s": float(np.median(drake_times)) if drake_times else None,
            "median_earliest_separation_twin_prime_s": float(np.median(earliest)) if earliest
            else None,
            "runs_floor_separates_no_later_than_drake": sum(p <= d for d, p in both),
            "runs_both_separate": len(both)}


def _frame(rows: Any):
    import pandas as pd

    return rows.reset_index(drop=True) if isinstance(rows, pd.DataFrame) else pd.DataFrame(list(rows))


def trajectory_summary(rows: Sequence[Mapping[str, Any]],
                       names: Sequence[str] | None = None) -> dict[str, Any]:
    """Over a study's checked runs (`names`: each run in words, default its scenario,
    controller and condition): how many, how many follow the twin's trajectory and how many
    left it (how early), the largest |Δq| before the first sign difference of S and in which
    run, how many runs have one and the earliest; NaN columns (runs the twin refuses) apart."""
    if names is None:
        names = [" ".join(str(r[k]) for k in ("scenario", "controller", "condition") if k in r)
                 for r in rows]
    measured = [(n, r) for n, r in zip(names, rows, strict=True)
                if not math.isnan(_float(r.get(TWIN_AGREEMENT_COLUMNS[0], math.nan)))]
    firsts = [_float(r.get(TWIN_AGREEMENT_COLUMNS[1], math.inf)) for _, r in measured]
    flipped = [t for t in firsts if math.isfinite(t)]
    largest = max(measured, key=lambda e: float(e[1][TWIN_AGREEMENT_COLUMNS[0]]), default=None)
    separations = [_float(r.get(TWIN_AGREEMENT_COLUMNS[2], math.inf)) for _, r in measured]
    apart = [t for t in separations if math.isfinite(t)]
    return {"runs": len(measured), "not_on_the_twin": len(rows) - len(measured),
            "following": len(measured) - len(apart),
            "separated": len(apart),
            "separated_without_a_sign_difference": sum(
                math.isfinite(t) and not math.isfinite(f) for t, f in zip(separations, firsts)),
            "earliest_separation_s": min(apart, default=None),
            "median_separation_s": float(np.median(apart)) if apart else None,
            "largest_position_difference_before_first_sign_difference_rad":
                None if largest is None else float(largest[1][TWIN_AGREEMENT_COLUMNS[0]]),
            "largest_in": None if largest is None else largest[0],
            "runs_with_a_sign_difference": len(flipped),
            "earliest_first_sign_difference_s": min(flipped, default=None),
            "median_first_sign_difference_s": float(np.median(flipped)) if flipped else None}


# --------------------------------------------------------------------------------- claims


def claim_margin(claim: Any, metrics: Mapping[str, Any], unavailable: Mapping[Any, str]) -> float | None:
    """How narrowly `claim` was decided on one scenario's metrics: a ranking's smallest
    |ln(next/previous)| between neighbours over its checks, an insensitivity's smallest
    | |change| − threshold | [% points]; None if a value is missing."""
    from stsmc.pipeline.analysis.claims import NEARLY_INSENSITIVE_THRESHOLD_PCT, claim_checks

    margins = []
    for check in claim_checks(claim, metrics, unavailable=unavailable):
        values = check.values
        if check.holds is None or any(v is None for v in values):
            continue
        if check.condition is None:  # insensitivity: (certain, uncertain, change %)
            margins.append(abs(abs(values[2]) - NEARLY_INSENSITIVE_THRESHOLD_PCT))
        else:
            finite = [float(v) for v in values]
            margins += [abs(math.log(b / a)) if a > 0 and b > 0 and math.isfinite(a * b)
                        else math.inf for a, b in zip(finite, finite[1:])]
    return min(margins) if margins else None


def claim_flips(compiled_frame: Any, drake_frame: Any, metadata: Mapping[str, Any],
                added: Sequence[str], prime_frame: Any = None) -> dict[str, Any]:
    """Every sweep claim decided on the sample's scenarios on both engines: how many claims have
    the same k/n, and each scenario whose verdict differs, with both margins (`claim_margin`).
    With `prime_frame` (the same runs on the first twin′, `twin_prime_frame`): the verdicts that
    flip between twin and twin′ beside those that flip between the engines, and Fisher's exact
    test (one-sided: the engines flip more) of the two counts over the decisions."""
    from pathlib import Path

    from scipy.stats import fisher_exact

    from stsmc.pipeline.studies.sweep.claims import (
        claim_catalogue,
        decide_over_sweep,
        scenario_runs,
        sweep_table,
    )

    compiled = scenario_runs(sweep_table(compiled_frame, metadata, Path("compiled sample")))
    drake = scenario_runs(sweep_table(drake_frame, metadata, Path("drake sample")))
    catalogue = claim_catalogue(added)
    ours_all = decide_over_sweep(compiled, catalogue)
    on_both = zip(ours_all, decide_over_sweep(drake, catalogue), strict=True)
    same, flips, shares, decisions = 0, [], {}, 0
    for ours, theirs in on_both:
        claim, name = ours.claim.claim, ours.claim.name
        shares[name] = {"compiled": f"{ours.share.k}/{ours.share.n}",
                        "drake": f"{theirs.share.k}/{theirs.share.n}"}
        same += (ours.share.k, ours.share.n) == (theirs.share.k, theirs.share.n)
        decisions += len(ours.decisions)
        for index in sorted(ours.decisions):
            a, b = ours.decisions[index], theirs.decisions.get(index)
            if a != b:
                flips.append({
                    "claim": name, "scenario": int(index), "compiled": a, "drake": b,
                    "margin_compiled": claim_margin(claim, compiled[index].metrics,
                                                    compiled[index].unavailable),
                    "margin_drake": claim_margin(claim, drake[index].metrics,
                                                 drake[index].unavailable)})
    found = {"claims": len(catalogue), "same_share": same, "decisions": decisions,
             "flipped_decisions": len(flips), "flipped_scenarios": flips,
             "differing_shares": {name: share for name, share in shares.items()
                                  if share["compiled"] != share["drake"]}}
    if prime_frame is not None:
        prime = scenario_runs(sweep_table(prime_frame, metadata, Path("twin′ sample")))
        prime_flips = sum(ours.decisions[i] != theirs.decisions.get(i)
                          for ours, theirs in zip(ours_all, decide_over_sweep(prime, catalogue),
                                                  strict=True)
                          for i in ours.decisions)
        table = [[len(flips), decisions - len(flips)], [prime_flips, decisions - prime_flips]]
        found.update(flipped_decisions_twin_prime=int(prime_flips),
                     fisher_p=float(fisher_exact(table, alternative="greater").pvalue)
                     if decisions else 1.0)
    return found


def twin_prime_frame_rows(drake_rows: Sequence[Mapping[str, Any]], which: int = 0) -> list[dict[str, Any]]:
    """The check's Drake rows with their metrics replaced by twin′ number `which`'s (a row
    without an ensemble as it is): the same runs as a table on the chaos floor."""
    rows = []
    for row in drake_rows:
        ensemble = _ensemble(row)
        base = {k: v for k, v in row.items() if k != TWIN_PRIME_COLUMN}
        if ensemble:
            base.update(ensemble[which]["metrics"], status=ensemble[which]["status"])
        rows.append(base)
    return rows
