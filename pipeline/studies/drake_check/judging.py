"""How one value of a checked run that is not bit-identical is judged (`Judged`): by its
tolerance on the twin's trajectory; off it (and for a switching-sensitive metric) against the
chaos floor, max(tolerance, FLOOR_FACTOR × the largest |twin′ − twin|) (`against_floor`); a
single sample's metric of a separated run over the sample only (`whole_run`). A separated run's
whole-run values are counted against twin′'s own (`floor_counts`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from stsmc.pipeline.studies.drake_check.trajectories import TWIN_PRIME_RUNS, float_or_nan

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


def whole_run(tolerances: Mapping[str, Any], column: str) -> bool:
    """A metric of the whole run: neither switching-sensitive (tolerances.yaml) nor of a
    single sample (SINGLE_SAMPLE_METRICS)."""
    import fnmatch

    from stsmc.pipeline.analysis.regression import is_switching_sensitive

    return not (is_switching_sensitive(tolerances, column)
                or any(fnmatch.fnmatchcase(column, p) for p in SINGLE_SAMPLE_METRICS))


def against_floor(d: Any, ensemble: Sequence[Mapping[str, Any]] | None,
                   duration: float = math.nan) -> Judged:
    """A numeric value beyond its tolerance in a separated run (or a switching-sensitive one),
    judged against the unit's twin′ ensemble: within max(tolerance, FLOOR_FACTOR × the largest
    |twin′ − twin|); a non-finite Drake value passes if some twin′ has the same. An instant
    never reached (a `*_time_s*` of +∞) counts as the run's end, `duration` [s]."""
    def value(v: Any) -> float:
        v = float_or_nan(v)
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
        t, d = float_or_nan(twin.get(metric)), float_or_nan(row.get(metric))
        primes = [float_or_nan(p["metrics"].get(metric)) for p in ensemble]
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
