"""The "Findings" section of report.md, stated from an all_metrics() dict: how much of each
run's mean-square error falls before the steady-state start T₀ (the reaching phase), and
whether the bounds the gain rules assume held in closed loop."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from stsmc.pipeline.interfaces import CONDITION_NAMES, PAPER_CONTROLLER_NAMES
from stsmc.pipeline.report.common import (
    CONTROLLER_LABELS,
    MISSING,
    RunKey,
    format_number,
    is_number,
    steady_state_start,
    unavailable_flag,
    window_text,
)


def _format_share(share: float | None) -> str:
    """A share in [0, 1] as a percentage, with enough decimals not to round 99.97 % to 100 %."""
    if share is None:
        return MISSING
    if not math.isfinite(share):
        return "NaN"
    percent = 100.0 * share
    digits = 1
    while digits < 4 and percent < 100.0 and round(percent, digits) >= 100.0:
        digits += 1
    return f"{percent:.{digits}f} %"


def _joints_above_one(values: Mapping[str, Any], metric: str) -> list[str]:
    """Joint suffixes (j1 …) whose per-joint `metric` exceeds 1."""
    return [
        key.rsplit("_", 1)[1]
        for key, value in values.items()
        if key.startswith(f"{metric}_j") and is_number(value) and value > 1.0
    ]


def _bound_check_text(
    metrics: Mapping[str, Any],
    unavailable: Mapping[RunKey, str],
    controller: str,
    condition: str,
    metric: str,
    absent_text: str,
    steady_metric: str | None = None,
    window: str = "",
) -> str:
    """One condition's max-ratio check, e.g. "uncertain 1.44 — **violated** (> 1 on j2, j5)"."""
    values = metrics.get(controller, {}).get(condition)
    if values is None:
        return f"{condition} {MISSING} (no run)"
    value = values.get(metric)
    if not is_number(value):
        return f"{condition} {absent_text}"
    flag = unavailable_flag(unavailable, controller, condition)
    if value <= 1.0:
        verdict = "held"
    else:
        joints = _joints_above_one(values, metric)
        where = f"> 1 on {', '.join(joints)}" if joints else "> 1"
        verdict = f"**violated** ({where})"
    extra = ""
    steady = values.get(steady_metric) if steady_metric else None
    if is_number(steady):
        extra = f"; {window}: {format_number(steady, 3)}"
    return f"{condition} {format_number(value, 3)}{flag} — {verdict}{extra}"


def findings_markdown(
    metrics: Mapping[str, Any], unavailable: Mapping[RunKey, str] | None = None
) -> list[str]:
    """The "Findings" section, computed from an all_metrics() dict: the share of each run's
    whole-run mean-square error before T₀, and whether the gain rules' bound assumptions held
    in closed loop (max ratio ≤ 1). Empty if the provenance records no T₀."""
    unavailable = dict(unavailable or {})
    t0 = steady_state_start(metrics)
    if t0 is None:
        return []
    window = window_text(t0)
    shares = []
    for controller in PAPER_CONTROLLER_NAMES:
        by_condition = metrics.get(controller, {})
        cells = []
        for condition in CONDITION_NAMES:
            share = by_condition.get(condition, {}).get("error_mean_square_share_before_steady")
            cells.append(
                _format_share(share if is_number(share) else None)
                + (unavailable_flag(unavailable, controller, condition) if is_number(share) else "")
            )
        shares.append(f"{CONTROLLER_LABELS[controller]} {' / '.join(cells)}")
    conditions = " / ".join(CONDITION_NAMES)
    reaching = (
        "- **The paper's whole-run errors are mostly the reaching phase.** Share of each run's "
        f"whole-run mean-square e_p that falls before T₀ = {t0:g} s ({conditions}): "
        f"{'; '.join(shares)}. Tables 1–2 (whole run) therefore mostly rank how fast the "
        f"initial offset is removed; the “{window}” columns and verdict lines rank the "
        "tracking after it."
    )
    lines = ["## Findings", "", reaching]
    tsmc = [
        _bound_check_text(
            metrics, unavailable, "tsmc", condition, "lambda_over_gamma_max",
            "λ ≡ 0 (nominal plant)" if condition == "certain" else "not measured (no Γ in log)",
            "lambda_over_gamma_max_steady", window,
        )
        for condition in CONDITION_NAMES
    ]  # fmt: skip
    lines.append(
        "- **TSMC's rule K_ω ≥ Γ ≥ |λ|** (eq. 8/11; Γ from λ along the reference): "
        f"max over the run of |λ_i|/Γ_i in closed loop: {'; '.join(tsmc)}."
    )
    observer = []
    for controller in ("esmc", "hostsmc"):
        checks = [
            _bound_check_text(
                metrics, unavailable, controller, condition,
                "lambda_error_over_delta_max_steady", "not measured (no δ in log)",
            )
            for condition in CONDITION_NAMES
        ]  # fmt: skip
        observer.append(f"{CONTROLLER_LABELS[controller]} {', '.join(checks)}")
    lines.append(
        "- **Observer residual |ẑ₃ − λ| ≤ δ** (δ = μ·L·Ts, behind ESMC's K_B ≥ δ, eq. 13; "
        f"HOSTSMC runs the same observer): max over {window} of |ẑ₃,i − λ_i|/δ_i: "
        f"{'; '.join(observer)}."
    )
    return [*lines, ""]
