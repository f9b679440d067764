"""How `stsmc verify` compares: a unit's committed rows with its fresh ones (`compare_rows`,
paired on the unit's keys, numbers within results/tolerances.yaml, strings equal, a missing
value only with a missing value) and two JSON documents leaf by leaf (`compare_documents`),
into the differences and a study's report; the types every part of the verification shares
(`Unit`, `Difference`, `StudyReport`, `VerificationError`). The Drake check judges its values
by the same rule (`drake_check`)."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from stsmc.pipeline.studies.parts import StudyError, Task
from stsmc.pipeline.studies.values import plain_value

# where and how, not what, was computed (the engine: a row's simulator, `simulators.ENGINES`)
STAMP_COLUMNS = frozenset({"package_version", "git_revision", "engine"})
# columns a study adds when it writes its table, which its units' results lack by construction:
# where the unit sits in the study (the tune's design is compared as the trial's input)
WRITTEN_COLUMNS = {"calibration": frozenset({"origin"}),
                   "tune": frozenset({"setup", "controller", "trial", "rule_designed", "on_front"})}
WRITTEN_PREFIXES = {"tune": ("design_",)}
# A source revision as the results stamp it (provenance.source_revision: 12 hex digits, maybe
# "+dirty"); the 16-digit parameter and study hashes are not stamps but identities.
REVISION_STAMP = re.compile(r"(?<![0-9a-f])[0-9a-f]{12}(\+dirty)?(?![0-9a-f])")


class VerificationError(StudyError):
    """A committed study that cannot be verified (missing or unreadable table)."""


@dataclass(frozen=True)
class Unit:
    """One unit of a committed study to evaluate again: its task and its committed rows."""

    study: str  # one of STUDIES
    name: str  # e.g. "scenario 17", "trial 3 of hostsmc on setup 9 (certain)"
    task: Task | None  # None: a table an analysis wrote (compared, not run)
    committed: Any  # DataFrame: the unit's rows as the study wrote them
    keys: tuple[str, ...]  # columns that pair fresh rows with committed ones
    extra: Mapping[str, Any] = field(default_factory=dict)  # committed summary values (calibration,
    # inference)
    more: tuple[Task, ...] = ()  # further tasks whose rows are the unit's too (an inference
    # particle's baselines)


@dataclass(frozen=True)
class Difference:
    unit: str
    row: str
    column: str
    committed: Any
    fresh: Any
    allowed: float | None  # atol + rtol·|committed|; None for non-numbers
    beyond: bool  # outside the tolerance (or unequal, for non-numbers)
    # outside it, but a switching-sensitive metric of a run that differs in the last bits (another
    # CPU's trajectory): reported, not judged (results/tolerances.yaml's switching_sensitive)
    sensitive: bool = False

    @property
    def absolute(self) -> float:
        try:
            return abs(float(self.fresh) - float(self.committed))
        except (TypeError, ValueError):
            return math.inf

    @property
    def relative(self) -> float:
        try:
            scale = abs(float(self.committed))
        except (TypeError, ValueError):
            return math.inf
        return self.absolute / scale if scale > 0 else (0.0 if self.absolute == 0 else math.inf)

    def __str__(self) -> str:
        return self.describe()

    def describe(self, reference: str = "committed", candidate: str = "fresh") -> str:
        """One line naming the two values as `reference` and `candidate` (a Drake check's: the
        twin's and Drake's)."""
        line = (f"{self.unit}, {self.row}, {self.column}: {reference} {self.committed!r}, "
                f"{candidate} {self.fresh!r}")
        if self.allowed is None:
            return line
        return f"{line}, |difference| {self.absolute:.3g} > allowed {self.allowed:.3g}"


@dataclass(frozen=True)
class StudyReport:
    study: str
    units: tuple[str, ...]
    values: int  # values compared
    identical: int  # of which bit-identical
    largest_absolute: Difference | None  # the largest numeric difference, by its share of the tolerance
    beyond: tuple[Difference, ...]
    revision: str  # the source revision the study was computed at
    wall_s: float
    sensitive: tuple[Difference, ...] = ()  # beyond tolerance, not judged (Difference.sensitive)

    @property
    def passed(self) -> bool:
        return not self.beyond


def is_missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def compare_rows(unit: Unit, fresh_rows: Sequence[Mapping[str, Any]], tolerances: Mapping[str, Any],
                 ) -> tuple[int, int, list[Difference]]:
    """(values compared, identical, every difference) between a unit's committed rows and its
    fresh ones, paired on `unit.keys`. A row or column on one side only is a difference. In a
    row whose metrics other than the switching-sensitive ones are not all bit-identical (a
    trajectory that differs in the last bits: another CPU), a switching-sensitive metric beyond
    tolerance is marked `sensitive` instead of `beyond`."""
    from stsmc.pipeline.analysis.regression import is_switching_sensitive, tolerance_for

    skipped = STAMP_COLUMNS | WRITTEN_COLUMNS.get(unit.study, frozenset())
    committed = {tuple(plain_value(row[k]) for k in unit.keys): row
                 for row in unit.committed.to_dict("records")}
    fresh = {tuple(plain_value(row.get(k)) for k in unit.keys): row for row in fresh_rows}
    compared = identical = 0
    differences: list[Difference] = []
    for key in sorted(set(committed) | set(fresh), key=str):
        label = "/".join(str(k) for k in key)
        if key not in fresh or key not in committed:
            differences.append(Difference(unit.name, label, "*", "present" if key in committed
                                          else "absent", "present" if key in fresh else "absent",
                                          None, True))
            continue
        ours, theirs = committed[key], fresh[key]
        # a committed table holds the union of its units' columns: a column missing from this
        # fresh row must be missing (NaN) in the committed one too
        prefixes = WRITTEN_PREFIXES.get(unit.study, ())
        columns = (set(ours) | set(theirs)) - skipped - set(unit.keys)
        columns = sorted(c for c in columns if not c.startswith(prefixes))
        perturbed = any(
            plain_value(ours.get(c)) != plain_value(theirs.get(c)) for c in columns
            if not is_switching_sensitive(tolerances, c)
            and not (is_missing(plain_value(ours.get(c)))
                     and is_missing(plain_value(theirs.get(c)))))
        for column in columns:
            a, b = plain_value(ours.get(column)), plain_value(theirs.get(column))
            compared += 1
            if is_missing(a) and is_missing(b):
                identical += 1
                continue
            numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in (a, b))
            if numeric:
                if a == b:
                    identical += 1
                    continue
                controller, condition = (str(ours.get("controller", "")), str(ours.get("condition", "")))
                tol = tolerance_for(tolerances, controller, condition, column)
                allowed = tol["atol"] + tol["rtol"] * abs(a)
                beyond = not (abs(b - a) <= allowed if math.isfinite(a) and math.isfinite(b)
                              else a == b)
                sensitive = beyond and perturbed and is_switching_sensitive(tolerances, column)
                differences.append(Difference(unit.name, label, column, a, b, allowed,
                                              beyond and not sensitive, sensitive))
            elif a == b:
                identical += 1
            else:
                differences.append(Difference(unit.name, label, column, a, b, None, True))
    return compared, identical, differences


def flatten(document: Any, prefix: str = "") -> dict[str, Any]:
    """A JSON document as {"a/b/0/c": leaf}."""
    if isinstance(document, Mapping):
        items = document.items()
    elif isinstance(document, list):
        items = enumerate(document)
    else:
        return {prefix: document}
    flat: dict[str, Any] = {}
    for key, value in items:
        flat.update(flatten(value, f"{prefix}/{key}" if prefix else str(key)))
    return flat


def compare_documents(name: str, committed: Any, fresh: Any, tolerances: Mapping[str, Any],
                      ) -> tuple[int, int, list[Difference]]:
    """(values, identical, differences) of two JSON documents, leaf by leaf: numbers within
    the tolerance of their last key (as a metric name), anything else equal once the
    revision stamps are masked."""
    from stsmc.pipeline.analysis.regression import tolerance_for

    ours, theirs = flatten(committed), flatten(fresh)
    compared = identical = 0
    differences = []
    for path in sorted(set(ours) | set(theirs)):
        if path.rsplit("/", 1)[-1] in STAMP_COLUMNS:
            continue
        compared += 1
        a, b = ours.get(path), theirs.get(path)
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in (a, b))
        if numeric and a != b:
            tol = tolerance_for(tolerances, "", "", path.rsplit("/", 1)[-1])
            allowed = tol["atol"] + tol["rtol"] * abs(a)
            differences.append(Difference(name, path, path.rsplit("/", 1)[-1], a, b, allowed,
                                          not abs(b - a) <= allowed))
        elif not numeric and (REVISION_STAMP.sub("", str(a)) != REVISION_STAMP.sub("", str(b))
                              or (path in ours) != (path in theirs)):
            differences.append(Difference(name, path, path.rsplit("/", 1)[-1], a, b, None, True))
        else:
            identical += 1
    return compared, identical, differences


def study_report(study: str, units: Sequence[str], compared: int, identical: int,
                 differences: Sequence[Difference], revision: str, wall_s: float,
                 ) -> StudyReport:
    numeric = [d for d in differences if d.allowed is not None and math.isfinite(d.absolute)
               and not d.sensitive]
    largest = max(numeric, key=lambda d: (d.absolute / d.allowed if d.allowed else math.inf),
                  default=None)
    return StudyReport(study, tuple(units), compared, identical, largest,
                       tuple(d for d in differences if d.beyond), revision, wall_s,
                       tuple(d for d in differences if d.sensitive))
