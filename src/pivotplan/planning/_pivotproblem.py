"""A pivoting problem planned in one compiled call: the problem's ends, the regrasp-graph
search (Sec. IV-D, Algorithm 3), every edge's grid search and table positions
(:func:`._pivotedge.pivot_edge`) and the plan's arrays.

The same search as ``planner.plan`` with :class:`~.regrasp_search.RegraspSearch` (for the
pivoting planner without an arm, both ends on model grasps), step for step: the ends
snapped onto their grasps and checked (``planner._problem_ends``), the graph of the
placements and the two ends (``planner._regrasp_graph``), breadth-first paths with the
failed edges removed (``regrasp_search.shortest_path``), each edge's grasps in order
(``RegraspSearch.plan_path`` and ``_edge_pairs``), the attempts counted alike, and the
waypoints laid out as ``assemble.build_plan`` lays them out. What it cannot say in
numbers (the reasons) the caller words: ``compiled_search``. It calls the kernels of
other files: :func:`._kernelcache.guard_cache` keeps its cached code in step with them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import _gridsearch, _pivotedge, _positions
from ._gridsearch import end_pose, yaw_towards
from ._kernelcache import guard_cache
from ._pivotedge import pivot_edge
from ._positions import plan_arrays

__all__ = ["pivot_problem"]

#: Status codes of :func:`pivot_problem`.
SOLVED, INITIAL_TILT, INITIAL_COLLIDES, FINAL_TILT, FINAL_COLLIDES, INFEASIBLE = range(6)
_FREE = 3  # MODES.index("free"): the two free waypoints of a regrasp


@njit(cache=True)
def _rotation_deg(grasp, k):
    """``GraspFrame.rotation_deg(k)``: the gripper-to-object rotation at ``k`` whole
    degrees, the same arithmetic (``rotation_at``)."""
    x, r, s = grasp[0], grasp[1], grasp[2]
    theta = k * (math.pi / 180.0)
    c, sn = math.cos(theta), math.sin(theta)
    z0, z1, z2 = c * r[0] + sn * s[0], c * r[1] + sn * s[1], c * r[2] + sn * s[2]
    out = np.empty((3, 3))
    out[0, 0], out[0, 1], out[0, 2] = x[0], z1 * x[2] - z2 * x[1], z0
    out[1, 0], out[1, 1], out[1, 2] = x[1], z2 * x[0] - z0 * x[2], z1
    out[2, 0], out[2, 1], out[2, 2] = x[2], z0 * x[1] - z1 * x[0], z2
    return out


@njit(cache=True)
def _shortest_path(nbr_ptr, nbr_idx, nbr_edge, removed, start, goal):
    """``regrasp_search.shortest_path``: the fewest-edge path (nodes), neighbours in list
    order, without the removed edges (by edge id); (0,) when there is none."""
    n = nbr_ptr.shape[0] - 1
    prev = np.full(n, -2, dtype=np.int64)  # -2: not met; -1: the start
    queue = np.empty(n, dtype=np.int64)
    prev[start] = -1
    queue[0] = start
    head, tail = 0, 1
    while head < tail:
        u = queue[head]
        head += 1
        if u == goal:
            m = 1
            w = u
            while prev[w] >= 0:
                w = prev[w]
                m += 1
            path = np.empty(m, dtype=np.int64)
            w = u
            for k in range(m - 1, -1, -1):
                path[k] = w
                w = prev[w]
            return path
        for q in range(nbr_ptr[u], nbr_ptr[u + 1]):
            w = nbr_idx[q]
            if prev[w] == -2 and not removed[nbr_edge[q]]:
                prev[w] = u
                queue[tail] = w
                tail += 1
    return np.zeros(0, dtype=np.int64)


@njit(cache=True)
def _problem_graph(graph, rest_tilt, g_i, g_f, tilt, direct):
    """The regrasp graph of one problem (``planner._regrasp_graph``) as CSR neighbour lists
    over the placements ``0 .. V-1``, INIT ``V`` and FINAL ``V+1``, each entry with its
    edge's id: the placement edges' ids ``0 .. E-1``, then ``(v, INIT)`` as ``E + v``,
    ``(v, FINAL)`` as ``E + V + v`` and ``(INIT, FINAL)`` as ``E + 2 V``."""
    p_ptr, p_idx, p_edge, e_ptr, _ = graph
    V = p_ptr.shape[0] - 1
    E = e_ptr.shape[0] - 1
    at_i = np.empty(V, dtype=np.bool_)
    at_f = np.empty(V, dtype=np.bool_)
    n_i = n_f = 0
    for v in range(V):
        at_i[v] = rest_tilt[g_i, v] <= tilt
        at_f[v] = rest_tilt[g_f, v] <= tilt
        n_i += at_i[v]
        n_f += at_f[v]
    total = p_idx.shape[0] + 2 * (n_i + n_f) + (2 if direct else 0)
    ptr = np.empty(V + 3, dtype=np.int64)
    idx = np.empty(total, dtype=np.int64)
    eid = np.empty(total, dtype=np.int64)
    q = 0
    for v in range(V):  # a placement's neighbours, then INIT, then FINAL
        ptr[v] = q
        for k in range(p_ptr[v], p_ptr[v + 1]):
            idx[q], eid[q] = p_idx[k], p_edge[k]
            q += 1
        if at_i[v]:
            idx[q], eid[q] = V, E + v
            q += 1
        if at_f[v]:
            idx[q], eid[q] = V + 1, E + V + v
            q += 1
    for end in range(2):  # INIT's placements then FINAL, FINAL's then INIT
        ptr[V + end] = q
        for v in range(V):
            if at_i[v] if end == 0 else at_f[v]:
                idx[q], eid[q] = v, E + end * V + v
                q += 1
        if direct:
            idx[q], eid[q] = V + 1 - end, E + 2 * V
            q += 1
    ptr[V + 2] = q
    return ptr, idx, eid, E, V


@njit(cache=True)
def pivot_problem(ends, grasps, tables, graph, obj, table, search):
    """Plan a pivoting problem: see the module's docstring.

    Parameters
    ----------
    ends : tuple
        ``(R_i, G_i, grasp_i, g_i, keyed_i, R_f, G_f, grasp_f, g_f, keyed_f, same)``: each
        end's object-to-world and given gripper-to-world rotations (3, 3), its grasp
        (``GraspFrame.kernel_grasp``), the model grasp's index, whether its frame is the
        model grasp's own (not flipped: ``start_columns`` are keyed by it), and whether
        the two ends hold the same grasp frame.
    grasps : tuple
        The model grasps' ``kernel_grasp`` fields stacked: ``(G, 3)`` x_obj, reference,
        side and centre, ``(G, 24, 3)`` corners, ``(G, 360)`` collision-free angles.
    tables : tuple
        ``(usable tilt (V, G, 360), least tilt (V, G), its angle (V, G), least rest tilt
        (G, V), start-column row (V, G) (-1: none), the start columns' heights, basic
        and needed tilts (K, L), placement rotations (V, 3, 3))``
        of the context (``PlanningContext.usable_tilt``, ``usable_angles``,
        ``end_placements``, ``start_columns``, ``placement_rotation``).
    graph : tuple
        The placement graph at this tilt limit: neighbours as CSR ``(ptr (V+1,), idx,
        edge id of each entry)``, and each edge's grasps ``(ptr (E+1,), grasp index)``,
        in ``PlanningContext.placement_edges``'s order.
    obj, table : tuple
        ``PlanningContext.kernel_object`` and ``table_object``.
    search : tuple
        ``(Limits.kernel_limits, Limits.kernel_table, tilt (radians), max turn (int),
        grid step (radians), clear-of-edges band, slide ratio, max attempts, the
        gripper's retreat (finger length, metres))``.

    Returns
    -------
    status : int
        ``SOLVED``, ``INITIAL_TILT`` ... ``FINAL_COLLIDES`` (the end's tilt in ``floats``)
        or ``INFEASIBLE``.
    ints : (11,) int
        Attempts, exhausted, no path in the whole graph, and the last one-grasp failure:
        its kind (0 none, 1 grid search, 2 off the workspace), ``pivot_search``'s code,
        reached, code2, any_stable, gravity_ok, whether it had a goal table, the state
        off the workspace.
    floats : (6,) float
        The two ends' tilts (radians), the last grid failure's relative-angle change
        (degrees) and the gripper position off the workspace (metres).
    R_all : (2n, 3, 3) float
        The waypoints' object-to-world rotations, then their gripper-to-world ones.
    obj_pos, grp_pos : (n, 3) float
    codes : (n,) uint8
        The waypoints' modes (``MODES``).
    seg_grasp, seg_len : (s,) int
        Each segment's grasp (its model index; -1: the initial end's frame, -2: the
        final's) and its held waypoints.
    rotation, translation : float
        ``_positions.plan_arrays``'s.
    """
    R_i, G_i, grasp_i, g_i, keyed_i, R_f, G_f, grasp_f, g_f, keyed_f, same = ends
    X, REF, SIDE, CEN, CORNERS, FREE = grasps
    usable_tilt, least_tilt, least_angle, rest_tilt, col_row, col_h, col_basic, col_tneed, R_place = tables
    kernel_limits, kernel_table, tilt, max_turn, step, clear, min_ratio, max_attempts, retreat = search
    ints = np.zeros(11, dtype=np.int64)
    floats = np.zeros(6)
    none_R = np.empty((0, 3, 3))
    none_p = np.empty((0, 3))
    none_i = np.zeros(0, dtype=np.int64)
    nothing = (none_R, none_p, none_p, np.zeros(0, dtype=np.uint8), none_i, none_i, 0.0, 0.0)
    # The ends on their grasps (planner._problem_ends).
    G_is, _, tilt_i, free_i = end_pose(R_i, G_i, grasp_i)
    G_fs, _, tilt_f, free_f = end_pose(R_f, G_f, grasp_f)
    floats[0], floats[1] = tilt_i, tilt_f
    if tilt_i > tilt + 1e-6:
        return (INITIAL_TILT, ints, floats) + nothing  # noqa: RUF005 (what numba compiles)
    if not free_i:
        return (INITIAL_COLLIDES, ints, floats) + nothing  # noqa: RUF005
    if tilt_f > tilt + 1e-6:
        return (FINAL_TILT, ints, floats) + nothing  # noqa: RUF005
    if not free_f:
        return (FINAL_COLLIDES, ints, floats) + nothing  # noqa: RUF005
    ptr, idx, eid, E, V = _problem_graph(graph, rest_tilt, g_i, g_f, tilt, same)
    e_ptr, e_grasp = graph[3], graph[4]
    INIT, FINAL = V, V + 1
    removed = np.zeros(E + 2 * V + 1, dtype=np.bool_)
    if _shortest_path(ptr, idx, eid, removed, INIT, FINAL).shape[0] == 0:
        ints[2] = 1
    no_table = np.zeros(0, dtype=np.bool_)
    no_columns = (np.zeros(0), no_table, np.zeros(0))
    attempts = 0
    while ints[2] == 0 and attempts < max_attempts:
        path = _shortest_path(ptr, idx, eid, removed, INIT, FINAL)
        if path.shape[0] == 0:
            break
        # RegraspSearch.plan_path: every edge of the path, each over its grasps in order.
        seg_codes = []
        seg_parts = []
        R_s = R_i
        t_xy = np.zeros(0)
        failed = -1
        for p in range(path.shape[0] - 1):
            a, b = path[p], path[p + 1]
            lo_ab, hi_ab = min(a, b), max(a, b)
            if hi_ab == FINAL and lo_ab == INIT:
                e, n_g = E + 2 * V, 1
            elif hi_ab == INIT:
                e, n_g = E + lo_ab, 1
            elif hi_ab == FINAL:
                e, n_g = E + V + lo_ab, 1
            else:
                for q in range(ptr[lo_ab], ptr[lo_ab + 1]):
                    if idx[q] == hi_ab:
                        e = eid[q]
                n_g = e_ptr[e + 1] - e_ptr[e]
            # The goal placement turned to the yaw nearest the start (RegraspSearch._edge_pairs).
            R_b = R_f if b == FINAL else yaw_towards(R_place[b], R_s)
            found = False
            for kg in range(n_g):
                # The grasp: an end's frame, or a model grasp of a placement edge.
                if e >= E:
                    code = -1 if (e == E + 2 * V or e < E + V) else -2
                else:
                    code = e_grasp[e_ptr[e] + kg]
                if code == -1:
                    grasp, g, keyed = grasp_i, g_i, keyed_i
                elif code == -2:
                    grasp, g, keyed = grasp_f, g_f, keyed_f
                else:
                    grasp, g, keyed = (
                        (X[code], REF[code], SIDE[code], CEN[code], CORNERS[code], FREE[code]),
                        code,
                        True,
                    )
                # RegraspSearch._edge_pairs: at most one candidate per grasp.
                start_table = no_table
                columns = no_columns
                if a == INIT:
                    G_s = G_is
                else:
                    if not least_tilt[a, g] <= tilt:
                        continue  # no usable angle at the start placement: no candidate
                    start_table = usable_tilt[a, g] <= tilt
                    row = col_row[a, g] if keyed else -1
                    if row >= 0:
                        z0, z1, z2 = R_s[2, 0], R_s[2, 1], R_s[2, 2]
                        u0, u1, u2 = R_place[a, 2, 0], R_place[a, 2, 1], R_place[a, 2, 2]  # its up
                        if abs(z0 - u0) + abs(z1 - u1) + abs(z2 - u2) <= 1e-9:
                            columns = (col_h[row], col_basic[row], col_tneed[row])
                    G_s = R_s @ _rotation_deg(grasp, least_angle[a, g])
                goal_table = no_table
                G_goal = np.empty((0, 3))
                if b == FINAL:
                    G_goal = G_fs
                else:
                    if not least_tilt[b, g] <= tilt:
                        continue
                    goal_table = usable_tilt[b, g] <= tilt
                if attempts >= max_attempts:
                    break  # exhausted: RegraspSearch._plan_edge plans nothing more
                attempts += 1
                tabled = (start_table, goal_table)
                out = pivot_edge(
                    grasp, obj, R_s, G_s, R_b, G_goal, tabled, kernel_limits, max_turn, step, clear, columns,
                    table, kernel_table, min_ratio, t_xy,
                )  # fmt: skip
                if out[0] != 0:
                    ints[3], ints[4], ints[5], ints[6] = 1, out[0], out[5], out[6]
                    ints[7], ints[8], ints[9] = out[7], out[8], goal_table.shape[0] > 0
                    floats[2] = out[10] - out[9]
                    continue
                if out[13] >= 0:
                    ints[3], ints[10] = 2, out[13]
                    for c in range(3):
                        floats[3 + c] = out[12][out[13], c]
                    continue
                seg_codes.append(code)
                seg_parts.append((out[1], out[2], out[11], out[12], out[3]))
                found = True
                break
            if not found:
                failed = e
                break
            R_obj, t = seg_parts[-1][0], seg_parts[-1][2]
            R_s = R_obj[R_obj.shape[0] - 1]
            t_xy = t[t.shape[0] - 1, :2]
        if failed >= 0:
            removed[failed] = True
            continue
        ints[0] = attempts
        return (SOLVED, ints, floats) + _assemble(seg_codes, seg_parts, retreat)  # noqa: RUF005
    ints[0] = attempts
    ints[1] = attempts >= max_attempts
    return (INFEASIBLE, ints, floats) + nothing  # noqa: RUF005


@njit(cache=True)
def _assemble(seg_codes, seg_parts, retreat):
    """The plan's arrays from its held segments, as ``assemble.build_plan`` lays them out:
    two free waypoints between segments (the object at rest, the gripper backing off the
    grasp it leaves and coming in to the next), then ``plan_arrays``."""
    S = len(seg_parts)
    n = 2 * (S - 1)
    for s in range(S):
        n += seg_parts[s][0].shape[0]
    R_all = np.empty((2 * n, 3, 3))
    obj_pos = np.empty((n, 3))
    grp_pos = np.empty((n, 3))
    codes = np.empty(n, dtype=np.uint8)
    seg_grasp = np.empty(S, dtype=np.int64)
    seg_len = np.empty(S, dtype=np.int64)
    held_lo = np.empty(S, dtype=np.int64)
    held_hi = np.empty(S, dtype=np.int64)
    k = 0
    for s in range(S):
        R_obj, R_grp, t, grp, rolls = seg_parts[s]
        m = R_obj.shape[0]
        if s > 0:
            pR, pG, pt, pg, _ = seg_parts[s - 1]
            last = pR.shape[0] - 1
            for f in range(2):
                _copy_pose(R_all, k + f, pR, last)
                _copy_row(obj_pos, k + f, pt, last)
                codes[k + f] = _FREE
            _copy_pose(R_all, n + k, pG, last)
            _copy_pose(R_all, n + k + 1, R_grp, 0)
            _copy_row(grp_pos, k, pg, last)
            _copy_row(grp_pos, k + 1, grp, 0)
            k += 2
        held_lo[s] = k
        for w in range(m):
            _copy_pose(R_all, k + w, R_obj, w)
            _copy_pose(R_all, n + k + w, R_grp, w)
            _copy_row(obj_pos, k + w, t, w)
            _copy_row(grp_pos, k + w, grp, w)
            codes[k + w] = rolls[w]  # 0 pivot, 1 roll
        k += m
        held_hi[s] = k
        seg_grasp[s] = seg_codes[s]
        seg_len[s] = m
    rotation, translation = plan_arrays(
        R_all, grp_pos, held_lo, held_hi, np.zeros(S, dtype=np.bool_), retreat
    )
    return R_all, obj_pos, grp_pos, codes, seg_grasp, seg_len, rotation, translation


@njit(cache=True, inline="always")
def _copy_pose(out, i, R, j):
    """``out[i] = R[j]`` for (3, 3) entries, element by element (no view made)."""
    for a in range(3):
        for b in range(3):
            out[i, a, b] = R[j, a, b]


@njit(cache=True, inline="always")
def _copy_row(out, i, x, j):
    """``out[i] = x[j]`` for (3,) rows, element by element."""
    for a in range(3):
        out[i, a] = x[j, a]


guard_cache(pivot_problem, _gridsearch, _positions, _pivotedge)
