"""What every section of the parameter file is built with: the one error, the joints' count,
the fields' bounds (metadata `min`, `max`, `min_exclusive`, `length`) and the number check."""

from __future__ import annotations

import math
from dataclasses import field
from typing import Any

N = 6  # joints of the PUMA 560


class ParamsError(ValueError):
    """A parameter file that cannot be used; the message is one line for the user."""


def _positive(**extra: Any) -> dict[str, Any]:
    return {"min": 0.0, "min_exclusive": True, **extra}


def _nonneg(**extra: Any) -> dict[str, Any]:
    return {"min": 0.0, **extra}


def vec(meta: dict[str, Any] | None = None, *, length: int = N) -> Any:
    """A list of `length` floats, each checked against `meta`'s bounds."""
    return field(metadata={"length": length, **(meta or {})})


def _check_number(value: Any, key: str, meta: dict[str, Any], src: str, *, integer: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        kind = "an integer" if integer else "a number"
        raise ParamsError(f"{src}: {key} must be {kind}, got {value!r}")
    if integer and not isinstance(value, int):
        raise ParamsError(f"{src}: {key} must be an integer, got {value!r}")
    if not math.isfinite(value):
        raise ParamsError(f"{src}: {key} must be finite, got {value!r}")
    lo, hi = meta.get("min"), meta.get("max")
    if lo is not None:
        if meta.get("min_exclusive") and not value > lo:
            raise ParamsError(f"{src}: {key} must be > {lo:g}, got {value!r}")
        if not value >= lo:
            raise ParamsError(f"{src}: {key} must be ≥ {lo:g}, got {value!r}")
    if hi is not None and not value <= hi:
        raise ParamsError(f"{src}: {key} must be ≤ {hi:g}, got {value!r}")
    return int(value) if integer else float(value)
