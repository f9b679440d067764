"""`stsmc verify --against-head`: the committed files under results/ (and dvc.lock) of a git
checkout that differ from HEAD in more than the source-revision stamps — what `stsmc
reproduce`, `dvc repro` or `make results` must leave empty on any machine. Text files are
compared with the stamps masked, a study's Parquet table as a table, dvc.lock without the
machine's hashes of the logs and replays."""

from __future__ import annotations

import json
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from stsmc.pipeline.studies.verification.compare import REVISION_STAMP, VerificationError

TEXT_SUFFIXES = (".json", ".md", ".csv", ".yaml", ".yml", ".txt")
# dvc.lock entries whose hashes are the machine's, not the results': the logs and replays hold
# full-precision floating point, whose last bits depend on the CPU (pipeline/analysis/metrics.py's
# TEXT_SIGNIFICANT_DIGITS), and are git-ignored
MACHINE_OUTPUTS = ("results/logs/", "results/replays/")


def _git(repo: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, check=False)


def _masked_lock(text: str) -> Any:
    """dvc.lock without the hashes of MACHINE_OUTPUTS entries."""
    data = yaml.safe_load(text) or {}

    def strip(value: Any) -> Any:
        if isinstance(value, dict):
            if str(value.get("path", "")).startswith(MACHINE_OUTPUTS):
                return {"path": value["path"]}
            return {k: strip(v) for k, v in value.items()}
        if isinstance(value, list):
            return [strip(v) for v in value]
        return value

    return strip(data)


# what stamps a study's table with the code that computed it (a column of its rows, a key of
# its metadata): a study computed again at another revision differs in these alone
STAMP_KEYS = frozenset({"git_revision", "source_hash"})


def _same_table(old: bytes, new: bytes) -> bool:
    """Two Parquet tables (a study's, as committed and as computed again) with the same columns
    in the same order and types, every value the same (NaN where NaN), and the same metadata,
    but for STAMP_KEYS: the `git_revision` column and the stamp keys of each JSON metadata
    entry, at any depth."""
    import io

    import pyarrow.parquet as pq

    tables = [pq.read_table(io.BytesIO(data)) for data in (old, new)]
    if tables[0].schema.remove_metadata() != tables[1].schema.remove_metadata():
        return False
    frames = [table.to_pandas() for table in tables]
    if any(not frames[0][c].equals(frames[1][c]) for c in frames[0].columns if c not in STAMP_KEYS):
        return False

    def unstamped(value: Any) -> Any:
        if isinstance(value, dict):
            return {k: unstamped(v) for k, v in value.items() if k not in STAMP_KEYS}
        if isinstance(value, list):
            return [unstamped(v) for v in value]
        return value

    def entry(value: bytes) -> Any:
        try:
            return unstamped(json.loads(value))
        except ValueError:  # not JSON: as it is
            return value

    metadata = [{key: entry(value) for key, value in (table.schema.metadata or {}).items()}
                for table in tables]
    return metadata[0] == metadata[1]


def changes_beyond_stamps(repo: Path, paths: Sequence[str] = ("results", "dvc.lock")) -> list[str]:
    """The committed files under `paths` of the git checkout `repo` that differ from HEAD in
    more than the source-revision stamps (a new file counts too): what `stsmc reproduce`,
    `dvc repro` or `make results` must leave empty on any machine. A study's Parquet table is
    compared as a table (`_same_table`: its values, not its bytes), so a study computed again
    at another revision passes if it gives the same numbers; dvc.lock is compared without the
    machine's hashes of the logs and replays."""
    status = _git(repo, "status", "--porcelain", "--untracked-files=all", "--", *paths)
    if status.returncode != 0:
        raise VerificationError(f"{repo}: git status failed: {status.stderr.decode().strip()}")
    changed = []
    for line in status.stdout.decode().splitlines():
        code, path = line[:2], line[3:].strip().strip('"')
        if "?" in code or "A" in code or "D" in code or "R" in code:
            changed.append(f"{path} ({code.strip()})")
            continue
        old = _git(repo, "show", f"HEAD:{path}").stdout
        new = (Path(repo) / path).read_bytes()
        if path == "dvc.lock":
            same = _masked_lock(old.decode()) == _masked_lock(new.decode())
        elif path.endswith(TEXT_SUFFIXES):
            same = REVISION_STAMP.sub("<revision>", old.decode()) == REVISION_STAMP.sub(
                "<revision>", new.decode())
        elif path.endswith(".parquet"):
            same = _same_table(old, new)
        else:
            same = old == new
        if not same:
            changed.append(path)
    return changed
