"""The Drake check made (`compare_units`): each unit's twin rows against its Drake rows by
the verification's rule (`verification.compare.compare_rows`), every value judged
(`judging`), the runs' trajectories and the chaos floor summed up (`trajectories`,
`statistics`) and the tests over the sample, into a `DrakeCheck`."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from stsmc.pipeline.studies.drake_check.judging import (
    Judged,
    against_floor,
    floor_counts,
    whole_run,
)
from stsmc.pipeline.studies.drake_check.record import DrakeCheck
from stsmc.pipeline.studies.drake_check.statistics import (
    floor_exceedances,
    floor_summary,
    metric_tests,
)
from stsmc.pipeline.studies.drake_check.trajectories import (
    TWIN_AGREEMENT_COLUMNS,
    TWIN_PRIME_COLUMN,
    float_or_nan,
    separated_rows,
    trajectory_summary,
    twin_prime_ensemble,
)
from stsmc.pipeline.studies.parts import Task


@dataclass(frozen=True)
class CheckUnit:
    """One unit of a study to re-run on Drake: its name, its Drake task and the twin's rows."""

    name: str  # e.g. "scenario 17"
    task: Task  # on Drake (`drake_task`)
    compiled: Sequence[Mapping[str, Any]]  # the unit's rows as the study computed them
    keys: tuple[str, ...]  # the columns that pair rows (e.g. controller, condition)


def _frame(rows: Any):
    import pandas as pd

    return rows.reset_index(drop=True) if isinstance(rows, pd.DataFrame) else pd.DataFrame(list(rows))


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
        ensembles = {label: twin_prime_ensemble(row)
                     for label, row in zip(labels, rows, strict=True)}
        for label, row in zip(labels, rows, strict=True):
            agreement.append((f"{unit.name} ({label})" if label else unit.name, row))
            if ensembles[label] is not None:
                floor_runs.append((float_or_nan(row.get(TWIN_AGREEMENT_COLUMNS[2])),
                                   [float_or_nan(p.get("separation_s")) for p in ensembles[label]]))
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
                duration = float_or_nan(twin_rows.get(d.row, {}).get("duration_s"))
                found_floor = against_floor(d, ensembles.get(d.row), duration)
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
            if label not in apart and not math.isfinite(
                    float_or_nan(ensemble[0].get("separation_s"))):
                continue  # neither Drake nor twin′₁ left the twin's trajectory
            name = f"{unit.name} ({label})" if label else unit.name
            for metric, prime in ensemble[0]["metrics"].items():
                values = (float_or_nan(row.get(metric)), float_or_nan(twin.get(metric)),
                          float_or_nan(prime))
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
