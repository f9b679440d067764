"""A sweep's table: runs.parquet read and checked (`SweepTable`, `read_sweep_table`), whether it
was made with these parameters (`check_made_with`), and its rows per scenario as the single-run
verdicts see them (`ScenarioRuns`, `scenario_runs`).

What the claims (`sweep.claims`), the effect sizes (`sweep.ratios`) and the distance to the
paper (`sweep.paper_distance`) read; one place that knows the table's columns and statuses
(the report's tables of the claims: `sweep.tables`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stsmc.pipeline.report.common import (
    CHATTERING_METRICS,
    ERROR_METRICS,
    STEADY_METRIC_OF,
    RunKey,
)
from stsmc.pipeline.studies.values import column_records

RUN_STATUSES = ("ok", "diverged", "error")  # what `stsmc sweep` writes in the status column
CLAIM_METRICS = tuple(
    metric
    for base in (*ERROR_METRICS, *CHATTERING_METRICS)
    for metric in (base, STEADY_METRIC_OF[base])
)


class SweepTableError(Exception):
    """A runs.parquet that cannot be analysed (missing, unreadable, wrong columns); the message
    is one line for the user."""


# --------------------------------------------------------------------------------- the table


@dataclass(frozen=True)
class SweepTable:
    """A sweep's rows (one per scenario × controller × condition) and its stored metadata."""

    frame: Any  # pandas.DataFrame as `stsmc sweep` writes it
    metadata: Mapping[str, Any]  # `stsmc.pipeline.studies.sweep.run.read_sweep_metadata`
    path: Path

    @property
    def scenarios(self) -> list[int]:
        return sorted(int(i) for i in self.frame["scenario"].unique())

    @property
    def seed(self) -> int:
        return int(self.frame["sweep_seed"].iloc[0])

    def factor_specs(self) -> dict[str, Any]:
        """Every factor of the sweep with its spec as params.yaml writes it (a plain value when
        fixed, else {distribution, low, high} or {distribution: choice, values})."""
        specs = self.metadata.get("sweep", {}).get("factors", {})
        return {name: specs.get(name) for name in self.metadata.get("factors", [])}

    def provenance(self) -> dict[str, Any]:
        """Where the rows come from: the sweep's package version, source revision, parameter
        hash (sweep_hash: everything the rows depend on but N), seed, N and run duration."""
        first = self.frame.iloc[0]
        return {
            "package_version": str(first["package_version"]),
            "git_revision": str(first["git_revision"]),
            "sweep_hash": str(first["sweep_hash"]),
            "sweep_seed": self.seed,
            "scenarios": len(self.scenarios),
            "duration_s": self.metadata.get("sweep", {}).get("duration"),
        }


def required_columns(factors: Sequence[str]) -> list[str]:
    """Columns the claims need. The t ≥ T₀ metrics are not among them: runs no longer than T₀
    have none, and their claims are then decided nowhere (every scenario "no finite value")."""
    return [
        "scenario", "controller", "condition", "status", "message", "sweep_seed", *factors,
        *ERROR_METRICS, *CHATTERING_METRICS, "package_version", "git_revision", "sweep_hash",
    ]  # fmt: skip


def read_sweep_table(path: Path) -> SweepTable:
    """runs.parquet as a SweepTable; SweepTableError (one line) if it is missing, unreadable,
    lacks a column the claims need, or holds duplicate or unknown rows."""
    import pandas as pd

    from stsmc.pipeline.studies.parts import StudyError
    from stsmc.pipeline.studies.sweep.run import read_sweep_metadata

    path = Path(path)
    if not path.is_file():
        raise SweepTableError(f"{path}: sweep table not found (run `stsmc sweep` first)")
    try:
        metadata = read_sweep_metadata(path)
        frame = pd.read_parquet(path)
    except StudyError as exc:
        raise SweepTableError(str(exc)) from None
    except Exception as exc:  # pyarrow's errors for a truncated or corrupt file vary
        raise SweepTableError(f"{path}: unreadable sweep table ({type(exc).__name__})") from None
    return sweep_table(frame, metadata, path)


def sweep_table(frame: Any, metadata: Mapping[str, Any], path: Path) -> SweepTable:
    """Check a sweep table held in memory (what `read_sweep_table` does after reading)."""
    missing = [c for c in required_columns(metadata.get("factors", [])) if c not in frame.columns]
    if missing:
        more = len(missing) - 5
        shown = ", ".join(missing[:5]) + (f" and {more} more" if more > 0 else "")
        raise SweepTableError(f"{path}: not a sweep table of this version: no column {shown}")
    if frame.empty:
        raise SweepTableError(f"{path}: the sweep table has no rows")
    unknown = sorted(set(frame["status"]) - set(RUN_STATUSES))
    if unknown:
        raise SweepTableError(
            f"{path}: unknown run status {unknown[0]!r} (allowed: {', '.join(RUN_STATUSES)})")
    duplicated = frame.duplicated(["scenario", "controller", "condition"])
    if duplicated.any():
        row = frame[duplicated].iloc[0]
        raise SweepTableError(
            f"{path}: two rows of scenario {row['scenario']} {row['controller']}/{row['condition']}"
        )
    for column in ("sweep_hash", "sweep_seed"):
        if frame[column].nunique() != 1:
            raise SweepTableError(f"{path}: rows of more than one sweep ({column} differs)")
    return SweepTable(frame=frame, metadata=metadata, path=path)


@dataclass(frozen=True)
class ScenarioRuns:
    """One scenario's runs as the single-run verdicts see them."""

    metrics: dict[str, dict[str, dict[str, float]]]  # {controller: {condition: {metric: value}}}
    unavailable: dict[RunKey, str]  # runs that did not finish → why
    status: dict[RunKey, str]  # every run in the table → its status


def scenario_runs(table: SweepTable) -> dict[int, ScenarioRuns]:
    """Every scenario's rows, keyed by scenario index."""
    result: dict[int, ScenarioRuns] = {}
    present = [m for m in CLAIM_METRICS if m in table.frame.columns]
    read = ["controller", "condition", "status", "message", *present]
    for index, rows in table.frame.groupby("scenario", sort=True):
        metrics: dict[str, dict[str, dict[str, float]]] = {}
        unavailable: dict[RunKey, str] = {}
        status: dict[RunKey, str] = {}
        for row in column_records(rows, read):
            key = (row["controller"], row["condition"])
            status[key] = row["status"]
            if row["status"] != "ok":
                message = row["message"] if isinstance(row["message"], str) else ""
                unavailable[key] = f"status {row['status']!r}" + (f": {message}" if message else "")
            values = {m: float(row[m]) for m in present if _is_real(row[m])}
            metrics.setdefault(key[0], {})[key[1]] = values
        result[int(index)] = ScenarioRuns(metrics, unavailable, status)
    return result


def _is_real(value: Any) -> bool:
    return isinstance(value, int | float | np.floating | np.integer) and not isinstance(value, bool)


def run_status_counts(runs_by_scenario: Mapping[int, ScenarioRuns]) -> dict[str, dict[str, int]]:
    """{"controller/condition": {status: scenarios}}, every status and every run seen."""
    counts: dict[str, dict[str, int]] = {}
    for runs in runs_by_scenario.values():
        for (controller, condition), status in runs.status.items():
            key = f"{controller}/{condition}"
            counts.setdefault(key, dict.fromkeys(RUN_STATUSES, 0))[status] += 1
    return dict(sorted(counts.items()))


def run_value(runs: ScenarioRuns, key: RunKey, metric: str) -> float | None:
    if key in runs.unavailable:
        return None
    value = runs.metrics.get(key[0], {}).get(key[1], {}).get(metric)
    return value if value is not None and math.isfinite(value) else None


def check_made_with(table: SweepTable, params: Any) -> None:
    """SweepTableError unless the table was made with `params` (a Params) apart from its own
    sweep section (N, duration, …, stored in the table): the claims read T₀ from `params`,
    and results from other simulation or report settings must not be reported as these."""
    from stsmc.pipeline.config import ParamsError, params_from_dict
    from stsmc.pipeline.studies.sweep.run import sweep_hash

    data = params.to_dict()
    data["sweep"] = dict(table.metadata.get("sweep", {}))
    try:
        expected = sweep_hash(params_from_dict(data, source=str(table.path)))
    except ParamsError as exc:
        raise SweepTableError(f"{table.path}: its sweep section does not load: {exc}") from None
    found = table.provenance()["sweep_hash"]
    if found != expected:
        raise SweepTableError(
            f"{table.path}: made with other parameters than {params.source or 'these'} (sweep "
            f"hash {found}, the parameters give {expected}): re-run `stsmc sweep`"
        )
