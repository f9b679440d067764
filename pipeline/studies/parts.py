"""A study's results as part files, one per finished task, stamped with the study's identity:
what `--resume` keeps and what a study with another identity refuses to touch (`PartStore`);
the task a study describes (`Task`); the one-line fault of a study (`StudyError`). It knows
nothing of Dask (`engine`) or of what a task computes. The design: docs/design/engine.md.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Protocol


class StudyError(Exception):
    """A study that cannot go on (unreachable scheduler, another study's parts, a failed task,
    an unreadable file); the message is one line for the user."""


def identity_hash(identity: Mapping[str, Any]) -> str:
    """sha256 (16 hex digits) of an identity (JSON-able values)."""
    blob = json.dumps(identity, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


# --------------------------------------------------------------------------------- tasks, parts


@dataclass(frozen=True)
class Task:
    key: int  # names the result: its part file, its Dask key, the messages
    function: Callable[..., Any]  # module-level (pickled by reference)
    args: tuple[Any, ...] = ()  # plain, picklable values


class PartFormat(Protocol):
    """How a study's results are stored: one file a result, its stamp inside."""

    suffix: str  # e.g. ".parquet"

    def write(self, value: Any, stream: IO[bytes], stamp: Mapping[str, Any]) -> None:
        """Write a task's result and the store's stamp (a JSON-able mapping)."""

    def read_stamp(self, path: Path) -> Mapping[str, Any]:
        """The stamp written with the file. For a damaged file it may raise anything: the
        store words it in one line (`PartStore.damaged`)."""

    def read(self, path: Path) -> Any:
        """The result as a study gets it back when it is kept (may raise likewise)."""


class JsonFormat:
    """A PartFormat for small JSON-able results (e.g. a trial's numbers): one JSON object
    {"stamp": …, "value": …} a file."""

    suffix = ".json"

    def write(self, value: Any, stream: IO[bytes], stamp: Mapping[str, Any]) -> None:
        stream.write(json.dumps({"stamp": stamp, "value": value}, sort_keys=True).encode())

    def _load(self, path: Path) -> dict[str, Any]:
        try:
            data = json.loads(Path(path).read_bytes())
        except (OSError, ValueError) as exc:
            raise StudyError(f"{path}: not a readable part ({type(exc).__name__})") from None
        if not isinstance(data, dict) or not isinstance(data.get("stamp"), dict):
            raise StudyError(f"{path}: not a part of a study (no stamp)")
        return data

    def read_stamp(self, path: Path) -> Mapping[str, Any]:
        return self._load(path)["stamp"]

    def read(self, path: Path) -> Any:
        return self._load(path).get("value")


def _describe_identity(identity: Mapping[str, Any]) -> str:
    return ", ".join(f"{key} {value}" for key, value in identity.items())


class PartStore:
    """The finished tasks of one study, as part files `folder/<task>-NNNNNN<suffix>` written as
    they complete (atomically and durably: `metrics.atomic_file`). `identity` decides which
    parts belong to the study; `stamp` (default: the identity; it must contain it) is what
    each part records; `task` and `study` name them in file names and messages ("scenario",
    "sweep"); `describe` words an identity for those messages."""

    def __init__(self, folder: Path, identity: Mapping[str, Any], *, format: PartFormat,
                 task: str, study: str, stamp: Mapping[str, Any] | None = None,
                 describe: Callable[[Mapping[str, Any]], str] = _describe_identity):
        self.folder = Path(folder)
        self.identity = dict(identity)
        self.stamp = dict(identity if stamp is None else stamp)
        self.format, self.task, self.study, self.describe = format, task, study, describe
        self.digest = identity_hash(self.identity)  # distinguishes studies on one scheduler
        self.across_code: str | None = None  # an identity key whose value may differ in a
        # kept part (the code's: an inference resumed across code, `history.open_history`)

    def is_ours(self, theirs: Mapping[str, Any]) -> bool:
        """Whether a part of identity `theirs` is this study's (`across_code` aside)."""
        if theirs == self.identity:
            return True
        skip = self.across_code
        return skip is not None and ({k: v for k, v in theirs.items() if k != skip}
                                     == {k: v for k, v in self.identity.items() if k != skip})

    def path(self, key: int) -> Path:
        return self.folder / f"{self.task}-{key:06d}{self.format.suffix}"

    def parts(self) -> dict[int, Path]:
        """The part files in the folder, by key."""
        name = re.compile(rf"{re.escape(self.task)}-(\d+){re.escape(self.format.suffix)}")
        found = sorted(self.folder.iterdir()) if self.folder.is_dir() else []
        return {int(match[1]): path for path in found if (match := name.fullmatch(path.name))}

    def identity_of(self, path: Path) -> dict[str, Any]:
        stored = self.format.read_stamp(path)
        return {key: stored.get(key) for key in self.identity}

    def damaged(self, path: Path, exc: BaseException, what: str | None = None) -> StudyError:
        """The one line for a kept file that cannot be read back (`what` it held: one task by
        default): its name and the way to recover."""
        detail = " ".join(str(exc).removeprefix(f"{path}: ").split()) or type(exc).__name__
        return StudyError(f"{path}: damaged, cannot be kept ({detail}): delete it to compute "
                          f"{what or f'its {self.task}'} again with --resume, or run without "
                          "--resume to start over")

    def read(self, path: Path, what: str | None = None) -> tuple[dict[str, Any], Any]:
        """(identity of `path`, its content if the identity is this study's, else None);
        a damaged file is a StudyError (`damaged`)."""
        try:
            theirs = self.identity_of(path)
            return theirs, self.format.read(path) if self.is_ours(theirs) else None
        except Exception as exc:  # whatever the format's reader raises for a damaged file
            raise self.damaged(path, exc, what) from None

    def foreign(self, theirs: Mapping[str, Any], what: str = "runs") -> str:
        """A file of identity `theirs` in a message: "another sweep's runs (…; this one is …)"."""
        return (f"another {self.study}'s {what} ({self.describe(theirs)}; this one is "
                f"{self.describe(self.identity)})")

    def finished(self, *, resume: bool) -> dict[int, Any]:
        """The finished tasks to keep (key → `format.read`); reads, never deletes. Without
        `resume`, none; with it every part of this study — a part of another study is a
        StudyError: it holds work the user may want."""
        if not resume:
            return {}
        kept: dict[int, Any] = {}
        for key, path in self.parts().items():
            theirs, value = self.read(path)
            if not self.is_ours(theirs):
                raise StudyError(f"{path}: --resume: holds {self.foreign(theirs)}; run without "
                                 "--resume to start over")
            kept[key] = value
        return kept

    def clear(self, *, keep_parts: bool) -> None:
        """Remove what a killed study left half-written (temporary files) and, unless
        `keep_parts`, the parts of an earlier one (a Session calls it once the engine is up,
        so a study that cannot start destroys nothing)."""
        if not self.folder.is_dir():
            return
        for leftover in self.folder.glob(f".{self.task}-*.tmp"):
            leftover.unlink(missing_ok=True)
        if not keep_parts:
            for path in self.parts().values():
                path.unlink()

    def add(self, key: int, value: Any) -> None:
        from stsmc.pipeline.analysis.metrics import atomic_file

        with atomic_file(self.path(key), "wb") as stream:
            self.format.write(value, stream, self.stamp)

    def remove(self) -> None:
        """Every part and temporary file, and the folder if nothing else is in it: once the
        study has written its own result from them."""
        self.clear(keep_parts=False)
        if self.folder.is_dir() and not any(self.folder.iterdir()):
            self.folder.rmdir()
