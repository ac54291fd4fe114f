"""Compiled kernels (numba) for meshes of millions of faces: :mod:`.mesh_file`, :mod:`.big_mesh`
and :mod:`.reduce`.

Each is one pass over flat arrays with an open-addressing hash table where grouping is
needed, a few bytes a face, where sorting millions of keys takes seconds:

- :func:`unique_rows` and :func:`unique_stl_corners`: the distinct rows of an array of
  coordinate bits (welding corners; the latter straight from a binary STL's bytes),
  compared in full, so the merge is exact;
- :func:`nondegenerate` and :func:`surface_integrals`: which faces have area, and the
  volume and first moment of a closed surface;
- :func:`edge_census`: edges, open ones, those shared by more than two faces, and whether
  the winding is consistent (no directed edge used twice);
- :func:`first_copies`: faces whose three corners no earlier face has;
- :func:`incident_faces`: the faces around each vertex;
- :func:`build_bvh` and :func:`nearest_distance`: exact point-to-mesh distances through a
  bounding-volume hierarchy of the triangles;
- :func:`distance_to_faces`: distance to the nearest triangle around a few given vertices
  (an upper bound of the distance to the mesh);
- :func:`surface_bounds`: from distances at a mesh's vertices, bounds over its triangles.

The kernels that call one another stay in this one module (numba's on-disk cache is
checked against the file a function is defined in only).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "build_bvh",
    "convex_bounds",
    "distance_to_faces",
    "edge_census",
    "first_copies",
    "incident_faces",
    "nearest_distance",
    "nondegenerate",
    "surface_bounds",
    "surface_integrals",
    "unique_rows",
    "unique_stl_corners",
]

_M1 = np.uint64(0x9E3779B97F4A7C15)
_M2 = np.uint64(0xBF58476D1CE4E5B9)
_M3 = np.uint64(0x94D049BB133111EB)
#: Most triangles in a leaf of :func:`build_bvh`'s hierarchy.
_LEAF = 4
#: Deepest node stack of :func:`nearest_distance` (a median-split tree is about log2(m) deep).
_STACK = 128


@njit(cache=True, inline="always")
def _mix(h, x):
    """One round of a 64-bit hash (splitmix64's finaliser over ``h`` combined with ``x``)."""
    z = (h ^ x) * _M1
    z = (z ^ (z >> np.uint64(30))) * _M2
    z = (z ^ (z >> np.uint64(27))) * _M3
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def _table_size(n):
    size = 16
    while size < 2 * n:
        size *= 2
    return size


@njit(cache=True)
def unique_rows(bits):
    """Distinct rows of ``bits`` ``(p, 3)`` unsigned ints (coordinate bit patterns).

    Returns
    -------
    first : (n,) int64
        The row where each distinct row is first seen, in order of first sight.
    inverse : (p,) int64
        The distinct row of each row (``bits[first[inverse]] == bits``).
    """
    p = bits.shape[0]
    size = _table_size(p)
    mask = np.uint64(size - 1)
    table = np.full(size, -1, dtype=np.int32)
    first = np.empty(p, dtype=np.int64)
    inverse = np.empty(p, dtype=np.int64)
    n = 0
    for i in range(p):
        h = _mix(
            _mix(_mix(np.uint64(0), np.uint64(bits[i, 0])), np.uint64(bits[i, 1])), np.uint64(bits[i, 2])
        )
        slot = h & mask
        while True:
            j = table[slot]
            if j < 0:
                table[slot] = n
                first[n] = i
                inverse[i] = n
                n += 1
                break
            r = first[j]
            if bits[r, 0] == bits[i, 0] and bits[r, 1] == bits[i, 1] and bits[r, 2] == bits[i, 2]:
                inverse[i] = j
                break
            slot = (slot + np.uint64(1)) & mask
    return first[:n].copy(), inverse


@njit(cache=True)
def unique_stl_corners(records):
    """Distinct corners of a binary STL's triangles, from its records ``(m, 50)`` uint8.

    Corner ``k`` of triangle ``t`` is three little-endian float32 at bytes
    ``12 + 12 k`` to ``24 + 12 k`` of record ``t``; -0.0 counts as 0.0.

    Returns
    -------
    bits : (n, 3) uint32
        The distinct corners' coordinate bits (view them as float32), in order of first sight.
    faces : (m, 3) int64
        Each triangle's corners among them.
    """
    m = records.shape[0]
    size = _table_size(3 * m // 4 + 1)  # STL lists each vertex of a closed mesh about 6 times
    mask = np.uint64(size - 1)
    table = np.full(size, -1, dtype=np.int32)
    bits = np.empty((size // 2, 3), dtype=np.uint32)
    faces = np.empty((m, 3), dtype=np.int64)
    corner = np.empty(3, dtype=np.uint32)
    n = 0
    for t in range(m):
        for k in range(3):
            for d in range(3):
                o = 12 + 12 * k + 4 * d
                x = (
                    np.uint32(records[t, o])
                    | (np.uint32(records[t, o + 1]) << np.uint32(8))
                    | (np.uint32(records[t, o + 2]) << np.uint32(16))
                    | (np.uint32(records[t, o + 3]) << np.uint32(24))
                )
                corner[d] = np.uint32(0) if x == np.uint32(0x80000000) else x
            h = _mix(
                _mix(_mix(np.uint64(0), np.uint64(corner[0])), np.uint64(corner[1])), np.uint64(corner[2])
            )
            slot = h & mask
            while True:
                j = table[slot]
                if j < 0:
                    if n == bits.shape[0]:  # more distinct corners than the table was sized for
                        return bits[:0].copy(), faces[:0].copy()
                    table[slot] = n
                    bits[n, 0], bits[n, 1], bits[n, 2] = corner[0], corner[1], corner[2]
                    faces[t, k] = n
                    n += 1
                    break
                if bits[j, 0] == corner[0] and bits[j, 1] == corner[1] and bits[j, 2] == corner[2]:
                    faces[t, k] = j
                    break
                slot = (slot + np.uint64(1)) & mask
    return bits[:n].copy(), faces


@njit(cache=True)
def nondegenerate(vertices, faces, min_area2):
    """``(m,)`` bool: the face has three distinct corners and twice its area exceeds ``min_area2``."""
    m = faces.shape[0]
    keep = np.empty(m, dtype=np.bool_)
    for f in range(m):
        i, j, k = faces[f, 0], faces[f, 1], faces[f, 2]
        if i == j or j == k or i == k:
            keep[f] = False
            continue
        a, b, c = vertices[i], vertices[j], vertices[k]
        u0, u1, u2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        v0, v1, v2 = c[0] - a[0], c[1] - a[1], c[2] - a[2]
        x, y, z = u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0
        keep[f] = math.sqrt(x * x + y * y + z * z) > min_area2
    return keep


@njit(cache=True)
def surface_integrals(vertices, faces):
    """Six times the signed volume, and 24 times the first moment ``(3,)`` times the
    volume, of a closed surface (the divergence theorem, face by face)."""
    six_volume = 0.0
    moment = np.zeros(3)
    for f in range(faces.shape[0]):
        a, b, c = vertices[faces[f, 0]], vertices[faces[f, 1]], vertices[faces[f, 2]]
        det = (
            a[0] * (b[1] * c[2] - b[2] * c[1])
            + a[1] * (b[2] * c[0] - b[0] * c[2])
            + a[2] * (b[0] * c[1] - b[1] * c[0])
        )
        six_volume += det
        for d in range(3):
            moment[d] += det * (a[d] + b[d] + c[d])
    return six_volume, moment


@njit(cache=True)
def edge_census(faces, n_vertices):
    """Edges of a triangle mesh ``faces (m, 3)``.

    Returns
    -------
    edges, open_edges, nonmanifold : int
        Distinct edges, those of one face, those of more than two.
    consistent : bool
        No directed edge (corner ``k`` to ``k + 1`` of a face) appears twice, as in a
        consistently wound surface.
    """
    m = faces.shape[0]
    size = _table_size(3 * m // 2 + 1)
    mask = np.uint64(size - 1)
    keys = np.full(size, -1, dtype=np.int64)
    forward = np.zeros(size, dtype=np.uint8)  # uses from the lower vertex index to the higher
    backward = np.zeros(size, dtype=np.uint8)
    nv = np.int64(n_vertices)
    for f in range(m):
        for k in range(3):
            a = np.int64(faces[f, k])
            b = np.int64(faces[f, (k + 1) % 3])
            lo, hi = (a, b) if a < b else (b, a)
            key = lo * nv + hi
            slot = _mix(np.uint64(0), np.uint64(key)) & mask
            while keys[slot] != key and keys[slot] != -1:
                slot = (slot + np.uint64(1)) & mask
            keys[slot] = key
            if a < b:
                forward[slot] = min(forward[slot] + 1, 255)
            else:
                backward[slot] = min(backward[slot] + 1, 255)
    edges = 0
    open_edges = 0
    nonmanifold = 0
    consistent = True
    for s in range(size):
        if keys[s] == -1:
            continue
        edges += 1
        c = np.int64(forward[s]) + np.int64(backward[s])
        if c == 1:
            open_edges += 1
        elif c > 2:
            nonmanifold += 1
        if forward[s] > 1 or backward[s] > 1:
            consistent = False
    return edges, open_edges, nonmanifold, consistent


@njit(cache=True)
def first_copies(faces):
    """``(m,)`` bool: the face is the first with its three corners (in any order)."""
    m = faces.shape[0]
    size = _table_size(m)
    mask = np.uint64(size - 1)
    table = np.full(size, -1, dtype=np.int64)
    keep = np.ones(m, dtype=np.bool_)
    for f in range(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        if a > b:
            a, b = b, a
        if b > c:
            b, c = c, b
        if a > b:
            a, b = b, a
        slot = _mix(_mix(_mix(np.uint64(0), np.uint64(a)), np.uint64(b)), np.uint64(c)) & mask
        while True:
            g = table[slot]
            if g < 0:
                table[slot] = f
                break
            x, y, z = faces[g, 0], faces[g, 1], faces[g, 2]
            if x > y:
                x, y = y, x
            if y > z:
                y, z = z, y
            if x > y:
                x, y = y, x
            if x == a and y == b and z == c:
                keep[f] = False
                break
            slot = (slot + np.uint64(1)) & mask
    return keep


@njit(cache=True)
def incident_faces(faces, n_vertices):
    """The faces around each vertex, as ``ptr (n + 1,)`` and ``face (3 m,)`` int64: the
    faces of vertex ``i`` are ``face[ptr[i]:ptr[i + 1]]``, ascending."""
    m = faces.shape[0]
    ptr = np.zeros(n_vertices + 1, dtype=np.int64)
    for f in range(m):
        for k in range(3):
            ptr[faces[f, k] + 1] += 1
    for i in range(n_vertices):
        ptr[i + 1] += ptr[i]
    fill = ptr[:-1].copy()
    out = np.empty(3 * m, dtype=np.int64)
    for f in range(m):
        for k in range(3):
            v = faces[f, k]
            out[fill[v]] = f
            fill[v] += 1
    return ptr, out


@njit(cache=True)
def _closest_sq(p, a, b, c):
    """Squared distance from point ``p`` to triangle ``abc`` (Ericson, Real-Time Collision
    Detection, 5.1.5: the Voronoi region of ``p`` among vertices, edges and face)."""
    ab0, ab1, ab2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    ac0, ac1, ac2 = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    ap0, ap1, ap2 = p[0] - a[0], p[1] - a[1], p[2] - a[2]
    d1 = ab0 * ap0 + ab1 * ap1 + ab2 * ap2
    d2 = ac0 * ap0 + ac1 * ap1 + ac2 * ap2
    if d1 <= 0.0 and d2 <= 0.0:
        return ap0 * ap0 + ap1 * ap1 + ap2 * ap2
    bp0, bp1, bp2 = p[0] - b[0], p[1] - b[1], p[2] - b[2]
    d3 = ab0 * bp0 + ab1 * bp1 + ab2 * bp2
    d4 = ac0 * bp0 + ac1 * bp1 + ac2 * bp2
    if d3 >= 0.0 and d4 <= d3:
        return bp0 * bp0 + bp1 * bp1 + bp2 * bp2
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        t = d1 / (d1 - d3)
        q0, q1, q2 = ap0 - t * ab0, ap1 - t * ab1, ap2 - t * ab2
        return q0 * q0 + q1 * q1 + q2 * q2
    cp0, cp1, cp2 = p[0] - c[0], p[1] - c[1], p[2] - c[2]
    d5 = ab0 * cp0 + ab1 * cp1 + ab2 * cp2
    d6 = ac0 * cp0 + ac1 * cp1 + ac2 * cp2
    if d6 >= 0.0 and d5 <= d6:
        return cp0 * cp0 + cp1 * cp1 + cp2 * cp2
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        t = d2 / (d2 - d6)
        q0, q1, q2 = ap0 - t * ac0, ap1 - t * ac1, ap2 - t * ac2
        return q0 * q0 + q1 * q1 + q2 * q2
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        bc0, bc1, bc2 = c[0] - b[0], c[1] - b[1], c[2] - b[2]
        q0, q1, q2 = bp0 - t * bc0, bp1 - t * bc1, bp2 - t * bc2
        return q0 * q0 + q1 * q1 + q2 * q2
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    q0, q1, q2 = ap0 - v * ab0 - w * ac0, ap1 - v * ab1 - w * ac1, ap2 - v * ab2 - w * ac2
    return q0 * q0 + q1 * q1 + q2 * q2


@njit(cache=True)
def distance_to_faces(points, vertices, faces, near, ptr, incident):
    """Distance from each point to the nearest triangle around its nearest vertices.

    Parameters
    ----------
    points : (n, 3) float
    vertices : (v, 3) float
    faces : (m, 3) int
    near : (n, k) int
        Indices of each point's nearest vertices (a k-d tree's answer).
    ptr, incident : int arrays
        The faces around each vertex (:func:`incident_faces`).

    Returns
    -------
    (n,) float
        Upper bounds of the distances to the mesh (the candidates are some of its
        triangles), exact where the nearest point lies on a triangle around one of the
        nearest vertices (on a mesh of small, well-shaped triangles, nearly everywhere).
    """
    n, k = near.shape
    out = np.empty(n)
    for i in range(n):
        best = np.inf
        p = points[i]
        for j in range(k):
            v = near[i, j]
            for s in range(ptr[v], ptr[v + 1]):
                f = incident[s]
                d = _closest_sq(p, vertices[faces[f, 0]], vertices[faces[f, 1]], vertices[faces[f, 2]])
                if d < best:
                    best = d
        out[i] = math.sqrt(best)
    return out


@njit(cache=True)
def build_bvh(vertices, faces):
    """A median-split hierarchy of axis-aligned boxes over a mesh's triangles.

    Returns
    -------
    order : (m,) int64
        Triangles in leaf order: leaf ``k`` holds ``order[first[k] : first[k] + count[k]]``.
    lo, hi : (k, 3) float
        Corners of each node's box.
    first : (k,) int64
        A leaf's first slot in ``order``; an inner node's left child (its right child
        is ``first + 1``).
    count : (k,) int64
        Triangles in a leaf, -1 for an inner node.
    """
    m = faces.shape[0]
    tlo = np.empty((m, 3))
    thi = np.empty((m, 3))
    centre = np.empty((m, 3))
    for f in range(m):
        for d in range(3):
            a, b, c = vertices[faces[f, 0], d], vertices[faces[f, 1], d], vertices[faces[f, 2], d]
            tlo[f, d] = min(a, b, c)
            thi[f, d] = max(a, b, c)
            centre[f, d] = (a + b + c) / 3.0
    order = np.arange(m)
    n_nodes = 2 * m + 1  # leaves hold at least 2 triangles (median splits of more than 4)
    lo = np.empty((n_nodes, 3))
    hi = np.empty((n_nodes, 3))
    first = np.zeros(n_nodes, dtype=np.int64)
    count = np.zeros(n_nodes, dtype=np.int64)
    # Work items: (node, start, stop) over order.
    stack = np.empty((_STACK * 4, 3), dtype=np.int64)
    stack[0] = (0, 0, m)
    top = 1
    used = 1
    while top > 0:
        top -= 1
        node, start, stop = stack[top, 0], stack[top, 1], stack[top, 2]
        for d in range(3):
            lo[node, d] = np.inf
            hi[node, d] = -np.inf
        clo = np.full(3, np.inf)
        chi = np.full(3, -np.inf)
        for s in range(start, stop):
            f = order[s]
            for d in range(3):
                lo[node, d] = min(lo[node, d], tlo[f, d])
                hi[node, d] = max(hi[node, d], thi[f, d])
                clo[d] = min(clo[d], centre[f, d])
                chi[d] = max(chi[d], centre[f, d])
        if stop - start <= _LEAF:
            first[node] = start
            count[node] = stop - start
            continue
        axis = 0
        for d in range(1, 3):
            if chi[d] - clo[d] > chi[axis] - clo[axis]:
                axis = d
        idx = order[start:stop]
        keys = centre[idx, axis]
        order[start:stop] = idx[np.argsort(keys, kind="mergesort")]
        mid = (start + stop) // 2
        first[node] = used
        count[node] = -1
        stack[top] = (used, start, mid)
        stack[top + 1] = (used + 1, mid, stop)
        top += 2
        used += 2
    return order, lo[:used].copy(), hi[:used].copy(), first[:used].copy(), count[:used].copy()


@njit(cache=True)
def _box_sq(p, lo, hi):
    s = 0.0
    for d in range(3):
        if p[d] < lo[d]:
            s += (lo[d] - p[d]) ** 2
        elif p[d] > hi[d]:
            s += (p[d] - hi[d]) ** 2
    return s


@njit(cache=True)
def nearest_distance(points, vertices, faces, order, lo, hi, first, count):
    """Exact distance ``(n,)`` from each point ``(n, 3)`` to a mesh, and the nearest
    triangle ``(n,)`` int64, through its :func:`build_bvh` hierarchy (nearer child first,
    nodes farther than the best pruned)."""
    n = points.shape[0]
    out = np.empty(n)
    nearest = np.empty(n, dtype=np.int64)
    stack = np.empty(_STACK, dtype=np.int64)
    for i in range(n):
        p = points[i]
        best = np.inf
        best_face = -1
        stack[0] = 0
        top = 1
        while top > 0:
            top -= 1
            node = stack[top]
            if _box_sq(p, lo[node], hi[node]) >= best:
                continue
            if count[node] >= 0:
                for s in range(first[node], first[node] + count[node]):
                    f = order[s]
                    d = _closest_sq(p, vertices[faces[f, 0]], vertices[faces[f, 1]], vertices[faces[f, 2]])
                    if d < best:
                        best = d
                        best_face = f
                continue
            left, right = first[node], first[node] + 1
            dl = _box_sq(p, lo[left], hi[left])
            dr = _box_sq(p, lo[right], hi[right])
            if dl < dr:  # the nearer child on top, examined first
                stack[top], stack[top + 1] = right, left
            else:
                stack[top], stack[top + 1] = left, right
            top += 2
        out[i] = math.sqrt(best)
        nearest[i] = best_face
    return out, nearest


@njit(cache=True)
def convex_bounds(vertices, faces, selected, nearest, target_vertices, target_faces):
    """For the triangles ``selected`` ``(s,)`` of a mesh: how far their points can be from
    a target mesh, ``(s,)``. Distance to one target triangle is convex, so over a triangle
    it is largest at a corner; the target triangle tried is each corner's nearest one
    (``nearest`` ``(v,)``), and the best of the three is kept."""
    out = np.empty(selected.shape[0])
    for s in range(selected.shape[0]):
        f = selected[s]
        best = np.inf
        for c in range(3):
            g = nearest[faces[f, c]]
            a = target_vertices[target_faces[g, 0]]
            b = target_vertices[target_faces[g, 1]]
            cc = target_vertices[target_faces[g, 2]]
            worst = 0.0
            for k in range(3):
                worst = max(worst, _closest_sq(vertices[faces[f, k]], a, b, cc))
            best = min(best, worst)
        out[s] = math.sqrt(best)
    return out


@njit(cache=True)
def surface_bounds(vertices, faces, distance):
    """How far each triangle's points can be from a set, given each vertex's distance
    ``(v,)``: ``(bound, reach)``, both ``(m,)``. ``reach`` is the farthest a point of the
    triangle is from its nearest corner (the circumradius when no angle is obtuse, at most
    half the longest edge otherwise), and ``bound`` its corners' largest distance plus
    ``reach``: the distance to a set is 1-Lipschitz."""
    m = faces.shape[0]
    bound = np.empty(m)
    reach = np.empty(m)
    for f in range(m):
        i, j, k = faces[f, 0], faces[f, 1], faces[f, 2]
        p, q, r = vertices[i], vertices[j], vertices[k]
        a2 = (q[0] - r[0]) ** 2 + (q[1] - r[1]) ** 2 + (q[2] - r[2]) ** 2
        b2 = (r[0] - p[0]) ** 2 + (r[1] - p[1]) ** 2 + (r[2] - p[2]) ** 2
        c2 = (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2
        longest2 = max(a2, b2, c2)
        u0, u1, u2 = q[0] - p[0], q[1] - p[1], q[2] - p[2]
        v0, v1, v2 = r[0] - p[0], r[1] - p[1], r[2] - p[2]
        x, y, z = u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0
        area2 = math.sqrt(x * x + y * y + z * z)
        if 2.0 * longest2 > a2 + b2 + c2 or area2 <= 0.0:  # obtuse (or flat)
            reach[f] = 0.5 * math.sqrt(longest2)
        else:
            reach[f] = math.sqrt(a2 * b2 * c2) / (2.0 * area2)  # circumradius abc / (4 area)
        bound[f] = max(distance[i], distance[j], distance[k]) + reach[f]
    return bound, reach
