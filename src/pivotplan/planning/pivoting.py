"""The pivoting one-grasp planner (Sec. IV-B): stage 1 on the object/gripper angle grid, stage 2 rolling.

Stage 1, *regrasping*: the grasp axis stays fixed in the world and the object turns about
it (object angle phi) while the gripper turns about it too (gripper angle psi), until the
object-gripper relative angle ``theta = theta_start + psi - phi`` is the final one. Stage
2, *reorienting*: a firm grasp rolls the object along the SLERP to its final pose. The
grid is searched by the compiled dynamic programme of :mod:`._gridsearch`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mechanics import pivot_plane
from .onegrasp import GraspFrame, Limits, Motion, OneGraspResult, held_ok

__all__ = ["exact_goal_reached", "plan_pivoting"]

_DEG = np.pi / 180.0
#: A start angle's fraction of a degree this far from 1e-6 and from 1 - 1e-6 reads the
#: collision-free table as ``GraspFrame.free_at`` does at every ``k + frac`` (free_at
#: takes an angle within 1e-6 of a whole degree as that degree, else both neighbours;
#: ``k + frac`` is exact to about 1e-13 for k < 360): by ``_lookup``, whole tables.
_CLEAR_OF_EDGES = 1e-9


def plan_pivoting(
    ctx,
    gf: GraspFrame,
    R_s: np.ndarray,
    G_s: np.ndarray,
    R_f: np.ndarray,
    G_f: np.ndarray | None,
    lim: Limits,
    *,
    start_table: np.ndarray | None = None,
    goal_table: np.ndarray | None = None,
) -> OneGraspResult:
    """Plan stage 1 (pivot/roll about the fixed grasp axis) and stage 2 (rolling).

    Parameters
    ----------
    ctx : PlanningContext
        Provides ``hull_vertices`` (P), ``simplified_vertices`` (P^) and ``com``.
    gf : GraspFrame
    R_s, G_s : (3, 3) float
        Start object-to-world rotation, and a gripper-to-world rotation on the grasp:
        the start itself, or (with ``start_table``) the reference of the grid rows.
    R_f : (3, 3) float
        Goal object rotation.
    G_f : (3, 3) float or None
        Goal gripper rotation (None with ``goal_table``).
    lim : Limits
    start_table : (360,) bool, optional
        The object starts in a placement and may be grasped at any of these relative
        angles (degrees): the search starts from all of them at once.
    goal_table : (360,) bool, optional
        The object ends in a placement and may be released at any of these angles.

    Returns
    -------
    OneGraspResult
    """
    n = R_s @ gf.x_obj
    plane = pivot_plane(n)
    theta_s = float(np.degrees(gf.angle(R_s.T @ G_s)))
    if goal_table is None:
        F_f = R_f.T @ G_f
        theta_f = float(np.degrees(gf.angle(F_f)))
    else:
        F_f = np.eye(3)
        theta_f = theta_s
    if start_table is None:
        refused = _start_refusal(ctx, gf, R_s, G_s, theta_s, lim)
        if refused is not None:
            return refused
    grid = _grid_rows(gf, n, G_s, lim)
    if grid is None:
        return OneGraspResult(None, "the grasp axis leaves no gripper angle within the tilt limit", "middle")
    delta = theta_f - theta_s
    gravity_ok = plane.s >= lim.min_gravity_share
    geom, glim = _grid_records(ctx, gf, n, plane, R_s, R_f, F_f, lim, gravity_ok)
    found = _search_grid(grid, geom, glim, gf, theta_s, delta, start_table, goal_table, lim.max_turn_deg)
    if found.best is None:
        return _no_path(found, gravity_ok, delta, goal_table)
    return _motion(found.best, grid.i0, n, R_s, G_s, R_f, F_f, G_f, goal_table)


@dataclass(frozen=True)
class _GridRows:
    """The grid's rows: gripper angles about the axis, relative to G_s, inside the tilt band.

    The band is one interval of width < 180 degrees (tilt is the arccos of a cosine of
    the angle), so rows never wrap around.
    """

    rows: np.ndarray  # (r,) int degrees from G_s
    lo: int  # index of the first row in -180..179
    band: np.ndarray  # (r,) bool
    low_off: np.ndarray  # (r,) float: lowest gripper-box corner below the gripper origin
    i0: int  # the row of G_s itself


@dataclass(frozen=True)
class _Found:
    # (d, j, r, goal_psi, pre, post, feasible, stable, R_goal) of the cheapest path, or None
    best: tuple | None
    reached: int
    code2: int
    any_stable: bool


def _start_refusal(ctx, gf: GraspFrame, R_s, G_s, theta_s: float, lim: Limits) -> OneGraspResult | None:
    """Why the start state itself cannot be held, or None."""
    t_ok, c_ok, w_ok = held_ok(ctx, gf, R_s[None], G_s[None], lim)
    if not bool(gf.free_at(theta_s)):
        return OneGraspResult(None, "the start gripper angle collides with the object", "start")
    if not (t_ok[0] and c_ok[0] and w_ok[0]):
        why = "tilt limit" if not t_ok[0] else ("table" if not c_ok[0] else "workspace height")
        return OneGraspResult(None, f"the start state violates the {why}", "start")
    return None


def _grid_rows(gf: GraspFrame, n: np.ndarray, G_s: np.ndarray, lim: Limits) -> _GridRows | None:
    """The rows within the tilt band (None when there are none)."""
    from ._gridsearch import grid_rows

    lo, band, low_off = grid_rows(np.ascontiguousarray(n, dtype=float), G_s, gf.corners, float(lim.tilt))
    if lo < 0:
        return None
    return _GridRows(np.arange(lo - 180, lo - 180 + len(band)), lo, band, low_off, 180 - lo)


def _grid_records(ctx, gf: GraspFrame, n, plane, R_s, R_f, F_f, lim: Limits, gravity_ok: bool):
    """The kernel's object, grasp and limit records (the same for both directions)."""
    from ._gridrecords import GraspGeometry, GridLimits

    # The axis height over the contact is off by the arm's height error plus the grasp's
    # position error on the object; for a tilted axis that moves the contact dz / s in
    # the pivot plane.
    dz = float(lim.height_error) + float(lim.grasp_margin)
    dz_plane = dz / plane.s if plane.s > 0 else np.inf
    # Writable copies: the compiled kernel is typed on writable arrays (cached models
    # are read-only), and one signature avoids a second compilation.
    x_obj, ref, side, center = gf.kernel_vectors
    geom = GraspGeometry(
        x_obj,
        ref,
        side,
        gf.corners,
        center,
        ctx.simplified_vertices,
        ctx.simplified_edges,
        ctx.com,
        np.ascontiguousarray(n, dtype=float),
        np.ascontiguousarray(plane.x, dtype=float),
        np.ascontiguousarray(plane.y, dtype=float),
        np.ascontiguousarray(R_s, dtype=float),
        R_f,
        F_f,
        *ctx.simplified_adjacency,
    )
    glim = GridLimits(
        float(np.cos(lim.tilt)),
        float(lim.table_clearance),
        float(lim.z_min),
        float(lim.z_max),
        float(lim.hausdorff),
        bool(lim.robust),
        bool(gravity_ok),
        float(lim.com_margin),
        float(lim.grasp_margin),
        float(lim.lever_margin),
        float(lim.contact_tie),
        float(lim.max_normal_force),
        float(dz_plane),
        float(np.radians(lim.pivot_error_deg)),
        float(np.radians(max(lim.pivot_swing_deg, lim.pivot_error_deg))),
    )
    return geom, glim


def _search_grid(
    grid: _GridRows, geom, glim, gf: GraspFrame, theta_s, delta, start_table, goal_table, J
) -> _Found:
    """The least-rotation path over both directions of object rotation."""
    from ._gridrecords import GridStart
    from ._gridsearch import search_both

    rows, lo, band, low_off, i0 = grid.rows, grid.lo, grid.band, grid.low_off, grid.i0
    exact_goal = abs(delta - np.rint(delta)) < 1e-6
    # The relative angle of cell (j, i) is theta_s + (i - i0) - d j: one lookup table
    # per grasp, indexed by the floor of that angle, serves the whole grid.
    base = int(np.floor(theta_s))
    frac = theta_s - base
    # entry k: relative angle k + frac (a writable copy: the kernel's one signature)
    if frac == 0.0:
        free_table = np.array(gf.free, dtype=bool)
    elif abs(frac - 1e-6) > _CLEAR_OF_EDGES and abs(1.0 - frac - 1e-6) > _CLEAR_OF_EDGES:
        free_table = _lookup(gf.free, frac)
    else:  # within a hair of free_at's 1e-6 rule: its own arithmetic
        free_table = np.asarray(gf.free_at(np.arange(360) + frac))
    if start_table is not None:
        sources = _lookup(start_table, frac)[(base + rows) % 360]
    else:
        sources = rows == 0
    goal_lookup = _lookup(goal_table, frac) if goal_table is not None else None
    goal_lookup_arr = goal_lookup if goal_lookup is not None else np.zeros(360, dtype=bool)
    start = GridStart(
        0, float(delta), bool(exact_goal), float(theta_s), _DEG, np.inf, int(i0), int(base), int(lo)
    )
    best, reached, code2, any_stable = search_both(
        sources, band, low_off, free_table, goal_lookup_arr, goal_lookup is not None, J + 1, geom, glim, start
    )
    if best[1] == 0:
        return _Found(None, reached, code2, any_stable)
    return _Found(best[1:], reached, code2, any_stable)


def _no_path(found: _Found, gravity_ok: bool, delta: float, goal_table) -> OneGraspResult:
    """Why the grid has no path, by level (Sec. IV-B's bottom and middle levels)."""
    reached, code2, any_stable = found.reached, found.code2, found.any_stable
    if reached and code2:
        why2 = {
            1: "exceeds the tilt limit",
            2: "puts the gripper into the table",
            3: "leaves the workspace height",
        }[int(code2)]
        return OneGraspResult(None, f"reorienting stage: rolling to the final pose {why2}", "middle")
    if not gravity_ok:
        why = (
            "the grasp axis is too close to vertical for pivoting, and rolling alone "
            "cannot change the relative angle"
        )
    elif not any_stable and not exact_goal_reached(delta, goal_table):
        return OneGraspResult(
            None,
            "object rotation planning: pivoting is unstable (condition (3), robustly) at "
            "every object angle the search reached, and rolling alone cannot change the "
            "relative angle",
            "bottom",
        )
    else:
        why = (
            "no path in the object/gripper angle grid reaches the final relative angle "
            "within the tilt limit, the collision-free angles and the table"
        )
    return OneGraspResult(None, f"gripper rotation planning: {why}", "middle")


_PIVOT, _ROLL = "pivot", "roll"  # the modes, by stage_one's roll flag


def _motion(best: tuple, i0: int, n, R_s, G_s, R_f, F_f, G_f, goal_table) -> OneGraspResult:
    """The path's object and gripper rotations, stage 1 then stage 2, with their modes."""
    from ._gridsearch import path_motion

    d, j, r, goal_psi, pre, post, feasible, stable, R_goal = best
    if goal_table is not None:
        R_f = R_goal  # the placement, turned to the yaw this path rolls to
    # A pivot run ends only where the grid allows it to end (see _gridsearch.grid_search).
    R_obj, R_grp, rolls, rotation, ok = path_motion(
        int(j),
        int(r),
        int(d),
        pre,
        post,
        feasible,
        stable,
        int(i0),
        float(goal_psi),
        np.ascontiguousarray(n, dtype=float),
        np.ascontiguousarray(R_s, dtype=float),
        np.ascontiguousarray(G_s, dtype=float),
        np.ascontiguousarray(R_f, dtype=float),
        _NONE if goal_table is not None else np.ascontiguousarray(F_f, dtype=float),
        _NONE if G_f is None or goal_table is not None else np.ascontiguousarray(G_f, dtype=float),
        _DEG,
    )
    if not ok:  # pragma: no cover - a broken table
        raise RuntimeError("gripper rotation path reconstruction failed: inconsistent cost table")
    modes = tuple([_ROLL if x else _PIVOT for x in rolls.tolist()])
    return OneGraspResult(Motion(R_obj, R_grp, modes), gripper_rotation_deg=float(rotation))


_NONE = np.zeros((0, 3))  # no matrix, for path_motion


def exact_goal_reached(delta: float, goal_table) -> bool:
    """Whether the goal needs no change of relative angle (so rolling alone could do)."""
    if goal_table is not None:
        return True  # any usable release angle will do, including the current one
    return abs((delta + 180.0) % 360.0 - 180.0) < 1e-6


def _lookup(table: np.ndarray, frac: float) -> np.ndarray:
    """A per-degree table read at angles ``k + frac``: both neighbours must hold."""
    t = np.asarray(table, dtype=bool)
    if abs(frac) < 1e-6:
        return t.copy()
    after = np.concatenate((t[1:], t[:1]))  # entry k + 1
    return after if abs(frac - 1.0) < 1e-6 else t & after


def _backtrack_cells(j, i, d, pre, post, feasible, stable) -> np.ndarray:
    """The path's cells ``(m, 2)``, walked back through the cost tables to a start cell."""
    from ._gridsearch import backtrack

    cells = backtrack(int(j), int(i), int(d), pre, post, feasible, stable)
    if len(cells) == 0:  # pragma: no cover - a broken table
        raise RuntimeError("gripper rotation path reconstruction failed: inconsistent cost table")
    return cells


def _backtrack(j, i, d, pre, post, feasible, stable) -> list[tuple[int, int]]:
    """:func:`_backtrack_cells` as a list of ``(column, row)``."""
    return [(int(a), int(b)) for a, b in _backtrack_cells(j, i, d, pre, post, feasible, stable)]
