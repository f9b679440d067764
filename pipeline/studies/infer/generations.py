"""An inference's generations from its history: per generation ε, pyabc's proposals, the setups
evaluated, their runs and what exact early rejection saved (the history's stsmc_evaluations),
the particles, acceptance rate, n_eff and wall time (`generation_table`: inference.json's
"generations", tables/generations). A resample-move generation (`moves`) is a row of its own:
its proposals are its sweeps × copies, its acceptance rate the moves accepted of them, and its
"move" entry `moves.summary`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from stsmc.pipeline.studies.infer.run import RUNS_PER_SETUP

COST_KEYS = ("runs", "runs_stopped", "runs_skipped", "simulated_s", "saved_s")


def generation_costs(evaluations: Sequence[Mapping[str, Any]]) -> dict[int, dict[str, float]]:
    """Per generation with recorded evaluations (`history.evaluation_records`): the runs
    finished, stopped within and skipped by early rejection, the simulated seconds run and
    saved, and the setups whose distance is a lower bound."""
    found: dict[int, dict[str, float]] = {}
    for entry in evaluations:
        row = found.setdefault(int(entry["t"]), {**dict.fromkeys(COST_KEYS, 0), "bounds": 0})
        for key in COST_KEYS:
            row[key] += entry["costs"].get(key, 0)
        row["bounds"] += int(entry["bound"])
    return found


def share(part: float, whole: float) -> float:
    """part ÷ whole, 0 for nothing (a model whose evaluations record no simulated time)."""
    return part / whole if whole else 0.0


def generation_walls(history, started: Sequence[Any] = ()) -> dict[int, float | None]:
    """Each stored generation's wall time [s]: from the end of the previous generation (for
    generation 0: the analysis' start), or from the start of a session (`history.sessions`:
    a resumed run) after it, to its own end; pyabc's timestamps."""
    frame = history.get_all_populations().sort_values("t")
    ends = {int(r.t): r.population_end_time for r in frame.itertuples()}
    walls: dict[int, float | None] = {}
    for t in sorted(k for k in ends if k >= 0):
        before = ends.get(t - 1)
        later = [x for x in started if (before is None or x >= before) and x <= ends[t]]
        if later:
            before = max(later)
        walls[t] = None if before is None else (ends[t] - before).total_seconds()
    return walls


def generation_table(history, records: Sequence[Mapping[str, Any]],
                     evaluations: Sequence[Mapping[str, Any]] = (),
                     started: Sequence[Any] = (),
                     moves: Mapping[int, Mapping[str, Any]] | None = None) -> list[dict[str, Any]]:
    """Per stored generation: ε (None for generation 0: any finished setup), pyabc's proposals,
    the setups evaluated (and those past the n-th acceptance: the last batch's tail), their
    runs — finished, and saved by early rejection (skipped, stopped within; the simulated
    seconds run and saved) where the history records them, else 6 a setup —, the particles,
    acceptance rate, n_eff and wall time; `moves` (`history.move_records`): the generations a
    resample-move made, {t: its summary}."""
    from stsmc.pipeline.studies.infer.abc_smc import generations

    complete = {r["t"]: r for r in records if r["complete"]}
    costs = generation_costs(evaluations)
    walls = generation_walls(history, started)
    table = []
    for g in generations(history):
        evaluated = complete[g.t]["evaluated"] if g.t in complete else g.proposed
        cost = costs.get(g.t)
        row = {"generation": g.t, "epsilon": None if g.t == 0 else g.epsilon,
               "proposed": g.proposed, "evaluated": evaluated,
               "evaluated_past_population": evaluated - g.proposed,
               "runs": RUNS_PER_SETUP * evaluated, "particles": g.particles,
               "acceptance_rate": g.acceptance_rate, "n_eff": g.effective_size,
               "wall_s": walls.get(g.t)}
        if cost is not None:
            saved = cost["runs_skipped"]
            row.update({"runs": int(cost["runs"] + cost["runs_stopped"]),
                        "runs_finished": int(cost["runs"]),
                        "runs_stopped": int(cost["runs_stopped"]), "runs_saved": int(saved),
                        "runs_saved_share": saved / (RUNS_PER_SETUP * evaluated),
                        "simulated_s": cost["simulated_s"], "saved_s": cost["saved_s"],
                        "saved_s_share": share(cost["saved_s"], cost["simulated_s"] + cost["saved_s"]),
                        "bounds": int(cost["bounds"])})
        else:
            row.update({"runs_finished": None, "runs_stopped": 0, "runs_saved": 0,
                        "runs_saved_share": 0.0, "simulated_s": None, "saved_s": 0.0,
                        "saved_s_share": 0.0, "bounds": 0})
        move = (moves or {}).get(g.t)
        if move is not None:  # pyabc counts the simulated proposals; the move proposed more
            row.update({"proposed": int(move["proposals"]), "evaluated_past_population": 0,
                        "acceptance_rate": float(move["acceptance_rate"]), "move": dict(move)})
        table.append(row)
    return table


def history_epsilon(history) -> float | None:
    """The last stored generation's ε (None for generation 0: any finished setup)."""
    from stsmc.pipeline.studies.infer.abc_smc import generations

    last = generations(history)[-1]
    return None if last.t == 0 else last.epsilon
