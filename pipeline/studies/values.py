"""A study table's value as plain Python: numpy's scalars (what a pandas row of a Parquet table
holds) as the int, float, bool or str they stand for, so that rows pair, compare and print alike
whether they were read back from a table or computed now. Shared by the studies' checks and
analyses; it imports nothing of the studies."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


def plain_value(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return value


def column_records(frame: Any, columns: Sequence[str]) -> list[dict[str, Any]]:
    """`frame.to_dict("records")` of the `columns` it has (in that order): the rows as plain
    Python values, as pandas gives them. A study table is wide (≈ 250 columns of metrics) and
    `to_dict` converts every column of every row, so a reader of a few columns asks for them."""
    present = [c for c in dict.fromkeys(columns) if c in frame.columns]
    return frame[present].to_dict("records")
