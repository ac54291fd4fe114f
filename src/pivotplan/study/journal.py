"""The study's journal: every finished batch, appended as it arrives, so a study can resume.

A journal is a JSON-lines file. Its first line names the study (:func:`study_fingerprint`:
the objects, the settings, pivotplan's version); each further line is one finished batch
(object, tilt limit, seconds it took on its worker, its rows and failed plans), written and
fsync'd as soon as the batch's result reaches the caller. A run that dies (the caller, a
worker, the machine) loses no finished batch, and :class:`StudyJournal` with
``resume=True`` gives them back, so that only the rest is run again. A last line cut off by
a crash is dropped (that batch runs again); a journal of another study is refused.

The rows read back are the rows written: JSON keeps every float exactly, so a resumed
study's CSV is the one an uninterrupted run writes.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any, BinaryIO

from .._version import __version__
from ..errors import SettingsError
from ..plans.planfile import Plan
from .records import BatchResult, FailedPlan, StudyRow, StudySettings

__all__ = ["JOURNAL_NAME", "JOURNAL_SCHEMA", "StudyJournal", "study_fingerprint"]

#: The journal's file name in a study's output folder.
JOURNAL_NAME = "journal.jsonl"
JOURNAL_SCHEMA = "pivotplan.study-journal/1"


def _jsonable(value: Any) -> Any:
    """``value`` as plain JSON: tuples as lists, infinities and NaN as strings."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


def study_fingerprint(
    specs: list[str], settings: StudySettings, meshes: dict[str, str] | None = None
) -> dict:
    """What makes two runs the same study: the objects as given, every setting, the version,
    and the mesh files' contents.

    Parameters
    ----------
    meshes : dict of str to str, optional
        Each object's mesh SHA-256 (``ObjectSource.sha256``): a mesh edited in place
        between two runs makes them different studies.

    Returns
    -------
    dict
        JSON-ready; two runs with equal fingerprints give the same rows.
    """
    fields = dataclasses.asdict(settings)  # the planner's settings too, nested
    extra = {"meshes": {s: meshes[s] for s in specs}} if meshes is not None else {}
    return _jsonable({"pivotplan": __version__, "objects": list(specs), **fields, **extra})


def _differences(old: dict, new: dict) -> list[str]:
    out = []
    for key in dict.fromkeys([*old, *new]):
        if old.get(key) != new.get(key):
            if isinstance(old.get(key), dict) and isinstance(new.get(key), dict):
                out += [f"{key}.{d}" for d in _differences(old[key], new[key])]
            else:
                out.append(f"{key} {_short(old.get(key))} there, {_short(new.get(key))} here")
    return out


def _short(value: Any) -> str:
    text = json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _batch_key(spec: str, tilt: float) -> tuple[str, float]:
    return (str(spec), float(tilt))


def _failure_dict(f: FailedPlan) -> dict:
    return {
        "object": f.object,
        "tilt_limit_deg": f.tilt_limit_deg,
        "problem_id": f.problem_id,
        "planner": f.planner,
        "problem": f.problem,
        "plan": f.plan.to_dict(),
        "check_rules": f.check_rules,
        "sim_reason": f.sim_reason,
    }


def _failure(d: dict) -> FailedPlan:
    return FailedPlan(**{**d, "plan": Plan.from_dict(d["plan"], where="the study journal")})


class StudyJournal:
    """The append-only record of a study's finished batches (one JSON line each, fsync'd).

    Parameters
    ----------
    path : path
        The journal file (``<output folder>/journal.jsonl`` for ``pivotplan bench``).
    fingerprint : dict
        :func:`study_fingerprint` of the run.
    resume : bool
        False: start a new journal (an old one is replaced). True: keep the batches of the
        journal there (none when there is no journal yet) and append to it.

    Attributes
    ----------
    finished : dict of (str, float) to BatchResult
        The batches read back (``resume=True``), by object as given and tilt limit.
    seconds : dict of (str, float) to float
        Seconds each of them took on its worker.

    Raises
    ------
    SettingsError
        When resuming a journal of another study (other objects, meshes, settings or version), or
        one that is not a study journal.
    """

    def __init__(self, path: str | os.PathLike, fingerprint: dict, *, resume: bool):
        self.path = Path(path)
        self.finished: dict[tuple[str, float], BatchResult] = {}
        self.seconds: dict[tuple[str, float], float] = {}
        fingerprint = json.loads(json.dumps(fingerprint))
        keep = self._read(fingerprint) if resume and self.path.exists() else None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: BinaryIO
        if keep is None:
            self._file = open(self.path, "wb")  # closed by close()
            self._append({"schema": JOURNAL_SCHEMA, "study": fingerprint})
        else:
            self._file = open(self.path, "r+b")
            self._file.truncate(keep)  # a line cut off by a crash goes; its batch runs again
            self._file.seek(keep)

    def _read(self, fingerprint: dict) -> int:
        """Read the finished batches; the length of the journal's whole lines, bytes."""
        data = self.path.read_bytes()
        lines = data.split(b"\n")
        whole = lines[:-1]  # the part after the last newline was never finished
        try:
            head = json.loads(whole[0]) if whole else None
        except ValueError:
            head = None
        if not isinstance(head, dict) or head.get("schema") != JOURNAL_SCHEMA:
            raise SettingsError(
                f"{self.path} is not a study journal; rerun without --resume or choose another --out-dir"
            )
        if head["study"] != fingerprint:
            diff = "; ".join(_differences(head["study"], fingerprint)[:3])
            raise SettingsError(
                f"--resume: the journal in {self.path.parent} is of another study ({diff}); run the same "
                "command as before, or drop --resume to start afresh"
            )
        size = len(whole[0]) + 1
        for raw in whole[1:]:
            try:
                rec = json.loads(raw)
                key = _batch_key(rec["object"], rec["tilt_limit_deg"])
                result = BatchResult(
                    [StudyRow(**r) for r in rec["rows"]], [_failure(f) for f in rec["failures"]]
                )
            except (ValueError, KeyError, TypeError):
                break  # a damaged line: it and what follows run again
            self.finished[key] = result
            self.seconds[key] = float(rec.get("seconds", 0.0))
            size += len(raw) + 1
        return size

    def _append(self, record: dict) -> None:
        self._file.write(json.dumps(record).encode() + b"\n")  # NaN as NaN: rows read back exactly
        self._file.flush()
        os.fsync(self._file.fileno())

    def record(self, spec: str, tilt: float, result: BatchResult, seconds: float) -> None:
        """Append one finished batch (on disk when this returns)."""
        self._append(
            {
                "object": str(spec),
                "tilt_limit_deg": float(tilt),
                "seconds": round(float(seconds), 4),
                "rows": [r.as_dict() for r in result.rows],
                "failures": [_failure_dict(f) for f in result.failures],
            }
        )

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> StudyJournal:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
