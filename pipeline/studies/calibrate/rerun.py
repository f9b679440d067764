"""best.yaml's check, the calibration's and the inference's: the best setup's six runs again, in
this process (`rerun`), and every cell compared with the one the study stored, to REPRODUCE_RTOL,
with Drake judged by the Drake check's rule for a study on the twin (`rerun_and_check`); the
check in words for the command's output (`rerun_text`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from stsmc.pipeline.config import Params
from stsmc.pipeline.studies.calibrate.run import BEST_FILE
from stsmc.pipeline.studies.parts import StudyError

# best.yaml's runs against the trial's: the same runs in the same order, bit-identical on the
# machine that ran the trial, but on another CPU the logs' last bits differ (an ESMC cell moved by
# 1.5e-10 relative, method §12); 1e-3's tightest tolerance is results/tolerances.yaml's on errors,
# and a file that gives another setup moves a cell by far more
REPRODUCE_RTOL = 1e-6


def rerun(best: Params, report, engine: str = "drake") -> dict[str, Any]:
    """The best setup's six runs again (in this process) on `engine` (`simulators.ENGINES`;
    "drake": what `stsmc run --params best.yaml` gives): {controller: {condition: RunLog}}
    and its 12 cells."""
    from stsmc.pipeline.analysis.metrics import run_metrics
    from stsmc.pipeline.control.design import resolve_gains
    from stsmc.pipeline.sim.engines import simulate
    from stsmc.pipeline.studies.sweep.paper_distance import PAPER_CELLS

    gains = resolve_gains(best)
    logs: dict[str, dict[str, Any]] = {}
    metrics: dict[tuple[str, str], dict] = {}  # each run's metrics, once per run
    cells = {}
    for metric, controller, condition in PAPER_CELLS:
        if (controller, condition) not in metrics:
            outcome, _ = simulate(engine, params=best, controller_name=controller,
                                  condition_name=condition, gains=gains,
                                  metadata={"gains": gains}, true_uncertainty=False)
            logs.setdefault(controller, {})[condition] = outcome.log
            metrics[controller, condition] = run_metrics(
                outcome.log, chattering_cutoff_hz=report.chattering_cutoff_hz,
                reaching_band=report.reaching_band, steady_state_from_s=report.steady_state_from_s)
        cells[(metric, controller, condition)] = float(metrics[controller, condition][metric])
    return {"logs": logs, "cells": cells}


def _relative(value: float, stored: float) -> float:
    return 0.0 if value == stored else abs(value - stored) / abs(stored)


def rerun_and_check(stored: Mapping[tuple[str, str, str], float], best: Params, report, *,
                    engine: str, study: str, unit: str) -> dict[str, Any]:
    """best.yaml's check: its six runs again, on Drake (what `stsmc run --params best.yaml`
    gives) and, for a study on the twin, on the twin too. Returns Drake's {"logs", "cells"} and
    "check" (what the document records); a StudyError (one line) where a cell is not reproduced.

    - The study's engine must give the stored cells to REPRODUCE_RTOL: the same runs.
    - On the twin, Drake judges by the Drake check's rule (method §12): a run whose q stays within
      `drake_check.trajectories.TRAJECTORY_ATOL` of the twin's must give its cells to REPRODUCE_RTOL; a run
      that leaves the twin's trajectory (a switching decision taken the other way) agrees only
      statistically, so its cells are reported beside the stored ones, not judged."""
    from stsmc.pipeline.studies.drake_check import separation_time

    drake = rerun(best, report)
    same = drake if engine == "drake" else rerun(best, report, engine=engine)
    where = "" if engine == "drake" else f" on the study's engine ({engine})"
    for cell, value in same["cells"].items():
        if not math.isclose(value, stored[cell], rel_tol=REPRODUCE_RTOL, abs_tol=0.0):
            raise StudyError(f"{study}: the best setup run again from {BEST_FILE}{where} gives "
                             f"{'/'.join(cell)} = {value!r}, the {unit} {stored[cell]!r}: not reproduced")
    separated = {}
    if same is not drake:
        for controller, conditions in drake["logs"].items():
            for condition, log in conditions.items():
                when = separation_time(log, same["logs"][controller][condition])
                if math.isfinite(when):
                    separated[f"{controller}/{condition}"] = when
    judged = {cell: value for cell, value in drake["cells"].items()
              if f"{cell[1]}/{cell[2]}" not in separated}
    for cell, value in judged.items():
        if not math.isclose(value, stored[cell], rel_tol=REPRODUCE_RTOL, abs_tol=0.0):
            raise StudyError(f"{study}: the best setup run again on Drake from {BEST_FILE} gives "
                             f"{'/'.join(cell)} = {value!r}, the {unit} {stored[cell]!r} on the "
                             f"{engine} engine, with their trajectories together: not reproduced")
    check = {
        "engine": engine,
        "within": REPRODUCE_RTOL,  # relative, every judged cell
        "largest_relative_difference": max(_relative(v, stored[c]) for c, v in same["cells"].items()),
        # Drake's cells where they differ from the stored ones (stsmc run gives these)
        "drake_largest_relative_difference": max(_relative(v, stored[c])
                                                 for c, v in drake["cells"].items()),
        "separated_runs": {run: float(t) for run, t in sorted(separated.items())},  # s
        "drake_cells_of_separated_runs": {
            "/".join(cell): value for cell, value in drake["cells"].items()
            if f"{cell[1]}/{cell[2]}" in separated},
    }
    return {**drake, "check": check}


def rerun_text(check: Mapping[str, Any]) -> str:
    """best.yaml's check in words (`rerun_and_check`'s "check"), for the command's output."""
    if check["engine"] == "drake":
        return f"best.yaml reruns its cells to {check['largest_relative_difference']:.1e} relative"
    text = (f"best.yaml reruns its cells to {check['largest_relative_difference']:.1e} relative on "
            f"the {check['engine']} engine, to {check['drake_largest_relative_difference']:.1e} on Drake")
    if check["separated_runs"]:
        runs = ", ".join(f"{run} at {t:.3g} s" for run, t in check["separated_runs"].items())
        text += f" (left the twin's trajectory, so not judged: {runs})"
    return text
