"""Distances from points to triangles and to convex hulls (vectorised numpy).

Conventions: points are rows, ``(n, 3)``; planes are ``(normal, offset)`` with
``normal . x <= offset`` inside.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull

__all__ = ["point_triangle_distance", "points_to_convex_hull_distance"]


def point_triangle_distance(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Exact Euclidean distance from every point to every triangle.

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3, 3) float
        Triangle corners.

    Returns
    -------
    (n, m) float
        ``d[i, j]`` is the distance from point ``i`` to the closed triangle ``j``.

    Notes
    -----
    The closest point is found by region tests on the barycentric coordinates
    (Ericson, *Real-Time Collision Detection*, 5.1.5), written for arrays.
    """
    p = np.asarray(points, dtype=float)[:, None, :]
    a = triangles[None, :, 0, :]
    b = triangles[None, :, 1, :]
    c = triangles[None, :, 2, :]
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ijk,ijk->ij", ab, ap)
    d2 = np.einsum("ijk,ijk->ij", ac, ap)
    bp = p - b
    d3 = np.einsum("ijk,ijk->ij", ab, bp)
    d4 = np.einsum("ijk,ijk->ij", ac, bp)
    cp = p - c
    d5 = np.einsum("ijk,ijk->ij", ab, cp)
    d6 = np.einsum("ijk,ijk->ij", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v_face = vb / denom
        w_face = vc / denom
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    # A degenerate (zero-area) triangle has no face region: take its corner a, an upper
    # bound that the edge regions below refine; its neighbours give the true distance.
    bad = ~np.isfinite(v_face) | ~np.isfinite(w_face)
    v_face = np.where(bad, 0.0, v_face)
    w_face = np.where(bad, 0.0, w_face)
    # Default: inside the face region.
    closest = a + v_face[..., None] * ab + w_face[..., None] * ac
    cond_bc = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
    closest = np.where(cond_bc[..., None], b + t_bc[..., None] * (c - b), closest)
    cond_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    closest = np.where(cond_ac[..., None], a + t_ac[..., None] * ac, closest)
    cond_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    closest = np.where(cond_ab[..., None], a + t_ab[..., None] * ab, closest)
    cond_c = (d6 >= 0) & (d5 <= d6)
    closest = np.where(cond_c[..., None], c, closest)
    cond_b = (d3 >= 0) & (d4 <= d3)
    closest = np.where(cond_b[..., None], b, closest)
    cond_a = (d1 <= 0) & (d2 <= 0)
    closest = np.where(cond_a[..., None], a, closest)
    return np.linalg.norm(p - closest, axis=-1)


def points_to_convex_hull_distance(
    points: np.ndarray, hull_points: np.ndarray, *, chunk: int = 4096
) -> np.ndarray:
    """Exact distance from points to the convex hull of ``hull_points`` (0 inside).

    Parameters
    ----------
    points : (n, 3) float
    hull_points : (k, 3) float
        Points spanning a full-dimensional convex polytope.

    Returns
    -------
    (n,) float

    Notes
    -----
    Outside a convex polytope the closest point lies on its boundary, so the
    distance is the minimum point-triangle distance over the boundary triangles;
    inside it is zero. Only points outside some facet plane need the triangles.
    """
    hull = ConvexHull(hull_points)
    eq = hull.equations  # (f, 4): n . x + d <= 0 inside
    tris = hull.points[hull.simplices]
    plane = points @ eq[:, :3].T + eq[:, 3]
    out = np.zeros(len(points))
    outside = np.flatnonzero(plane.max(axis=1) > 0)
    for s in range(0, len(outside), chunk):
        sel = outside[s : s + chunk]
        out[sel] = point_triangle_distance(points[sel], tris).min(axis=1)
    return out


def segments_to_convex_hull_distance(
    p0: np.ndarray,
    p1: np.ndarray,
    hull_points: np.ndarray,
    *,
    cutoff: float = np.inf,
    iterations: int = 20,
) -> np.ndarray:
    """Distance from line segments to the convex hull of ``hull_points`` (0 where they meet).

    Parameters
    ----------
    p0, p1 : (n, 3) float
        Segment end points.
    hull_points : (k, 3) float
        Points spanning a full-dimensional convex polytope.
    cutoff : float
        Segments farther than this from the hull's bounding sphere get a lower bound of
        their distance (at least ``cutoff``) instead of the exact one (it is cheaper).
    iterations : int
        Golden-section steps of the search along each segment.

    Returns
    -------
    (n,) float

    Notes
    -----
    The distance to a convex set is a convex function of the point, so along a segment
    it is a convex function of the segment parameter: a golden-section search finds its
    minimum; after ``iterations`` steps the parameter is within ``0.618^iterations`` of
    the minimiser (7e-5 for 20), so the answer exceeds the distance by at most that times
    the segment's length.
    """
    p0 = np.asarray(p0, dtype=float).reshape(-1, 3)
    p1 = np.asarray(p1, dtype=float).reshape(-1, 3)
    hull = ConvexHull(hull_points)
    eq, tris = hull.equations, hull.points[hull.simplices]
    centre = hull.points[hull.vertices].mean(axis=0)
    rho = float(np.linalg.norm(hull.points[hull.vertices] - centre, axis=1).max())
    d = p1 - p0
    # The segment point nearest the centre bounds the distance from below: |x - c| - rho.
    t_c = np.clip(
        np.einsum("ij,ij->i", centre - p0, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0, 1
    )
    out = np.linalg.norm(p0 + t_c[:, None] * d - centre, axis=1) - rho
    near = np.flatnonzero(out < cutoff)
    if not len(near):
        return out

    # First the facet planes' bound, max_f (n_f . x + d_f) <= distance (convex along the
    # segment too): where its minimum already exceeds the cutoff, that is the answer.
    plane = _golden_min(
        lambda idx, x: (x @ eq[:, :3].T + eq[:, 3]).max(axis=1), p0[near], d[near], iterations
    )
    out[near] = np.maximum(out[near], plane)
    # Below 0 a point of the segment is inside every facet plane: inside the hull.
    out[near[plane <= 0]] = 0.0
    near = near[(plane > 0) & (plane < cutoff)]
    if not len(near):
        return out

    def exact(idx: np.ndarray, x: np.ndarray) -> np.ndarray:
        val = np.zeros(len(x))
        outside = (x @ eq[:, :3].T + eq[:, 3]).max(axis=1) > 0
        if outside.any():
            val[outside] = point_triangle_distance(x[outside], tris).min(axis=1)
        return val

    out[near] = _golden_min(exact, p0[near], d[near], iterations)
    return out


def _golden_min(f, p0: np.ndarray, d: np.ndarray, iterations: int) -> np.ndarray:
    """Minimum over ``t`` in [0, 1] of a convex ``f(idx, p0 + t d)`` per segment, ``(n,)``."""
    n = len(p0)
    every = np.arange(n)

    def at(t: np.ndarray) -> np.ndarray:
        return f(every, p0 + t[:, None] * d)

    g = (np.sqrt(5.0) - 1.0) / 2.0
    a, b = np.zeros(n), np.ones(n)
    c, e = b - g * (b - a), a + g * (b - a)
    fc, fe = at(c), at(e)
    best = np.minimum(at(a), at(b))
    for _ in range(iterations):
        left = fc < fe
        b = np.where(left, e, b)
        a = np.where(left, a, c)
        best = np.minimum(best, np.minimum(fc, fe))
        c_new, e_new = b - g * (b - a), a + g * (b - a)
        # One new evaluation per step: the kept interior point is reused.
        f_new = at(np.where(left, c_new, e_new))
        fe, fc = np.where(left, fc, f_new), np.where(left, f_new, fe)
        c, e = np.where(left, c_new, e), np.where(left, c, e_new)
    return np.minimum(best, np.minimum(fc, fe))
