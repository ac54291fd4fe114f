"""An on-disk cache of object models, keyed by the mesh bytes and every setting.

One file per model: a magic line, a JSON header (format, key, the model's
metadata, and a SHA-256 over header and payload) and an ``.npz`` payload of its arrays.
The bytes depend on the key (mesh, settings, version) and the object's name and path only:
the build's timings are not stored, so a model built twice gives the same file. Writes go
to a temporary file in the same folder and are renamed into place, so a reader
never sees half a file. A file that is truncated, altered, of another format
version or of another key is reported as invalid and rebuilt, never used.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from .._files import write_atomic
from ..errors import CacheError
from .pipeline import MODEL_VERSION, ModelSettings, ObjectModel
from .serialize import from_flat, to_flat

__all__ = ["CACHE_ENV", "ModelCache", "cache_key", "default_cache_dir"]

CACHE_ENV = "PIVOTPLAN_CACHE"
_MAGIC = b"PIVOTPLAN-MODEL\n"
_FORMAT = 1


def default_cache_dir() -> Path:
    """``$PIVOTPLAN_CACHE`` or the per-user cache folder (e.g. ``~/.cache/pivotplan``)."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("pivotplan"))


def cache_key(mesh_sha256: str, settings: ModelSettings) -> str:
    """Hex key of a model: mesh bytes, every setting, and the pipeline version."""
    blob = json.dumps(
        {"mesh": mesh_sha256, "settings": settings.to_dict(), "version": MODEL_VERSION},
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()


@dataclass(frozen=True)
class CacheLookup:
    """Result of :meth:`ModelCache.load`: a model, or why there is none."""

    model: ObjectModel | None
    path: Path
    problem: str | None = None  # set when an entry existed but could not be used


class ModelCache:
    """A folder of cached object models.

    Parameters
    ----------
    root : path, optional
        Cache folder; default :func:`default_cache_dir`.
    """

    def __init__(self, root: str | os.PathLike | None = None):
        self.root = Path(root).expanduser() if root is not None else default_cache_dir()

    def path_for(self, name: str, key: str) -> Path:
        safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in Path(name).stem)[:48]
        return self.root / f"{safe}-{key[:20]}.pvm"

    def load(self, name: str, key: str) -> CacheLookup:
        """Load a model if a valid entry exists."""
        path = self.path_for(name, key)
        if not path.exists():
            return CacheLookup(None, path)
        try:
            return CacheLookup(_read(path, key), path)
        except (CacheError, OSError, ValueError, KeyError, TypeError, EOFError) as exc:
            return CacheLookup(None, path, problem=str(exc))

    def store(self, model: ObjectModel, key: str) -> Path:
        """Write a model atomically; returns its path.

        Raises
        ------
        CacheError
            When the folder cannot be created or written.
        """
        path = self.path_for(model.name, key)
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            write_atomic(path, _encode(model, key), fsync=True)
        except OSError as exc:
            raise CacheError(
                f"cannot write the model cache in {self.root} ({exc.strerror or exc}); pass "
                f"--cache DIR or set {CACHE_ENV} to a writable folder"
            ) from None
        return path


def _digest(header: dict, payload: bytes) -> str:
    """SHA-256 over the header (results live there too) and the array payload."""
    h = hashlib.sha256(json.dumps(header, sort_keys=True).encode())
    h.update(payload)
    return h.hexdigest()


def _encode(model: ObjectModel, key: str) -> bytes:
    meta, arrays = to_flat(model)
    # A file is a function of its key alone, so that models built anywhere (a cluster's
    # workers, another run) give the same bytes: the build's timings are measurements of
    # that run, not part of the model, and stay out (a loaded model has none).
    meta["timings"] = {}
    buf = io.BytesIO()
    # dict[str, Any]: numpy's stub of savez types **kwds against its allow_pickle: bool too.
    np.savez(buf, **cast(dict[str, Any], {k.replace("/", "__"): v for k, v in arrays.items()}))
    payload = buf.getvalue()
    body = {
        "format": _FORMAT,
        "model_version": MODEL_VERSION,
        "key": key,
        "arrays": sorted(arrays),
        "meta": meta,
    }
    body["sha256"] = _digest(body, payload)
    header = json.dumps(body).encode()
    return _MAGIC + struct.pack("<Q", len(header)) + header + payload


def _read(path: Path, key: str) -> ObjectModel:
    data = path.read_bytes()
    if not data.startswith(_MAGIC) or len(data) < len(_MAGIC) + 8:
        raise CacheError("not a pivotplan model file")
    (n,) = struct.unpack("<Q", data[len(_MAGIC) : len(_MAGIC) + 8])
    start = len(_MAGIC) + 8
    if start + n > len(data):
        raise CacheError("the file is truncated")
    header = json.loads(data[start : start + n])
    payload = data[start + n :]
    if header.get("format") != _FORMAT or header.get("model_version") != MODEL_VERSION:
        raise CacheError("written by another version of pivotplan")
    if header.get("key") != key:
        raise CacheError("belongs to other settings")
    stored = header.pop("sha256", None)
    if _digest(header, payload) != stored:
        raise CacheError("the checksum does not match (corrupt or edited file)")
    with np.load(io.BytesIO(payload), allow_pickle=False) as npz:
        arrays = {k: npz[k.replace("/", "__")] for k in header["arrays"]}
    return from_flat(ObjectModel, header["meta"], arrays)
