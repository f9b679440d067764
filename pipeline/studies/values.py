"""A study table's value as plain Python: numpy's scalars (what a pandas row of a Parquet table
holds) as the int, float, bool or str they stand for, so that rows pair, compare and print alike
whether they were read back from a table or computed now. Shared by the studies' checks and
analyses; it imports nothing of the studies."""

from __future__ import annotations

from typing import Any

import numpy as np


def plain_value(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return value
