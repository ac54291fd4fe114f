"""Flatten frozen dataclasses of arrays to (JSON metadata, named arrays) and back.

Used by the model cache. Field types are read from the dataclass annotations,
so a class round-trips without hand-written converters. Supported field types:
numpy arrays, bool/int/float/str/None, dicts of JSON values, tuples of scalars,
nested dataclasses and tuples of dataclasses.
"""

from __future__ import annotations

import dataclasses
import types
import typing

import numpy as np

__all__ = ["from_flat", "to_flat"]


def to_flat(obj, prefix: str = "") -> tuple[dict, dict[str, np.ndarray]]:
    """Split a dataclass instance into JSON-ready metadata and arrays.

    Returns
    -------
    meta : dict
        Scalars and structure; arrays are replaced by ``{"__array__": key}``.
    arrays : dict of str to ndarray
    """
    arrays: dict[str, np.ndarray] = {}

    def walk(value, path: str):
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return {
                f.name: walk(getattr(value, f.name), f"{path}{f.name}/") for f in dataclasses.fields(value)
            }
        if isinstance(value, np.ndarray):
            key = path.rstrip("/")
            arrays[key] = value
            return {"__array__": key}
        if isinstance(value, tuple | list):
            return [walk(v, f"{path}{i}/") for i, v in enumerate(value)]
        if isinstance(value, dict):
            return {str(k): walk(v, f"{path}{k}/") for k, v in value.items()}
        if isinstance(value, np.generic):
            return value.item()
        return value

    return walk(obj, prefix), arrays


def _strip_optional(tp):
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return tp


def from_flat(cls, meta, arrays: dict[str, np.ndarray]):
    """Rebuild an instance of dataclass ``cls`` from :func:`to_flat` output.

    Raises
    ------
    KeyError, TypeError, ValueError
        When the data do not match the class (a stale or foreign cache entry).
    """

    def build(tp, value):
        tp = _strip_optional(tp)
        if isinstance(value, dict) and "__array__" in value:
            arr = arrays[value["__array__"]]
            arr.setflags(write=False)
            return arr
        if value is None:
            return None
        if dataclasses.is_dataclass(tp):
            hints = typing.get_type_hints(tp)
            # A field added since the data were written takes its default (which must be
            # what the writer's version meant, e.g. None for "not there").
            kwargs = {
                f.name: build(hints[f.name], value[f.name])
                for f in dataclasses.fields(tp)
                if f.name in value or f.default is dataclasses.MISSING
            }
            return tp(**kwargs)
        origin = typing.get_origin(tp)
        if origin is tuple:
            args = typing.get_args(tp)
            if len(args) == 2 and args[1] is Ellipsis:
                return tuple(build(args[0], v) for v in value)
            return tuple(build(a, v) for a, v in zip(args, value, strict=True))
        if tp is float:
            return float(value)
        if tp is int:
            return int(value)
        return value

    return build(cls, meta)
