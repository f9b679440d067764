"""`write_sweep_claims`: a sweep's folder — claims.json, tables/, figures/ beside runs.parquet —
staged and swapped in as a whole like the single run's (`report.install`), so a failure
anywhere leaves the previous claims intact; runs.parquet and anything else there is left
alone."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from stsmc.pipeline.analysis.metrics import write_metrics_json
from stsmc.pipeline.report.common import ProgressCallback
from stsmc.pipeline.report.install import install_entries, owned, staging
from stsmc.pipeline.report.tables import write_tables
from stsmc.pipeline.studies.sweep.factors import SweepAnalysis
from stsmc.pipeline.studies.sweep.figures import write_sweep_figures
from stsmc.pipeline.studies.sweep.tables import claims_document, sweep_tables

SWEEP_OWNED_ENTRIES = ("claims.json", "tables", "figures")


def write_sweep_claims(
    analysis: SweepAnalysis, out_dir: Path, *, progress: ProgressCallback | None = None,
    figures: bool = True,
) -> dict[str, Any]:
    """Write claims.json, tables/ and figures/ of a sweep into `out_dir` as a whole (staged,
    then swapped in; anything else there, e.g. runs.parquet, is left alone) and return
    claims.json's content. `figures` False: claims.json and tables/ alone (the figures are
    most of the time), an existing figures/ left as it is."""
    out_dir = Path(out_dir)
    document = claims_document(analysis)
    with staging(out_dir) as folder:
        write_metrics_json(document, folder / "claims.json")
        if progress:
            progress("tables")
        write_tables(sweep_tables(analysis), folder / "tables", document["provenance"])
        if figures:
            write_sweep_figures(analysis, folder / "figures", progress=progress)
        if progress:
            progress(f"install into {out_dir}")
        install_entries(folder, out_dir, owned(SWEEP_OWNED_ENTRIES, figures))
    return document
