"""Studies over many runs, a package each — `sweep`, `tune`, `calibrate`, `infer`, each with its
`run` (the study on the engine) and its analysis — on what they share: `engine` (Dask, `--resume`),
`parts` (one part file per task), `scenarios` (scenario i of the paper's unknowns as a `Params`),
`drake_check` (every study's sample re-run on Drake, judged against the chaos floor; a
committed study's check made again), `verification` (`stsmc verify`: the
committed studies evaluated again) and `values` (a table's value as plain Python). Nothing is
imported at the package's import: `config` reads `scenarios` without loading Dask.
"""
