"""The results folder — metrics.json, tables, figures and report.md — one module per thing made,
along the data's way: `claims` and `findings` (from the metrics) → `tables`, `figures` →
`markdown` (report.md) → `install` (`write_report`: everything staged, then swapped into place).
`common` holds the labels, look-ups and number formats they share. A module imports only
modules before it on that way."""
