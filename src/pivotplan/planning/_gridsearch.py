"""Compiled kernels of the pivoting planner's middle level (numba).

The object/gripper angle grid of Fig. 4 is searched by dynamic programming over
object-angle columns: a column's cells are gripper angles (rows). Moving to the
next column keeps the row, or changes it by one (pivoting: both columns stable),
or must change it by the direction of travel (a rolling zone: the gripper turns
with the object). Within a stable column the gripper may turn with the object
still (pivoting in place). The cost is the gripper rotation in degrees; the goal
is the row where the relative angle equals the final one, from which the stage-2
rolling (SLERP to the final pose) must also be feasible.

The kernels that call one another stay in this one module: numba's on-disk cache is
checked against the file a function is defined in only, so a kernel calling a kernel
of another file could keep running a stale copy of it after that file changes.
"""

from __future__ import annotations

import math

import numba.core.cpu
import numpy as np
from numba import njit

_INF = np.inf
#: Candidates a settle finds by a scan before it sorts those left (see _settle).
_SCANS = 8
#: Columns filled per call of _fill_columns (and roll steps per call of the roll's tables).
_BLOCK = 16
#: The option that compiles a kernel without numba's runtime (``_nrt``): no reference
#: counts, so no arrays made. The kernels that make none take it (they and the kernels
#: they call: numba compiles a callee with its caller's options); without the option (a
#: numba that lacks it) they run all the same, with the counts.
_NO_RUNTIME = {"_nrt": False} if hasattr(numba.core.cpu.CPUTargetOptions, "_nrt") else {}
#: ``njit(cache=True)`` without the runtime, as a decorator.
_njit_no_runtime = njit(cache=True, **_NO_RUNTIME)  # type: ignore[call-overload]
#: cos and sin of the grid rows' angles, -180 .. 179 degrees (a screen; see grid_rows).
_ROW_COS = np.cos(np.radians(np.arange(360) - 180.0))
_ROW_SIN = np.sin(np.radians(np.arange(360) - 180.0))
# cos and sin of the columns' object turns ``j * pi / 180`` (j = 0 .. 720), by the C
# library's cos and sin, as the compiled code calls them: _fill_columns reads them instead
# of calling sincos per column (the same numbers: a turn of -j is the exact negative).
_COL_COS = np.array([math.cos(j * math.pi / 180.0) for j in range(721)])
_COL_SIN = np.array([math.sin(j * math.pi / 180.0) for j in range(721)])
# cos(k + 1e-4 degrees), k = 0 .. 180: a roll whose cosine is at most _ROLL_COS[k] is at
# least k degrees (less _roll_floor's rounding margin); see _floor_to_go.
_ROLL_COS = np.array([math.cos((k + 1e-4) * math.pi / 180.0) for k in range(181)])


@njit(cache=True, inline="always")
def _rotate_axis_angle(axis, angle, out):
    _rotate_cos_sin(axis, math.cos(angle), math.sin(angle), out)


@njit(cache=True, inline="always")
def _rotate_cos_sin(axis, c, s, out):
    """``out`` (3, 3): the rotation about the unit ``axis`` by the angle of cosine ``c`` and
    sine ``s`` (Rodrigues)."""
    x, y, z = axis[0], axis[1], axis[2]
    t = 1.0 - c
    out[0, 0] = c + x * x * t
    out[0, 1] = x * y * t - z * s
    out[0, 2] = x * z * t + y * s
    out[1, 0] = y * x * t + z * s
    out[1, 1] = c + y * y * t
    out[1, 2] = y * z * t - x * s
    out[2, 0] = z * x * t - y * s
    out[2, 1] = z * y * t + x * s
    out[2, 2] = c + z * z * t


@njit(cache=True, inline="always")
def _matmul3(A, B, out):
    """``out = A @ B`` for 3x3 matrices, unrolled (numba's ``@`` calls BLAS: a microsecond
    of overhead per product, more than the product)."""
    for r in range(3):
        a0, a1, a2 = A[r, 0], A[r, 1], A[r, 2]
        for c in range(3):
            out[r, c] = a0 * B[0, c] + a1 * B[1, c] + a2 * B[2, c]


@njit(cache=True, inline="always")
def _matmul3_to(A, B, out, i):
    """``out[i] = A @ B`` for 3x3 matrices, unrolled, into a stack of them ``out (n, 3,
    3)`` (no view of ``out[i]`` made: a view costs two reference counts)."""
    for r in range(3):
        a0, a1, a2 = A[r, 0], A[r, 1], A[r, 2]
        for c in range(3):
            out[i, r, c] = a0 * B[0, c] + a1 * B[1, c] + a2 * B[2, c]


@_njit_no_runtime
def _matmul3_bt(A, B, out):
    """``out = A @ B.T`` for 3x3 matrices, unrolled."""
    for r in range(3):
        a0, a1, a2 = A[r, 0], A[r, 1], A[r, 2]
        for c in range(3):
            out[r, c] = a0 * B[c, 0] + a1 * B[c, 1] + a2 * B[c, 2]


@njit(cache=True)
def relative_axis_angle(R_a, R_b):
    """Axis and angle of ``R_b @ R_a.T`` (angle in [0, pi])."""
    axis = np.empty(3)
    angle = _relative_axis_angle_into(R_a, R_b, np.empty((3, 3)), axis)
    return axis, angle


@_njit_no_runtime
def _relative_axis_angle_into(R_a, R_b, M, axis):
    """Axis and angle of ``R_b @ R_a.T`` (angle in [0, pi]) into the given arrays (``M``
    (3, 3): scratch, ``axis`` (3,)); returns the angle (:func:`relative_axis_angle` makes
    the arrays)."""
    _matmul3_bt(R_b, R_a, M)
    tr = M[0, 0] + M[1, 1] + M[2, 2]
    c = min(1.0, max(-1.0, (tr - 1.0) / 2.0))
    angle = math.acos(c)
    axis[0] = M[2, 1] - M[1, 2]
    axis[1] = M[0, 2] - M[2, 0]
    axis[2] = M[1, 0] - M[0, 1]
    n = math.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2)
    if angle < 1e-12:
        axis[0], axis[1], axis[2] = 1.0, 0.0, 0.0
        return 0.0
    if n > 1e-6:
        axis[0] /= n
        axis[1] /= n
        axis[2] /= n
        return angle
    # Near a half turn: the axis is the column of M + I with the largest norm.
    best = 0
    bestn = -1.0
    for k in range(3):
        v0 = M[0, k] + (1.0 if k == 0 else 0.0)
        v1 = M[1, k] + (1.0 if k == 1 else 0.0)
        v2 = M[2, k] + (1.0 if k == 2 else 0.0)
        nn = v0 * v0 + v1 * v1 + v2 * v2
        if nn > bestn:
            bestn = nn
            best = k
    r = math.sqrt(bestn)
    axis[0] = (M[0, best] + (1.0 if best == 0 else 0.0)) / r
    axis[1] = (M[1, best] + (1.0 if best == 1 else 0.0)) / r
    axis[2] = (M[2, best] + (1.0 if best == 2 else 0.0)) / r
    return angle


@_njit_no_runtime
def rolling_feasible(
    R_a, R_f, F_f, hull, adj_ptr, adj_idx, hausdorff, corners, center, cos_tilt, clearance, z_min, z_max,
    step, rows, heights, known, M, axis,
):  # fmt: skip
    """Whether rolling from R_a to R_f (gripper fixed on the object by F_f) keeps the
    gripper within the tilt limit, above the table and within the workspace height,
    checked at steps of at most ``step`` radians.

    ``hull`` is the simplified hull P^ (inside the real hull, within ``hausdorff``):
    the real gripper height lies in ``[h, h + hausdorff]`` of the one computed on it,
    so the table test uses ``h`` and the workspace test both ends (conservative);
    ``adj_ptr, adj_idx``: its edges (see ``GraspGeometry``). Scratch, written: ``rows``
    (m, 3) and ``heights`` (m,) of at least ``ceil(pi / step) + 1`` steps, ``known`` (3,)
    int, ``M`` (3, 3), ``axis`` (3,) (nothing is allocated: the grid search calls this
    for its goal cells).
    Returns (code, angle): code 0 ok, 1 tilt, 2 table, 3 workspace height.
    """
    angle = _relative_axis_angle_into(R_a, R_f, M, axis)
    n = max(1, int(math.ceil(angle / step - 1e-9)))
    known[0] = 0
    known[1] = 0
    known[2] = 0
    code = _roll_code(
        R_a, axis, angle, n, F_f, hull, adj_ptr, adj_idx, center, rows, heights, known, corners, cos_tilt,
        clearance, z_min, z_max, hausdorff,
    )  # fmt: skip
    return code, angle


@_njit_no_runtime
def _roll_rows(R_a, axis, angle, n, rows, filled, upto):
    """Rows ``filled .. upto`` of the roll's table: ``rows[k]`` is the third row of
    ``Rot(axis, angle k / n) @ R_a`` (the world z of object-frame directions at step k).
    Returns the new count of known rows."""
    ax, ay, az = axis[0], axis[1], axis[2]
    for k in range(filled, upto + 1):
        ang = angle * k / n
        cs = math.cos(ang)
        sn = math.sin(ang)
        tt = 1.0 - cs
        k0 = az * ax * tt - ay * sn
        k1 = az * ay * tt + ax * sn
        k2 = cs + az * az * tt
        for c in range(3):
            rows[k, c] = k0 * R_a[0, c] + k1 * R_a[1, c] + k2 * R_a[2, c]
    return max(filled, upto + 1)


@_njit_no_runtime
def _roll_heights(rows, center, hull, adj_ptr, adj_idx, heights, known, upto):
    """Steps ``known[1] .. upto`` of the roll's ``heights``: the gripper origin's height
    with P^ resting on the table, from the rows of :func:`_roll_rows` (known up to
    ``upto``). Each step's lowest vertex is found by descent along the edges from the
    last step's, kept in ``known[2]``: on a convex polytope a vertex with no lower
    neighbour is lowest (over every vertex when ``adj_ptr`` is empty)."""
    u = known[2]
    for k in range(known[1], upto + 1):
        r0, r1, r2 = rows[k, 0], rows[k, 1], rows[k, 2]
        zc = r0 * center[0] + r1 * center[1] + r2 * center[2]
        if adj_ptr.shape[0] == 0:
            fu = _INF
            for v in range(hull.shape[0]):
                zv = r0 * hull[v, 0] + r1 * hull[v, 1] + r2 * hull[v, 2]
                if zv < fu:
                    fu = zv
                    u = v
        else:
            fu = r0 * hull[u, 0] + r1 * hull[u, 1] + r2 * hull[u, 2]
            while True:
                nxt = -1
                for e in range(adj_ptr[u], adj_ptr[u + 1]):
                    w = adj_idx[e]
                    fw = r0 * hull[w, 0] + r1 * hull[w, 1] + r2 * hull[w, 2]
                    if fw < fu:
                        fu = fw
                        nxt = w
                if nxt < 0:
                    break
                u = nxt
        heights[k] = zc - fu
    known[1] = max(known[1], upto + 1)
    known[2] = u


@_njit_no_runtime
def _roll_code(
    R_a,
    axis,
    angle,
    n,
    F_f,
    hull,
    adj_ptr,
    adj_idx,
    center,
    rows,
    heights,
    known,
    corners,
    cos_tilt,
    clearance,
    z_min,
    z_max,
    hausdorff,
):
    """:func:`rolling_feasible` on the roll ``Rot(axis, angle k / n) @ R_a``, k = 0..n.

    What depends on the object's roll only, not on the gripper, is computed once, the
    first time a step needs it, and kept for the other gripper angles tried on the same
    roll: the step's rotation row (``rows``, of :func:`_roll_rows`) and the gripper
    origin's height with P^ resting on the table (``heights``). ``known`` (3,) counts
    the steps of each that are known, and holds the last step's lowest vertex (updated).
    Returns the code: 0 ok, 1 tilt, 2 table, 3 workspace height.
    """
    for pass_ in range(2):  # tilt first: no geometry needed, and the usual failure
        for k in range(n + 1):
            if k >= known[0]:  # a few steps at a time: each call costs more than a step
                known[0] = _roll_rows(R_a, axis, angle, n, rows, known[0], min(n, k + _BLOCK - 1))
            gz0 = rows[k, 0] * F_f[0, 0] + rows[k, 1] * F_f[1, 0] + rows[k, 2] * F_f[2, 0]
            gz1 = rows[k, 0] * F_f[0, 1] + rows[k, 1] * F_f[1, 1] + rows[k, 2] * F_f[2, 1]
            gz2 = rows[k, 0] * F_f[0, 2] + rows[k, 1] * F_f[1, 2] + rows[k, 2] * F_f[2, 2]
            if pass_ == 0:
                if -gz2 < cos_tilt - 1e-12:
                    return 1
                continue
            if k >= known[1]:  # k == known[1]: the steps are visited in order
                _roll_heights(rows, center, hull, adj_ptr, adj_idx, heights, known, min(n, k + _BLOCK - 1))
            h = heights[k]
            low = _INF
            for q in range(corners.shape[0]):
                zz = gz0 * corners[q, 0] + gz1 * corners[q, 1] + gz2 * corners[q, 2]
                if zz < low:
                    low = zz
            if h + low < clearance - 1e-12:
                return 2
            if h < z_min - 1e-12 or h + hausdorff > z_max + 1e-12:
                return 3
    return 0


@njit(cache=True, inline="always")
def _rotation_angle_at(R_all, j, R_b):
    """The angle of :func:`relative_axis_angle` of ``R_all[j]`` and ``R_b`` alone, the
    same arithmetic without its arrays (the trace of ``R_b @ R_all[j].T``; the rotation
    read in place: a view of it would cost reference counts)."""
    tr = 0.0
    for i in range(3):
        d = R_b[i, 0] * R_all[j, i, 0] + R_b[i, 1] * R_all[j, i, 1] + R_b[i, 2] * R_all[j, i, 2]
        tr = d if i == 0 else tr + d
    return math.acos(min(1.0, max(-1.0, (tr - 1.0) / 2.0)))


@njit(cache=True)
def _roll_cosine(n_axis, R_s, R_f, goal_set):
    """The cosine of stage 2's roll from column phi (object turned by phi about ``n_axis``
    from ``R_s``) as ``k0 + rho cos(phi - phi0)``: returns ``(k0, rho, phi0)`` (radians).

    Single goal: the roll's angle is that of ``R_f Rs^T Rot(n, phi)^T``, whose trace is
    ``n.A.n + (tr A - n.A.n) cos phi + tr([n]x A) sin phi`` with ``A = R_s R_f^T``. Goal
    set (a placement at the yaw nearest the column): the least roll to any yaw of it is
    the angle between the object's up vectors, ``e_z . Rot(n, phi) w`` with
    ``w = R_s R_f^T e_z``.
    """
    n0, n1, n2 = n_axis[0], n_axis[1], n_axis[2]
    if goal_set:
        w0 = R_s[0, 0] * R_f[2, 0] + R_s[0, 1] * R_f[2, 1] + R_s[0, 2] * R_f[2, 2]
        w1 = R_s[1, 0] * R_f[2, 0] + R_s[1, 1] * R_f[2, 1] + R_s[1, 2] * R_f[2, 2]
        w2 = R_s[2, 0] * R_f[2, 0] + R_s[2, 1] * R_f[2, 1] + R_s[2, 2] * R_f[2, 2]
        nw = n0 * w0 + n1 * w1 + n2 * w2
        k0 = n2 * nw
        k1 = w2 - n2 * nw
        k2 = n0 * w1 - n1 * w0
    else:
        A = np.empty((3, 3))
        _matmul3_bt(R_s, R_f, A)
        tr = A[0, 0] + A[1, 1] + A[2, 2]
        nAn = 0.0
        for a in range(3):
            nAn += n_axis[a] * (A[a, 0] * n0 + A[a, 1] * n1 + A[a, 2] * n2)
        sk = n0 * (A[1, 2] - A[2, 1]) + n1 * (A[2, 0] - A[0, 2]) + n2 * (A[0, 1] - A[1, 0])
        k0 = (nAn - 1.0) / 2.0
        k1 = (tr - nAn) / 2.0
        k2 = sk / 2.0
    return k0, math.sqrt(k1 * k1 + k2 * k2), math.atan2(k2, k1)


@njit(cache=True, inline="always")
def _roll_floor(j, d, J1, k0, rho, phi0):
    """A lower bound (degrees) of stage 2's roll from every column ``j .. J1 - 1`` of a
    search in direction ``d`` (see :func:`_roll_cosine`): the largest cosine over the
    object angles they span, less a margin for rounding (1e-4 degrees; a cosine within
    1e-15 of 1 gives an angle within 3e-6 degrees)."""
    lo = (j if d > 0 else -(J1 - 1)) * math.pi / 180.0
    hi = ((J1 - 1) if d > 0 else -j) * math.pi / 180.0
    two_pi = 2.0 * math.pi
    k = math.ceil((lo - phi0) / two_pi)
    if hi - lo >= two_pi or phi0 + k * two_pi <= hi:
        best = 1.0
    else:
        best = max(math.cos(lo - phi0), math.cos(hi - phi0))
    c = min(1.0, max(-1.0, k0 + rho * best))
    return max(0.0, math.acos(c) * 180.0 / math.pi - 1e-4)


@_njit_no_runtime
def _floor_to_go(d, J1, k0, rho, phi0, pre_basic, out):
    """``out[j]`` (J1,): a lower bound (whole degrees) of what a path through a column
    ``j' >= j`` adds to the least cost of column ``j``, for a search in direction ``d``
    whose columns' ``basic`` is known beforehand (``pre_basic`` (360,), see
    :func:`_fill_columns`).

    Entering a column that is not a pivot column after a pivot column is a roll, which
    turns the gripper a degree with the object: every cell's cost grows by one. A column
    is a pivot column only where ``basic`` holds, so each ``m`` with ``basic[m - 1]`` and
    ``basic[m]`` not both true adds at least a degree. Stage 2's roll from column ``j'``
    is at least the angle of :func:`_roll_cosine` there less 1e-4 degrees for rounding
    (as :func:`_roll_floor`), taken in whole degrees (``_ROLL_COS``). So ``out[j] =
    min(roll(j), inc(j + 1) + out[j + 1])``: within a degree of :func:`_roll_floor` where
    the least roll is near, and far above it where many columns must be rolled through
    first. The roll changes by at most a degree from column to column, so its whole
    degrees are followed from the last column's with a step or two, with no ``acos``."""
    cp, sp = math.cos(phi0), math.sin(phi0)
    k = -1
    ahead = 0.0
    for j in range(J1 - 1, -1, -1):
        if j < _COL_COS.shape[0]:
            c_j, s_j = _COL_COS[j], d * _COL_SIN[j]
        else:
            c_j, s_j = math.cos(d * j * math.pi / 180.0), math.sin(d * j * math.pi / 180.0)
        cosine = k0 + rho * (c_j * cp + s_j * sp)  # k0 + rho cos(d j - phi0)
        if k < 0:  # the last column: from acos, then made exact by the steps below
            k = int(max(0.0, min(180.0, math.acos(min(1.0, max(-1.0, cosine))) * 180.0 / math.pi)))
        while k < 180 and _ROLL_COS[k + 1] >= cosine:
            k += 1
        while k > 0 and _ROLL_COS[k] < cosine:
            k -= 1
        roll = float(k)
        if j < J1 - 1 and not (pre_basic[(d * j) % 360] and pre_basic[(d * (j + 1)) % 360]):
            ahead += 1.0  # entering column j + 1 is a roll
        if j == J1 - 1 or roll < ahead:
            ahead = roll
        out[j] = ahead


@njit(cache=True)
def yaw_towards(R_v, R_ref):
    """``Rz(y) @ R_v`` for the yaw y that brings it closest to R_ref."""
    M = np.empty((3, 3))
    _matmul3_bt(R_v, R_ref, M)
    y = math.atan2(M[0, 1] - M[1, 0], M[0, 0] + M[1, 1])
    c = math.cos(y)
    s = math.sin(y)
    Rz = np.zeros((3, 3))
    Rz[0, 0] = c
    Rz[0, 1] = -s
    Rz[1, 0] = s
    Rz[1, 1] = c
    Rz[2, 2] = 1.0
    out = np.empty((3, 3))
    _matmul3(Rz, R_v, out)
    return out


@_njit_no_runtime
def _roll_to_yaw(R_f, Rj, M, R_t, axis_t):
    """``R_t = yaw_towards(R_f, Rj)`` and ``axis_t, angle = relative_axis_angle(Rj, R_t)``
    into the given arrays (``M``: scratch), the same arithmetic without allocating;
    returns the angle."""
    _matmul3_bt(R_f, Rj, M)
    y = math.atan2(M[0, 1] - M[1, 0], M[0, 0] + M[1, 1])
    c = math.cos(y)
    s = math.sin(y)
    for k in range(3):  # Rz(y) @ R_f, as _matmul3 of the full Rz: the same sums
        R_t[0, k] = c * R_f[0, k] + -s * R_f[1, k] + 0.0 * R_f[2, k]
        R_t[1, k] = s * R_f[0, k] + c * R_f[1, k] + 0.0 * R_f[2, k]
        R_t[2, k] = 0.0 * R_f[0, k] + 0.0 * R_f[1, k] + 1.0 * R_f[2, k]
    return _relative_axis_angle_into(Rj, R_t, M, axis_t)


@_njit_no_runtime
def _frame(theta_deg, x_obj, ref, side, out):
    """Gripper-to-object rotation at relative angle ``theta_deg`` (columns x, y, z)."""
    t = theta_deg * math.pi / 180.0
    c = math.cos(t)
    s = math.sin(t)
    for r in range(3):
        out[r, 2] = c * ref[r] + s * side[r]
        out[r, 0] = x_obj[r]
    # y = z x x
    out[0, 1] = out[1, 2] * out[2, 0] - out[2, 2] * out[1, 0]
    out[1, 1] = out[2, 2] * out[0, 0] - out[0, 2] * out[2, 0]
    out[2, 1] = out[0, 2] * out[1, 0] - out[1, 2] * out[0, 0]


@_njit_no_runtime
def _fill_columns(
    j_lo,
    j_hi,
    d,
    n_axis,
    R_s,
    P_hat,
    edges,
    hausdorff,
    robust,
    gravity_ok,
    plane_x,
    center,
    com,
    com_margin,
    grasp_margin,
    lever_margin,
    max_force,
    plane_y,
    dz_plane,
    max_turn,
    tie,
    band,
    low_off,
    free_table,
    goal_lookup,
    base,
    row_lo,
    clearance,
    z_min,
    z_max,
    R_col,
    basic,
    tneed,
    feasible,
    goal_cells,
    zs,
    xs,
    ys,
    adj_ptr,
    adj_idx,
    heights,
    pre_h,
    pre_basic,
    pre_tneed,
):
    """Compute columns ``j_lo .. j_hi - 1`` of the grid on demand: object rotation,
    stability, usable cells. Several columns per call (a block is vectorised better).

    ``free_table, goal_lookup`` (720,): the grasp's tables of 360 relative angles, twice
    over, so that a column's rows never wrap around.

    ``basic[j]``: condition (3) with its margins, the lever margin and the normal-force
    bound (``mechanics.stable_pivot`` without the height error). ``tneed[j]``: the turn
    (radians) by which the axis height error turns the object here, for the nearest
    contact and the highest axis (``mechanics.absorbs_height_error``): inf where the
    error would carry the contact under the axis, 0 without an error. ``zs, xs, ys``
    (nv,): scratch for the vertices' world z and pivot-plane coordinates; ``adj_ptr,
    adj_idx``: the edges of P^ by vertex (see ``GraspGeometry``; empty: use ``edges``).
    ``heights[j]`` (J+1,): the gripper origin's height above the table, written.

    ``pre_h, pre_basic, pre_tneed`` (360,): the columns' height, ``basic`` and ``tneed``
    made beforehand for the object turned by 0 .. 359 degrees from a start of the same
    up vector (a placement at another yaw: none of them depends on the yaw), read
    instead of computed; (0,) to compute them here.
    """
    # No array is made per column: the rotation is kept in scalars, the rows are made for
    # the whole block at the end.
    given = pre_h.shape[0] > 0
    px0, px1, px2 = plane_x[0], plane_x[1], plane_x[2]
    py0, py1, py2 = plane_y[0], plane_y[1], plane_y[2]
    x, y, z = n_axis[0], n_axis[1], n_axis[2]
    s00, s01, s02 = R_s[0, 0], R_s[0, 1], R_s[0, 2]
    s10, s11, s12 = R_s[1, 0], R_s[1, 1], R_s[1, 2]
    s20, s21, s22 = R_s[2, 0], R_s[2, 1], R_s[2, 2]
    nv = P_hat.shape[0]
    for j in range(j_lo, j_hi):
        # R_col[j] = Rot(n_axis, d j degrees) @ R_s: _rotate_axis_angle's and _matmul3's
        # arithmetic, term for term.
        if j < _COL_COS.shape[0]:
            c = _COL_COS[j]
            sn = d * _COL_SIN[j]
        else:
            angle = d * j * math.pi / 180.0
            c = math.cos(angle)
            sn = math.sin(angle)
        t = 1.0 - c
        a00, a01, a02 = c + x * x * t, x * y * t - z * sn, x * z * t + y * sn
        a10, a11, a12 = y * x * t + z * sn, c + y * y * t, y * z * t - x * sn
        a20, a21, a22 = z * x * t - y * sn, z * y * t + x * sn, c + z * z * t
        r00 = a00 * s00 + a01 * s10 + a02 * s20
        r01 = a00 * s01 + a01 * s11 + a02 * s21
        r02 = a00 * s02 + a01 * s12 + a02 * s22
        r10 = a10 * s00 + a11 * s10 + a12 * s20
        r11 = a10 * s01 + a11 * s11 + a12 * s21
        r12 = a10 * s02 + a11 * s12 + a12 * s22
        r20 = a20 * s00 + a21 * s10 + a22 * s20
        r21 = a20 * s01 + a21 * s11 + a22 * s21
        r22 = a20 * s02 + a21 * s12 + a22 * s22
        R_col[j, 0, 0], R_col[j, 0, 1], R_col[j, 0, 2] = r00, r01, r02
        R_col[j, 1, 0], R_col[j, 1, 1], R_col[j, 1, 2] = r10, r11, r12
        R_col[j, 2, 0], R_col[j, 2, 1], R_col[j, 2, 2] = r20, r21, r22
        if given:
            a = (d * j) % 360
            heights[j] = pre_h[a]
            basic[j] = pre_basic[a]
            tneed[j] = pre_tneed[a]
            continue
        # Height of the gripper origin with the object (P^) resting on z = 0; the vertices'
        # world z and (for the stability test) pivot-plane coordinates, in one pass.
        zc = r20 * center[0] + r21 * center[1] + r22 * center[2]
        zmin = _INF
        for v in range(nv):
            w2 = r20 * P_hat[v, 0] + r21 * P_hat[v, 1] + r22 * P_hat[v, 2]
            zs[v] = w2
            if w2 < zmin:
                zmin = w2
        h = zc - zmin
        heights[j] = h
        # Bottom level: robust Theorem 1 against the contact set of Theorem 3.
        st = False
        t_need = 0.0
        if gravity_ok:
            # The contact set of mechanics.contact_sets: the slice of P^ below zmin + d_H
            # + tie (vertices and edge crossings), grown by d_H; non-robust: the vertices
            # within tie of the lowest.
            level = zmin + (hausdorff if robust else 0.0) + tie + 1e-12 * (1.0 + abs(zmin))
            r = hausdorff if robust else 0.0
            x_lo = _INF
            x_hi = -_INF
            y_lo = _INF
            # Pivot-plane coordinates of the vertices below the level and of their
            # neighbours (the ends of the crossing edges): the others are not needed.
            for v in range(nv):
                if zs[v] <= level:
                    w0 = r00 * P_hat[v, 0] + r01 * P_hat[v, 1] + r02 * P_hat[v, 2]
                    w1 = r10 * P_hat[v, 0] + r11 * P_hat[v, 1] + r12 * P_hat[v, 2]
                    xs[v] = px0 * w0 + px1 * w1 + px2 * zs[v]
                    ys[v] = py0 * w0 + py1 * w1 + py2 * zs[v]
                    x_lo = min(x_lo, xs[v])
                    x_hi = max(x_hi, xs[v])
                    y_lo = min(y_lo, ys[v])
                    if robust and adj_ptr.shape[0] > 0:
                        for e in range(adj_ptr[v], adj_ptr[v + 1]):
                            w = adj_idx[e]
                            if zs[w] > level:
                                w0 = r00 * P_hat[w, 0] + r01 * P_hat[w, 1] + r02 * P_hat[w, 2]
                                w1 = r10 * P_hat[w, 0] + r11 * P_hat[w, 1] + r12 * P_hat[w, 2]
                                xs[w] = px0 * w0 + px1 * w1 + px2 * zs[w]
                                ys[w] = py0 * w0 + py1 * w1 + py2 * zs[w]
            if robust and adj_ptr.shape[0] == 0:  # every vertex may end a crossing edge
                for v in range(nv):
                    if zs[v] > level:
                        w0 = r00 * P_hat[v, 0] + r01 * P_hat[v, 1] + r02 * P_hat[v, 2]
                        w1 = r10 * P_hat[v, 0] + r11 * P_hat[v, 1] + r12 * P_hat[v, 2]
                        xs[v] = px0 * w0 + px1 * w1 + px2 * zs[v]
                        ys[v] = py0 * w0 + py1 * w1 + py2 * zs[v]
            if robust and adj_ptr.shape[0] > 0:
                # The edges crossing the level, each from its one endpoint below it (the
                # few bottom vertices' lists, not every edge), ends ordered as in ``edges``.
                for v in range(nv):
                    if zs[v] > level:
                        continue
                    for e in range(adj_ptr[v], adj_ptr[v + 1]):
                        w = adj_idx[e]
                        if zs[w] <= level:
                            continue
                        p0 = min(v, w)
                        p1 = max(v, w)
                        f = (level - zs[p0]) / (zs[p1] - zs[p0])
                        xc = xs[p0] + f * (xs[p1] - xs[p0])
                        x_lo = min(x_lo, xc)
                        x_hi = max(x_hi, xc)
                        y_lo = min(y_lo, ys[p0] + f * (ys[p1] - ys[p0]))
            elif robust:
                for e in range(edges.shape[0]):
                    p0 = edges[e, 0]
                    p1 = edges[e, 1]
                    if (zs[p0] <= level) != (zs[p1] <= level):
                        f = (level - zs[p0]) / (zs[p1] - zs[p0])
                        xc = xs[p0] + f * (xs[p1] - xs[p0])
                        x_lo = min(x_lo, xc)
                        x_hi = max(x_hi, xc)
                        y_lo = min(y_lo, ys[p0] + f * (ys[p1] - ys[p0]))
            x_lo -= r
            x_hi += r
            y_lo -= r
            # The grasp centre and the centre of mass in the pivot plane (sums in the
            # order of a loop over the world axes from 0.0).
            q0 = r00 * center[0] + r01 * center[1] + r02 * center[2]
            q1 = r10 * center[0] + r11 * center[1] + r12 * center[2]
            q2 = r20 * center[0] + r21 * center[1] + r22 * center[2]
            q_x = ((0.0 + px0 * q0) + px1 * q1) + px2 * q2
            q_y = ((0.0 + py0 * q0) + py1 * q1) + py2 * q2
            c_x = (
                (0.0 + px0 * (r00 * com[0] + r01 * com[1] + r02 * com[2]))
                + px1 * (r10 * com[0] + r11 * com[1] + r12 * com[2])
            ) + px2 * (r20 * com[0] + r21 * com[1] + r22 * com[2])
            # mechanics.stable_pivot: condition (3) with margins, a lever of at least
            # lever_margin and a table normal force of at most max_force weights.
            lever_r = (q_x - grasp_margin) - x_hi
            lever_l = x_lo - (q_x + grasp_margin)
            st = (
                q_x - grasp_margin > c_x + com_margin
                and lever_r > lever_margin
                and lever_r * max_force >= (q_x + grasp_margin) - (c_x - com_margin)
            ) or (
                q_x + grasp_margin < c_x - com_margin
                and lever_l > lever_margin
                and lever_l * max_force >= (c_x + com_margin) - (q_x - grasp_margin)
            )
            if st and dz_plane > 0.0:
                # The turn t that lowers the nearest contact by dz on its circle about Q:
                # L sin t + h cos t = dz + h, i.e. r sin(t + a) = dz + h with r = |O - Q|
                # and a = atan2(h, L); none when dz + h > r (the contact would pass under
                # the axis).
                lever = lever_r if q_x - grasp_margin > c_x + com_margin else lever_l
                hh = max((q_y + grasp_margin) - y_lo, 0.0)
                rr = math.sqrt(lever * lever + hh * hh)
                if dz_plane + hh > rr:
                    t_need = _INF
                else:
                    t_need = math.asin((dz_plane + hh) / rr) - math.atan2(hh, lever)
        basic[j] = st
        tneed[j] = t_need if st else _INF
    _feasible_rows(j_lo, j_hi, heights, d, band, low_off, free_table, goal_lookup, base, row_lo,
                   clearance, z_min, z_max, hausdorff, feasible, goal_cells)  # fmt: skip


@_njit_no_runtime
def _feasible_rows(
    j_lo, j_hi, heights, d, band, low_off, free_table, goal_lookup, base, row_lo, clearance, z_min, z_max,
    hausdorff, feasible, goal_cells,
):  # fmt: skip
    """Columns ``j_lo .. j_hi - 1``'s usable cells (and goal cells) from their gripper
    heights ``heights[j]``: within the workspace height, the tilt band, clear of the
    table and of the object."""
    goal_set = goal_cells.shape[0] > 0
    nr = feasible.shape[1]
    thr = clearance - 1e-12
    for j in range(j_lo, j_hi):
        h = heights[j]
        if not (h >= z_min - 1e-12 and h + hausdorff <= z_max + 1e-12):
            for i in range(nr):
                feasible[j, i] = False
            if goal_set:
                for i in range(nr):
                    goal_cells[j, i] = False
            continue
        # The tables' entry of row 0, then one per row: the tables are given twice over
        # (720,), so that the rows never wrap around; no branch in the loop.
        k = (base + (row_lo - 180) - d * j) % 360
        if goal_set:
            for i in range(nr):
                ok = band[i] & (h + low_off[i] >= thr) & free_table[k + i]
                feasible[j, i] = ok
                goal_cells[j, i] = ok & goal_lookup[k + i]
        else:
            for i in range(nr):
                feasible[j, i] = band[i] & (h + low_off[i] >= thr) & free_table[k + i]


@njit(cache=True, inline="always")
def _swing_ok(j, basic, tneed, max_turn, max_swing):
    """Whether column j may be pivoted through: the height error turns the object by at
    most ``max_turn`` there, or by at most ``max_swing`` with every column within that
    turn stable (basic). Columns are one degree apart; beyond the grid counts as not
    stable. (Within ``max_turn`` no neighbour is asked for, as in the one-level rule
    that the replay validated.)"""
    J1 = basic.shape[0]
    if not basic[j] or tneed[j] > max_swing:
        return False
    if tneed[j] <= max_turn:
        return True
    k = int(math.ceil(tneed[j] * 180.0 / math.pi - 1e-9))
    if j + k >= J1:
        return False
    for m in range(max(0, j - k), j + k + 1):
        if not basic[m]:
            return False
    return True


@_njit_no_runtime
def _release_code(
    Rj,
    axis_t,
    angle_t,
    n_t,
    theta,
    x_obj,
    ref,
    side,
    F,
    hull,
    adj_ptr,
    adj_idx,
    center,
    rows_t,
    heights,
    known,
    a_t,
    b_t,
    corners,
    cos_tilt,
    clearance,
    z_min,
    z_max,
    hausdorff,
):
    """The stage-2 code (0 ok, 1 tilt, 2 table, 3 workspace height) of releasing at
    relative angle ``theta`` (degrees) after the roll ``Rot(axis_t, angle_t k / n_t) @
    Rj``, k = 0..n_t, of a goal-set column. Along the roll the gripper's -z_world is
    a(t) cos(theta) + b(t) sin(theta): one table per column (made with the roll's rows
    when first needed, ``known[0] == 0``) settles the tilt before the full check."""
    if known[0] == 0:
        known[0] = _roll_rows(Rj, axis_t, angle_t, n_t, rows_t, 0, n_t)
        for k in range(n_t + 1):
            a_t[k] = rows_t[k, 0] * ref[0] + rows_t[k, 1] * ref[1] + rows_t[k, 2] * ref[2]
            b_t[k] = rows_t[k, 0] * side[0] + rows_t[k, 1] * side[1] + rows_t[k, 2] * side[2]
    ct = math.cos(theta * math.pi / 180.0)
    st = math.sin(theta * math.pi / 180.0)
    for k in range(n_t + 1):
        if -(a_t[k] * ct + b_t[k] * st) < cos_tilt - 1e-12:
            return 1
    _frame(theta, x_obj, ref, side, F)
    return _roll_code(
        Rj,
        axis_t,
        angle_t,
        n_t,
        F,
        hull,
        adj_ptr,
        adj_idx,
        center,
        rows_t,
        heights,
        known,
        corners,
        cos_tilt,
        clearance,
        z_min,
        z_max,
        hausdorff,
    )


@_njit_no_runtime
def _settle(
    pending, n_heap, best, limit, R_goal, goal_set, R_col, R_f, F_f, known, step, row0, hull, adj_ptr,
    adj_idx, hausdorff, corners, center, cos_tilt, clearance, z_min, z_max, x_obj, ref, side, F, rows_t,
    heights, a_t, b_t, scratch, M_t, R_t, axis_t, failed
):  # fmt: skip
    """Check the goal cells set aside (rows of ``pending``: column, row, total cost, angle,
    the order met; in the order met) that cost less than ``best`` and at most ``limit``,
    cheapest first, in the order they were met among equal costs, until one checks out:
    it is the best of them, as it would have been had each been checked when met. The
    arguments after ``row0`` are those of :func:`rolling_feasible` and
    :func:`_release_code`, and scratch: ``scratch`` (twice the rows of ``pending``,) int,
    whose first ``n_heap`` entries are the heap of the cells set aside (cheapest on top:
    :func:`_heap_push`), then room for an order; ``M_t``, ``R_t`` (3, 3), ``axis_t`` (3,);
    ``failed`` (4,): the last cell that failed its check in the order the cells are met
    in a search that checks each when met (column, cost, order met, its code: see
    :func:`_note_failure`). Compiled without numba's runtime, as its callers and callees
    are: it makes no array.

    Returns (best, j, r, goal_psi, n_heap, least): j = -1 when none beat ``best``; with a
    goal set, ``R_goal`` (3, 3) is then overwritten with the placement turned to the
    path's yaw; the cells left on the heap (none once one checks out: the others cost as
    much or more) and the least cost among them (inf: none). (Only numbers are returned.)
    """
    col = -1
    angle_t = 0.0
    n_t = 1
    room = pending.shape[0]
    heap = scratch[:room]
    order = scratch[room:]  # the candidates left, by column, once sorted
    tried = 0
    n_order = -1  # not sorted yet
    at = 0
    win = -1  # the best candidate that checked out, once checked by column
    while True:
        # The candidates cheapest first (the first that checks out is the best), from the
        # heap: a settle usually ends at its first or second. With a goal set, after a
        # few that failed (a search with no path may set thousands aside, all failing),
        # those left are checked column by column instead, each column cheapest first,
        # skipping any that cannot beat the best found: the same best, and one stage-2
        # roll per column (in order of cost a column's roll would be made again for nearly
        # every candidate; a single goal has one candidate per column).
        q = -1
        if tried < _SCANS or not goal_set:
            if n_heap == 0:
                break
            if pending[heap[0], 2] >= best:  # none left below best
                n_heap = 0
                break
            if pending[heap[0], 2] > limit:  # none due yet
                break
            q, n_heap = _heap_pop(heap, n_heap, pending)
        else:
            if n_order < 0:
                n_order = 0
                while n_heap > 0 and pending[heap[0], 2] < best and pending[heap[0], 2] <= limit:
                    order[n_order], n_heap = _heap_pop(heap, n_heap, pending)
                    n_order += 1
                if n_heap > 0 and pending[heap[0], 2] >= best:
                    n_heap = 0
                _sort_by_column(order, n_order, pending)
            while at < n_order:
                p = order[at]
                at += 1
                if win < 0 or _cheaper(p, win, pending):
                    q = p
                    break
            if q < 0:
                break
        tried += 1
        j = int(pending[q, 0])
        if not goal_set:
            code, _ = rolling_feasible(
                R_col[j], R_f, F_f, hull, adj_ptr, adj_idx, hausdorff, corners, center, cos_tilt, clearance,
                z_min, z_max, step, rows_t, heights, known, M_t, axis_t,
            )  # fmt: skip
        else:
            if j != col:  # the column's roll, as the sweep made it
                col = j
                angle_t = _roll_to_yaw(R_f, R_col[j], M_t, R_t, axis_t)  # as yaw_towards, relative_axis_angle
                n_t = max(1, int(math.ceil(angle_t / step - 1e-9)))
                known[0] = 0
                known[1] = 0
            code = _release_code(
                R_col[j], axis_t, angle_t, n_t, pending[q, 3], x_obj, ref, side, F, hull, adj_ptr, adj_idx,
                center, rows_t, heights, known, a_t, b_t, corners, cos_tilt, clearance, z_min, z_max,
                hausdorff,
            )  # fmt: skip
        if code != 0:
            _note_failure(failed, pending, q, code)
            continue
        if goal_set:
            for u in range(3):  # R_goal[:, :] = R_t (a slice's copy needs the runtime)
                for w in range(3):
                    R_goal[u, w] = R_t[u, w]
        win = q
        if n_order < 0:  # found cheapest first: the best
            break
    if win >= 0:
        r = int(pending[win, 1])
        psi = float(r - row0) if goal_set else pending[win, 3]
        return pending[win, 2], int(pending[win, 0]), r, psi, 0, _INF
    return best, -1, -1, 0.0, n_heap, pending[heap[0], 2] if n_heap > 0 else _INF


@njit(cache=True, inline="always")
def _heap_push(heap, n, row, pending):
    """Put row ``row`` of ``pending`` on the heap ``heap[:n]`` (cheapest on top: by cost,
    then row, :func:`_cheaper`); returns its new size."""
    i = n
    heap[i] = row
    while i > 0:
        parent = (i - 1) // 2
        if not _cheaper(heap[i], heap[parent], pending):
            break
        heap[i], heap[parent] = heap[parent], heap[i]
        i = parent
    return n + 1


@njit(cache=True, inline="always")
def _heap_pop(heap, n, pending):
    """Take the top of the heap ``heap[:n]`` (see :func:`_heap_push`): ``(row, new size)``."""
    top = heap[0]
    n -= 1
    heap[0] = heap[n]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and _cheaper(heap[c + 1], heap[c], pending):
            c += 1
        if not _cheaper(heap[c], heap[i], pending):
            break
        heap[i], heap[c] = heap[c], heap[i]
        i = c
    return top, n


@_njit_no_runtime
def _sort_by_column(order, n, pending):
    """Sort ``order[:n]`` (rows of ``pending``) by column, cost, then row, in place: a heap
    sort (no array made; the rows are distinct, so the order is total)."""
    for start in range(n // 2 - 1, -1, -1):
        _sift_down_by_column(order, start, n, pending)
    for end in range(n - 1, 0, -1):
        order[0], order[end] = order[end], order[0]
        _sift_down_by_column(order, 0, end, pending)


@njit(cache=True, inline="always")
def _cheaper(a, b, pending):
    """Whether goal cell ``pending[a]`` comes before ``pending[b]`` cheapest first: by
    cost, then the order met (its row)."""
    ca, cb = pending[a, 2], pending[b, 2]
    return ca < cb or (ca == cb and a < b)


@njit(cache=True, inline="always")
def _column_before(a, b, pending):
    """Whether ``pending[a]`` comes before ``pending[b]`` column by column: by column,
    then cheapest first."""
    ja, jb = pending[a, 0], pending[b, 0]
    return ja < jb or (ja == jb and _cheaper(a, b, pending))


@_njit_no_runtime
def _sift_down_by_column(order, root, n, pending):
    """The heap step of :func:`_sort_by_column` (a max-heap of ``order[:n]``)."""
    while True:
        child = 2 * root + 1
        if child >= n:
            return
        if child + 1 < n and _column_before(order[child], order[child + 1], pending):
            child += 1
        if _column_before(order[root], order[child], pending):
            order[root], order[child] = order[child], order[root]
            root = child
        else:
            return


@njit(cache=True, inline="always")
def _note_failure(failed, pending, q, code):
    """Keep the goal cell ``pending[q]`` in ``failed`` (see :func:`_settle`) when it comes
    later than the one kept in the order a search checking each cell when met would
    check them: by column, then (a goal set's column, cheapest first) cost, then the
    order met."""
    j, cost, met = pending[q, 0], pending[q, 2], pending[q, 4]
    if j > failed[0] or (j == failed[0] and (cost > failed[1] or (cost == failed[1] and met > failed[2]))):
        failed[0], failed[1], failed[2], failed[3] = j, cost, met, code


@_njit_no_runtime
def _settle_full(
    pending, n_heap, best, j_goal, r_goal, goal_psi, R_goal, goal_set, R_col, R_f, F_f, known, step, row0,
    hull, adj_ptr, adj_idx, hausdorff, corners, center, cos_tilt, clearance, z_min, z_max, x_obj, ref, side,
    F, rows_t, heights, a_t, b_t, settle_t, M_t, R_t, axis_t, failed,
):  # fmt: skip
    """:func:`_settle` of a full ``pending``, at any cost (a safety net: its room is more
    than a sweep usually sets aside). The path is the same as had they been settled later
    with the rest: the later ones must then cost strictly less than the best of these, so
    among equal costs the first met still wins; only more cells may be checked. None is
    left."""
    b, jj, rr, psi, _, _ = _settle(
        pending, n_heap, best, _INF, R_goal, goal_set, R_col, R_f, F_f, known, step, row0, hull,
        adj_ptr, adj_idx, hausdorff, corners, center, cos_tilt, clearance, z_min, z_max, x_obj, ref, side, F,
        rows_t, heights, a_t, b_t, settle_t, M_t, R_t, axis_t, failed,
    )  # fmt: skip
    if jj >= 0:
        return b, jj, rr, psi
    return best, j_goal, r_goal, goal_psi


@njit(cache=True)
def grid_search(cells, geom, lim, start):
    """Least-gripper-rotation path on the grid, one direction of object rotation.

    The grid's columns (``R_col``, ``stable``, ``feasible``, ``goal_cells``) are
    filled on demand as the search reaches them (see :func:`_fill_columns`), so a
    search that ends early computes only what it visited.

    Parameters
    ----------
    cells : GridCells
    geom : GraspGeometry
    lim : GridLimits
    start : GridStart
        The records of :mod:`._gridrecords`; their fields are:

    feasible : (J+1, n) bool
        Usable cells; row i is the gripper turned by ``i - row0`` degrees about the
        grasp axis from the reference gripper orientation.
    stable : (J+1,) bool
        Pivoting is stable in the column.
    d : int
        Direction of object rotation, +1 or -1.
    sources : (n,) bool
        Rows of column 0 the path may start from (the start gripper angle, or every
        usable angle when the object starts in a placement).
    delta : float
        Single goal: final minus reference relative angle, degrees (goal_cells empty).
    exact_goal : bool
        Whether ``delta`` is a whole number of degrees.
    goal_cells : (J+1, n) bool
        Goal set: cells whose relative angle is usable in the goal placement (shape
        (0, 0) for the single goal).
    pre_h, pre_basic, pre_tneed : (360,) float, bool, float
        The columns' object-only part made beforehand (see :func:`start_columns`), or (0,).
    theta0 : float
        Relative angle of row ``row0`` in column 0, degrees; cell (j, i) has
        ``theta0 + (i - row0) - d j``.
    x_obj, ref, side : (3,) float
        The grasp's gripper x, and z at angle 0 and 90 degrees, object frame.
    R_col : (J+1, 3, 3) float
        Object rotation per column.
    R_f, F_f : (3, 3) float
        Final object rotation and, for the single goal, the final gripper-to-object rotation.
    hull, hausdorff, corners, center
        Simplified hull vertices (object frame) and its Hausdorff distance, gripper
        box corners (gripper frame), grasp centre (object frame).
    cos_tilt, clearance, z_min, z_max, step : float
    bound : float
        Only a path that costs less is taken (it prunes): the cost of a path known, or inf.
    row0 : int
    tie : float
        Height band of the contact set above the lowest point, metres (see
        ``mechanics.CONTACT_TIE_FRACTION``).
    max_force : float
        Largest table normal force while pivoting, object weights (inf: no bound).
    plane_y, dz_plane, max_turn
        In-plane up direction (3,), the axis height error in the plane (metres) and
        the largest turn that may absorb it (radians): ``mechanics.absorbs_height_error``.
    max_swing : float
        The largest turn (radians) the height error may cause while a pivot goes on;
        where a pivot ends the error must be within ``max_turn``.

    Returns
    -------
    best : float
        Total cost (gripper rotation, stage 2 included) or inf.
    j_goal, r_goal : int
    goal_psi : float
        Gripper angle (degrees from the reference) at the end of stage 1.
    pre, post : (J+1, n) float32
        Cost tables (before and after turning within columns), for backtracking; only
        the columns up to the last one searched are written.
    reached, stage2_code : int
        Goal cells met that might have beaten the best path (each set aside to be
        checked), and the stage-2 failure code of the last goal cell that failed, in the
        order a search checking each cell when met would check them (0: none).
    R_goal : (3, 3) float
        Goal set: the placement turned to the yaw the path rolls to.
    last : int
        The last column with a reachable cell (-1: none).
    """
    feasible, stable, goal_cells, R_col, sources, band, low_off, free_table, goal_lookup = cells[:9]
    pre_h, pre_basic, pre_tneed = cells[9:]
    (
        x_obj,
        ref,
        side,
        corners,
        center,
        hull,
        edges,
        com,
        n_axis,
        plane_x,
        plane_y,
        R_s,
        R_f,
        F_f,
        adj_ptr,
        adj_idx,
    ) = geom
    (
        cos_tilt,
        clearance,
        z_min,
        z_max,
        hausdorff,
        robust,
        gravity_ok,
        com_margin,
        grasp_margin,
        lever_margin,
        tie,
        max_force,
        dz_plane,
        max_turn,
        max_swing,
    ) = lim
    d, delta, exact_goal, theta0, step, bound, row0, base, row_lo = start

    J1, nr = feasible.shape
    basic = np.zeros(J1, dtype=np.bool_)
    tneed = np.full(J1, _INF)
    # Rows of the columns the search reaches are written whole (0 .. ``last``); the others
    # are never read, so not cleared (for a 361 x 80 grid that was a third of the time).
    # Costs are whole degrees (or inf) until stage 2, exact in float32: half the memory a
    # 361 x 150 grid's two tables take (0.43 MB instead of 0.87 per direction).
    pre = np.empty((J1, nr), dtype=np.float32)
    post = np.empty((J1, nr), dtype=np.float32)
    goal_set = goal_cells.shape[0] > 0
    best = bound
    c = np.full(nr, _INF)
    # What _fill_columns takes besides the records' fields: the grasp's tables twice
    # over, and scratch (the sweep makes no array: see _sweep_columns).
    free2 = np.concatenate((free_table, free_table))
    goal2 = np.concatenate((goal_lookup, goal_lookup))
    zs = np.empty(hull.shape[0])
    xs = np.empty(hull.shape[0])
    ys = np.empty(hull.shape[0])
    col_h = np.empty(J1)
    _fill_columns(
        0, min(J1, _BLOCK), d, n_axis, R_s, hull, edges, hausdorff, robust, gravity_ok, plane_x, center, com,
        com_margin, grasp_margin, lever_margin, max_force, plane_y, dz_plane, max_turn, tie, band, low_off,
        free2, goal2, base, row_lo, clearance, z_min, z_max, R_col, basic, tneed, feasible, goal_cells, zs,
        xs, ys, adj_ptr, adj_idx, col_h, pre_h, pre_basic, pre_tneed,
    )  # fmt: skip
    filled = min(J1, _BLOCK)  # columns 0 .. filled - 1 are computed
    sstate = np.zeros(J1, dtype=np.int8)  # stable[j]: 0 unknown, 1 yes, 2 no
    any_source = False
    for i in range(nr):
        if sources[i] and feasible[0, i]:
            c[i] = 0.0
            any_source = True
    if not any_source:
        return _INF, -1, -1, 0.0, pre, post, 0, 0, R_f.copy(), -1
    F = np.empty((3, 3))
    R_goal = R_f.copy()
    # Scratch of the goal set's rolls.
    m_t = int(math.ceil(math.pi / step)) + 2  # steps of the longest roll, and one
    a_t = np.empty(m_t)
    b_t = np.empty(m_t)
    rows_t = np.empty((m_t, 3))
    heights = np.empty(m_t)
    known = np.zeros(3, dtype=np.int64)
    # The goal cells set aside (column, row, cost, angle, order met), in the order met,
    # until no later column can hold a cheaper one (see _sweep_columns): most are settled
    # within a few columns (were it full, settling then gives the same path: see
    # _settle_full). settle_t: the heap of those not settled yet, then _settle's scratch.
    pending = np.empty(((33 * nr + 16) if goal_set else J1 + 1, 5))
    settle_t = np.empty(2 * pending.shape[0], dtype=np.int64)
    failed = np.array([-1.0, 0.0, 0.0, 0.0])  # the last goal cell that failed (_note_failure)
    # The roll of a goal set's column (and scratch of the stage-2 checks).
    R_t = np.eye(3)
    M_t = np.empty((3, 3))
    axis_t = np.zeros(3)
    # The search stops where no later column can beat the best path: its cost so far plus
    # the least stage-2 roll from any later column (every path's cost only grows from
    # column to column). With the columns' basic known beforehand (a start in a
    # placement), the bound also counts the rolls on the way to each later column
    # (_floor_to_go): 18% fewer cells swept on the benchmark's problems, the same paths.
    k0, rho, phi0 = _roll_cosine(n_axis, R_s, R_f, goal_set)
    cost_floor = np.empty(J1 if pre_basic.shape[0] > 0 else 0)
    if cost_floor.shape[0] > 0:
        _floor_to_go(d, J1, k0, rho, phi0, pre_basic, cost_floor)
    best, j_goal, r_goal, goal_psi, reached, code2, last = _sweep_columns(
        (
            F, F_f, J1, M_t, R_col, R_f, R_goal, R_s, R_t, a_t, adj_idx, adj_ptr, axis_t, b_t, band, base,
            basic, best, c, center, clearance, col_h, com, com_margin, corners, cos_tilt, cost_floor, d,
            delta, dz_plane, edges, exact_goal, failed, feasible, filled, free2, goal2, goal_cells, goal_set,
            grasp_margin, gravity_ok, hausdorff, heights, hull, k0, known, lever_margin, low_off, max_force,
            max_swing, max_turn, n_axis, nr, pending, phi0, plane_x, plane_y, post, pre, pre_basic, pre_h,
            pre_tneed, ref, rho, robust, row0, row_lo, rows_t, settle_t, side, sstate, stable, step, theta0,
            tie, tneed, x_obj, xs, ys, z_max, z_min, zs,
        ),
    )  # fmt: skip
    return best, j_goal, r_goal, goal_psi, pre, post, reached, code2, R_goal, last


@_njit_no_runtime
def _column_costs(j, d, nr, into, relax, c, pre, post, feasible):
    """One column of the grid's dynamic programme: the costs ``c`` (nr,) of column ``j - 1``
    carried into column ``j`` (``into``: 0 the first column, as is; 1 both columns pivot
    columns, the gripper may turn a degree on the way; 2 a roll, the gripper turns with the
    object, row ``i - d`` to row ``i``) and masked by its usable cells, written to
    ``pre[j]``; then, in a pivot column (``relax``), relaxed in place along runs of usable
    rows (one degree per row, both ways); written to ``post[j]``. Returns the least cost.

    The carry and the upward relaxation are one pass up the rows (the old cost of the row
    below kept aside, as it is overwritten), the downward relaxation a pass down."""
    if into == 1:  # a pivot column after a pivot column (relax: it is a pivot column)
        prev = _INF  # the old c[i - 1]
        below = _INF  # the new c[i - 1]
        for i in range(nr):
            old = c[i]
            v = old
            if i > 0 and prev + 1.0 < v:
                v = prev + 1.0
            if i < nr - 1 and c[i + 1] + 1.0 < v:
                v = c[i + 1] + 1.0
            v = v if feasible[j, i] else _INF
            prev = old
            pre[j, i] = v
            if i > 0 and feasible[j, i] and feasible[j, i - 1] and below + 1.0 < v:
                v = below + 1.0
            c[i] = v
            below = v
    else:
        if into == 2:  # a roll: row i - d to row i, one degree
            if d > 0:
                for i in range(nr - 1, 0, -1):
                    c[i] = c[i - 1] + 1.0 if feasible[j, i] else _INF
                c[0] = _INF
            else:
                for i in range(nr - 1):
                    c[i] = c[i + 1] + 1.0 if feasible[j, i] else _INF
                c[nr - 1] = _INF
        for i in range(nr):
            pre[j, i] = c[i]
        if not relax:
            cmin = _INF
            for i in range(nr):
                post[j, i] = c[i]
                if c[i] < cmin:
                    cmin = c[i]
            return cmin
        for i in range(1, nr):
            if feasible[j, i] and feasible[j, i - 1] and c[i - 1] + 1.0 < c[i]:
                c[i] = c[i - 1] + 1.0
    cmin = c[nr - 1]
    post[j, nr - 1] = cmin
    for i in range(nr - 2, -1, -1):
        if feasible[j, i] and feasible[j, i + 1] and c[i + 1] + 1.0 < c[i]:
            c[i] = c[i + 1] + 1.0
        post[j, i] = c[i]
        if c[i] < cmin:
            cmin = c[i]
    return cmin


@_njit_no_runtime
def _sweep_columns(state):
    """:func:`grid_search`'s sweep over the columns, compiled without numba's runtime (no
    reference counts: they were a fifth of the search's time), so it makes no array:
    grid_search makes them all and hands them in, with its numbers, in ``state`` (the
    names grid_search gives them, in alphabetical order).

    A goal cell the sweep meets is set aside with its cost (its gripper rotation, stage 2
    included, should its stage-2 roll check out), not checked at once: it is checked
    (:func:`_settle`) once no later column can hold a cheaper one (``lb``, the least cost
    of a path through a later column, has reached its cost), cheapest first. The first
    that checks out is the best path, as it would be had each cell been checked when met
    and the cheapest kept; the cells that cost more than it are never checked.

    Returns ``(best, j_goal, r_goal, goal_psi, reached, stage2_code, last)``."""
    (
        F, F_f, J1, M_t, R_col, R_f, R_goal, R_s, R_t, a_t, adj_idx, adj_ptr, axis_t, b_t, band, base, basic,
        best, c, center, clearance, col_h, com, com_margin, corners, cos_tilt, cost_floor, d, delta, dz_plane,
        edges, exact_goal, failed, feasible, filled, free2, goal2, goal_cells, goal_set, grasp_margin,
        gravity_ok, hausdorff, heights, hull, k0, known, lever_margin, low_off, max_force, max_swing,
        max_turn, n_axis, nr, pending, phi0, plane_x, plane_y, post, pre, pre_basic, pre_h, pre_tneed, ref,
        rho, robust, row0, row_lo, rows_t, settle_t, side, sstate, stable, step, theta0, tie, tneed, x_obj,
        xs, ys, z_max, z_min, zs,
    ) = state  # fmt: skip
    j_goal = -1
    r_goal = -1
    goal_psi = 0.0
    reached = 0
    last = -1  # the last column with a reachable cell
    n_pending = 0  # rows of pending written (in the order met)
    n_heap = 0  # of them, on the heap of those not yet settled (settle_t[:n_heap])
    least = _INF  # the least cost set aside
    lb = 0.0  # every path through a later column costs at least this
    for j in range(J1):
        if least <= lb:  # no later column can beat the cheapest cell set aside: settle
            b, jj, rr, psi, n_heap, least = _settle(
                pending, n_heap, best, lb, R_goal, goal_set, R_col, R_f, F_f, known, step, row0, hull,
                adj_ptr, adj_idx, hausdorff, corners, center, cos_tilt, clearance, z_min, z_max, x_obj, ref,
                side, F, rows_t, heights, a_t, b_t, settle_t, M_t, R_t, axis_t, failed,
            )  # fmt: skip
            if jj >= 0:
                best, j_goal, r_goal, goal_psi = b, jj, rr, psi
                break  # it costs at most lb: no later path beats it
            if n_heap == 0:
                n_pending = 0  # every row settled: written anew
        # stable[j] (the grid's pivot columns): the height error turns the object by at
        # most max_swing here, every column it may turn into is stable (basic), and
        # the run of such columns from j on reaches one where the error is within
        # max_turn before it ends: a pivot that ends (in a roll, at the goal) keeps its
        # error, so it may only end where that error is small.
        if sstate[j] == 0:
            e = j
            val = False
            while e < J1:
                # Column e, and the columns its height error may turn the object into
                # when that is more than max_turn (only then does _swing_ok read them).
                need = e
                for _ in range(2):  # column e, then (known from it) the columns it may reach
                    if filled < J1 and filled <= need:
                        hi = min(J1, max(need + 1, filled + _BLOCK))
                        _fill_columns(
                            filled, hi, d, n_axis, R_s, hull, edges, hausdorff, robust, gravity_ok, plane_x,
                            center, com, com_margin, grasp_margin, lever_margin, max_force, plane_y, dz_plane,
                            max_turn, tie, band, low_off, free2, goal2, base, row_lo, clearance, z_min, z_max,
                            R_col, basic, tneed, feasible, goal_cells, zs, xs, ys, adj_ptr, adj_idx, col_h,
                            pre_h, pre_basic, pre_tneed,
                        )  # fmt: skip
                        filled = hi
                    if not (basic[e] and max_turn < tneed[e] <= max_swing):
                        break
                    need = e + int(math.ceil(tneed[e] * 180.0 / math.pi - 1e-9))
                if not _swing_ok(e, basic, tneed, max_turn, max_swing):
                    break
                if tneed[e] <= max_turn:
                    val = True
                    break
                e += 1
            for m in range(j, min(e, J1 - 1) + 1):
                sstate[m] = 1 if val else 2
            if not val and e < J1:
                sstate[e] = 2
        stable[j] = sstate[j] == 1
        into = 0 if j == 0 else (1 if stable[j - 1] and stable[j] else 2)
        cmin = _column_costs(j, d, nr, into, stable[j], c, pre, post, feasible)
        if cmin < _INF:
            last = j
        if cmin >= best:
            break
        if cost_floor.shape[0] > 0:  # the columns' basic known: rolls ahead counted
            lb = cmin + cost_floor[j]
        else:
            lb = cmin + _roll_floor(j, d, J1, k0, rho, phi0)
        if lb >= best:
            break
        if not goal_set:
            g = (delta + d * j + 180.0) % 360.0 - 180.0
            r = int(round(g)) + row0
            if r < 0 or r >= nr or c[r] >= best:
                continue
            angle0 = _rotation_angle_at(R_col, j, R_f)
            roll0 = angle0 * 180.0 / math.pi
            if cmin + roll0 >= best:
                continue
            if (not exact_goal) and (not stable[j]):
                continue
            # A pivot that ends here keeps its error: only a cell rolled into (from a
            # column that is not a pivot column, no turning within this one) may end
            # stage 1 where the error is not small.
            if stable[j] and tneed[j] > max_turn:
                rolled_in = (j == 0 or not stable[j - 1]) and pre[j, r] == c[r] and exact_goal
                if not rolled_in:
                    continue
            total0 = c[r] + abs(g - (r - row0))
            if total0 + roll0 >= best:
                continue
            if n_pending == pending.shape[0]:
                best, j_goal, r_goal, goal_psi = _settle_full(
                    pending, n_heap, best, j_goal, r_goal, goal_psi, R_goal, goal_set, R_col, R_f, F_f, known,
                    step, row0, hull, adj_ptr, adj_idx, hausdorff, corners, center, cos_tilt, clearance,
                    z_min, z_max, x_obj, ref, side, F, rows_t, heights, a_t, b_t, settle_t, M_t, R_t, axis_t,
                    failed,
                )  # fmt: skip
                n_pending = 0
                n_heap = 0
                least = _INF
                if total0 + roll0 >= best:
                    continue
            cost = total0 + roll0
            pending[n_pending, 0] = j
            pending[n_pending, 1] = r
            pending[n_pending, 2] = cost
            pending[n_pending, 3] = g
            pending[n_pending, 4] = reached
            reached += 1
            n_heap = _heap_push(settle_t, n_heap, n_pending, pending)
            n_pending += 1
            least = min(least, cost)
            continue
        # Goal set: the placement's yaw is free, so roll to the yaw nearest this
        # column; set the reachable goal cells aside (one roll for the whole column:
        # along it the gripper's -z_world is a(t) cos(theta) + b(t) sin(theta), one table
        # per column settles the tilt of every candidate before the full check).
        pivot_end_ok = not (stable[j] and tneed[j] > max_turn)  # see the single goal above
        some = False
        for i in range(nr):
            if goal_cells[j, i] and c[i] < best:
                some = True
                break
        if not some:
            continue
        angle_t = _roll_to_yaw(R_f, R_col[j], M_t, R_t, axis_t)
        roll_t = angle_t * 180.0 / math.pi
        if cmin + roll_t >= best:
            continue
        for i in range(nr):
            if goal_cells[j, i] and c[i] + roll_t < best:
                if pivot_end_ok or ((j == 0 or not stable[j - 1]) and pre[j, i] == c[i]):
                    if n_pending == pending.shape[0]:
                        best, j_goal, r_goal, goal_psi = _settle_full(
                            pending, n_heap, best, j_goal, r_goal, goal_psi, R_goal, goal_set, R_col, R_f,
                            F_f, known, step, row0, hull, adj_ptr, adj_idx, hausdorff, corners, center,
                            cos_tilt, clearance, z_min, z_max, x_obj, ref, side, F, rows_t, heights, a_t, b_t,
                            settle_t, M_t, R_t, axis_t, failed,
                        )  # fmt: skip
                        n_pending = 0
                        n_heap = 0
                        least = _INF
                        if c[i] + roll_t >= best:
                            continue
                    cost = c[i] + roll_t
                    pending[n_pending, 0] = j
                    pending[n_pending, 1] = i
                    pending[n_pending, 2] = cost
                    pending[n_pending, 3] = theta0 + (i - row0) - d * j
                    pending[n_pending, 4] = reached
                    reached += 1
                    n_heap = _heap_push(settle_t, n_heap, n_pending, pending)
                    n_pending += 1
                    least = min(least, cost)
    if n_heap > 0:  # the cells set aside: the best of them
        b, jj, rr, psi, n_heap, least = _settle(
            pending, n_heap, best, _INF, R_goal, goal_set, R_col, R_f, F_f, known, step, row0, hull,
            adj_ptr, adj_idx, hausdorff, corners, center, cos_tilt, clearance, z_min, z_max, x_obj, ref, side,
            F, rows_t, heights, a_t, b_t, settle_t, M_t, R_t, axis_t, failed,
        )  # fmt: skip
        if jj >= 0:
            best, j_goal, r_goal, goal_psi = b, jj, rr, psi
    code2 = int(failed[3])
    return best, j_goal, r_goal, goal_psi, reached, code2, last


@njit(cache=True)
def grid_rows(n_axis, G_s, corners, tilt):
    """The grid's rows: gripper angles about the axis n (degrees from G_s) inside the tilt band.

    Row ``a`` of the 360 is the gripper ``Rot(n, a - 180 degrees) @ G_s``; the band (tilt
    of its z from -Z within ``tilt`` radians) is one interval of width < 180 degrees, so
    the rows kept, ``lo .. hi``, never wrap around.

    Returns
    -------
    lo : int
        First row kept, 0..359 (-1: none is inside the band).
    band : (r,) bool
        Rows ``lo .. hi`` inside the band.
    low_off : (r,) float
        Lowest gripper-box corner below the gripper origin per row, metres.
    """
    R = np.empty((3, 3))
    inside = np.zeros(360, dtype=np.bool_)
    lo = -1
    hi = -1
    # The gripper z's height is A + B cos + C sin of the row's angle (Rodrigues): rows
    # clearly inside or outside the band are told by that; the rest, near its edges,
    # by the exact test (the same arithmetic as every row had before).
    x, y, z = n_axis[0], n_axis[1], n_axis[2]
    g0, g1, g2 = G_s[0, 2], G_s[1, 2], G_s[2, 2]
    zn = z * (x * g0 + y * g1 + z * g2)
    A, B, C = zn, g2 - zn, x * g1 - y * g0
    cos_band = math.cos(min(tilt + 1e-9, math.pi))
    for a in range(360):
        up = -(A + B * _ROW_COS[a] + C * _ROW_SIN[a])  # -z_world of the gripper's z
        if up > cos_band + 1e-7:
            ok = True
        elif up < cos_band - 1e-7:
            ok = False
        else:
            _rotate_axis_angle(n_axis, (a - 180) * math.pi / 180.0, R)
            zz = R[2, 0] * g0 + R[2, 1] * g1 + R[2, 2] * g2
            ok = math.acos(min(1.0, max(-1.0, -zz))) <= tilt + 1e-9
        inside[a] = ok
        if ok:
            if lo < 0:
                lo = a
            hi = a
    if lo < 0:
        return -1, np.zeros(0, dtype=np.bool_), np.zeros(0)
    nr = hi - lo + 1
    low_off = np.empty(nr)
    g = np.empty(3)
    for i in range(nr):
        # _rotate_axis_angle(n_axis, (lo + i - 180) degrees), its cos and sin read from
        # the table of whole degrees (the same numbers).
        m = lo + i - 180
        cs, sn = (_COL_COS[m], _COL_SIN[m]) if m >= 0 else (_COL_COS[-m], -_COL_SIN[-m])
        _rotate_cos_sin(n_axis, cs, sn, R)
        for c in range(3):  # third row of R @ G_s
            g[c] = R[2, 0] * G_s[0, c] + R[2, 1] * G_s[1, c] + R[2, 2] * G_s[2, c]
        low = _INF
        for q in range(corners.shape[0]):
            z = g[0] * corners[q, 0] + g[1] * corners[q, 1] + g[2] * corners[q, 2]
            if z < low:
                low = z
        low_off[i] = low
    return lo, inside[lo : hi + 1].copy(), low_off


@njit(cache=True)
def backtrack(j, i, d, pre, post, feasible, stable):
    """The path's cells ``(m, 2)`` (column, row), from a zero-cost start cell to (j, i),
    walked back through the cost tables of :func:`grid_search`. Rows (-1, -1): an
    inconsistent table (a bug)."""
    n_rows = feasible.shape[1]
    cells = np.empty((pre.shape[0] * (n_rows + 1) + 1, 2), dtype=np.int64)
    m = 0
    cells[m, 0] = j
    cells[m, 1] = i
    m += 1
    while not (j == 0 and pre[0, i] == 0.0):
        if m >= cells.shape[0]:
            return cells[:0]
        found = False
        if post[j, i] < pre[j, i]:  # reached by turning the gripper within the column
            for k in (i - 1, i + 1):
                if 0 <= k < n_rows and feasible[j, k] and post[j, k] + 1.0 == post[j, i]:
                    i = k
                    found = True
                    break
        elif stable[j - 1] and stable[j]:
            for k in (i, i - 1, i + 1):
                if 0 <= k < n_rows and post[j - 1, k] + abs(i - k) == pre[j, i]:
                    i = k
                    found = True
                    break
            j -= 1
        else:
            i = i - d
            j -= 1
            found = True
        if not found:
            return cells[:0]
        cells[m, 0] = j
        cells[m, 1] = i
        m += 1
    return cells[:m][::-1].copy()


@njit(cache=True)
def stage_one(cells, d, i0, goal_psi, stable, n_axis, R_s, G_s):
    """Object and gripper rotations along a grid path, with each state's mode.

    Parameters
    ----------
    cells : (m, 2) int
        The path from :func:`backtrack`.
    d : int
        Direction of object rotation.
    i0 : int
        Row of the reference gripper G_s.
    goal_psi : float
        Gripper angle at the end of stage 1, degrees from G_s (a last pivot by the
        fraction of a degree the goal is off the grid).

    Returns
    -------
    R_obj, R_grp : (k, 3, 3) float
        ``Rot(n, phi) @ R_s`` and ``Rot(n, psi) @ G_s``.
    rolls : (k,) bool
        The motion arriving at the state is a roll (state 0: the one leaving it).
    turned : float
        Gripper rotation along the path, degrees.
    """
    m = cells.shape[0]
    extra = 1 if abs(goal_psi - (cells[m - 1, 1] - i0)) > 1e-9 else 0
    k = m + extra
    R_obj = np.empty((k, 3, 3))
    R_grp = np.empty((k, 3, 3))
    rolls = np.zeros(k, dtype=np.bool_)
    R = np.empty((3, 3))
    turned = 0.0
    for s in range(k):
        if s < m:
            phi = float(cells[s, 0] * d)
            psi = float(cells[s, 1] - i0)
        else:
            phi = float(cells[m - 1, 0] * d)
            psi = goal_psi
        _rotate_axis_angle(n_axis, phi * math.pi / 180.0, R)
        _matmul3_to(R, R_s, R_obj, s)
        _rotate_axis_angle(n_axis, psi * math.pi / 180.0, R)
        _matmul3_to(R, G_s, R_grp, s)
        if s > 0:
            prev_psi = float(cells[s - 1, 1] - i0) if s - 1 < m else goal_psi
            turned += abs(psi - prev_psi)
        if 0 < s < m:
            j0, r0 = cells[s - 1, 0], cells[s - 1, 1]
            j1, r1 = cells[s, 0], cells[s, 1]
            # A step that turns gripper and object together is a roll only where the
            # grid forces it (a column that is not stable); between stable columns it
            # is a pivot whose gripper follows the object.
            forced = not (stable[j0] and stable[j1])
            rolls[s] = (j1 - j0) == 1 and (r1 - r0) == d and forced
    if k > 1:
        rolls[0] = rolls[1]
    else:
        rolls[0] = True
    return R_obj, R_grp, rolls, turned


@njit(cache=True)
def roll_rotations(R_a, R_b, step):
    """Object rotations from R_a to R_b about one axis (SLERP), steps of at most ``step``
    radians, the last exactly R_b; and the angle (radians). ``(n + 1, 3, 3)``."""
    axis, angle = relative_axis_angle(R_a, R_b)
    if angle < 1e-12:
        out = np.empty((2, 3, 3))
        out[0] = R_a
        out[1] = R_b
        return out, angle
    n = max(1, int(math.ceil(angle / step - 1e-9)))
    out = np.empty((n + 1, 3, 3))
    R = np.empty((3, 3))
    for k in range(n):
        _rotate_axis_angle(axis, k * (angle / n), R)
        _matmul3_to(R, R_a, out, k)
    out[n] = R_b
    return out, angle


@njit(cache=True)
def path_motion(j, i, d, pre, post, feasible, stable, i0, goal_psi, n_axis, R_s, G_s, R_f, F_f, G_f, step):
    """A grid path's whole motion, in one call: :func:`backtrack` from cell (j, i),
    :func:`stage_one` along it, and stage 2, the roll to ``R_f`` (:func:`roll_rotations`)
    with the gripper fixed on the object.

    ``F_f`` (3, 3): the gripper-to-object rotation held in stage 2; empty (0, 3): the
    one the path ends with (a goal placement, released at any usable angle). ``G_f``
    (3, 3): the final gripper rotation, set exactly on the last state when the roll has
    steps; empty (0, 3): none.

    Returns
    -------
    R_obj, R_grp : (n, 3, 3) float
        Object and gripper rotations, stage 1 then stage 2.
    rolls : (n,) bool
        The motion arriving at the state is a roll (stage 2's all are).
    rotation : float
        Gripper rotation, degrees (stage 1's turning and stage 2's roll).
    ok : bool
        False for an inconsistent cost table (a bug): the arrays are then empty.
    """
    cells = backtrack(j, i, d, pre, post, feasible, stable)
    if cells.shape[0] == 0:
        return np.empty((0, 3, 3)), np.empty((0, 3, 3)), np.zeros(0, dtype=np.bool_), 0.0, False
    R1, G1, rolls1, turned = stage_one(cells, d, i0, goal_psi, stable, n_axis, R_s, G_s)
    m = R1.shape[0]
    F = np.empty((3, 3))
    if F_f.shape[0] == 0:  # released at the relative angle the path ends with
        _matmul3(R1[m - 1].T.copy(), G1[m - 1], F)
    else:
        F[:, :] = F_f
    R2, angle2 = roll_rotations(R1[m - 1].copy(), R_f, step)
    k = R2.shape[0] - 1
    R_obj = np.empty((m + k, 3, 3))
    R_grp = np.empty((m + k, 3, 3))
    rolls = np.ones(m + k, dtype=np.bool_)
    R_obj[:m] = R1
    R_grp[:m] = G1
    rolls[:m] = rolls1
    for s in range(k):  # R_obj[m + s] = R2[s + 1], R_grp[m + s] = R2[s + 1] @ F, without views
        for r in range(3):
            b0, b1, b2 = R2[s + 1, r, 0], R2[s + 1, r, 1], R2[s + 1, r, 2]
            R_obj[m + s, r, 0], R_obj[m + s, r, 1], R_obj[m + s, r, 2] = b0, b1, b2
            for c in range(3):
                R_grp[m + s, r, c] = b0 * F[0, c] + b1 * F[1, c] + b2 * F[2, c]
    if k > 0 and G_f.shape[0] == 3:
        R_grp[m + k - 1] = G_f
    return R_obj, R_grp, rolls, turned + angle2 * 180.0 / math.pi, True


@njit(cache=True)
def _first_direction(geom, goal_set):
    """The direction of object rotation searched first: the one that turns the object
    sooner to where stage 2's roll is least (see :func:`_roll_cosine`)."""
    n_axis, R_s, R_f = geom[8], geom[11], geom[12]
    phi0 = _roll_cosine(n_axis, R_s, R_f, goal_set)[2]
    ahead = phi0 % (2.0 * math.pi)  # the turn to the least roll in direction +1
    return 1 if ahead <= math.pi else -1


@njit(cache=True)
def search_both(sources, band, low_off, free_table, goal_lookup, goal_set, J1, geom, lim, start, columns):
    """:func:`grid_search` in both directions of object rotation, the second bounded by
    the first's cost; the cheaper path wins (direction +1's on a tie).

    The direction searched first is the one likely to hold the cheaper path
    (:func:`_first_direction`), so that the second is bounded tightly; which it is does
    not change the path (a bound above a direction's best path leaves that path as it is).

    ``start`` is a :class:`GridStart` whose ``d`` and ``bound`` are ignored; the grid's
    output arrays are made here, one set per direction. ``columns``: ``(pre_h, pre_basic,
    pre_tneed)`` of :class:`GridCells`.

    Returns
    -------
    best : tuple or None-like
        ``(cost, d, j, r, goal_psi, pre, post, feasible, stable, R_goal)`` of the
        cheapest path; ``d == 0`` when there is none.
    reached, code2 : int
        Goal cells met in both directions, and the last stage-2 failure code (direction
        -1's, or if none direction +1's).
    any_stable : bool
        Some column the searches reached is a pivot column.
    """
    _, delta, exact_goal, theta0, step, _, row0, base, row_lo = start
    nr = band.shape[0]
    best_cost = _INF
    best_d = 0
    best_j = -1
    best_r = -1
    best_psi = 0.0
    best_pre = np.empty((0, 0), dtype=np.float32)
    best_post = np.empty((0, 0), dtype=np.float32)
    best_feasible = np.zeros((0, 0), dtype=np.bool_)
    best_stable = np.zeros(0, dtype=np.bool_)
    best_goal = np.eye(3)
    reached = 0
    codes = np.zeros(2, dtype=np.int64)  # the last stage-2 failure code, by direction
    any_stable = False
    first = _first_direction(geom, goal_set)
    for d in (first, -first):
        if best_cost == 0.0 and best_d == 1:  # nothing beats a path without gripper rotation
            break
        R_col = np.empty((J1, 3, 3))
        stable = np.zeros(J1, dtype=np.bool_)
        # Written whole, column by column, as the search reaches them (_fill_columns); the
        # columns it does not reach are never read: not cleared.
        feasible = np.empty((J1, nr), dtype=np.bool_)
        goal_cells = np.empty((J1, nr) if goal_set else (0, 0), dtype=np.bool_)
        cells = (feasible, stable, goal_cells, R_col, sources, band, low_off, free_table, goal_lookup)
        cells = cells + columns
        # The second search only takes a cheaper path; on a tie, direction +1's.
        bound = np.nextafter(best_cost, _INF) if d == 1 else best_cost
        here = (d, delta, exact_goal, theta0, step, bound, row0, base, row_lo)
        cost, j, r, goal_psi, pre, post, n_reached, code, R_goal, last = grid_search(cells, geom, lim, here)
        reached += n_reached
        codes[0 if d == 1 else 1] = code
        for m in range(max(last, 0) + 1):
            if stable[m]:
                any_stable = True
                break
        if j >= 0 and (cost < best_cost or (cost == best_cost and d == 1)):
            best_cost = cost
            best_d = d
            best_j = j
            best_r = r
            best_psi = goal_psi
            best_pre = pre
            best_post = post
            best_feasible = feasible
            best_stable = stable
            best_goal = R_goal
    code2 = codes[1] if codes[1] != 0 else codes[0]
    best = (
        best_cost,
        best_d,
        best_j,
        best_r,
        best_psi,
        best_pre,
        best_post,
        best_feasible,
        best_stable,
        best_goal,
    )
    return best, reached, code2, any_stable


@njit(cache=True)
def _lookup(table, frac):
    """``pivoting._lookup``: a per-degree table (360,) read at angles ``k + frac``, both
    neighbours must hold (a new array)."""
    out = table.copy()
    if abs(frac) < 1e-6:
        return out
    for k in range(360):
        after = table[(k + 1) % 360]
        out[k] = after if abs(frac - 1.0) < 1e-6 else (table[k] and after)
    return out


@njit(cache=True)
def _free_at(free, theta):
    """``GraspFrame.free_at`` at one angle (degrees): within 1e-6 of a whole degree that
    degree, else both neighbours."""
    t = theta % 360.0
    r = np.rint(t)
    if abs(t - r) < 1e-6:
        return free[int(r) % 360]
    return free[int(math.floor(t)) % 360] and free[int(math.ceil(t)) % 360]


@njit(cache=True)
def start_columns(grasp, obj, n, plane_x, plane_y, plane_s, R_s, lim):
    """The object-only part of the grid's columns for a start at ``R_s`` (3, 3), made
    once for a placement and read by every search that starts there, at any yaw:
    ``(h, basic, tneed)`` (360,) for the object turned by 0 .. 359 degrees about the
    grasp axis ``n`` (3,), world frame (see :func:`_fill_columns`). The arguments are
    :func:`one_grasp_search`'s (``plane_*``: ``mechanics.pivot_plane(n)``)."""
    center = grasp[3]
    P_hat, edges, com, adj_ptr, adj_idx, _ = obj
    hausdorff, robust, com_margin, grasp_margin, lever_margin, tie, max_force, dz = lim[5:13]
    max_turn, min_gravity_share = lim[13], lim[15]
    gravity_ok = plane_s >= min_gravity_share
    dz_plane = dz / plane_s if plane_s > 0 else _INF
    J1 = 360
    heights = np.empty(J1)
    basic = np.zeros(J1, dtype=np.bool_)
    tneed = np.full(J1, _INF)
    nv = P_hat.shape[0]
    no_rows = np.zeros(0, dtype=np.bool_)
    nothing = np.zeros(0)
    _fill_columns(0, J1, 1, n, R_s, P_hat, edges, hausdorff, robust, gravity_ok, plane_x, center, com,
                  com_margin, grasp_margin, lever_margin, max_force, plane_y, dz_plane, max_turn, tie,
                  no_rows, nothing, no_rows, no_rows, 0, 0, 0.0, -_INF, _INF, np.empty((J1, 3, 3)), basic,
                  tneed, np.zeros((J1, 0), dtype=np.bool_), np.zeros((0, 0), dtype=np.bool_),
                  np.empty(nv), np.empty(nv), np.empty(nv), adj_ptr, adj_idx, heights, nothing, no_rows,
                  nothing)  # fmt: skip
    return heights, basic, tneed


@njit(cache=True)
def one_grasp_search(grasp, obj, states, tables, lim, J, step, clear_of_edges, columns):
    """The pivoting one-grasp planner's middle level in one call: the start state's test,
    the grid's rows, its tables, :func:`search_both` and the path's motion
    (:func:`path_motion`), as ``pivoting.plan_pivoting`` lays them out.

    Parameters
    ----------
    grasp : tuple
        ``(x_obj, ref, side, center (3,), corners (24, 3), free (360,) bool)``, object
        frame (gripper frame for the corners).
    obj : tuple
        ``(P_hat (k, 3), edges (e, 2), com (3,), adj_ptr, adj_idx, hull (m, 3))``: the
        simplified hull, its edges and adjacency, the centre of mass, the real hull.
    states : tuple
        ``(n (3,), plane_x, plane_y (3,), plane_s, R_s, G_s, R_f, F_f, G_f (3, 3),
        theta_s, theta_f)``: the grasp axis and pivot plane in the world, the start and
        goal, their relative angles (degrees); ``G_f`` (0, 3) with a goal table.
    tables : tuple
        ``(start_table, goal_table)`` (360,) bool, or (0,) when the end is a pose.
    lim : tuple
        ``(tilt, cos_tilt, clearance, z_min, z_max, hausdorff, robust, com_margin,
        grasp_margin, lever_margin, tie, max_force, dz, max_turn, max_swing,
        min_gravity_share)`` (radians, metres, object weights).
    J : int
        Columns of the grid are ``0 .. J`` degrees of object turn.
    step : float
        Stage 2's roll step, radians.
    clear_of_edges : float
        ``pivoting.CLEAR_OF_EDGES``.
    columns : tuple
        :func:`start_columns` of the start (a placement, at any yaw), or three (0,) arrays.

    Returns
    -------
    code : int
        0 a path; 1 the start gripper angle collides, 2/3/4 the start state violates the
        tilt limit / the table / the workspace height; 5 no gripper angle within the
        tilt limit; 6 no path on the grid.
    R_obj, R_grp : (n, 3, 3) float
    rolls : (n,) bool
    rotation : float
        Gripper rotation, degrees.
    reached, code2 : int
        As :func:`search_both` (for the reason when there is no path).
    any_stable : bool
    gravity_ok : bool
    """
    x_obj, ref, side, center, corners, free = grasp
    P_hat, edges, com, adj_ptr, adj_idx, hull = obj
    n, plane_x, plane_y, plane_s, R_s, G_s, R_f, F_f, G_f, theta_s, theta_f = states
    start_table, goal_table = tables
    (
        tilt,
        cos_tilt,
        clearance,
        z_min,
        z_max,
        hausdorff,
        robust,
        com_margin,
        grasp_margin,
        lever_margin,
        tie,
        max_force,
        dz,
        max_turn,
        max_swing,
        min_gravity_share,
    ) = lim
    none3 = np.empty((0, 3, 3))
    nobool = np.zeros(0, dtype=np.bool_)
    goal_set = goal_table.shape[0] > 0
    gravity_ok = plane_s >= min_gravity_share
    if start_table.shape[0] == 0:  # the start itself must be held (onegrasp.held_ok)
        if not _free_at(free, theta_s):
            return 1, none3, none3, nobool, 0.0, 0, 0, False, gravity_ok
        tilt_ok = math.acos(min(1.0, max(-1.0, -G_s[2, 2]))) <= tilt + 1e-9
        low_obj = _INF
        for v in range(hull.shape[0]):
            low_obj = min(low_obj, R_s[2, 0] * hull[v, 0] + R_s[2, 1] * hull[v, 1] + R_s[2, 2] * hull[v, 2])
        h = R_s[2, 0] * center[0] + R_s[2, 1] * center[1] + R_s[2, 2] * center[2] - low_obj
        low = _INF
        for q in range(corners.shape[0]):
            low = min(low, G_s[2, 0] * corners[q, 0] + G_s[2, 1] * corners[q, 1] + G_s[2, 2] * corners[q, 2])
        if not tilt_ok:
            return 2, none3, none3, nobool, 0.0, 0, 0, False, gravity_ok
        if not h + low >= clearance - 1e-12:
            return 3, none3, none3, nobool, 0.0, 0, 0, False, gravity_ok
        if not (h >= z_min - 1e-12 and h <= z_max + 1e-12):
            return 4, none3, none3, nobool, 0.0, 0, 0, False, gravity_ok
    lo, band, low_off = grid_rows(n, G_s, corners, tilt)
    if lo < 0:
        return 5, none3, none3, nobool, 0.0, 0, 0, False, gravity_ok
    nr = band.shape[0]
    i0 = 180 - lo
    delta = theta_f - theta_s
    exact_goal = abs(delta - np.rint(delta)) < 1e-6
    # The relative angle of cell (j, i) is theta_s + (i - i0) - d j: one lookup table
    # per grasp, indexed by the floor of that angle, serves the whole grid.
    base = int(math.floor(theta_s))
    frac = theta_s - base
    if frac == 0.0:
        free_table = free.copy()
    elif abs(frac - 1e-6) > clear_of_edges and abs(1.0 - frac - 1e-6) > clear_of_edges:
        free_table = _lookup(free, frac)
    else:  # within a hair of free_at's 1e-6 rule: its own arithmetic, angle by angle
        free_table = np.empty(360, dtype=np.bool_)
        for k in range(360):
            free_table[k] = _free_at(free, k + frac)
    sources = np.empty(nr, dtype=np.bool_)
    if start_table.shape[0] > 0:
        start_lookup = _lookup(start_table, frac)
        for i in range(nr):
            sources[i] = start_lookup[(base + lo - 180 + i) % 360]
    else:
        for i in range(nr):
            sources[i] = lo - 180 + i == 0
    goal_lookup = _lookup(goal_table, frac) if goal_set else np.zeros(360, dtype=np.bool_)
    dz_plane = dz / plane_s if plane_s > 0 else _INF
    F_use = F_f if not goal_set else np.eye(3)
    geom = (
        x_obj,
        ref,
        side,
        corners,
        center,
        P_hat,
        edges,
        com,
        n,
        plane_x,
        plane_y,
        R_s,
        R_f,
        F_use,
        adj_ptr,
        adj_idx,
    )
    glim = (
        cos_tilt,
        clearance,
        z_min,
        z_max,
        hausdorff,
        robust,
        gravity_ok,
        com_margin,
        grasp_margin,
        lever_margin,
        tie,
        max_force,
        dz_plane,
        max_turn,
        max_swing,
    )
    start = (0, delta, exact_goal, theta_s, step, _INF, i0, base, lo)
    best, reached, code2, any_stable = search_both(
        sources, band, low_off, free_table, goal_lookup, goal_set, J + 1, geom, glim, start, columns
    )
    _, d, j, r, goal_psi, pre, post, feasible, stable, R_goal = best
    if d == 0:
        return 6, none3, none3, nobool, 0.0, reached, code2, any_stable, gravity_ok
    # A goal placement: turned to the yaw this path rolls to, released at the relative
    # angle the path ends with (path_motion's empty F_f); no final gripper then.
    R_end = R_goal if goal_set else R_f
    F_end = np.empty((0, 3)) if goal_set else F_f
    G_end = np.empty((0, 3)) if goal_set else G_f
    R_obj, R_grp, rolls, rotation, ok = path_motion(
        j, r, d, pre, post, feasible, stable, i0, goal_psi, n, R_s, G_s, R_end, F_end, G_end, step
    )
    if not ok:  # an inconsistent cost table (a bug): said by the caller
        return -1, none3, none3, nobool, 0.0, reached, code2, any_stable, gravity_ok
    return 0, R_obj, R_grp, rolls, rotation, reached, code2, any_stable, gravity_ok


@njit(cache=True)
def pivot_search(grasp, obj, R_s, G_s, R_f, G_f, tables, lim, J, step, clear_of_edges, columns):
    """:func:`one_grasp_search` from the start and goal rotations themselves: the grasp
    axis in the world, its pivot plane (``mechanics.pivot_plane``) and the relative angles
    (``GraspFrame.angle``) made here, as ``pivoting.plan_pivoting`` made them.

    Parameters
    ----------
    grasp, obj, tables, lim, J, step, clear_of_edges, columns
        As :func:`one_grasp_search`.
    R_s, G_s : (3, 3) float
        Start object-to-world and gripper-to-world rotations (the gripper on the grasp).
    R_f : (3, 3) float
        Goal object rotation.
    G_f : (3, 3) float, or (0, 3) with a goal table
        Goal gripper rotation.

    Returns
    -------
    As :func:`one_grasp_search`, and ``theta_s, theta_f`` (degrees).
    """
    x_obj, ref, side = grasp[0], grasp[1], grasp[2]
    n = np.empty(3)
    for a in range(3):
        n[a] = R_s[a, 0] * x_obj[0] + R_s[a, 1] * x_obj[1] + R_s[a, 2] * x_obj[2]
    # pivot_plane(n): x = unit(n x Z), y = unit(Z - (Z.n) n), s = |n x Z|.
    cx, cy = n[1], -n[0]  # n x (0, 0, 1)
    s = math.sqrt(cx * cx + cy * cy)
    plane_x = np.array([1.0, 0.0, 0.0])
    plane_y = np.array([0.0, 1.0, 0.0])
    plane_s = 0.0
    if s >= 1e-9:
        plane_x[0], plane_x[1], plane_x[2] = cx / s, cy / s, 0.0
        y0, y1, y2 = -n[2] * n[0], -n[2] * n[1], 1.0 - n[2] * n[2]
        ny = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
        plane_y[0], plane_y[1], plane_y[2] = y0 / ny, y1 / ny, y2 / ny
        plane_s = s
    theta_s = math.degrees(_relative_angle(R_s, G_s, ref, side))
    goal_set = tables[1].shape[0] > 0
    F_f = np.eye(3)
    theta_f = theta_s
    G_use = np.empty((0, 3))
    if not goal_set:
        if G_f.shape[0] != 3:
            raise ValueError("pivot_search: a goal pose needs its gripper rotation G_f (3, 3)")
        _matmul3_ta(R_f, G_f, F_f)
        theta_f = math.degrees(_relative_angle(R_f, G_f, ref, side))
        G_use = G_f
    states = (n, plane_x, plane_y, plane_s, R_s, G_s, R_f, F_f, G_use, theta_s, theta_f)
    code, R_obj, R_grp, rolls, rotation, reached, code2, any_stable, gravity_ok = one_grasp_search(
        grasp, obj, states, tables, lim, J, step, clear_of_edges, columns
    )
    return code, R_obj, R_grp, rolls, rotation, reached, code2, any_stable, gravity_ok, theta_s, theta_f


@njit(cache=True)
def _matmul3_ta(A, B, out):
    """``out = A.T @ B`` for 3x3 matrices, unrolled."""
    for r in range(3):
        for c in range(3):
            out[r, c] = A[0, r] * B[0, c] + A[1, r] * B[1, c] + A[2, r] * B[2, c]


@njit(cache=True)
def _relative_angle(R_obj, G, ref, side):
    """``GraspFrame.angle(R_obj.T @ G)``: the gripper's relative angle on the grasp, radians."""
    z0 = R_obj[0, 0] * G[0, 2] + R_obj[1, 0] * G[1, 2] + R_obj[2, 0] * G[2, 2]
    z1 = R_obj[0, 1] * G[0, 2] + R_obj[1, 1] * G[1, 2] + R_obj[2, 1] * G[2, 2]
    z2 = R_obj[0, 2] * G[0, 2] + R_obj[1, 2] * G[1, 2] + R_obj[2, 2] * G[2, 2]
    return math.atan2(z0 * side[0] + z1 * side[1] + z2 * side[2], z0 * ref[0] + z1 * ref[1] + z2 * ref[2])


@njit(cache=True)
def end_pose(R_obj, G, grasp):
    """A problem's end on its grasp: the gripper rotation turned exactly onto the grasp
    axis, its relative angle, tilt and whether that angle is collision-free
    (``planner._problem_ends``'s arithmetic, compiled).

    Parameters
    ----------
    R_obj, G : (3, 3) float
        Object-to-world and (given) gripper-to-world rotations.
    grasp : tuple
        ``GraspFrame.kernel_grasp``.

    Returns
    -------
    G_snap : (3, 3) float
        Columns ``x = R_obj x_obj``, ``y = z x x``, ``z = unit(g - (g.x) x)`` with ``g``
        the given gripper z.
    theta_deg : float
        ``degrees(GraspFrame.angle(R_obj.T @ G_snap))``.
    tilt : float
        Angle of the gripper's z from straight down, radians.
    free : bool
        ``GraspFrame.free_at(theta_deg)``.
    """
    x_obj, ref, side, free = grasp[0], grasp[1], grasp[2], grasp[5]
    x = np.empty(3)
    for a in range(3):
        x[a] = R_obj[a, 0] * x_obj[0] + R_obj[a, 1] * x_obj[1] + R_obj[a, 2] * x_obj[2]
    gx = G[0, 2] * x[0] + G[1, 2] * x[1] + G[2, 2] * x[2]
    z0, z1, z2 = G[0, 2] - gx * x[0], G[1, 2] - gx * x[1], G[2, 2] - gx * x[2]
    nz = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
    z0, z1, z2 = z0 / nz, z1 / nz, z2 / nz
    out = np.empty((3, 3))
    out[0, 0], out[1, 0], out[2, 0] = x[0], x[1], x[2]
    out[0, 1] = z1 * x[2] - z2 * x[1]
    out[1, 1] = z2 * x[0] - z0 * x[2]
    out[2, 1] = z0 * x[1] - z1 * x[0]
    out[0, 2], out[1, 2], out[2, 2] = z0, z1, z2
    theta_deg = math.degrees(_relative_angle(R_obj, out, ref, side))
    tilt = math.acos(min(1.0, max(-1.0, -z2)))
    return out, theta_deg, tilt, _free_at(free, theta_deg)


@njit(cache=True)
def end_poses(R_initial, G_initial, grasp_initial, R_final, G_final, grasp_final):
    """:func:`end_pose` of a problem's two ends in one call (one call from Python, not
    two): ``(G_snap, theta_deg, tilt, free)`` of the initial end, then of the final."""
    a = end_pose(R_initial, G_initial, grasp_initial)
    b = end_pose(R_final, G_final, grasp_final)
    return a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3]
