"""The original mesh as the checker uses it, set up once per mesh and reused across plans.

Set-up (FCL's bounding-volume hierarchy, the ray tracer, the convex hull and the
depths of :mod:`.contacts`) costs far more than checking one plan, so it is cached. The
cache holds its own read-only copy of each mesh's vertices and faces, and a mesh is found
in it only when its arrays are equal to a copy, number for number: a mesh changed in
place, or another mesh in the same arrays, is never taken for one seen before. The
comparison (some 0.1 ms for 8,000 vertices, less than hashing them) is the cache's one
cost per plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .clearance import MeshCollider
from .contacts import ContactCandidates

__all__ = ["CACHE_SIZE", "CheckMesh", "check_mesh"]

#: Meshes kept (the oldest is dropped first).
CACHE_SIZE = 4


@dataclass(frozen=True, eq=False)
class CheckMesh:
    """One original mesh, object frame, with what the rules query it with.

    Attributes
    ----------
    vertices : (v, 3) float
        Metres (read-only).
    faces : (m, 3) int
        (read-only)
    diagonal : float
        Bounding-box diagonal, metres.
    collider : MeshCollider
        Gripper boxes against the mesh (:mod:`.clearance`).
    contact_candidates : ContactCandidates
        The vertices that can touch the table (:mod:`.contacts`).
    """

    vertices: np.ndarray
    faces: np.ndarray
    diagonal: float
    collider: MeshCollider
    contact_candidates: ContactCandidates


#: The meshes set up, the one used last at the end.
_CACHE: list[CheckMesh] = []


def check_mesh(vertices: np.ndarray, faces: np.ndarray) -> CheckMesh:
    """The :class:`CheckMesh` of these arrays (``(v, 3)`` float, ``(m, 3)`` int), from the cache."""
    for i, mesh in enumerate(_CACHE):
        if _same(mesh.vertices, vertices) and _same(mesh.faces, faces):
            _CACHE.append(_CACHE.pop(i))
            return mesh
    mesh = _set_up(np.array(vertices, dtype=float), np.array(faces))
    _CACHE.append(mesh)
    del _CACHE[:-CACHE_SIZE]
    return mesh


def _same(kept: np.ndarray, given: np.ndarray) -> bool:
    """Whether an array equals a kept copy, number for number (NaN equal to NaN)."""
    return kept.shape == given.shape and bool(np.array_equal(kept, given, equal_nan=kept.dtype.kind == "f"))


def _set_up(V: np.ndarray, F: np.ndarray) -> CheckMesh:
    from scipy.spatial import ConvexHull, QhullError

    V.setflags(write=False)
    F.setflags(write=False)
    diagonal = float(np.linalg.norm(np.ptp(V, axis=0)))
    # Bounds that stand for many exact values are widened by this against rounding.
    slack = 1e-9 * (diagonal + float(np.abs(V).max(initial=0.0)))
    try:
        hull = ConvexHull(V)
    except (QhullError, ValueError):  # a flat mesh
        hull = None
    return CheckMesh(
        vertices=V,
        faces=F,
        diagonal=diagonal,
        collider=MeshCollider.build(V, F, np.zeros((0, 4)) if hull is None else hull.equations, slack),
        contact_candidates=ContactCandidates.build(V, hull, slack),
    )
