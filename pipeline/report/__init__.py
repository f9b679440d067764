"""The results folder — metrics.json, tables, figures and report.md — one module per thing made,
along the data's way: `claims` and `findings` (from the metrics) → `tables`, `figures` →
`markdown` (report.md) → `install` (`write_report`: everything staged, then swapped into place).
A sweep's claims (results/sweep) branch off after `claims`: `sweep_claims` (each claim per
scenario from runs.parquet, shares, ratios, distance to the paper) → `sweep_factors` (what
decides each claim; `analyse_sweep`) → `sweep_tables` (claims.json, tables), `sweep_figures` →
`sweep_markdown` (report.md's section) → `install` (`write_sweep_claims`).
`common` holds the labels, look-ups and number formats they share. A module imports only
modules before it on that way."""
