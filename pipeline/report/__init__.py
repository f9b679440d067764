"""The results folder of the single run — metrics.json, tables, figures and report.md — one
module per thing made, along the data's way: `claims` and `findings` (from the metrics) →
`tables`, `figures` → `markdown` (report.md) → `install` (`write_report`: everything staged,
then swapped into place). `common` holds the labels, look-ups and number formats they share. A
module imports only modules before it on that way. The claims over many runs (results/sweep)
are `stsmc.pipeline.studies`'; report.md's "Over the scenario space" is its section
(`studies.markdown`), which `install` puts after the single-run verdicts."""
