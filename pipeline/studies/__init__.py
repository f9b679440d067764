"""Studies over many runs: the scenario space, the sweep on Dask, and the paper's claims over it.

Along the data's way:
- `engine`: Dask (a local cluster or a scheduler), tasks with retries, one atomic part file
  per finished task, `--resume`, interrupts, the progress bar — nothing study-specific;
- `scenarios`: scenario i of the paper's unknowns as a `Params` (Sobol point, seeds, families,
  step rule);
- `sweep`: `stsmc sweep` on the engine — one task a scenario, runs.parquet;
- `claims` (each claim per scenario from runs.parquet, k/n with exact intervals, paired ratios,
  distance to the paper) → `factors` (what decides each claim; `analyse_sweep`) → `tables`
  (claims.json, tables), `figures` → `markdown` (report.md's "Over the scenario space") →
  `install` (`write_sweep_claims`: results/sweep's folder, staged then swapped in).

A module imports only modules before it in that list, and from `stsmc.pipeline.report` its
single-run pieces (`report.claims.decide_claim`, the one decision rule of a single run and a
sweep; labels, tables, figures, `report.install`'s staging); `report.install` imports only
`markdown` from here. Nothing is imported at the package's import: `config` reads `scenarios`
without loading Dask.
"""
