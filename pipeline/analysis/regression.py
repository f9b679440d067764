"""Regression check: fresh metrics vs a committed baseline, within per-metric tolerances.

Tolerance file (YAML, or JSON with a .json suffix):

    default: {rtol: 1.0e-3, atol: 1.0e-9}     # for every metric not matched below
    metrics:
      rms_error_m: {rtol: 0.02, atol: 1.0e-6}  # exact metric name
      "torque_*": {rtol: 0.05}                  # glob (fnmatch) on the metric name
      "tsmc/uncertain/reaching_time_s": {atol: 0.01}   # a pattern with "/" matches
                                                        # controller/condition/metric

Lookup order: exact "controller/condition/metric", exact metric name, then the glob patterns
in file order (first match wins), then `default`. A missing rtol/atol in an entry is 0.
A value passes if |fresh − baseline| ≤ atol + rtol·|baseline| (numpy.isclose's rule, the
baseline being the reference). null (a non-finite value in metrics.json) equals only null.
"""

from __future__ import annotations

import fnmatch
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import yaml

from stsmc.pipeline.analysis.metrics import NON_RUN_KEYS

DEFAULT_TOLERANCE = {"rtol": 0.0, "atol": 0.0}  # used when a file gives no `default`


@dataclass(frozen=True)
class Deviation:
    """One metric (or whole run, metric "*") where fresh and baseline disagree."""

    controller: str
    condition: str
    metric: str
    baseline: float | None  # baseline value (None: missing or null)
    fresh: float | None  # fresh value (None: missing or null)
    allowed: float | None  # atol + rtol·|baseline| [metric's unit]; None when not applicable
    reason: str  # "outside tolerance", "missing in fresh", "missing in baseline", "null mismatch"

    def __str__(self) -> str:
        where = f"{self.controller}/{self.condition}/{self.metric}"
        if self.allowed is None:
            return f"{where}: {self.reason} (baseline {self.baseline}, fresh {self.fresh})"
        difference = abs(self.fresh - self.baseline)  # type: ignore[operator]
        return (
            f"{where}: {self.reason}: baseline {self.baseline!r}, fresh {self.fresh!r}, "
            f"|difference| {difference:.6g} > allowed {self.allowed:.6g}"
        )


def _tolerance_entry(entry: Any, where: str) -> dict[str, float]:
    if not isinstance(entry, Mapping):
        raise ValueError(
            f"tolerance {where} must be a mapping with rtol/atol, got {entry!r}"
        )
    unknown = set(entry) - {"rtol", "atol"}
    if unknown:
        raise ValueError(f"tolerance {where}: unknown keys {sorted(unknown)}")
    result = {}
    for key in ("rtol", "atol"):
        value = float(entry.get(key, 0.0))
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"tolerance {where}.{key} must be a finite number >= 0, got {value}")
        result[key] = value
    return result


def normalise_tolerances(raw: Mapping[str, Any]) -> dict[str, Any]:
    """`{"default": {rtol, atol}, "metrics": {pattern: {rtol, atol}}}` from a parsed file,
    validated (ValueError on unknown keys or negative/non-numeric tolerances)."""
    if not isinstance(raw, Mapping):
        raise ValueError("a tolerance file must hold a mapping")
    unknown = set(raw) - {"default", "metrics", "switching_sensitive"}
    if unknown:
        raise ValueError(f"tolerance file: unknown top-level keys {sorted(unknown)}")
    default = _tolerance_entry(raw.get("default", DEFAULT_TOLERANCE), "default")
    patterns = raw.get("metrics") or {}
    if not isinstance(patterns, Mapping):
        raise ValueError("tolerance file: `metrics` must be a mapping")
    sensitive = raw.get("switching_sensitive") or []
    if not isinstance(sensitive, list) or not all(isinstance(p, str) for p in sensitive):
        raise ValueError("tolerance file: `switching_sensitive` must be a list of metric globs")
    return {
        "default": default,
        "metrics": {
            str(pattern): _tolerance_entry(entry, f"metrics.{pattern}")
            for pattern, entry in patterns.items()
        },
        "switching_sensitive": list(sensitive),
    }


def is_switching_sensitive(tolerances: Mapping[str, Any], metric: str) -> bool:
    """`metric` matches one of the file's `switching_sensitive` globs."""
    return any(fnmatch.fnmatchcase(metric, p) for p in tolerances.get("switching_sensitive", ()))


def load_tolerances(path: Path) -> dict[str, Any]:
    """Read and validate a tolerance file (format in the module docstring)."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    raw = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    return normalise_tolerances(raw or {})


def tolerance_for(
    tolerances: Mapping[str, Any], controller: str, condition: str, metric: str
) -> dict[str, float]:
    """The {rtol, atol} that applies to one metric of one run (lookup order: module docstring)."""
    patterns: Mapping[str, Mapping[str, float]] = tolerances.get("metrics", {})
    full_name = f"{controller}/{condition}/{metric}"
    for exact in (full_name, metric):
        if exact in patterns:
            return dict(patterns[exact])
    for pattern, entry in patterns.items():
        subject = full_name if "/" in pattern else metric
        if fnmatch.fnmatchcase(subject, pattern):
            return dict(entry)
    return dict(tolerances.get("default", DEFAULT_TOLERANCE))


def _as_float(value: Any) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _runs(metrics: Mapping[str, Any]) -> dict[tuple[str, str], Mapping[str, Any]]:
    return {
        (controller, condition): values
        for controller, by_condition in metrics.items()
        if controller not in NON_RUN_KEYS
        for condition, values in by_condition.items()
    }


def compare_metrics(
    fresh: Mapping[str, Any], baseline: Mapping[str, Any], tolerances: Mapping[str, Any]
) -> list[Deviation]:
    """Every disagreement between two all_metrics() dicts (as read from metrics.json), sorted
    by controller/condition/metric. Provenance is ignored. A run present on one side only gives
    one Deviation with metric "*"; a metric present on one side only gives one Deviation."""
    tolerances = normalise_tolerances(tolerances)
    fresh_runs, baseline_runs = _runs(fresh), _runs(baseline)
    deviations: list[Deviation] = []
    for key in sorted(set(fresh_runs) | set(baseline_runs)):
        controller, condition = key
        if key not in fresh_runs or key not in baseline_runs:
            side = "fresh" if key not in fresh_runs else "baseline"
            deviations.append(
                Deviation(controller, condition, "*", None, None, None, f"run missing in {side}")
            )
            continue
        fresh_values, baseline_values = fresh_runs[key], baseline_runs[key]
        for metric in sorted(set(fresh_values) | set(baseline_values)):
            baseline_value = _as_float(baseline_values.get(metric))
            fresh_value = _as_float(fresh_values.get(metric))
            found = Deviation(controller, condition, metric, baseline_value, fresh_value, None, "")
            if metric not in fresh_values or metric not in baseline_values:
                side = "fresh" if metric not in fresh_values else "baseline"
                deviations.append(replace(found, reason=f"missing in {side}"))
            elif fresh_value is None or baseline_value is None:
                if fresh_value is not baseline_value:  # exactly one side is null
                    deviations.append(replace(found, reason="null mismatch"))
            else:
                tolerance = tolerance_for(tolerances, controller, condition, metric)
                allowed = tolerance["atol"] + tolerance["rtol"] * abs(baseline_value)
                if abs(fresh_value - baseline_value) > allowed:
                    deviations.append(replace(found, allowed=allowed, reason="outside tolerance"))
    return deviations


def claims_as_metrics(document: Mapping[str, Any]) -> dict[str, dict[str, dict[str, Any]]]:
    """A sweep's claims.json (`stsmc claims`) in the layout `compare_metrics` takes, so the
    same tolerances apply: {"claims": {claim: {k, n, share, ci95_low, ci95_high,
    not_usable_<reason>}}, "ratios": {ratio: {n, median, ci95_low, ci95_high}}, "nearest":
    {"rank1"…: {scenario, distance, worst_cell_factor}, "summary": {…}}}. Tolerance patterns
    name them "claims/<claim>/k", "ratios/<ratio>/median", … (the "/" form)."""

    def interval(value: Any) -> dict[str, Any]:
        low, high = value if value else (None, None)
        return {"ci95_low": low, "ci95_high": high}

    claims = {
        name: {"k": c["k"], "n": c["n"], "share": c["share"], **interval(c["ci95"]),
               **{f"not_usable_{reason}": count for reason, count in c["not_usable"].items()}}
        for name, c in document.get("claims", {}).items()
    }
    ratios = {name: {"n": r["n"], "median": r["median"], **interval(r["ci95"])}
              for name, r in document.get("ratios", {}).items()}
    paper = document.get("nearest_to_paper", {})
    nearest: dict[str, dict[str, Any]] = {
        f"rank{i + 1}": {key: item[key] for key in ("scenario", "distance", "worst_cell_factor")}
        for i, item in enumerate(paper.get("nearest", []))
    }
    nearest["summary"] = {key: value for key, value in paper.items() if key != "nearest"}
    return {"claims": claims, "ratios": ratios, "nearest": nearest}
