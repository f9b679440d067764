"""Every study checks a sample of itself on Drake (method §12: a fast path is a twin of its
reference, never a second truth).

A study on the compiled twin (`simulators`, engine "compiled") re-runs a seeded sample of its
units on Drake — at least `DRAKE_SHARE` of them and at least `DRAKE_MINIMUM` (more on request) —
in the same Dask session. Each Drake run is run beside the twin's (`twin_agreement`: when and
whether the trajectories separate) and TWIN_PRIME_RUNS twin′ runs, the twin under a one-ulp
perturbation after every RK3 step, whose spread is the chaos floor (docs/design/drake-check.md).
Every value is judged (`compare_units`): on the twin's trajectory by `verification.compare_rows`
and `results/tolerances.yaml`, the rule `stsmc verify` uses for another CPU's last bits; off it,
a whole-run metric against FLOOR_FACTOR × the twin′ spread; and per metric over the sample by a
two-sample test and a bias test against twin′ (`metric_tests`, Holm). Drake must leave the
twin's trajectory no more often than twin′ does (`floor_summary`), and a sweep's claims flip
between the engines no more often than between twin and twin′ (`claim_flips`). A failure ends
the study in one line naming the metric, the unit and the value or statistic
(`DrakeCheck.failure`); its parts stay for `--resume` or a rerun with `--engine drake`.

The sample is a function of (the study's check seed, the study, the unit count) alone, and its
result goes into the study's provenance (`DrakeCheck.provenance`): a study's table is
byte-identical for any number of workers, in one go or resumed. `recheck` makes a committed
study's check again without the study.

The package: `sampling` (which units, their Drake tasks, the default tolerances),
`trajectories` (a Drake run beside the twin's, the twin′ ensemble, separations), `judging` (one
value by its tolerance or against the chaos floor), `statistics` (the tests over the sample:
Mann–Whitney, Wilcoxon, Holm; the floor's Fisher and McNemar tests), `record` (`DrakeCheck`: the
failure line, the provenance record, the summary), `compare` (`compare_units`: the check made)
`claims` (a sweep's claims decided on both engines and on twin′) and `recheck` (`stsmc
drake-check STUDY`: it imports the studies, so it is not imported here). What the studies call
is imported here.
"""

from stsmc.pipeline.studies.drake_check.claims import claim_flips, twin_prime_frame_rows
from stsmc.pipeline.studies.drake_check.compare import CheckUnit, compare_units
from stsmc.pipeline.studies.drake_check.record import DrakeCheck
from stsmc.pipeline.studies.drake_check.sampling import (
    check_requested,
    check_size,
    default_tolerances,
    default_tolerances_path,
    drake_task,
    sample_positions,
)
from stsmc.pipeline.studies.drake_check.trajectories import (
    TWIN_PRIME_COLUMN,
    separation_time,
    twin_agreement,
)

__all__ = ["TWIN_PRIME_COLUMN", "CheckUnit", "DrakeCheck", "check_requested", "check_size",
           "claim_flips", "compare_units", "default_tolerances", "default_tolerances_path",
           "drake_task", "sample_positions", "separation_time", "twin_agreement",
           "twin_prime_frame_rows"]
