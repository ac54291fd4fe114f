"""The object's contact with the table at every waypoint: its lowest point and the vertices on the table.

At waypoint ``k`` the height of vertex ``i`` is ``z_ik = v_i . u_k + t_k`` with ``u_k`` the
world's z axis in the object frame (row 2 of ``R_obj2world``) and ``t_k`` the height of
the object frame's origin. A vertex touches the table when ``z_ik <= min_i z_ik + tol``.

Only a few vertices can: a vertex at depth ``d`` inside the boundary of the mesh's convex
hull has a ball of radius ``d`` around it inside the hull, so in every direction it is at
least ``d`` above the hull's lowest point, which is a hull vertex. So the lowest point is
a hull vertex, and a vertex deeper than ``tol`` never touches. Heights are computed for the
hull's vertices and those within ``tol`` of its boundary (a few hundred at most for a
scanned mesh), which gives the same lowest points and touching sets as all vertices do.
Depths are found once per mesh (:class:`ContactCandidates`), exactly up to
:data:`DEPTH_CAP` of the diagonal; a tolerance beyond that measures every vertex.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .segments import run_starts, spread

__all__ = ["DEPTH_CAP", "ContactCandidates", "TableContacts", "table_contacts"]

#: Depths are known exactly up to this share of the mesh's diagonal (far beyond the
#: default length tolerance, 1e-6 of it).
DEPTH_CAP = 1e-3
#: Vertices per bounding sphere when finding depths.
_LEAF = 16
#: Sphere-facet pairs measured at once by :func:`_depths` (bounded memory: ~50 MB).
_BLOCK = 1_000_000


@dataclass(frozen=True, eq=False)
class ContactCandidates:
    """The vertices of a mesh that can be lowest, or within a tolerance of the lowest.

    Attributes
    ----------
    vertices : (v, 3) float
        Object frame, metres.
    depth : (v,) float
        Distance inside the boundary of the convex hull, metres: -inf for the hull's
        vertices, exact up to ``depth_cap``, +inf beyond it. -inf for all when the hull
        is degenerate (a flat mesh).
    depth_cap : float
        Metres.
    slack : float
        Depths are compared with this much to spare against rounding, metres.
    """

    vertices: np.ndarray
    depth: np.ndarray
    depth_cap: float
    slack: float

    @classmethod
    def build(cls, vertices: np.ndarray, hull, slack: float) -> ContactCandidates:
        """The candidates of a mesh's vertices ``(v, 3)``, from their convex hull (a
        ``scipy.spatial.ConvexHull``, or None when it is degenerate: a flat mesh)."""
        V = np.asarray(vertices, dtype=float)
        cap = DEPTH_CAP * float(np.linalg.norm(np.ptp(V, axis=0)))
        if hull is None:
            return cls(V, np.full(len(V), -np.inf), cap, slack)
        depth = _depths(V, hull.equations, hull.simplices, cap + slack, slack)
        depth[hull.vertices] = -np.inf
        return cls(V, depth, cap, slack)

    def indices(self, tol: float) -> np.ndarray:
        """Ascending indices ``(c,)`` of the vertices that can be within ``tol`` (metres) of the lowest."""
        if tol > self.depth_cap:
            return np.arange(len(self.vertices))
        return np.flatnonzero(self.depth <= tol + self.slack)


@dataclass(frozen=True, eq=False)
class TableContacts:
    """The lowest point and the touching vertices at each of ``n`` waypoints (``c`` in all).

    Attributes
    ----------
    z_min : (n,) float
        Height of the lowest vertex, metres.
    start : (n + 1,) int
        The touching vertices of waypoint ``k`` are rows ``start[k]:start[k + 1]`` below.
    waypoint : (c,) int
    vertex : (c,) int
        Mesh vertex indices, ascending within a waypoint.
    points_world : (c, 3) float
        The touching vertices, world frame.
    """

    z_min: np.ndarray
    start: np.ndarray
    waypoint: np.ndarray
    vertex: np.ndarray
    points_world: np.ndarray

    def at(self, k: int) -> np.ndarray:
        """The touching vertices of waypoint ``k``, world frame, ``(c_k, 3)``."""
        return self.points_world[self.start[k] : self.start[k + 1]]

    def rows_of(self, ks: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The touching vertices of waypoints ``ks`` ``(s,)``, in that order: their rows
        here and the place in ``ks`` of each, ``(c,)`` both, and where each waypoint's
        rows begin among them, ``(s,)`` (every waypoint has one at least, its lowest)."""
        first, size = self.start[ks], self.start[ks + 1] - self.start[ks]
        owner, place = spread(size)
        return first[owner] + place, owner, np.cumsum(size) - size


def table_contacts(
    candidates: ContactCandidates, R_obj2world: np.ndarray, t_obj_world: np.ndarray, tol: float
) -> TableContacts:
    """The lowest point and touching vertices at every waypoint.

    Parameters
    ----------
    candidates : ContactCandidates
    R_obj2world : (n, 3, 3) float
    t_obj_world : (n, 3) float
    tol : float
        A vertex within ``tol`` (metres) of the lowest one touches the table.
    """
    n = len(R_obj2world)
    idx = candidates.indices(tol)
    up_obj = np.ascontiguousarray(R_obj2world[:, 2, :])  # (n, 3)
    z = up_obj @ np.ascontiguousarray(candidates.vertices[idx].T)  # (n, c)
    z += np.ascontiguousarray(t_obj_world[:, 2])[:, None]
    z_min = z.min(axis=1)
    on = np.flatnonzero(z <= (z_min + tol)[:, None])
    k, vertex = on // len(idx), idx[on % len(idx)]
    points = np.einsum("cij,cj->ci", R_obj2world[k], candidates.vertices[vertex]) + t_obj_world[k]
    start = np.searchsorted(k, np.arange(n + 1))
    return TableContacts(z_min=z_min, start=start, waypoint=k, vertex=vertex, points_world=points)


def _depths(V: np.ndarray, planes: np.ndarray, facets: np.ndarray, cap: float, slack: float) -> np.ndarray:
    """Distance ``(v,)`` of each point inside a convex hull to its boundary, where it is at
    most ``cap``; +inf where it is more.

    The hull is its facets' planes ``n . x + d <= 0`` ``(f, 4)`` (unit normals) and their
    triangles ``(f, 3)`` (vertex indices). A point's distance to the boundary is its
    distance to the nearest facet plane, and that facet's triangle holds the nearest
    boundary point, so only facets whose triangles come within ``cap`` are measured: the
    points are grouped in bounding spheres (consecutive along a Morton curve), and a facet
    is measured for a sphere's points when the two bounding spheres are that close.
    """
    order = np.argsort(_morton(V), kind="stable")
    n_leaf = -(-len(V) // _LEAF)
    members = np.full(n_leaf * _LEAF, order[-1])  # pads repeat a point of the last sphere
    members[: len(V)] = order
    pts = V[members].reshape(n_leaf, _LEAF, 3)
    center, radius = _spheres(pts)
    facet_center, facet_radius = _spheres(V[facets])
    depth = np.full(len(V), np.inf)
    slots = members.reshape(n_leaf, _LEAF)
    # Spheres against facets in blocks of about _BLOCK pairs, so that memory stays bounded
    # for a mesh of millions of vertices and a hull of thousands of facets.
    step = max(1, _BLOCK // max(len(facets), 1))
    for lo in range(0, n_leaf, step):
        hi = min(n_leaf, lo + step)
        apart = np.sqrt(((center[lo:hi, None, :] - facet_center[None]) ** 2).sum(axis=2))  # (b, f)
        leaf, facet = np.nonzero(apart <= radius[lo:hi, None] + facet_radius + cap + slack)  # leaf ascending
        if not len(leaf):
            continue
        leaf += lo
        dist = -(np.einsum("pvj,pj->pv", pts[leaf], planes[facet, :3]) + planes[facet, 3:4])  # (p, LEAF)
        first = np.flatnonzero(run_starts(leaf))
        nearest = np.minimum.reduceat(dist, first, axis=0)  # (leaves measured, LEAF)
        depth[slots[leaf[first]]] = nearest  # a pad writes its point's own value
    depth[depth > cap] = np.inf
    return depth


def _spheres(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres ``(p, 3)`` and radii ``(p,)`` of spheres holding point sets ``(p, s, 3)``."""
    center = (points.min(axis=1) + points.max(axis=1)) / 2.0
    return center, np.sqrt(((points - center[:, None]) ** 2).sum(axis=2)).max(axis=1)


def _morton(V: np.ndarray) -> np.ndarray:
    """Morton codes ``(v,)`` of points quantised to 10 bits an axis over their bounding box."""
    lo, span = V.min(axis=0), np.ptp(V, axis=0)
    q = np.floor((V - lo) / np.where(span > 0, span, 1.0) * 1023.0).astype(np.int64)
    code = np.zeros(len(V), dtype=np.int64)
    for bit, axis in itertools.product(range(10), range(3)):
        code |= ((q[:, axis] >> bit) & 1) << (3 * bit + axis)
    return code
