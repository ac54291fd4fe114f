"""Compiled screen of gripper boxes against an object mesh (numba), for :mod:`.collision`.

:func:`screen_boxes` settles each box where the answer is beyond doubt and leaves the
rest to FCL and the ray test, so that the collision tables come out bit for bit as FCL
alone gives them. A box is (the codes of :mod:`.collision`)

- ``SEPARATED`` when it lies beyond one of the bounding half-spaces: the test that
  :meth:`ObjectCollider.separated_by_hull` makes, summed in another order, so values
  within a rounding tolerance of zero are flagged for NumPy to redo;
- ``HIT`` when a triangle runs more than ``band`` deep into it;
- ``OFF_SURFACE`` when every triangle is more than ``band`` from it (no triangle crosses
  it: the box is wholly inside or wholly outside the solid, for the ray test to say);
- ``NEAR`` otherwise (a triangle within ``band`` of its surface): FCL decides;
- ``SKIPPED`` when an earlier box of its group is a ``HIT`` (the group collides anyway).

Gaps and depths are those of the separating-axis test of a box and a triangle: the
signed separation ``s`` along each of the 13 candidate axes (3 box faces, the triangle's
normal, 9 box-edge x triangle-edge), ``max s`` over them. Any axis bounds the gap from
below, so ``max s > band`` proves a gap; the 13 axes are complete, so ``max s < -band``
proves a depth. Axes that nearly vanish (an edge within 1e-7 rad of a box axis, a
triangle of no area) are left out; the depth they could hide is below 1e-7 of the
longest edge, far inside ``band``. FCL's narrow phase (libccd's MPR, tolerance 1e-6 m)
can only differ from the exact answer within its tolerance, and ``band`` is at least
ten times that.

Triangles sit in a hierarchy of bounding volumes (:func:`build_bvh`): each node bounds
its triangles by an axis-aligned box and by a slab across their mean normal. A search
keeps a *cut* of the hierarchy (nodes and triangles that together hold every triangle
once) with a lower bound of each one's distance to the box. Boxes come in slots that
sweep (the palm of one grasp at one angle after another): a box that moved at most
``d`` since the one before it in its slot (:func:`_drift`) is at most ``d`` nearer to
any part of the mesh, so only the parts of the cut that the moves since their last test
could have brought within ``band`` are looked at again. The triangle that last ran deep
into a slot's box is tried first.

The kernels that call one another stay in this one module (numba's on-disk cache is
checked against the file a function is defined in only).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .collision import HIT, NEAR, OFF_SURFACE, SEPARATED, SKIPPED

__all__ = ["build_bvh", "screen_boxes"]

#: Edge axes shorter than this fraction of the edge are left out (parallel edges).
_PARALLEL = 1e-7
#: Triangle normals shorter than this fraction of the two edges' product are left out.
_FLAT = 1e-9
#: Deepest node stack of :func:`_refresh_cut` (a median-split tree of m triangles is
#: about log2(m) deep).
_STACK = 128
#: A box that moved more than this many half diagonals since the box before it in its
#: slot starts its search afresh.
_SWEEP = 1.0
#: Relative slack on computed distances and tests (rounding is under 1e-15 of them).
_ROUNDING = 1e-12


@njit(cache=True)
def build_bvh(triangles, leaf_size):
    """A median-split hierarchy of bounding volumes over triangles.

    Parameters
    ----------
    triangles : (m, 3, 3) float
        Vertices of each triangle, object frame.
    leaf_size : int
        Most triangles in a leaf (more only where their centroids coincide).

    Returns
    -------
    order : (m,) int
        Triangles in leaf order: leaf ``k`` holds ``order[first[k] : first[k] + count[k]]``.
    lo, hi : (k, 3) float
        Corners of each node's box.
    first : (k,) int
        A leaf's first slot in ``order``; an inner node's left child (its right child
        is ``first + 1``).
    count : (k,) int
        Triangles in a leaf, -1 for an inner node.
    normal : (k, 3) float
        A unit normal of each node's slab: its triangles' summed area normal (any axis
        where that vanishes).
    slab : (k, 2) float
        Least and greatest ``normal . v`` over the node's vertices.
    """
    m = triangles.shape[0]
    tri_lo = np.empty((m, 3))
    tri_hi = np.empty((m, 3))
    centroid = np.empty((m, 3))
    for t in range(m):
        for k in range(3):
            a, b, c = triangles[t, 0, k], triangles[t, 1, k], triangles[t, 2, k]
            tri_lo[t, k] = min(a, b, c)
            tri_hi[t, k] = max(a, b, c)
            centroid[t, k] = (a + b + c) / 3.0
    order = np.arange(m)
    n_max = max(1, 2 * m)
    lo = np.empty((n_max, 3))
    hi = np.empty((n_max, 3))
    first = np.zeros(n_max, dtype=np.int64)
    count = np.full(n_max, -1, dtype=np.int64)
    # Pending nodes: (node, start, end) slots of order.
    todo = np.empty((n_max, 3), dtype=np.int64)
    todo[0, 0], todo[0, 1], todo[0, 2] = 0, 0, m
    n_todo = 1
    n_nodes = 1
    while n_todo > 0:
        n_todo -= 1
        node, s, e = todo[n_todo, 0], todo[n_todo, 1], todo[n_todo, 2]
        c_lo = np.full(3, np.inf)
        c_hi = np.full(3, -np.inf)
        lo[node] = np.inf
        hi[node] = -np.inf
        for j in range(s, e):
            t = order[j]
            for k in range(3):
                lo[node, k] = min(lo[node, k], tri_lo[t, k])
                hi[node, k] = max(hi[node, k], tri_hi[t, k])
                c_lo[k] = min(c_lo[k], centroid[t, k])
                c_hi[k] = max(c_hi[k], centroid[t, k])
        axis = int(np.argmax(c_hi - c_lo))
        if e - s <= leaf_size or c_hi[axis] <= c_lo[axis]:
            first[node] = s
            count[node] = e - s
            continue
        part = order[s:e].copy()
        order[s:e] = part[np.argsort(centroid[part, axis], kind="mergesort")]
        mid = (s + e) // 2
        first[node] = n_nodes
        count[node] = -1
        todo[n_todo, 0], todo[n_todo, 1], todo[n_todo, 2] = n_nodes, s, mid
        todo[n_todo + 1, 0], todo[n_todo + 1, 1], todo[n_todo + 1, 2] = n_nodes + 1, mid, e
        n_todo += 2
        n_nodes += 2
    # Each node's slab: the planes across its triangles' summed normal that hold them.
    normal = np.zeros((n_nodes, 3))
    slab = np.empty((n_nodes, 2))
    for node in range(n_nodes):
        if count[node] < 0:
            continue
        for j in range(first[node], first[node] + count[node]):
            t = order[j]
            e1 = triangles[t, 1] - triangles[t, 0]
            e2 = triangles[t, 2] - triangles[t, 0]
            normal[node] += np.cross(e1, e2)
    for node in range(n_nodes - 1, -1, -1):  # children come after their parent
        if count[node] < 0:
            normal[node] = normal[first[node]] + normal[first[node] + 1]
    for node in range(n_nodes):
        length = math.sqrt(normal[node, 0] ** 2 + normal[node, 1] ** 2 + normal[node, 2] ** 2)
        if length > 0.0:
            normal[node] /= length
        else:
            normal[node, 0] = 1.0
    for node in range(n_nodes):
        slab[node, 0], slab[node, 1] = np.inf, -np.inf
    span = np.empty((n_nodes, 2), dtype=np.int64)  # slots of order under each node
    for node in range(n_nodes - 1, -1, -1):
        if count[node] >= 0:
            span[node, 0], span[node, 1] = first[node], first[node] + count[node]
        else:
            span[node, 0] = span[first[node], 0]
            span[node, 1] = span[first[node] + 1, 1]
    for node in range(n_nodes):
        u = normal[node]
        for j in range(span[node, 0], span[node, 1]):
            t = order[j]
            for i in range(3):
                d = u[0] * triangles[t, i, 0] + u[1] * triangles[t, i, 1] + u[2] * triangles[t, i, 2]
                slab[node, 0] = min(slab[node, 0], d)
                slab[node, 1] = max(slab[node, 1], d)
    return (
        order, lo[:n_nodes].copy(), hi[:n_nodes].copy(), first[:n_nodes].copy(), count[:n_nodes].copy(),
        normal, slab,
    )  # fmt: skip


@njit(cache=True)
def _axis_separation(ax, ay, az, p, h):
    """Signed gap along the axis ``(ax, ay, az)`` between a triangle ``p (3, 3)`` and
    the box of half extents ``h (3,)`` centred at the origin (box frame), times the
    axis's length."""
    d0 = ax * p[0, 0] + ay * p[0, 1] + az * p[0, 2]
    d1 = ax * p[1, 0] + ay * p[1, 1] + az * p[1, 2]
    d2 = ax * p[2, 0] + ay * p[2, 1] + az * p[2, 2]
    r = h[0] * abs(ax) + h[1] * abs(ay) + h[2] * abs(az)
    return max(min(d0, d1, d2) - r, -r - max(d0, d1, d2))


@njit(cache=True)
def _edge_axes_separation(fx, fy, fz, p, h, best, stop):
    """``max(best, s)`` over the three axes box axis x edge ``f``; stops over ``stop``."""
    f_len2 = fx * fx + fy * fy + fz * fz
    for k in range(3):
        if k == 0:
            ax, ay, az = 0.0, -fz, fy
        elif k == 1:
            ax, ay, az = fz, 0.0, -fx
        else:
            ax, ay, az = -fy, fx, 0.0
        a_len2 = ax * ax + ay * ay + az * az
        if a_len2 <= _PARALLEL * _PARALLEL * f_len2 or a_len2 == 0.0:
            continue
        a_len = math.sqrt(a_len2)
        s = _axis_separation(ax, ay, az, p, h)
        if s > best * a_len:  # divide only for a new best
            best = s / a_len
            if best > stop:
                return best
    return best


@njit(cache=True)
def _triangle_separation(p, h, stop):
    """``max s`` of the separating-axis test (see the module docstring) of a triangle
    ``p (3, 3)`` (box frame) and the box of half extents ``h (3,)`` at the origin.

    Stops as soon as an axis shows a gap over ``stop``.
    """
    best = -np.inf
    for k in range(3):
        s = max(min(p[0, k], p[1, k], p[2, k]) - h[k], -h[k] - max(p[0, k], p[1, k], p[2, k]))
        best = max(best, s)
    if best > stop:
        return best
    # Edges p1 - p0, p2 - p1, p0 - p2.
    ax, ay, az = p[1, 0] - p[0, 0], p[1, 1] - p[0, 1], p[1, 2] - p[0, 2]
    bx, by, bz = p[2, 0] - p[1, 0], p[2, 1] - p[1, 1], p[2, 2] - p[1, 2]
    cx, cy, cz = p[0, 0] - p[2, 0], p[0, 1] - p[2, 1], p[0, 2] - p[2, 2]
    nx, ny, nz = ay * cz - az * cy, az * cx - ax * cz, ax * cy - ay * cx
    n_len = math.sqrt(nx * nx + ny * ny + nz * nz)
    if n_len > _FLAT * math.sqrt((ax * ax + ay * ay + az * az) * (cx * cx + cy * cy + cz * cz)):
        best = max(best, _axis_separation(nx, ny, nz, p, h) / n_len)
        if best > stop:
            return best
    best = _edge_axes_separation(ax, ay, az, p, h, best, stop)
    if best > stop:
        return best
    best = _edge_axes_separation(bx, by, bz, p, h, best, stop)
    if best > stop:
        return best
    return _edge_axes_separation(cx, cy, cz, p, h, best, stop)


@njit(cache=True)
def _node_gap(node, lo, hi, normal, slab, c, R, h, reach, stop):
    """The largest gap between a node's triangles and the box (centre ``c``, rotation
    ``R``, half extents ``h``, object-frame half size ``reach (3,)``) along the node's
    slab normal, the object axes (its box ``lo, hi``) and the box axes; the first over
    ``stop`` as soon as one is."""
    u = normal[node]
    centre = u[0] * c[0] + u[1] * c[1] + u[2] * c[2]
    r = 0.0
    for j in range(3):
        r += abs(u[0] * R[0, j] + u[1] * R[1, j] + u[2] * R[2, j]) * h[j]
    best = max(slab[node, 0] - (centre + r), (centre - r) - slab[node, 1])
    if best > stop:
        return best
    for k in range(3):
        best = max(best, lo[node, k] - (c[k] + reach[k]), (c[k] - reach[k]) - hi[node, k])
        if best > stop:
            return best
    for j in range(3):
        d = 0.0
        r = h[j]
        for k in range(3):
            d += R[k, j] * (0.5 * (lo[node, k] + hi[node, k]) - c[k])
            r += abs(R[k, j]) * 0.5 * (hi[node, k] - lo[node, k])
        best = max(best, abs(d) - r)
        if best > stop:
            return best
    return best


@njit(cache=True)
def _size(c, h):
    """The magnitude of a box's coordinates, ``|c|_1 + sqrt(3) |h|_1``: rounding in a
    test on it is a small multiple of 1e-16 of this."""
    return abs(c[0]) + abs(c[1]) + abs(c[2]) + math.sqrt(3.0) * (h[0] + h[1] + h[2])


@njit(cache=True)
def _hull_state(c, R, h, plane_n, plane_d, hull_tol):
    """(separated, doubtful): the box is beyond a plane ``n . x + d <= 0`` by more than
    ``hull_tol`` of the magnitudes summed; or it is beyond none by that much but within
    that of one."""
    doubt = False
    size = _size(c, h)
    h_min = min(h[0], h[1], h[2])
    h_len = math.sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2])
    for f in range(plane_n.shape[0]):
        n0, n1, n2 = plane_n[f, 0], plane_n[f, 1], plane_n[f, 2]
        centre = n0 * c[0] + n1 * c[1] + n2 * c[2] + plane_d[f]
        tol = hull_tol * (size + abs(plane_d[f]))
        # The box's support radius along n is between h_min and |h|.
        if centre - h_len > tol:
            return True, False
        if centre - h_min <= -tol:
            continue
        reach = 0.0
        for j in range(3):
            reach += abs(n0 * R[0, j] + n1 * R[1, j] + n2 * R[2, j]) * h[j]
        lowest = centre - reach
        if lowest > tol:
            return True, False
        if lowest > -tol:
            doubt = True
    return False, doubt


@njit(cache=True)
def _separation(t, triangles, c, R, h, stop, p):
    """:func:`_triangle_separation` of triangle ``t`` and the box; ``p (3, 3)`` is scratch."""
    for i in range(3):
        for j in range(3):
            # Vertices in the box frame: R^T (v - c).
            p[i, j] = (
                R[0, j] * (triangles[t, i, 0] - c[0])
                + R[1, j] * (triangles[t, i, 1] - c[1])
                + R[2, j] * (triangles[t, i, 2] - c[2])
            )
    return _triangle_separation(p, h, stop)


@njit(cache=True)
def _refresh_cut(
    c, R, h, triangles, lo, hi, first, count, normal, slab, band, spent,
    cut, expiry, n_cut, new_cut, new_expiry, stack, p, reach,
):  # fmt: skip
    """Bring a cut of the hierarchy up to date for one box; ``(state, n_new, triangle)``.

    A cut is a set of nodes (``k >= 0``) and triangles (``-1 - t``) that covers every
    triangle once, each with an ``expiry``: its gap to the box it was last tested
    against, plus the drift ``spent`` by then. An entry whose ``expiry - spent`` is over
    ``band`` is still that far from the box and stays; the others are tested again
    (nodes over ``band`` away stay in the cut, nearer ones are replaced by their
    children). ``cut, expiry (n_cut,)`` are read and ``new_cut, new_expiry`` written.
    ``state`` is ``HIT`` (``triangle`` the one that runs deep into the box), ``NEAR`` or
    ``OFF_SURFACE``; after a ``HIT`` the rest is carried over untested (expiry -inf for
    what was due). ``stack (_STACK,) int``, ``p (3, 3)`` and ``reach (3,)`` are scratch.
    """
    for k in range(3):
        reach[k] = abs(R[k, 0]) * h[0] + abs(R[k, 1]) * h[1] + abs(R[k, 2]) * h[2]
    near = False
    n_new = 0
    for q in range(n_cut):
        item = cut[q]
        if expiry[q] - spent > band:
            new_cut[n_new] = item
            new_expiry[n_new] = expiry[q]
            n_new += 1
            continue
        stack[0] = item
        top = 1
        while top > 0:
            top -= 1
            node = stack[top]
            if node >= 0:
                gap = _node_gap(node, lo, hi, normal, slab, c, R, h, reach, band)
                if gap > band:
                    new_cut[n_new] = node
                    new_expiry[n_new] = gap + spent
                    n_new += 1
                    continue
                inner = count[node] < 0
                if top + (2 if inner else count[node]) > _STACK:
                    # Too deep to look closer: FCL decides, and the node is due again.
                    near = True
                    new_cut[n_new] = node
                    new_expiry[n_new] = -np.inf
                    n_new += 1
                elif inner:
                    stack[top] = first[node]
                    stack[top + 1] = first[node] + 1
                    top += 2
                else:
                    for t in range(first[node], first[node] + count[node]):
                        stack[top] = -1 - t
                        top += 1
                continue
            t = -1 - node
            gap = _separation(t, triangles, c, R, h, band, p)
            new_cut[n_new] = node
            new_expiry[n_new] = gap + spent
            n_new += 1
            if gap < -band:
                # Carry the rest over: what was on the stack is due, the rest as it was.
                for r in range(top):
                    new_cut[n_new] = stack[r]
                    new_expiry[n_new] = -np.inf
                    n_new += 1
                for r in range(q + 1, n_cut):
                    new_cut[n_new] = cut[r]
                    new_expiry[n_new] = expiry[r]
                    n_new += 1
                return HIT, n_new, t
            if gap <= band:
                near = True
    return (NEAR if near else OFF_SURFACE), n_new, -1


@njit(cache=True)
def _drift(c0, R0, h0, c1, R1, h1):
    """How far a point of box 1 can be from its counterpart in box 0 (the point at the
    same box coordinates, in units of the half extents): the farthest corner, since the
    offset is affine in those coordinates."""
    far = 0.0
    for corner in range(8):
        sx = 1.0 if corner & 1 else -1.0
        sy = 1.0 if corner & 2 else -1.0
        sz = 1.0 if corner & 4 else -1.0
        d2 = 0.0
        for k in range(3):
            d = (c1[k] + R1[k, 0] * sx * h1[0] + R1[k, 1] * sy * h1[1] + R1[k, 2] * sz * h1[2]) - (
                c0[k] + R0[k, 0] * sx * h0[0] + R0[k, 1] * sy * h0[1] + R0[k, 2] * sz * h0[2]
            )
            d2 += d * d
        far = max(far, d2)
    return math.sqrt(far)


@njit(cache=True)
def screen_boxes(
    centers, rotations, half_extents, group, plane_n, plane_d, hull_tol,
    triangles, lo, hi, first, count, normal, slab, band,
):  # fmt: skip
    """Settle boxes without FCL where the answer is beyond doubt (module docstring).

    Parameters
    ----------
    centers : (n, 3) float
        Box centres, object frame.
    rotations : (n, 3, 3) float
        Box-to-object rotations.
    half_extents : (n, 3) float
    group : int
        Boxes come in consecutive groups of this many; after a ``HIT`` the rest of its
        group is ``SKIPPED``. Box ``i`` follows box ``i - group`` (its slot): parts of the
        mesh that were far from a box are not looked at again until the box has moved
        (:func:`_drift`) enough to reach them, which makes a sweep cheap.
    plane_n : (f, 3) float
    plane_d : (f,) float
        Half-spaces ``n . x + d <= 0`` that contain the object.
    hull_tol : float
        Values of the half-space test within this fraction of the magnitudes they sum
        (unit normals: ``|c|_1 + sqrt(3) |h|_1 + |d|``) are doubtful.
    triangles : (m, 3, 3) float
        Mesh triangles in the order of the hierarchy's leaves.
    lo, hi, first, count
        The hierarchy (:func:`build_bvh`).
    band : float
        Gaps and depths under this are left to FCL.

    Returns
    -------
    state : (n,) int8
        ``SEPARATED``, ``HIT``, ``NEAR``, ``OFF_SURFACE`` or ``SKIPPED``.
    doubt : (n,) bool
        The half-space test is within ``hull_tol`` of zero: redo it exactly. The state
        is then the mesh's, and a ``HIT`` skips nothing.
    """
    n = centers.shape[0]
    state = np.empty(n, dtype=np.int8)
    doubt = np.zeros(n, dtype=np.bool_)
    stack = np.empty(_STACK, dtype=np.int64)
    p = np.empty((3, 3))
    reach = np.empty(3)
    # Per slot of a group: a cut of the hierarchy (two buffers, one current), the drift
    # spent since the sweep began, and the triangle that last ran deep into the box.
    cap = triangles.shape[0] + lo.shape[0]
    cut = np.empty((group, 2, cap), dtype=np.int64)
    expiry = np.empty((group, 2, cap))
    n_cut = np.zeros(group, dtype=np.int64)
    current = np.zeros(group, dtype=np.int64)
    spent = np.zeros(group)
    hint = np.full(group, -1, dtype=np.int64)
    lost = False
    for i in range(n):
        slot = i % group
        if slot == 0:
            lost = False
        c, R, h = centers[i], rotations[i], half_extents[i]
        drift = np.inf
        if i >= group:
            j = i - group
            drift = _drift(centers[j], rotations[j], half_extents[j], c, R, h)
        if drift <= _SWEEP * math.sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]):
            # Over-estimated a little, so that rounding cannot make it too small.
            spent[slot] += drift * (1.0 + _ROUNDING) + _ROUNDING * _size(c, h)
        else:
            # A jump, not a sweep: the whole hierarchy is due.
            spent[slot] = 0.0
            current[slot] = 0
            cut[slot, 0, 0] = 0
            expiry[slot, 0, 0] = -np.inf
            n_cut[slot] = 1
            hint[slot] = -1
        if lost:
            state[i] = SKIPPED
            continue
        separated, doubt[i] = _hull_state(c, R, h, plane_n, plane_d, hull_tol)
        if separated:
            state[i] = SEPARATED
            continue
        if hint[slot] >= 0 and _separation(hint[slot], triangles, c, R, h, band, p) < -band:
            state[i] = HIT
        else:
            a = current[slot]
            state[i], n_cut[slot], t = _refresh_cut(
                c, R, h, triangles, lo, hi, first, count, normal, slab, band, spent[slot],
                cut[slot, a], expiry[slot, a], n_cut[slot], cut[slot, 1 - a], expiry[slot, 1 - a],
                stack, p, reach,
            )  # fmt: skip
            current[slot] = 1 - a
            if t >= 0:
                hint[slot] = t
        lost = state[i] == HIT and not doubt[i]
    return state, doubt
