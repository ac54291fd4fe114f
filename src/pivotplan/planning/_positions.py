"""Compiled kernel of the top level: object and gripper positions along a held motion (numba)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def integrate_positions(
    R_obj, contact, z_off, grasp_center, slide, jam, friction, friction_hi, min_ratio, centre, slide_step, t0
):
    """Object positions along a held segment resting on the table (top level).

    State k keeps the previous state's contact vertex where it is on the table
    (the object turns about it), then its own lowest point touches z = 0; where the
    contact can slide, the gripper also moves up to ``slide_step`` towards ``centre``.

    A slide is taken only if friction lets the contact move that way (Theorem 2 in
    3D): with n = a x (O - Q) for each corner O of the contact set, the normal force
    while sliding in the horizontal direction v is the static one times
    ``n_z / (n_z - mu v.n)``, so the ratio ``(n_z - mu v.n) / n_z`` must be at least
    ``min_ratio`` (> 0) at every corner; otherwise the contact jams and sticks.

    Parameters
    ----------
    R_obj : (n, 3, 3) float
    contact : (n, 3) float
        Lowest hull vertex of each state, object frame.
    z_off : (n,) float
        World z of that vertex relative to the object origin.
    grasp_center : (3,) float
    slide : (n,) bool
        Whether the motion into state k may slide at all.
    jam : (n, c, 3) float
        ``n = a x (O - Q)`` (world) for c corners O of the contact set of the state
        each motion starts from.
    friction, friction_hi : float
        The interval the friction coefficient is known within (equal: known exactly);
        the ratio is linear in mu, so a slide must pass at both ends.
    min_ratio : float
    centre : (2,) float
    slide_step : float
    t0 : (3,) float
        Position of state 0.

    Returns
    -------
    (n, 3) float
    """
    n = R_obj.shape[0]
    t = np.empty((n, 3))
    t[0, :] = t0
    for k in range(1, n):
        for r in range(3):
            w = 0.0
            v = 0.0
            for c in range(3):
                w += R_obj[k - 1, r, c] * contact[k - 1, c]
                v += R_obj[k, r, c] * contact[k - 1, c]
            t[k, r] = t[k - 1, r] + w - v
        t[k, 2] = -z_off[k]
        if slide[k]:
            gx = t[k, 0]
            gy = t[k, 1]
            for c in range(3):
                gx += R_obj[k, 0, c] * grasp_center[c]
                gy += R_obj[k, 1, c] * grasp_center[c]
            dx = centre[0] - gx
            dy = centre[1] - gy
            dist = math.sqrt(dx * dx + dy * dy)
            ok = dist > 1e-12
            if ok:
                for j in range(jam.shape[1]):
                    nz = jam[k, j, 2]
                    vn = (dx * jam[k, j, 0] + dy * jam[k, j, 1]) / dist
                    if (
                        nz == 0.0
                        or (nz - friction * vn) / nz < min_ratio
                        or (nz - friction_hi * vn) / nz < min_ratio
                    ):
                        ok = False
                        break
            if ok:
                f = min(1.0, slide_step / dist)
                t[k, 0] += dx * f
                t[k, 1] += dy * f
    return t


@njit(cache=True)
def pivot_vertices(R, hull, tie, adj_ptr, adj_idx):
    """The hull vertex each motion turns about, and each state's lowest height
    (``cartesian``'s rule, compiled): ``(n, 3)`` and ``(n,)``.

    State k's lowest height is the least world z of the hull's vertices; the motion from
    k to k + 1 turns about the vertex, of those within ``tie`` of that lowest, that is
    lowest at k + 1 (the first by index among equals; the last state: its lowest vertex).
    With the hull's adjacency (CSR ``adj_ptr``, ``adj_idx``) only the bottom of the hull
    is visited: the lowest vertex by descent from the last state's, then the band by a
    search along the edges (on a convex polytope the vertices below a level are joined by
    edges below it); without it (empty arrays), every vertex.
    """
    n = R.shape[0]
    nv = hull.shape[0]
    contact = np.empty((n, 3))
    z_off = np.empty(n)
    marks = np.zeros(nv, dtype=np.int64)
    stack = np.empty(nv, dtype=np.int64)
    u = 0
    for k in range(n):
        # This state's world z row and the next one's, as scalars (views of R would
        # cost reference counting in this loop).
        r0, r1, r2 = R[k, 2, 0], R[k, 2, 1], R[k, 2, 2]
        kn = k + 1 if k < n - 1 else k
        n0, n1, n2 = R[kn, 2, 0], R[kn, 2, 1], R[kn, 2, 2]
        if adj_ptr.shape[0] == 0:
            zmin = np.inf
            for v in range(nv):
                zmin = min(zmin, r0 * hull[v, 0] + r1 * hull[v, 1] + r2 * hull[v, 2])
        else:
            # The lowest vertex by descent along the edges from the last state's (on a
            # convex polytope a vertex with no lower neighbour is lowest).
            zmin = r0 * hull[u, 0] + r1 * hull[u, 1] + r2 * hull[u, 2]
            while True:
                nxt_v = -1
                for e in range(adj_ptr[u], adj_ptr[u + 1]):
                    w = adj_idx[e]
                    fw = r0 * hull[w, 0] + r1 * hull[w, 1] + r2 * hull[w, 2]
                    if fw < zmin:
                        zmin = fw
                        nxt_v = w
                if nxt_v < 0:
                    break
                u = nxt_v
        z_off[k] = zmin
        # Of the vertices in the band (exactly lowest, for the last state), the least by
        # (z at the next state, index).
        band = zmin + tie + 1e-12 * (1.0 + abs(zmin)) if k < n - 1 else zmin
        best = np.inf
        arg = nv
        if adj_ptr.shape[0] == 0:
            for v in range(nv):
                if r0 * hull[v, 0] + r1 * hull[v, 1] + r2 * hull[v, 2] <= band:
                    zn = n0 * hull[v, 0] + n1 * hull[v, 1] + n2 * hull[v, 2]
                    if zn < best or (zn == best and v < arg):
                        best, arg = zn, v
        else:
            stamp = k + 1
            top = 0
            stack[0] = u
            marks[u] = stamp
            while top >= 0:
                v = stack[top]
                top -= 1
                zn = n0 * hull[v, 0] + n1 * hull[v, 1] + n2 * hull[v, 2]
                if zn < best or (zn == best and v < arg):
                    best, arg = zn, v
                for e in range(adj_ptr[v], adj_ptr[v + 1]):
                    w = adj_idx[e]
                    if marks[w] != stamp:
                        marks[w] = stamp
                        if r0 * hull[w, 0] + r1 * hull[w, 1] + r2 * hull[w, 2] <= band:
                            top += 1
                            stack[top] = w
        for c in range(3):
            contact[k, c] = hull[arg, c]
    return contact, z_off


@njit(cache=True)
def _plane(axis):
    """``mechanics.pivot_plane``: the plane's x, y (world) and s = |axis x Z|."""
    cx, cy = axis[1], -axis[0]
    s = math.sqrt(cx * cx + cy * cy)
    x = np.zeros(3)
    y = np.zeros(3)
    if s < 1e-9:
        x[0] = 1.0
        y[1] = 1.0
        return x, y, 0.0
    x[0] = cx / s
    x[1] = cy / s
    y[0] = -axis[2] * axis[0]
    y[1] = -axis[2] * axis[1]
    y[2] = 1.0 - axis[2] * axis[2]
    ny = math.sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2])
    for c in range(3):
        y[c] /= ny
    return x, y, s


@njit(cache=True, inline="always")
def _world(R_obj, k, P_hat, v):
    """Vertex ``v`` of P^ turned by ``R_obj[k]``: its world x, y, z (the scan's sums)."""
    w0 = R_obj[k, 0, 0] * P_hat[v, 0] + R_obj[k, 0, 1] * P_hat[v, 1] + R_obj[k, 0, 2] * P_hat[v, 2]
    w1 = R_obj[k, 1, 0] * P_hat[v, 0] + R_obj[k, 1, 1] * P_hat[v, 1] + R_obj[k, 1, 2] * P_hat[v, 2]
    w2 = R_obj[k, 2, 0] * P_hat[v, 0] + R_obj[k, 2, 1] * P_hat[v, 1] + R_obj[k, 2, 2] * P_hat[v, 2]
    return w0, w1, w2


@njit(cache=True, inline="always")
def _in_plane(w0, w1, w2, gx0, gx1, gx2, gy0, gy1, gy2):
    """A world point's pivot-plane coordinates (plane axes ``gx``, ``gy``)."""
    return w0 * gx0 + w1 * gx1 + w2 * gx2, w0 * gy0 + w1 * gy1 + w2 * gy2


@njit(cache=True, inline="always")
def _crossing(level, z, px, py, i, j):
    """Where edge ``(i, j)`` crosses height ``level``, in pivot-plane coordinates."""
    f = min(1.0, max(0.0, (level - z[i]) / (z[j] - z[i])))
    return px[i] + f * (px[j] - px[i]), py[i] + f * (py[j] - py[i])


@njit(cache=True)
def _contact_boxes(
    R_obj, states, group, plane_x, plane_y, P_hat, edges, adj_ptr, adj_idx, adj_edge, hausdorff, robust, tie
):
    """``mechanics.contact_sets`` at the given states: ``(m, 4)`` rows (x_lo, x_hi, y_lo,
    y_hi) in the pivot plane of each state's group (``group`` (m,); ``plane_x, plane_y``
    (g, 3)). All states in one call: a call with this many arrays costs about as much
    as a state's box.

    With P^'s adjacency (CSR ``adj_ptr``, ``adj_idx``, and ``adj_edge``: the row of
    ``edges`` of each entry) only the bottom of P^ is visited, as :func:`pivot_vertices`
    does: the lowest vertex by descent from the last state's, the vertices of the contact
    band by a search along the edges below its level (on a convex polytope they are
    joined by them), and the edges that cross the level from there. The same vertices
    and edges as a scan of them all (empty arrays: that scan), the same arithmetic.
    """
    nv = P_hat.shape[0]
    z = np.empty(nv)
    px = np.empty(nv)
    py = np.empty(nv)
    out = np.empty((states.shape[0], 4))
    with_edges = robust and edges.shape[0] > 0
    r = hausdorff if robust else 0.0
    use_adj = adj_ptr.shape[0] > 0
    known_z = np.zeros(nv, dtype=np.int64)  # the state (q + 1) whose z[v] is known
    known_p = np.zeros(nv, dtype=np.int64)  # ... whose px[v], py[v] are known
    queued = np.zeros(nv, dtype=np.int64)  # ... whose band search has met v
    stack = np.empty(nv, dtype=np.int64)
    u = 0
    for q in range(states.shape[0]):
        k = states[q]
        g = group[q]
        gx0, gx1, gx2 = plane_x[g, 0], plane_x[g, 1], plane_x[g, 2]
        gy0, gy1, gy2 = plane_y[g, 0], plane_y[g, 1], plane_y[g, 2]
        a = np.inf
        if not use_adj:
            for v in range(nv):
                w0, w1, w2 = _world(R_obj, k, P_hat, v)
                z[v] = w2
                px[v], py[v] = _in_plane(w0, w1, w2, gx0, gx1, gx2, gy0, gy1, gy2)
                a = min(a, w2)
        else:
            stamp = q + 1
            # The lowest vertex by descent along the edges from the last state's.
            a = _world(R_obj, k, P_hat, u)[2]
            while True:
                nxt = -1
                for e in range(adj_ptr[u], adj_ptr[u + 1]):
                    w = adj_idx[e]
                    zw = _world(R_obj, k, P_hat, w)[2]
                    if zw < a:
                        a = zw
                        nxt = w
                if nxt < 0:
                    break
                u = nxt
        if with_edges:
            level = a + hausdorff + max(tie, 0.0)
        else:
            level = a + (hausdorff if robust else 0.0) + max(tie, 0.0) + 1e-12 * (1.0 + abs(a))
        x_lo = np.inf
        x_hi = -np.inf
        y_lo = np.inf
        y_hi = -np.inf
        if not use_adj:
            for v in range(nv):
                if z[v] <= level:
                    x_lo = min(x_lo, px[v])
                    x_hi = max(x_hi, px[v])
                    y_lo = min(y_lo, py[v])
                    y_hi = max(y_hi, py[v])
            if with_edges:
                for e in range(edges.shape[0]):
                    i = edges[e, 0]
                    j = edges[e, 1]
                    if (z[i] <= level) != (z[j] <= level):
                        cx, cy = _crossing(level, z, px, py, i, j)
                        x_lo = min(x_lo, cx)
                        x_hi = max(x_hi, cx)
                        y_lo = min(y_lo, cy)
                        y_hi = max(y_hi, cy)
        else:
            # The band from the lowest vertex; each crossing edge from its end in the band.
            top = 0
            stack[0] = u
            queued[u] = stamp
            while top >= 0:
                v = stack[top]
                top -= 1
                if known_p[v] != stamp:
                    w0, w1, w2 = _world(R_obj, k, P_hat, v)
                    z[v] = w2
                    px[v], py[v] = _in_plane(w0, w1, w2, gx0, gx1, gx2, gy0, gy1, gy2)
                    known_z[v] = stamp
                    known_p[v] = stamp
                x_lo = min(x_lo, px[v])
                x_hi = max(x_hi, px[v])
                y_lo = min(y_lo, py[v])
                y_hi = max(y_hi, py[v])
                for p in range(adj_ptr[v], adj_ptr[v + 1]):
                    w = adj_idx[p]
                    if known_z[w] != stamp:
                        z[w] = _world(R_obj, k, P_hat, w)[2]
                        known_z[w] = stamp
                    if z[w] <= level:
                        if queued[w] != stamp:
                            queued[w] = stamp
                            top += 1
                            stack[top] = w
                    elif with_edges:
                        if known_p[w] != stamp:
                            w0, w1, w2 = _world(R_obj, k, P_hat, w)
                            px[w], py[w] = _in_plane(w0, w1, w2, gx0, gx1, gx2, gy0, gy1, gy2)
                            known_p[w] = stamp
                        e = adj_edge[p]  # the edge's ends in the order of ``edges``
                        cx, cy = _crossing(level, z, px, py, edges[e, 0], edges[e, 1])
                        x_lo = min(x_lo, cx)
                        x_hi = max(x_hi, cx)
                        y_lo = min(y_lo, cy)
                        y_hi = max(y_hi, cy)
        out[q, 0] = x_lo - r
        out[q, 1] = x_hi + r
        out[q, 2] = y_lo - r
        out[q, 3] = y_hi + r
    return out


@njit(cache=True)
def slide_tests(R_obj, pivot, x_obj, grasp_center, P_hat, edges, adjacency, hausdorff, robust, tie):
    """Which states' pivot motions may slide, ``(n,)`` bool, and their jam vectors
    ``(n, 4, 3)`` (``cartesian._slide_tests``, compiled). ``adjacency``: P^'s ``(adj_ptr,
    adj_idx, adj_edge)`` (see :func:`_contact_boxes`; three empty arrays: none).

    ``pivot[k]``: the motion into state k is a pivot. Each is judged (Theorem 2,
    robustly) at the state it starts from, k - 1, in the pivot plane of its run: states
    whose grasp axes agree to 1e-9 share the plane of the first of them.
    """
    n = R_obj.shape[0]
    slide = np.zeros(n, dtype=np.bool_)
    jam = np.zeros((n, 4, 3))
    keys = np.empty((n, 3))  # rounded axis of each group's first state
    axes = np.empty((n, 3))  # the grasp axis of each group's first state
    plane_x = np.empty((n, 3))  # and its pivot plane
    plane_y = np.empty((n, 3))
    n_groups = 0
    moves = np.empty(n, dtype=np.int64)  # the pivot motions k, their start states, groups
    starts = np.empty(n, dtype=np.int64)
    group = np.empty(n, dtype=np.int64)
    m = 0
    key = np.empty(3)
    for k in range(1, n):
        if not pivot[k]:
            continue
        s0 = k - 1  # the state the motion starts from
        for r in range(3):
            ar = R_obj[s0, r, 0] * x_obj[0] + R_obj[s0, r, 1] * x_obj[1] + R_obj[s0, r, 2] * x_obj[2]
            key[r] = np.rint(ar * 1e9) / 1e9
        g = -1
        for q in range(n_groups):
            if keys[q, 0] == key[0] and keys[q, 1] == key[1] and keys[q, 2] == key[2]:
                g = q
                break
        if g < 0:
            g = n_groups
            keys[g, :] = key
            for r in range(3):
                axes[g, r] = (
                    R_obj[s0, r, 0] * x_obj[0] + R_obj[s0, r, 1] * x_obj[1] + R_obj[s0, r, 2] * x_obj[2]
                )
            pxd, pyd, _ = _plane(axes[g])
            plane_x[g, :] = pxd
            plane_y[g, :] = pyd
            n_groups += 1
        moves[m] = k
        starts[m] = s0
        group[m] = g
        m += 1
    adj_ptr, adj_idx, adj_edge = adjacency
    boxes = _contact_boxes(
        R_obj, starts[:m], group[:m], plane_x, plane_y, P_hat, edges, adj_ptr, adj_idx, adj_edge, hausdorff,
        robust, tie,
    )  # fmt: skip
    for q in range(m):
        k = moves[q]
        s0 = starts[q]
        g = group[q]
        x_lo, x_hi, y_lo, y_hi = boxes[q, 0], boxes[q, 1], boxes[q, 2], boxes[q, 3]
        qx = 0.0
        qy = 0.0
        for r in range(3):
            qr = (
                R_obj[s0, r, 0] * grasp_center[0]
                + R_obj[s0, r, 1] * grasp_center[1]
                + R_obj[s0, r, 2] * grasp_center[2]
            )
            qx += qr * plane_x[g, r]
            qy += qr * plane_y[g, r]
        xs = (x_lo - qx, x_hi - qx, x_lo - qx, x_hi - qx)
        ys = (y_lo - qy, y_lo - qy, y_hi - qy, y_hi - qy)
        a0, a1, a2 = axes[g, 0], axes[g, 1], axes[g, 2]
        for c in range(4):
            d0 = xs[c] * plane_x[g, 0] + ys[c] * plane_y[g, 0]
            d1 = xs[c] * plane_x[g, 1] + ys[c] * plane_y[g, 1]
            d2 = xs[c] * plane_x[g, 2] + ys[c] * plane_y[g, 2]
            jam[k, c, 0] = a1 * d2 - a2 * d1
            jam[k, c, 1] = a2 * d0 - a0 * d2
            jam[k, c, 2] = a0 * d1 - a1 * d0
        slide[k] = True
    return slide, jam


@njit(cache=True)
def held_motion(R_grp, grp_pos, lifts):
    """The gripper's rotation (degrees, the sum of the angles between consecutive
    rotations) and translation (metres) over one grasp's ``(n, 3, 3)`` rotations and
    ``(n, 3)`` positions; with ``lifts``, moves that turn by less than 1e-4 degrees (the
    straight lifts and descents of pick-and-place) are left out of the translation."""
    rot = 0.0
    trans = 0.0
    for k in range(R_grp.shape[0] - 1):
        tr = 0.0  # trace of R_k^T R_k+1
        for i in range(3):
            tr += R_grp[k, 0, i] * R_grp[k + 1, 0, i] + R_grp[k, 1, i] * R_grp[k + 1, 1, i]
            tr += R_grp[k, 2, i] * R_grp[k + 1, 2, i]
        ang = math.degrees(math.acos(min(1.0, max(-1.0, (tr - 1.0) / 2.0))))
        rot += ang
        if lifts and ang < 1e-4:
            continue
        d0 = grp_pos[k + 1, 0] - grp_pos[k, 0]
        d1 = grp_pos[k + 1, 1] - grp_pos[k, 1]
        d2 = grp_pos[k + 1, 2] - grp_pos[k, 2]
        trans += math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    return rot, trans


@njit(cache=True)
def table_positions(
    R_obj,
    pivot,
    hull,
    corner_tie,
    hull_ptr,
    hull_idx,
    x_obj,
    grasp_center,
    P_hat,
    edges,
    adjacency,
    hausdorff,
    robust,
    tie,
    friction,
    friction_hi,
    min_ratio,
    centre,
    slide_step,
    start_xy,
    workspace_min,
    workspace_max,
):
    """``cartesian.place_on_table``'s compiled part, in one call: the corners each motion
    turns about (:func:`pivot_vertices` on the real hull, band ``corner_tie``), which
    pivot motions may slide (:func:`slide_tests` on P^), the object positions from the
    gripper's start xy (:func:`integrate_positions`) and the gripper positions.

    Returns
    -------
    t, gripper : (n, 3) float
        Object origin and gripper origin, world frame, metres.
    out : int
        The first state whose gripper leaves the workspace box (1e-9 slack), -1: none.
    """
    n = R_obj.shape[0]
    m0, m1, m2 = grasp_center[0], grasp_center[1], grasp_center[2]
    contact, z_off = pivot_vertices(R_obj, hull, corner_tie, hull_ptr, hull_idx)
    t0 = np.empty(3)
    for c in range(2):
        t0[c] = start_xy[c] - (R_obj[0, c, 0] * m0 + R_obj[0, c, 1] * m1 + R_obj[0, c, 2] * m2)
    t0[2] = -z_off[0]
    slide, jam = slide_tests(
        R_obj, pivot, x_obj, grasp_center, P_hat, edges, adjacency, hausdorff, robust, tie
    )
    t = integrate_positions(
        R_obj,
        contact,
        z_off,
        grasp_center,
        slide,
        jam,
        friction,
        friction_hi,
        min_ratio,
        centre,
        slide_step,
        t0,
    )
    gripper = np.empty((n, 3))
    out = -1
    for k in range(n):
        for c in range(3):
            g = (R_obj[k, c, 0] * m0 + R_obj[k, c, 1] * m1 + R_obj[k, c, 2] * m2) + t[k, c]
            gripper[k, c] = g
            if out < 0 and (g < workspace_min[c] - 1e-9 or g > workspace_max[c] + 1e-9):
                out = k
    return t, gripper, out


@njit(cache=True)
def quaternions_from_matrices(R):
    """``geometry.rotations.quaternion_from_matrix`` of ``(n, 3, 3)`` rotations, compiled:
    the same arithmetic (Shepperd's method: divide by the largest of 4w^2, 4x^2, 4y^2,
    4z^2; unit norm; w >= 0) and so the same bits, ``(n, 4)``."""
    n = R.shape[0]
    q = np.empty((n, 4))
    for m in range(n):
        # The entries read in place: a view per rotation costs two reference counts.
        a00, a01, a02 = R[m, 0, 0], R[m, 0, 1], R[m, 0, 2]
        a10, a11, a12 = R[m, 1, 0], R[m, 1, 1], R[m, 1, 2]
        a20, a21, a22 = R[m, 2, 0], R[m, 2, 1], R[m, 2, 2]
        c0 = 1 + a00 + a11 + a22
        c1 = 1 + a00 - a11 - a22
        c2 = 1 - a00 + a11 - a22
        c3 = 1 - a00 - a11 + a22
        k = 0
        best = c0
        if c1 > best:
            k, best = 1, c1
        if c2 > best:
            k, best = 2, c2
        if c3 > best:
            k, best = 3, c3
        r = math.sqrt(max(best, 1e-300))
        s = 0.5 / r
        if k == 0:
            v0, v1, v2, v3 = (
                0.5 * r,
                (a21 - a12) * s,
                (a02 - a20) * s,
                (a10 - a01) * s,
            )
        elif k == 1:
            v0, v1, v2, v3 = (
                (a21 - a12) * s,
                0.5 * r,
                (a01 + a10) * s,
                (a02 + a20) * s,
            )
        elif k == 2:
            v0, v1, v2, v3 = (
                (a02 - a20) * s,
                (a01 + a10) * s,
                0.5 * r,
                (a12 + a21) * s,
            )
        else:
            v0, v1, v2, v3 = (
                (a10 - a01) * s,
                (a02 + a20) * s,
                (a12 + a21) * s,
                0.5 * r,
            )
        norm = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2 + v3 * v3)
        v0, v1, v2, v3 = v0 / norm, v1 / norm, v2 / norm, v3 / norm
        if v0 < 0:  # q and -q are the same rotation: the hemisphere w >= 0
            v0, v1, v2, v3 = -v0, -v1, -v2, -v3
        q[m, 0] = v0
        q[m, 1] = v1
        q[m, 2] = v2
        q[m, 3] = v3
    return q


@njit(cache=True)
def plan_arrays(R_all, grp_pos, held_lo, held_hi, lifts, retreat):
    """A plan's held motion (``assemble.build_plan``), and the free waypoints' gripper
    positions.

    Parameters
    ----------
    R_all : (2n, 3, 3) float
        The n waypoints' object-to-world rotations, then their gripper-to-world ones.
    grp_pos : (n, 3) float
        Gripper positions, metres. The two free waypoints before each segment after the
        first, ``held_lo[s] - 2`` and ``held_lo[s] - 1``, are given where the gripper holds
        the object (the last held position of the segment before, the first of the
        segment after) and are moved back ``retreat`` along their approach axis (the
        gripper's z), in place.
    held_lo, held_hi : (s,) int
        Each segment's waypoints ``held_lo[s] .. held_hi[s] - 1`` (the held ones).
    lifts : (s,) bool
        Whether the segment lifts the object (pick-and-place): see :func:`held_motion`.
    retreat : float
        How far the gripper backs off a grasp it leaves, metres.

    Returns
    -------
    rotation, translation : float
        :func:`held_motion` summed over the segments in order (degrees, metres).
    """
    n = grp_pos.shape[0]
    for s in range(1, held_lo.shape[0]):
        for f in range(held_lo[s] - 2, held_lo[s]):
            for c in range(3):
                grp_pos[f, c] = grp_pos[f, c] - retreat * R_all[n + f, c, 2]
    rot = 0.0
    trans = 0.0
    for s in range(held_lo.shape[0]):
        lo, hi = held_lo[s], held_hi[s]
        r, t = held_motion(R_all[n + lo : n + hi], grp_pos[lo:hi], lifts[s])
        rot += r
        trans += t
    return rot, trans
