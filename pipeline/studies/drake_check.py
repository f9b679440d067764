"""Every study checks a sample of itself on Drake (SPEC §12: a fast path is a twin of its
reference, never a second truth).

A study on the compiled twin (`simulators`, engine "compiled") re-runs a seeded sample of its
units on Drake — at least `DRAKE_SHARE` of them and at least `DRAKE_MINIMUM` (more on request) —
in the same Dask session, and compares every value of each unit's rows with the twin's by
`verify.compare_rows` and `results/tolerances.yaml`: the same rule as `stsmc verify` uses for
another CPU's last bits. The twin and Drake solve the same dynamics in another order of
round-off, so their trajectories always differ in the last bits: a switching-sensitive metric
(tolerances.yaml's `switching_sensitive`: final error, reaching time, steady-state chattering)
beyond tolerance is reported, not judged; every other value beyond tolerance fails the study
(`DrakeCheck.failure`, one line naming the unit), whose parts stay for `--resume` or a rerun with
`--engine drake`.

The sample is a function of (the study's check seed, the study, the unit count) alone, and its
result goes into the study's provenance (`DrakeCheck.provenance`: the units, the values
compared and identical, the largest difference and its share of the tolerance): a study's table
is byte-identical for any number of workers, in one go or resumed.

A sweep's checked scenarios also compare the trajectories (`twin_agreement`: the largest |Δq|
before the first sample where sgn S differs, and when that happens) and the claims' decisions
(`claim_flips`: every claim's k/n over the sample on both engines, each flipped scenario named
with the margins its verdict was decided by).
"""

from __future__ import annotations

import dataclasses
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
# round-off alone keeps the twin's q within this of Drake's (SPEC §12; ≤ 2e-10 rad over the ten
# default runs, tests/test_twin.py); a run whose q leaves it has separated from Drake's trajectory
TRAJECTORY_ATOL = 1e-9  # rad
# A run separates through a discontinuity that a last bit decides (a sign flip of S, an encoder
# count, a saturated bang-bang limit cycle: measured on the N = 512 sweep's 64-scenario sample,
# 245 of 640 runs), after which its metrics agree only statistically. A twin that follows Drake
# in fewer runs than this share is not explained by them: the check fails.
MIN_FOLLOWING_SHARE = 0.25  # -, of the checked runs (measured: 395/640 = 62 %)


def default_tolerances_path():
    """The repository's results/tolerances.yaml (what `stsmc verify` and the regression
    checks use)."""
    from stsmc.pipeline.provenance import REPO_ROOT

    return REPO_ROOT / "results" / "tolerances.yaml"


def default_tolerances() -> dict[str, Any]:
    """`default_tolerances_path()`'s tolerances, normalised."""
    from stsmc.pipeline.check import load_tolerances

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


def twin_agreement(drake_outcome: Any, run: Mapping[str, Any]) -> dict[str, float]:
    """The Drake run `drake_outcome` (of `simulate_run(**run)`) beside the twin's of the same
    run: the largest |q_twin − q_drake| [rad] before the first sample where sgn S of some joint
    differs, that sample's time [s] (+∞: none in the run), and the first sample's time where
    |Δq| > TRAJECTORY_ATOL on some joint (+∞: they stay together). NaN for a run the twin
    refuses."""
    from stsmc.pipeline.twin import TwinUnsupported, simulate_run_twin

    try:
        twin = simulate_run_twin(**run)
    except TwinUnsupported:
        return dict.fromkeys(TWIN_AGREEMENT_COLUMNS, math.nan)
    gap, first = trajectory_agreement(drake_outcome.log, twin.log)
    return dict(zip(TWIN_AGREEMENT_COLUMNS,
                    (gap, first, separation_time(drake_outcome.log, twin.log)), strict=True))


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
    from stsmc.pipeline.studies.verify import _plain

    found = set()
    for row in rows:
        value = row.get(TWIN_AGREEMENT_COLUMNS[2])
        if value is not None and not math.isnan(float(value)) and math.isfinite(float(value)):
            found.add("/".join(str(_plain(row.get(k))) for k in keys))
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
class DrakeCheck:
    study: str
    units: tuple[str, ...]
    values: int  # values compared
    identical: int  # of which bit-identical
    largest: Any  # verify.Difference or None: the largest by its share of the tolerance
    sensitive: int  # values beyond tolerance reported, not judged: switching-sensitive ones,
    # and every value of a run that left the twin's trajectory (`separated_rows`)
    beyond: tuple[Any, ...]  # verify.Difference beyond tolerance: the study fails
    trajectories: Mapping[str, Any] | None = None  # a sweep's: twin_agreement over the sample
    claims: Mapping[str, Any] | None = None  # a sweep's: claim_flips over the sample

    @property
    def failure(self) -> StudyError | None:
        """The one line a failed check ends the study with (None if it passed): a value beyond
        tolerance, or (a sweep's) trajectories apart by more than TRAJECTORY_ATOL before S first
        changes sign differently."""
        trajectories = self.trajectories or {}
        runs, following = trajectories.get("runs"), trajectories.get("following")
        if runs and following is not None and following < MIN_FOLLOWING_SHARE * runs:
            return StudyError(f"{self.study}: the compiled twin follows Drake's trajectory (|Δq| ≤ "
                              f"{TRAJECTORY_ATOL:g} rad) in only {following} of {runs} checked "
                              f"runs (< {MIN_FOLLOWING_SHARE:.0%}): rerun with --engine drake, "
                              "and report it")
        if not self.beyond:
            return None
        first = self.beyond[0]
        more = f" (and {len(self.beyond) - 1} more values)" if len(self.beyond) > 1 else ""
        return StudyError(f"{self.study}: the compiled twin differs from Drake beyond tolerance in "
                          f"{first.describe('twin', 'Drake')}{more}: rerun with --engine drake, "
                          "and report it")

    def provenance(self) -> dict[str, Any]:
        """What the study's provenance records of the check (JSON; no wall times, so the table
        is the same however it was computed)."""
        largest = None
        if self.largest is not None:
            d = self.largest
            largest = {"unit": d.unit, "row": d.row, "column": d.column, "compiled": d.committed,
                       "drake": d.fresh, "absolute": d.absolute, "allowed": d.allowed,
                       "share_of_tolerance": d.absolute / d.allowed if d.allowed else None}
        return {"engine": "drake", "units": list(self.units), "values": self.values,
                "identical": self.identical, "largest_difference": largest,
                "switching_sensitive_reported": self.sensitive, "beyond_tolerance": len(self.beyond),
                **({"trajectories": dict(self.trajectories)} if self.trajectories else {}),
                **({"claims": dict(self.claims)} if self.claims else {})}

    def summary(self) -> str:
        """One line for the terminal."""
        line = (f"Drake check of {len(self.units)} {self.study} units: {self.values} values, "
                f"{self.identical} bit-identical")
        if self.largest is not None:
            d = self.largest
            where = f"{d.unit} ({d.row})" if d.row else d.unit
            line += (f"; largest difference {d.column} of {where} at "
                     f"{d.absolute / d.allowed:.2g} of its tolerance" if d.allowed else "")
        trajectories = self.trajectories or {}
        if trajectories.get("separated"):
            line += (f"; {trajectories['separated']} of {trajectories['runs']} runs left the "
                     "twin's trajectory (their values compared statistically)")
        if self.sensitive:
            line += f"; {self.sensitive} values beyond tolerance reported, not judged"
        if self.claims:
            line += (f"; claims' k/n the same on both engines for {self.claims['same_share']} of "
                     f"{self.claims['claims']} claims")
        return line + ("" if not self.beyond else f"; {len(self.beyond)} BEYOND tolerance")


def compare_units(study: str, units: Sequence[CheckUnit], drake: Mapping[int, Any],
                  tolerances: Mapping[str, Any],
                  fresh_rows: Callable[[CheckUnit, Any], list[Mapping[str, Any]]] | None = None,
                  ) -> DrakeCheck:
    """Each unit's twin rows against its Drake result (`drake`: task key → the task's result;
    `fresh_rows` turns one into rows, default: the result as a list of rows)."""

    from stsmc.pipeline.studies.verify import Unit, _report, compare_rows

    compared = identical = 0
    differences = []
    for unit in units:
        result = drake[unit.task.key]
        rows = fresh_rows(unit, result) if fresh_rows else _frame(result).to_dict("records")
        apart = separated_rows(rows, unit.keys)
        # both sides as one frame each: the same columns whether a side was computed now (a
        # list of rows) or kept (read back from its part), so the counts do not depend on it
        rows = _frame([{k: v for k, v in row.items() if k not in TWIN_AGREEMENT_COLUMNS}
                       for row in rows]).to_dict("records")
        committed = _frame(unit.compiled)
        n, same, found = compare_rows(Unit(study, unit.name, unit.task, committed, unit.keys), rows,
                                      tolerances)
        # a run that left the twin's trajectory agrees only statistically: reported, not judged
        found = [dataclasses.replace(d, beyond=False, sensitive=True)
                 if d.beyond and d.row in apart else d for d in found]
        compared, identical, differences = compared + n, identical + same, differences + found
    report = _report(study, [u.name for u in units], compared, identical, differences, "", 0.0)
    return DrakeCheck(study, report.units, report.values, report.identical,
                      report.largest_absolute, len(report.sensitive), report.beyond)


def _frame(rows: Any):
    import pandas as pd

    return rows.reset_index(drop=True) if isinstance(rows, pd.DataFrame) else pd.DataFrame(list(rows))


def trajectory_summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Over a sweep's checked runs: how many, the largest |Δq| before the first sign difference
    of S, how many runs have one and the earliest; NaN columns (runs the twin refuses) apart."""
    measured = [r for r in rows if not math.isnan(float(r.get(TWIN_AGREEMENT_COLUMNS[0], math.nan)))]
    firsts = [float(r[TWIN_AGREEMENT_COLUMNS[1]]) for r in measured]
    flipped = [t for t in firsts if math.isfinite(t)]
    largest = max(measured, key=lambda r: float(r[TWIN_AGREEMENT_COLUMNS[0]]), default=None)
    separations = [float(r.get(TWIN_AGREEMENT_COLUMNS[2], math.inf)) for r in measured]
    apart = [t for t in separations if math.isfinite(t)]
    return {"runs": len(measured), "not_on_the_twin": len(rows) - len(measured),
            "following": len(measured) - len(apart),
            "separated": len(apart),
            "separated_without_a_sign_difference": sum(
                math.isfinite(t) and not math.isfinite(f) for t, f in zip(separations, firsts)),
            "earliest_separation_s": min(apart, default=None),
            "median_separation_s": float(np.median(apart)) if apart else None,
            "largest_position_difference_before_first_sign_difference_rad":
                None if largest is None else float(largest[TWIN_AGREEMENT_COLUMNS[0]]),
            "largest_in": None if largest is None else " ".join(
                str(largest[k]) for k in ("scenario", "controller", "condition") if k in largest),
            "runs_with_a_sign_difference": len(flipped),
            "earliest_first_sign_difference_s": min(flipped, default=None),
            "median_first_sign_difference_s": float(np.median(flipped)) if flipped else None}


# --------------------------------------------------------------------------------- claims


def claim_margin(claim: Any, metrics: Mapping[str, Any], unavailable: Mapping[Any, str]) -> float | None:
    """How narrowly `claim` was decided on one scenario's metrics: a ranking's smallest
    |ln(next/previous)| between neighbours over its checks, an insensitivity's smallest
    | |change| − threshold | [% points]; None if a value is missing."""
    from stsmc.pipeline.report.claims import NEARLY_INSENSITIVE_THRESHOLD_PCT, claim_checks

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
                added: Sequence[str]) -> dict[str, Any]:
    """Every sweep claim decided on the sample's scenarios on both engines: how many claims have
    the same k/n, and each scenario whose verdict differs, with both margins (`claim_margin`)."""
    from pathlib import Path

    from stsmc.pipeline.studies.claims import (
        claim_catalogue,
        decide_over_sweep,
        scenario_runs,
        sweep_table,
    )

    compiled = scenario_runs(sweep_table(compiled_frame, metadata, Path("compiled sample")))
    drake = scenario_runs(sweep_table(drake_frame, metadata, Path("drake sample")))
    catalogue = claim_catalogue(added)
    on_both = zip(decide_over_sweep(compiled, catalogue), decide_over_sweep(drake, catalogue),
                  strict=True)
    same, flips, shares = 0, [], {}
    for ours, theirs in on_both:
        claim, name = ours.claim.claim, ours.claim.name
        shares[name] = {"compiled": f"{ours.share.k}/{ours.share.n}",
                        "drake": f"{theirs.share.k}/{theirs.share.n}"}
        same += (ours.share.k, ours.share.n) == (theirs.share.k, theirs.share.n)
        for index in sorted(ours.decisions):
            a, b = ours.decisions[index], theirs.decisions.get(index)
            if a != b:
                flips.append({
                    "claim": name, "scenario": int(index), "compiled": a, "drake": b,
                    "margin_compiled": claim_margin(claim, compiled[index].metrics,
                                                    compiled[index].unavailable),
                    "margin_drake": claim_margin(claim, drake[index].metrics,
                                                 drake[index].unavailable)})
    return {"claims": len(catalogue), "same_share": same, "flipped_scenarios": flips,
            "differing_shares": {name: share for name, share in shares.items()
                                 if share["compiled"] != share["drake"]}}
