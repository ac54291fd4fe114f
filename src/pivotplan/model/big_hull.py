"""The exact convex hull of a big mesh's vertices, or a refusal before qhull runs long.

Placements rest on the convex hull P of the file's mesh, and the planner puts the lowest
point of P on the table, which the plan checker tests against the file to a millionth of
the object's size: P must be the file's exact hull, not that of a reduced mesh. qhull finds
it in seconds for a scan, whose noise leaves few of its vertices on the hull; but on a
smooth convex surface (a finely tessellated ball) every vertex is a hull vertex, qhull
takes a minute and gigabytes, and the placements that follow cannot handle such a hull.

So the vertices are first tested against the hull of a sample of them (one in
:data:`SAMPLE_EVERY`): a vertex inside it is inside P, and not a vertex of P. What is left
(with the sample's hull vertices) has the same hull as all the vertices; when it is too
many to have a small hull, the mesh is refused at once, and otherwise qhull runs on it.
The inside test casts a ray from the sample hull's centre through each vertex (embree,
float32) and measures the vertex against the plane of the facet hit, in float64, with
:data:`SLACK` of the diagonal to spare: a vertex that close to the sample's hull is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import MeshError

__all__ = ["SAMPLE_EVERY", "SLACK", "ExactHull", "exact_hull"]

#: One vertex in this many makes the sample whose hull screens the others.
SAMPLE_EVERY = 32
#: A vertex within this share of the diagonal inside the sample's hull stays a candidate.
SLACK = 1e-5
#: More candidates than this many times the hull limit, and more than this share of all
#: vertices, refuses the mesh before the exact hull is computed.
_CANDIDATE_FACTOR = 4
_CANDIDATE_SHARE = 0.25


@dataclass(frozen=True, eq=False)
class ExactHull:
    """The convex hull of a point set.

    Attributes
    ----------
    vertices : (k, 3) float
        Its vertices (points of the set).
    equations : (f, 4) float
        Facet planes ``n . x + d <= 0`` inside, unit normals.
    volume : float
    """

    vertices: np.ndarray
    equations: np.ndarray
    volume: float


def exact_hull(points: np.ndarray, max_vertices: int, progress=None) -> ExactHull:
    """The exact convex hull of ``points`` ``(n, 3)``, refused above ``max_vertices`` vertices.

    Raises
    ------
    MeshError
        When the points are flat, or the hull has (or, by the screen above, would have
        far) more than ``max_vertices`` vertices.
    """
    from scipy.spatial import ConvexHull, QhullError

    points = np.asarray(points, dtype=float)
    n = len(points)
    if progress:
        progress("convex hull", 0, 2)
    try:
        candidates = _candidates(points)
        if progress:
            progress("convex hull", 1, 2)
        many = len(candidates) > _CANDIDATE_FACTOR * max_vertices and len(candidates) > _CANDIDATE_SHARE * n
        if many:
            raise MeshError(
                f"the mesh is too finely tessellated on its convex hull: {len(candidates):,} of its "
                f"{n:,} vertices ({len(candidates) / n:.0%}) may be hull vertices (a smooth convex "
                f"surface at this resolution has nearly all its vertices on the hull), and placements "
                f"need the file's exact hull, which pivotplan handles up to {max_vertices:,} vertices; "
                "give a copy of the mesh decimated to the accuracy you need (plans are then made and "
                "checked against that file)"
            )
        hull = ConvexHull(points[candidates])
    except (QhullError, ValueError):
        raise MeshError(
            "the mesh is flat (all vertices lie on a plane or a line): it has no volume and "
            "no convex hull; give the surface of a solid object"
        ) from None
    if len(hull.vertices) > max_vertices:
        raise MeshError(
            f"the mesh's convex hull has {len(hull.vertices):,} vertices, more than the "
            f"{max_vertices:,} that placements can be found on in bounded time; give a copy of "
            "the mesh decimated to the accuracy you need (plans are then made and checked "
            "against that file)"
        )
    if progress:
        progress("convex hull", 2, 2)
    return ExactHull(vertices=hull.points[hull.vertices], equations=hull.equations, volume=float(hull.volume))


def _candidates(points: np.ndarray) -> np.ndarray:
    """Indices ``(c,)`` of the points that may be vertices of their convex hull: all but
    those inside the hull of a sample of them by more than :data:`SLACK` of the diagonal
    (the sample's hull vertices included)."""
    from scipy.spatial import ConvexHull

    n = len(points)
    if n < 64 * SAMPLE_EVERY:
        return np.arange(n)
    try:
        import embreex  # noqa: F401  (trimesh's fast rays; without them every point is kept)
    except ImportError:
        return np.arange(n)
    import trimesh

    sample = np.random.default_rng(0).choice(n, n // SAMPLE_EVERY, replace=False)
    sample.sort()
    inner = ConvexHull(points[sample])
    centre = inner.points[inner.vertices].mean(axis=0)
    # Rays from the centre, in coordinates about it (float32 keeps their precision there).
    mesh = trimesh.Trimesh(inner.points - centre, inner.simplices, process=False)
    slack = SLACK * float(np.linalg.norm(np.ptp(points, axis=0)))
    keep = np.zeros(n, dtype=bool)
    keep[sample[inner.vertices]] = True
    block = 1 << 20
    for s in range(0, n, block):
        rel = points[s : s + block] - centre
        facet = mesh.ray.intersects_first(np.zeros_like(rel), rel)
        # Along the ray the plane's value rises from -h at the centre to 0 at the hit point:
        # below -slack the point comes before the hull's boundary, whichever facet was hit.
        plane = inner.equations[np.maximum(facet, 0)]
        height = np.einsum("ij,ij->i", plane[:, :3], rel + centre) + plane[:, 3]
        keep[s : s + block] |= (facet < 0) | ~(height < -slack)
    return np.flatnonzero(keep)
