"""What claims, findings, tables and report.md share: the metric groups and their labels,
look-ups in an all_metrics() dict, and how numbers and table cells are written."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

MISSING = "—"  # a run or value that is not there


class _Labels(dict):
    """The paper's three's labels; any other controller's from the registry (a baseline's,
    a plugin's: its spec's label, else its name)."""

    def __missing__(self, name: str) -> str:
        from stsmc.pipeline.controllers.registry import label

        return label(name)


CONTROLLER_LABELS = _Labels(tsmc="TSMC", esmc="ESMC", hostsmc="HOSTSMC")
ERROR_METRICS = {"rms_error_m": "RMS error", "average_error_m": "average error"}
CHATTERING_METRICS = {
    "torque_total_variation_nm_per_s": "torque total variation",
    "torque_hf_power_share": "torque HF power share",
}
# The same quantities over t ≥ T₀ (stsmc.pipeline.metrics, `_steady` window).
STEADY_METRIC_OF = {
    "rms_error_m": "rms_error_steady_m",
    "average_error_m": "average_error_steady_m",
    "torque_total_variation_nm_per_s": "torque_total_variation_steady_nm_per_s",
    "torque_hf_power_share": "torque_hf_power_share_steady",
}

ProgressCallback = Callable[[str], None]
RunKey = tuple[str, str]  # (controller, condition)


def is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def format_number(value: float | None, digits: int = 4) -> str:
    if value is None:
        return MISSING
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "never" if value > 0 else "−inf"
    return f"{value:.{digits}g}"


def format_percent(value: float | None) -> str:
    return MISSING if value is None else f"{value:+.2f} %"


def escape_cell(text: str) -> str:
    """Text safe inside one Markdown table cell."""
    return text.replace("|", "\\|").replace("\n", " ")


def unavailable_flag(unavailable: Mapping[RunKey, str], controller: str, condition: str) -> str:
    """The mark after a value from a run that did not finish."""
    return " ⚠" if (controller, condition) in unavailable else ""


def run_value(
    metrics: Mapping[str, Any], controller: str, condition: str, metric: str
) -> float | None:
    value = metrics.get(controller, {}).get(condition, {}).get(metric)
    return None if value is None else float(value)


def steady_state_start(metrics: Mapping[str, Any]) -> float | None:
    """T₀ [s] recorded in an all_metrics() dict's provenance, None if it records none."""
    value = metrics.get("provenance", {}).get("steady_state_from_s")
    return float(value) if is_number(value) else None


def window_text(t0: float) -> str:
    return f"t ≥ {t0:g} s"


def provenance_line(provenance: Mapping[str, Any]) -> str:
    return "Provenance: " + " · ".join(f"{key} `{value}`" for key, value in provenance.items())
