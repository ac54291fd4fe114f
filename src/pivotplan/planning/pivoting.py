"""The pivoting one-grasp planner (Sec. IV-B): stage 1 on the object/gripper angle grid, stage 2 rolling.

Stage 1, *regrasping*: the grasp axis stays fixed in the world and the object turns about
it (object angle phi) while the gripper turns about it too (gripper angle psi), until the
object-gripper relative angle ``theta = theta_start + psi - phi`` is the final one. Stage
2, *reorienting*: a firm grasp rolls the object along the SLERP to its final pose. The
grid is searched by the compiled dynamic programme of :mod:`._gridsearch`."""

from __future__ import annotations

import numpy as np

from ..plans.modes import MODES
from ._gridsearch import pivot_search  # compiled
from .onegrasp import GraspFrame, Limits, Motion, OneGraspResult

__all__ = ["CLEAR_OF_EDGES", "exact_goal_reached", "failure", "plan_pivoting", "search_args"]

_DEG = np.pi / 180.0
#: A start angle's fraction of a degree this far from 1e-6 and from 1 - 1e-6 reads the
#: collision-free table as ``GraspFrame.free_at`` does at every ``k + frac`` (free_at
#: takes an angle within 1e-6 of a whole degree as that degree, else both neighbours;
#: ``k + frac`` is exact to about 1e-13 for k < 360): by ``_gridsearch._lookup``, whole tables.
CLEAR_OF_EDGES = 1e-9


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
    start_columns: tuple | None = None,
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
    start_columns : tuple, optional
        ``PlanningContext.start_columns`` of the start placement (the grid's columns
        made beforehand); only for a start in that placement, at any yaw.

    Returns
    -------
    OneGraspResult
    """
    code, R_obj, R_grp, rolls, rotation, reached, code2, any_stable, gravity_ok, theta_s, theta_f = (
        pivot_search(*search_args(ctx, gf, R_s, G_s, R_f, G_f, lim, start_table, goal_table, start_columns))
    )
    if code == 0:
        # rolls as bytes are the modes' codes: 0 pivot, 1 roll
        motion = Motion(R_obj, R_grp, rolls.view(np.uint8), ~rolls)
        return OneGraspResult(motion, gripper_rotation_deg=float(rotation))
    return failure(code, reached, code2, any_stable, gravity_ok, theta_f - theta_s, goal_table)


def search_args(ctx, gf, R_s, G_s, R_f, G_f, lim, start_table, goal_table, start_columns) -> tuple:
    """:func:`plan_pivoting`'s arguments as ``_gridsearch.pivot_search`` takes them (the
    grasp axis in the world, its pivot plane and the relative angles are made by the
    kernel)."""
    return (
        gf.kernel_grasp,
        ctx.kernel_object,
        _matrix(R_s),
        _matrix(G_s),
        _matrix(R_f),
        _NONE if goal_table is not None or G_f is None else _matrix(G_f),
        (_table(start_table), _table(goal_table)),
        lim.kernel_limits,
        int(lim.max_turn_deg),
        _DEG,
        CLEAR_OF_EDGES,
        _NO_COLUMNS if start_columns is None else start_columns,
    )


def failure(code: int, reached: int, code2: int, any_stable, gravity_ok, delta: float, goal_table):
    """The :class:`OneGraspResult` of a grid search that gives no motion (``code`` of
    ``_gridsearch.pivot_search``, not 0), with the reason and the failing level;
    ``delta``: final minus start relative angle, degrees."""
    if code == 6:
        return _no_path(reached, code2, any_stable, gravity_ok, delta, goal_table)
    if code in _REFUSALS:
        return OneGraspResult(None, _REFUSALS[code], "middle" if code == 5 else "start")
    raise RuntimeError(
        "gripper rotation path reconstruction failed: inconsistent cost table"
    )  # pragma: no cover


#: Why one_grasp_search gives no motion, by its code (6, no path: _no_path says why).
_REFUSALS = {
    1: "the start gripper angle collides with the object",
    2: "the start state violates the tilt limit",
    3: "the start state violates the table",
    4: "the start state violates the workspace height",
    5: "the grasp axis leaves no gripper angle within the tilt limit",
}
_NONE = np.zeros((0, 3))  # no matrix, for the kernel
_NO_TABLE = np.zeros(0, dtype=bool)
_NO_COLUMNS = (np.zeros(0), _NO_TABLE, np.zeros(0))


def _matrix(a: np.ndarray) -> np.ndarray:
    """``a`` as a writable C-contiguous float array (the kernel's one signature), copied
    only when it is not one."""
    if a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=float)


def _table(table: np.ndarray | None) -> np.ndarray:
    """A placement's table of usable angles (360,) as the kernel takes it, (0,): none."""
    if table is None:
        return _NO_TABLE
    t = np.asarray(table)
    return (
        t if t.dtype == np.bool_ and t.flags.c_contiguous and t.flags.writeable else np.array(t, dtype=bool)
    )


def _no_path(
    reached: int, code2: int, any_stable: bool, gravity_ok: bool, delta: float, goal_table
) -> OneGraspResult:
    """Why the grid has no path, by level (Sec. IV-B's bottom and middle levels)."""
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


assert MODES[:2] == ("pivot", "roll")  # the codes plan_pivoting gives the modes


def exact_goal_reached(delta: float, goal_table) -> bool:
    """Whether the goal needs no change of relative angle (so rolling alone could do)."""
    if goal_table is not None:
        return True  # any usable release angle will do, including the current one
    return abs((delta + 180.0) % 360.0 - 180.0) < 1e-6
