"""The analyses `stsmc verify` makes again (unless `--units-only`): the tune's claims, the
calibration's summary and claims and the inference's summary, posterior and best.yaml, written
with the current code into a scratch folder from (copies of) the committed tables, and compared
with the committed files leaf by leaf (`compare.compare_documents`) or row by row."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from stsmc.pipeline.config import Params
from stsmc.pipeline.studies.verification.compare import (
    Difference,
    StudyReport,
    Unit,
    VerificationError,
    compare_documents,
    compare_rows,
    study_report,
)
from stsmc.pipeline.studies.verification.units import committed_paths


def analysis_reports(params: Params, results: Path, tolerances: Mapping[str, Any],
                     scratch: Path, studies: Sequence[str]) -> list[StudyReport]:
    """The tune study's claims (from its trials.parquet), the calibration's summary and
    claims (from its tables, its best setup run again) and the inference's summary, posterior
    and best.yaml (from copies of its history.db and runs.parquet, its best setup run again),
    made again with the current code into `scratch` and compared with the committed files
    (history.db itself, which holds pyabc's timestamps, only read). Figures are not drawn:
    their pixels follow the logs' last bits on another CPU, so they are not compared (`dvc
    repro` draws them); the tables are the documents' numbers as text (`stsmc verify
    --against-head` after `dvc repro` compares them)."""
    import json
    import shutil

    from stsmc.pipeline.studies.calibrate.analysis import (
        CLAIMS_FILE,
        SUMMARY_FILE,
        write_calibration,
    )
    from stsmc.pipeline.studies.calibrate.run import RUNS_FILE, TRIALS_FILE
    from stsmc.pipeline.studies.tune.install import write_tuned

    paths = committed_paths(results)
    reports = []
    if "tune" in studies:
        start = time.perf_counter()
        fresh = write_tuned(paths["tune"], Path(scratch) / "tune", figures=False)
        committed = json.loads((paths["tune"].parent / "claims.json").read_text(encoding="utf-8"))
        n, same, found = compare_documents("tune claims.json", committed, fresh, tolerances)
        reports.append(study_report("tune analysis", ("claims.json",), n, same, found,
                                    str(committed.get("provenance", {}).get("git_revision")),
                                    time.perf_counter() - start))
    if "calibration" in studies:
        start = time.perf_counter()
        folder = Path(scratch) / "calibration"
        folder.mkdir(parents=True, exist_ok=True)
        for name in (TRIALS_FILE, RUNS_FILE):
            shutil.copyfile(paths["calibration"] / name, folder / name)
        write_calibration(folder, params, figures=False)
        n = same = 0
        found: list[Difference] = []
        committed = {name: json.loads((paths["calibration"] / name).read_text(encoding="utf-8"))
                     for name in (SUMMARY_FILE, CLAIMS_FILE)}
        for name, document in committed.items():
            fresh = json.loads((folder / name).read_text(encoding="utf-8"))
            m, s, f = compare_documents(f"calibration {name}", document, fresh, tolerances)
            n, same, found = n + m, same + s, found + f
        revision = committed[SUMMARY_FILE].get("provenance", {}).get("git_revision")
        reports.append(study_report("calibration analysis", (SUMMARY_FILE, CLAIMS_FILE), n, same,
                                    found, str(revision), time.perf_counter() - start))
    if "inference" in studies:
        reports.append(inference_analysis_report(params, paths["inference"], tolerances,
                                                 Path(scratch) / "inference"))
    return reports


def inference_analysis_report(params: Params, committed: Path, tolerances: Mapping[str, Any],
                              folder: Path) -> StudyReport:
    """`infer.analysis.write_inference` made again into `folder` from copies of the committed
    history.db and runs.parquet; inference.json and best.yaml compared leaf by leaf,
    posterior.parquet row by row (paired on the particle's key)."""
    import json
    import shutil

    import pandas as pd

    from stsmc.pipeline.studies.infer.analysis import (
        BEST_FILE,
        POSTERIOR_FILE,
        SUMMARY_FILE,
        write_inference,
    )
    from stsmc.pipeline.studies.infer.run import HISTORY_FILE, RUNS_FILE

    start = time.perf_counter()
    for name in (SUMMARY_FILE, POSTERIOR_FILE, BEST_FILE):
        if not (committed / name).is_file():
            raise VerificationError(f"{committed / name}: the committed inference's analysis is "
                                    "not there (`dvc repro infer_report`; --units-only leaves the "
                                    "analyses out)")
    folder.mkdir(parents=True, exist_ok=True)
    for name in (HISTORY_FILE, RUNS_FILE):
        shutil.copyfile(committed / name, folder / name)
    trials = committed.parent / "calibration" / "trials.parquet"  # as dvc.yaml's infer_report
    write_inference(folder, params, calibration=trials if trials.is_file() else None,
                    figures=False)
    summary = json.loads((committed / SUMMARY_FILE).read_text(encoding="utf-8"))
    n, same, found = compare_documents(f"inference {SUMMARY_FILE}", summary, json.loads(
        (folder / SUMMARY_FILE).read_text(encoding="utf-8")), tolerances)
    m, s, f = compare_documents(
        f"inference {BEST_FILE}", yaml.safe_load((committed / BEST_FILE).read_text(encoding="utf-8")),
        yaml.safe_load((folder / BEST_FILE).read_text(encoding="utf-8")), tolerances)
    n, same, found = n + m, same + s, found + f
    posterior = Unit("inference analysis", f"inference {POSTERIOR_FILE}", None,
                     pd.read_parquet(committed / POSTERIOR_FILE), ("key",))
    m, s, f = compare_rows(posterior, pd.read_parquet(folder / POSTERIOR_FILE).to_dict("records"),
                           tolerances)
    n, same, found = n + m, same + s, found + f
    return study_report("inference analysis", (SUMMARY_FILE, POSTERIOR_FILE, BEST_FILE), n,
                        same, found, str(summary.get("provenance", {}).get("git_revision")),
                        time.perf_counter() - start)
