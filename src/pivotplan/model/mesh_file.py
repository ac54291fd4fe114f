"""Mesh files too big to read the ordinary way: their face count up front, and a fast reader.

A scanner's mesh may have millions of faces. Before anything is read, :func:`count_faces`
says how many a file holds, from its header where the format has one (binary STL, PLY,
OFF) or by counting face records (ASCII STL, OBJ), so that a mesh too big to reduce in
bounded memory is refused at once. :func:`read_binary_stl` reads a binary STL and merges
the corners that STL stores once per triangle, in one compiled pass over the file's
bytes: a few bytes per face, where trimesh's loader and vertex merging take hundreds.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

__all__ = ["count_faces", "is_binary_stl", "read_binary_stl", "unique_rows", "weld"]

#: One triangle of a binary STL: normal, three corners (float32) and an attribute word.
_STL_RECORD = np.dtype([("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
_STL_HEADER = 84
#: Text files are scanned in blocks of this many bytes.
_BLOCK = 1 << 24


def is_binary_stl(path: str | os.PathLike) -> bool:
    """Whether the file is a binary STL: its size is what its header's face count says."""
    p = Path(path)
    if p.suffix.lower() != ".stl":
        return False
    size = p.stat().st_size
    if size < _STL_HEADER:
        return False
    with open(p, "rb") as f:
        head = f.read(_STL_HEADER)
    n = int(np.frombuffer(head[80:84], dtype="<u4")[0])
    return size == _STL_HEADER + n * _STL_RECORD.itemsize


def count_faces(path: str | os.PathLike) -> int | None:
    """Triangles in a mesh file, read from its header or counted; None when the format
    does not tell cheaply (GLB and others). Polygons of more than three corners count
    once, so a PLY or OBJ of quads may give more triangles than this."""
    p = Path(path)
    suffix = p.suffix.lower()
    try:
        if suffix == ".stl":
            if is_binary_stl(p):
                with open(p, "rb") as f:
                    return int(np.frombuffer(f.read(_STL_HEADER)[80:84], dtype="<u4")[0])
            return _count_lines(p, b"endfacet")
        if suffix == ".ply":
            return _ply_faces(p)
        if suffix == ".off":
            return _off_faces(p)
        if suffix == ".obj":
            return _count_lines(p, b"f ")
    except (OSError, ValueError, IndexError):
        return None  # the reader proper says what is wrong with the file
    return None


def _count_lines(path: Path, start: bytes) -> int:
    """Lines that start with ``start`` (after blanks), counted in blocks."""
    pattern = re.compile(rb"(?:^|\n)[ \t]*" + re.escape(start))
    n, tail = 0, b""
    with open(path, "rb") as f:
        while block := f.read(_BLOCK):
            text = tail + block
            cut = text.rfind(b"\n")  # a line split between blocks is counted with the next
            if cut < 0:
                tail = text
                continue
            n += len(pattern.findall(text, 0, cut))
            tail = text[cut:]
    return n + len(pattern.findall(tail))


def _ply_faces(path: Path) -> int | None:
    with open(path, "rb") as f:
        head = f.read(1 << 16)
    end = head.find(b"end_header")
    match = re.search(rb"element\s+face\s+(\d+)", head[: end if end >= 0 else None])
    return int(match.group(1)) if match else None


def _off_faces(path: Path) -> int | None:
    with open(path, "rb") as f:
        head = f.read(1 << 16)
    words = [ln.split() for ln in head.splitlines() if ln.strip() and not ln.lstrip().startswith(b"#")]
    if not words:
        return None
    counts = words[0][1:] if words[0][0].upper().endswith(b"OFF") and len(words[0]) > 1 else words[1]
    return int(counts[1])


def read_binary_stl(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, int]:
    """A binary STL's triangles with their coincident corners merged (bit for bit, -0.0
    as 0.0), straight from the file's bytes.

    Returns
    -------
    vertices : (n, 3) float64
        File coordinates.
    faces : (m, 3) int64
    corners : int
        Corners in the file (``3 m``): ``corners - n`` were merged.
    """
    from ._big_mesh_kernel import unique_stl_corners

    records = np.fromfile(str(path), dtype=np.uint8, offset=_STL_HEADER).reshape(-1, _STL_RECORD.itemsize)
    bits, faces = unique_stl_corners(records)
    if len(faces) < len(records):  # more distinct corners than a mesh has (a triangle soup)
        vertices, faces = weld(records[:, 12:48].copy().view("<f4").reshape(-1, 3) + np.float32(0.0))
        return vertices, faces, 3 * len(records)
    return bits.view(np.float32).astype(np.float64), faces, 3 * len(records)


def weld(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge bit-identical corners into shared vertices.

    Parameters
    ----------
    corners : (3 m, 3) float32 or float64
        The corners of each triangle, three rows per triangle (-0.0 and 0.0 differ).

    Returns
    -------
    vertices : (n, 3) float64
        The distinct corner positions.
    faces : (m, 3) int64
        Triangles indexing ``vertices``.
    """
    vertices, inverse = unique_rows(corners)
    return vertices, inverse.reshape(-1, 3)


def unique_rows(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of ``points`` ``(p, 3)`` (float32 or float64, compared bit for
    bit), as float64 ``(n, 3)`` in order of first sight, and the index ``(p,)`` int64 of
    each row among them. One pass with a hash table (:mod:`._big_mesh_kernel`), about 20
    bytes a row."""
    from ._big_mesh_kernel import unique_rows as kernel

    points = np.ascontiguousarray(points)
    if points.dtype != np.float32:
        points = np.ascontiguousarray(points, dtype=np.float64)
    first, inverse = kernel(points.view(np.uint32 if points.dtype == np.float32 else np.uint64))
    return np.asarray(points[first], dtype=np.float64), inverse
