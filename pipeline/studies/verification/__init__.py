"""`stsmc verify`: do the committed studies still hold with the current code?

A change to the source that moves no number (a refactor) should not cost the 30–40 min of
regenerating every study. This re-evaluates a seeded sample of each committed study's units
with the current code, on the studies' engine, and compares each fresh value with the row the
study committed:

- sweep (results/sweep/runs.parquet): whole scenarios (every controller × condition), each
  by the sweep's own task (`sweep.run_scenario`);
- tune (results/tune/trials.parquet): single trials (one controller, one condition, one
  design), by the study's own task (`tune.evaluate_trial`);
- calibration (results/calibration/trials.parquet + runs.parquet): whole setups (the six
  paired runs, by `calibrate.evaluate_setup`), their rows and their distance to the paper and
  12 cells;
- inference (results/inference/runs.parquet + history.db): particles of the final population,
  each with every run runs.parquet holds of it — its setup's six runs (`infer.evaluate_setup`)
  and the baselines' (`infer.versus_tasks`) — and its distance to the paper against the
  history's.

The sample is a function of (seed, the study's units) alone. Every column the study wrote is
compared but the provenance stamps (package version, source revision): strings (status,
message, hashes) must be equal, numbers within `results/tolerances.yaml` (looked up by the
column's metric name, `check.tolerance_for`), a missing value only with a missing value. On
the machine that made the studies the values are bit-identical; on another CPU they differ in
the last bits (the logs' floating point, method §12), which the tolerances are there to absorb.

What a sample cannot see: the searches' proposals (tune, calibrate, infer: which setups a
search evaluated and kept) and the analyses of the tables are not re-run here — a change there
shows as a changed committed file when the cheap stages (claims, report) run again after `dvc
commit`, which `make verify-results` does.

The package: `compare` (the rule — a unit's committed rows against its fresh ones, two JSON
documents leaf by leaf — and the units', differences' and reports' types), `units` (each
study's seeded sample of units to evaluate again), `run` (`verify_studies`: the samples in one
Dask session, then the analyses), `analyses` (the tune's, the calibration's and the
inference's analyses made again) and `against_head` (`stsmc verify --against-head`: the
committed files against git HEAD but for the revision stamps).
"""
