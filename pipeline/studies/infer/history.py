"""The inference's SQLite history, beside pyabc's tables in the same file: the study's identity
(`stsmc_identity`: what it was made with, the code it was resumed across, its sessions' starts),
every generation's attempt (`stsmc_generations`) and every evaluation (`stsmc_evaluations`), and
whether a history is one to go on with (`open_history`). Apart from the sampler (`abc_smc`),
which writes them as it runs: the analysis reads them without pyabc's algorithm.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Mapping
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from stsmc.pipeline.studies.parts import StudyError

if TYPE_CHECKING:
    from stsmc.pipeline.studies.infer.abc_smc import Evaluation


CODE_KEY = "source_hash"  # the identity's code: --resume across code may change it alone


def database_url(path: Path) -> str:
    return f"sqlite:///{Path(path).resolve()}"


class HistoryExists(StudyError):
    """A history is where a new analysis would start (not resumed): refused, never overwritten."""


def damaged(path: Path, exc: BaseException) -> StudyError:
    detail = " ".join(str(exc).split()) or type(exc).__name__
    return StudyError(f"{path}: damaged, cannot be read ({detail}): delete it and the parts/ "
                      "beside it to start over (the setups already evaluated there are "
                      "computed again), or restore it from a copy and run with --resume")


def read_identity(path: Path) -> dict[str, Any] | None:
    """The identity a history database was made with (None if it has none: not an analysis of
    this module); a file that is not a readable SQLite database is a StudyError (`damaged`)."""
    try:
        db = sqlite3.connect(f"file:{Path(path).resolve()}?mode=ro", uri=True)
        try:
            tables = {row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE "
                                                   "type = 'table'")}
            if "stsmc_identity" not in tables:
                return None
            row = db.execute("SELECT value FROM stsmc_identity WHERE name = 'identity'").fetchone()
        finally:
            db.close()
    except sqlite3.Error as exc:
        raise damaged(path, exc) from None
    if row is None:
        return None
    try:
        return json.loads(row[0])
    except ValueError as exc:
        raise damaged(path, exc) from None


def _records(path: Path) -> sqlite3.Connection:
    db = sqlite3.connect(Path(path).resolve())
    db.execute("CREATE TABLE IF NOT EXISTS stsmc_identity (name TEXT PRIMARY KEY, value TEXT "
               "NOT NULL)")
    db.execute("CREATE TABLE IF NOT EXISTS stsmc_generations (attempt INTEGER PRIMARY KEY, "
               "t INTEGER NOT NULL, proposed INTEGER NOT NULL, evaluated INTEGER NOT NULL, "
               "complete INTEGER NOT NULL)")
    db.execute("CREATE TABLE IF NOT EXISTS stsmc_moves (t INTEGER PRIMARY KEY, summary TEXT "
               "NOT NULL)")
    db.execute("CREATE TABLE IF NOT EXISTS stsmc_evaluations (key INTEGER PRIMARY KEY, "
               "t INTEGER NOT NULL, distance REAL NOT NULL, bound INTEGER NOT NULL, "
               "costs TEXT NOT NULL)")
    return db


def record_evaluations(path: Path, t: int, evaluations: Mapping[int, Evaluation]) -> None:
    """Every evaluated proposal of generation t: its key, distance (a lower bound if `bound`)
    and costs (JSON), one row a key (an evaluation given back on resuming replaces its row)."""
    db = _records(path)
    try:
        with db:
            db.executemany("INSERT OR REPLACE INTO stsmc_evaluations VALUES (?, ?, ?, ?, ?)",
                           [(int(key), int(t), float(e.distance), int(bool(e.bound)),
                             json.dumps(dict(e.costs or {}), sort_keys=True))
                            for key, e in sorted(evaluations.items())])
    finally:
        db.close()


def evaluation_records(path: Path) -> list[dict[str, Any]]:
    """Every recorded evaluation (key, t, distance, bound, costs), by key; none for a history
    made before they were recorded."""
    db = sqlite3.connect(f"file:{Path(path).resolve()}?mode=ro", uri=True)
    try:
        tables = {row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE "
                                               "type = 'table'")}
        rows = [] if "stsmc_evaluations" not in tables else db.execute(
            "SELECT key, t, distance, bound, costs FROM stsmc_evaluations ORDER BY key").fetchall()
    finally:
        db.close()
    return [{"key": k, "t": t, "distance": d, "bound": bool(b), "costs": json.loads(c)}
            for k, t, d, b, c in rows]


def write_identity(path: Path, identity: Mapping[str, Any]) -> None:
    db = _records(path)
    try:
        with db:
            db.execute("INSERT OR REPLACE INTO stsmc_identity VALUES ('identity', ?)",
                       (json.dumps(identity, sort_keys=True),))
    finally:
        db.close()


def restamp(path: Path, theirs: Mapping[str, Any], identity: Mapping[str, Any]) -> None:
    """The history's identity replaced by `identity` (the same but the code), the code it was
    made with appended to its `code_history` row."""
    db = _records(path)
    try:
        with db:
            row = db.execute("SELECT value FROM stsmc_identity WHERE name = 'code_history'"
                             ).fetchone()
            earlier = json.loads(row[0]) if row else []
            earlier.append(theirs[CODE_KEY])
            db.execute("INSERT OR REPLACE INTO stsmc_identity VALUES ('code_history', ?)",
                       (json.dumps(earlier),))
            db.execute("INSERT OR REPLACE INTO stsmc_identity VALUES ('identity', ?)",
                       (json.dumps(dict(identity), sort_keys=True),))
    finally:
        db.close()


def record_session(path: Path, started: datetime) -> None:
    """A session's start (a run or a resumed one), appended to the history's `sessions` row:
    the wall time of the first generation a resumed session runs starts there, not at the
    previous generation's end."""
    db = _records(path)
    try:
        with db:
            row = db.execute("SELECT value FROM stsmc_identity WHERE name = 'sessions'").fetchone()
            found = json.loads(row[0]) if row else []
            found.append(started.isoformat())
            db.execute("INSERT OR REPLACE INTO stsmc_identity VALUES ('sessions', ?)",
                       (json.dumps(found),))
    finally:
        db.close()


def sessions(path: Path) -> list[datetime]:
    """The recorded sessions' starts (none for a history made before they were recorded)."""
    db = sqlite3.connect(f"file:{Path(path).resolve()}?mode=ro", uri=True)
    try:
        row = db.execute("SELECT value FROM stsmc_identity WHERE name = 'sessions'").fetchone()
    except sqlite3.Error:
        row = None
    finally:
        db.close()
    return [datetime.fromisoformat(x) for x in json.loads(row[0])] if row else []


def code_history(path: Path) -> list[str]:
    """The code (source hashes) a history was made with before it was resumed across code."""
    db = sqlite3.connect(f"file:{Path(path).resolve()}?mode=ro", uri=True)
    try:
        row = db.execute("SELECT value FROM stsmc_identity WHERE name = 'code_history'"
                         ).fetchone()
    except sqlite3.Error:
        row = None
    finally:
        db.close()
    return json.loads(row[0]) if row else []


def record_generation(path: Path, t: int, proposed: int, evaluated: int, complete: bool) -> None:
    db = _records(path)
    try:
        with db:
            db.execute("INSERT INTO stsmc_generations (t, proposed, evaluated, complete) "
                       "VALUES (?, ?, ?, ?)", (t, proposed, evaluated, int(complete)))
    finally:
        db.close()


def record_moves(path: Path, t: int, summary: Mapping[str, Any]) -> None:
    """What the resample-move that made generation t took (`moves.summary`)."""
    db = _records(path)
    try:
        with db:
            db.execute("INSERT INTO stsmc_moves (t, summary) VALUES (?, ?)",
                       (t, json.dumps(dict(summary), sort_keys=True)))
    finally:
        db.close()


def move_records(path: Path) -> dict[int, dict[str, Any]]:
    """{t: `moves.summary`} of every generation made by a resample-move (read only: a history
    made before resample-move has no such table and is not changed)."""
    db = sqlite3.connect(f"file:{Path(path).resolve()}?mode=ro", uri=True)
    try:
        if not db.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = "
                          "'stsmc_moves'").fetchone():
            return {}
        rows = db.execute("SELECT t, summary FROM stsmc_moves ORDER BY t").fetchall()
    finally:
        db.close()
    return {int(t): json.loads(text) for t, text in rows}


def generation_records(path: Path) -> list[dict[str, int]]:
    """Every generation's attempt (t, proposed, evaluated, complete), in order."""
    db = _records(path)
    try:
        rows = db.execute("SELECT t, proposed, evaluated, complete FROM stsmc_generations "
                          "ORDER BY attempt").fetchall()
    finally:
        db.close()
    return [{"t": t, "proposed": p, "evaluated": e, "complete": bool(c)} for t, p, e, c in rows]


def open_history(path: Path, identity: Mapping[str, Any], *, resume: bool,
                 across_code: bool = False, check_only: bool = False) -> bool:
    """Whether `path` holds an analysis to go on with (checked to be this one's); without
    `resume` an existing file is refused (HistoryExists). `across_code`: a history whose
    identity differs in the code alone (CODE_KEY) is taken, restamped with this identity and
    the code it was made with kept (`code_history`) — sound only for a change of code that
    leaves every stored generation as this code computes it (e.g. exact early rejection);
    `check_only`: check, write nothing."""
    path = Path(path)
    if not path.exists():
        return False
    if not resume:
        raise HistoryExists(f"{path}: an inference is there already: run with --resume to go on "
                            "with it, or delete it (or choose another --out) to start over")
    theirs = read_identity(path)
    if theirs is None:
        raise StudyError(f"{path}: not a history of `stsmc infer` (no stsmc_identity table): "
                         "delete it or choose another --out")
    differs = sorted(k for k in {*theirs, *identity} if theirs.get(k) != identity.get(k))
    if differs == [CODE_KEY] and across_code:
        if not check_only:
            restamp(path, theirs, identity)
        return True
    if theirs != dict(identity):
        raise StudyError(f"{path}: --resume: the history of another inference ({', '.join(differs)} "
                         "differ): delete it and the parts/ beside it, or choose another --out, "
                         "to start over")
    return True
