"""Time the analyses of the committed studies: what `stsmc claims`, `stsmc report` and
`stsmc verify` compute from the committed tables, without running anything.

Run: `python benchmarks/bench_analyses.py [--repeats N] [--json FILE]`. On
results/sweep/runs.parquet: the sweep's analysis (every claim's share, what decides it —
PAWN against the dummy's noise floor —, the paired ratios' bootstrap intervals, the distances
to the paper) and its figures (the claim figures and the two sensitivity maps); on
results/tune/trials.parquet: the tune's analysis (claims.json, no figures); on
results/inference/posterior.parquet: the null threshold of the inference's marginals (2 000
simulated sets of its dimensions under the posterior's weights). Each is timed
REPEATS times in this process after one untimed call (imports, caches); the machine may be
shared: compare runs of the same day.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from machine import describe, figure

REPO = Path(__file__).resolve().parents[1]
SWEEP = REPO / "results" / "sweep" / "runs.parquet"
TUNE = REPO / "results" / "tune" / "trials.parquet"
POSTERIOR = REPO / "results" / "inference" / "posterior.parquet"


def posterior_weights_and_bins(params) -> tuple:
    """The committed posterior's weights and its dimensions' bins (`infer.posterior`'s)."""
    import pyarrow.parquet as pq

    from stsmc.pipeline.studies.infer.posterior import dimension_bins
    from stsmc.pipeline.studies.infer.run import study_params

    posterior = pq.read_table(POSTERIOR)
    dimensions = json.loads(posterior.schema.metadata[b"stsmc.posterior"])["dimensions"]
    study = study_params(params)
    return (posterior.column("weight").to_numpy(),
            [dimension_bins(study, name) for name in dimensions])


def timed(work, repeats: int) -> list[float]:
    work()  # imports, caches: not timed
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        walls.append(time.perf_counter() - start)
    return walls


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    args = parser.parse_args()
    import matplotlib.style

    from stsmc.pipeline.config import load_params
    from stsmc.pipeline.studies.infer.posterior import null_threshold
    from stsmc.pipeline.studies.sweep.factors import analyse_sweep
    from stsmc.pipeline.studies.sweep.figures import write_sweep_figures
    from stsmc.pipeline.studies.sweep.table import read_sweep_table
    from stsmc.pipeline.studies.tune.install import write_tuned

    params = load_params(REPO / "params.yaml")
    steady = params.report.steady_state_from_s
    weights, bins = posterior_weights_and_bins(params)
    table = read_sweep_table(SWEEP)
    analysis = analyse_sweep(table, steady_state_from_s=steady)
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        with matplotlib.style.context("default"):
            results = {
                "sweep analysis": timed(lambda: analyse_sweep(table, steady_state_from_s=steady),
                                        args.repeats),
                "sweep figures": timed(lambda: write_sweep_figures(analysis, out / "figures"),
                                       args.repeats),
                "tune analysis": timed(lambda: write_tuned(TUNE, out / "tune", figures=False),
                                       args.repeats),
                "null threshold": timed(lambda: null_threshold(weights, bins), args.repeats),
            }
        figures = len(list((out / "figures").glob("*.png")))
    scenarios = table.provenance()["scenarios"]
    for what, walls in results.items():
        print(f"{what}: best {min(walls):.2f} s, median {sorted(walls)[len(walls) // 2]:.2f} s "
              f"of {len(walls)}")
    print(f"({scenarios} scenarios, {len(analysis.results)} claims, {figures} figures; "
          f"{len(weights)} particles, {len(bins)} dimensions)")
    if args.json:
        report = {"machine": describe(), "repeats": args.repeats, "scenarios": scenarios,
                  "claims": len(analysis.results), "figures": figures,
                  "particles": len(weights), "dimensions": len(bins),
                  "walls_s": results,
                  "summary": [figure(f"committed sweep ({scenarios} scenarios): its analysis",
                                     results["sweep analysis"], "s"),
                              figure(f"committed sweep: its {figures} figures",
                                     results["sweep figures"], "s"),
                              figure("committed tune: its analysis (no figures)",
                                     results["tune analysis"], "s"),
                              figure(f"committed inference ({len(weights)} particles, "
                                     f"{len(bins)} dimensions): its null threshold",
                                     results["null threshold"], "s")]}
        args.json.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
