"""The committed inference against its targets: what `stsmc infer` recorded, read back.

Run: `python benchmarks/bench_inference.py [--inference results/inference/inference.json]
[--json FILE]`. An inference takes hours, so this benchmark does not run one: it reads the
generations table the run recorded (ε, runs started and saved by early rejection, wall time,
n_eff per generation; the resample-move's sweeps and moved share) and sets the committed
posterior against the targets of its design — early rejection saves ≥ 30 % of the search's
last generation's runs, the final ε ≤ 0.45, n_eff ≥ 100, the posterior's best ≤ 0.20 — each
printed with its value and "met" or "missed". The wall times are those of the machine and
revision that ran each generation (the JSON output names the inference's revision).
Exit 1 when a target is missed.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from machine import describe, figure

REPO = Path(__file__).resolve().parents[1]
INFERENCE = REPO / "results" / "inference" / "inference.json"
# (what, the value's key in `measured`, the comparison, the target)
TARGETS = (
    ("runs saved by early rejection, the search's last generation", "saved_share", ">=", 0.30),
    ("final ε", "epsilon", "<=", 0.45),
    ("n_eff of the final population", "n_eff", ">=", 100.0),
    ("the posterior's best distance to Tables 1–2", "best", "<=", 0.20),
)


def measured(document: dict) -> dict[str, float]:
    """The values the targets read, from inference.json."""
    generations = document["generations"]
    searched = next(r for r in reversed(generations) if not r.get("move"))
    return {"saved_share": searched["runs_saved_share"],
            "epsilon": document["posterior"]["epsilon"],
            "n_eff": document["posterior"]["n_eff"],
            "best": document["best"]["distance"]}


def targets(values: dict[str, float]) -> list[dict]:
    return [{"what": what, "value": values[key], "target": f"{op} {limit:g}",
             "met": values[key] >= limit if op == ">=" else values[key] <= limit}
            for what, key, op, limit in TARGETS]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--inference", type=Path, default=INFERENCE)
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    args = parser.parse_args()
    try:
        document = json.loads(args.inference.read_text(encoding="utf-8"))
        generations = document["generations"]
    except (OSError, ValueError, KeyError) as exc:
        print(f"error: {args.inference}: not an inference summary ({exc})", file=sys.stderr)
        return 2
    for r in generations:
        wall = "—" if r.get("wall_s") is None else f"{r['wall_s']:.0f} s"
        kind = " (resample-move)" if r.get("move") else ""
        epsilon = "any" if r["epsilon"] is None else f"{r['epsilon']:.4f}"
        print(f"generation {r['generation']}{kind}: ε {epsilon}, {r['runs']} runs started, "
              f"{r['runs_saved']} saved ({100 * r['runs_saved_share']:.0f} %), n_eff "
              f"{r['n_eff']:.1f}, wall {wall}")
    found = targets(measured(document))
    for row in found:
        print(f"{row['what']}: {row['value']:.4g} (target {row['target']}): "
              f"{'met' if row['met'] else 'missed'}")
    if args.json:
        report = {"machine": {**describe(),
                              "source_revision": document["provenance"]["git_revision"]},
                  "source": str(args.inference.relative_to(REPO) if args.inference.is_relative_to(REPO)
                                else args.inference),
                  "generations": generations, "targets": found}
        walls = [r["wall_s"] for r in generations if r.get("wall_s") is not None]
        report["summary"] = [
            figure("inference: wall time per generation (as recorded)", walls, "s"),
            *(figure(f"inference: {row['what']} (target {row['target']})", row["value"], "-")
              for row in found)]
        args.json.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return 0 if all(row["met"] for row in found) else 1


if __name__ == "__main__":
    sys.exit(main())
