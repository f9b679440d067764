"""Which units of a study the Drake check re-runs and how: the sample's size (at least
DRAKE_SHARE of the units and DRAKE_MINIMUM, more on request), its seeded positions (a function
of the study's check seed, the study and the unit count alone), each unit's task on Drake under
a key of its own, and the tolerances it is judged by (results/tolerances.yaml)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from stsmc.pipeline.config import ParamsError
from stsmc.pipeline.studies.parts import Task

DRAKE_SHARE = 0.02  # -, the least share of a study's units re-run on Drake
DRAKE_MINIMUM = 2  # -, and at least this many units
KEY_OFFSET = 10_000_000  # a check task's key = KEY_OFFSET + the unit's key (no study has 10⁷ units)
SEED_TAG = 0xD4A6E  # keeps the check's sample apart from `stsmc verify`'s and the studies' seeds
STUDY_TAGS = {"sweep": 0, "tune": 1, "calibration": 2, "inference": 3}


def default_tolerances_path():
    """The repository's results/tolerances.yaml (what `stsmc verify` and the regression
    checks use)."""
    from stsmc.pipeline.io.provenance import REPO_ROOT

    return REPO_ROOT / "results" / "tolerances.yaml"


def default_tolerances() -> dict[str, Any]:
    """`default_tolerances_path()`'s tolerances, normalised."""
    from stsmc.pipeline.analysis.regression import load_tolerances

    return load_tolerances(default_tolerances_path())


def check_requested(requested: int | None) -> None:
    """A requested sample size (--drake-check) is at least DRAKE_MINIMUM (ParamsError)."""
    if requested is not None and requested < DRAKE_MINIMUM:
        raise ParamsError(f"--drake-check must be at least {DRAKE_MINIMUM} units, got {requested}")


def check_size(units: int, requested: int | None = None) -> int:
    """How many of `units` to re-run on Drake: at least max(DRAKE_MINIMUM, ⌈DRAKE_SHARE·units⌉),
    more if `requested`, never more than `units`."""
    check_requested(requested)
    least = max(DRAKE_MINIMUM, math.ceil(DRAKE_SHARE * units))
    return min(units, max(least, requested or 0))


def sample_positions(seed: int, study: str, count: int, size: int) -> list[int]:
    """`count` distinct positions among `size` units, a function of these alone."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, SEED_TAG, STUDY_TAGS[study]]))
    return sorted(int(i) for i in rng.choice(size, size=min(count, size), replace=False))


def drake_task(task: Task, engine_argument: int, key_offset: int = KEY_OFFSET) -> Task:
    """The unit's task on Drake: the same function and arguments, its `engine` argument
    (position `engine_argument`) "drake" and the next one, `against_twin`, True (each Drake
    run also run on the twin, its row with `TWIN_AGREEMENT_COLUMNS`), under a key of its own:
    `key_offset` + the unit's (a study whose keys reach KEY_OFFSET gives an offset above them)."""
    args = list(task.args)
    args[engine_argument] = "drake"
    args[engine_argument + 1: engine_argument + 2] = [True]
    return Task(key_offset + task.key, task.function, tuple(args))
