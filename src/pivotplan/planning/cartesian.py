"""Top level of the planner: gripper and object translations along a held segment.

Rotations are given; positions follow from the contact with the table. In pivot
and roll motions the object keeps touching the table (its real lowest point at
z = 0). Where Theorem 2 says the contact cannot slide, the contact point stays
put (the object turns about it); where sliding is possible, the gripper also
moves towards the workspace centre, as the paper does. In carry motions the
object is lifted clear of the table.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

# A slide is planned only where the normal force while sliding stays within 1/0.25 = 4
# times the static one (see mechanics.jam_vectors): close to a jam, small errors in
# friction or contact would make it one.
SLIDE_MIN_RATIO = 0.25

__all__ = ["SLIDE_MIN_RATIO", "Placed", "left_workspace", "place_carry", "place_on_table", "table_object"]


@dataclass(frozen=True, eq=False)
class Placed:
    """Positions of a held segment, or why it leaves the workspace."""

    object_pos: np.ndarray | None  # (n, 3)
    gripper_pos: np.ndarray | None  # (n, 3)
    reason: str | None = None


def place_on_table(
    ctx,
    gf,
    R_obj: np.ndarray,
    pivot: np.ndarray,
    start_xy: np.ndarray,
    lim,
) -> Placed:
    """Object and gripper positions for pivot/roll states resting on the table.

    Parameters
    ----------
    ctx : PlanningContext
        Gives the real hull and P^, the workspace box (``workspace_min``,
        ``workspace_max``) and ``slide_step``, the largest gripper move towards the
        workspace centre per sliding state (metres).
    gf : GraspFrame
    R_obj : (n, 3, 3) float
        Object-to-world rotations.
    pivot : (n,) bool
        Whether the motion arriving at state k is a pivot (``modes[k] == "pivot"``).
    start_xy : (2,) float
        Gripper xy at state 0.
    lim : Limits
        Gives the table friction interval (a slide must be possible for every value in
        it), the Hausdorff bound of P^, robustness and the contact tie (metres).
    """
    table_positions = _kernels().table_positions

    # Which corner a motion turns about is a question of rounding only (a face on the
    # table): a band far below the checker's 1e-6 D, so that the corner taken is one the
    # checker also sees on the table. The stability tests use the wide ``tie``.
    # pivot[k]: the motion from state k - 1 to k may slide, judged (Theorem 2, robustly)
    # at the state it starts from.
    pivot = np.array(pivot, dtype=bool)
    pivot[0] = False
    hull, corner_tie, hull_ptr, hull_idx, P_hat, edges, adjacency, centre, slide_step, ws_min, ws_max = (
        ctx.table_object
    )
    hausdorff, robust, tie, mu_lo, mu_hi = lim.kernel_table
    grasp = gf.kernel_grasp  # (x_obj, ref, side, center, ...), writable float copies
    t, gripper, out = table_positions(
        np.ascontiguousarray(R_obj),
        pivot,
        hull,
        corner_tie,
        hull_ptr,
        hull_idx,
        grasp[0],
        grasp[3],
        P_hat,
        edges,
        adjacency,
        hausdorff,
        robust,
        tie,
        mu_lo,
        mu_hi,
        SLIDE_MIN_RATIO,
        centre,
        slide_step,
        np.ascontiguousarray(start_xy, dtype=float),
        ws_min,
        ws_max,
    )
    if out >= 0:
        return Placed(None, None, left_workspace(out, gripper[out]))
    return Placed(t, gripper)


def left_workspace(out: int, position: np.ndarray) -> str:
    """Why a held segment cannot be placed: its gripper leaves the workspace box first at
    state ``out``, at ``position`` (3,) (world frame, metres)."""
    return (
        f"Cartesian planning: the gripper leaves the workspace box at step {out} "
        f"(at {np.round(position, 4).tolist()})"
    )


@functools.cache
def _kernels():
    """The compiled :mod:`._positions`, imported when first needed (reading this module
    needs no numba) and then at once."""
    from . import _positions

    return _positions


def table_object(ctx) -> tuple:
    """What :func:`place_on_table` reads of a context, as the kernel takes it (made once
    per context): ``(hull (m, 3), corner band (metres), hull adjacency (2 arrays), P^
    (k, 3), its edges (e, 2), its adjacency with the edge of each entry (3 arrays),
    workspace centre xy (2,), slide step (metres), workspace min and max (3,))``."""
    hull_ptr, hull_idx = ctx.hull_adjacency
    return (
        ctx.hull_vertices,
        1e-9 * float(ctx.diagonal),
        hull_ptr,
        hull_idx,
        ctx.simplified_vertices,
        ctx.simplified_edges,
        (*ctx.simplified_adjacency, ctx.simplified_adjacency_edges),
        ctx.workspace_centre_xy,
        float(ctx.slide_step),
        ctx.workspace_min,
        ctx.workspace_max,
    )


def place_carry(
    ctx,
    gf,
    R_obj: np.ndarray,
    R_grp: np.ndarray,
    start_xy: np.ndarray,
    *,
    workspace_min: np.ndarray,
    workspace_max: np.ndarray,
    lift_clearance: float,
    table_clearance: float,
) -> tuple[Placed, np.ndarray]:
    """Positions for pick-and-place: rest, lift, turn in the air at one height, lower.

    Returns
    -------
    Placed
        For the states ``[start on table, R_obj... (lifted), end on table]``.
    index : (n + 2,) int
        Which input rotation each output state uses.
    """
    hull = ctx.hull_vertices
    m = gf.center
    rel = hull - m  # hull relative to the grasp midpoint
    low_obj = np.einsum("nj,vj->nv", R_obj[:, 2, :], rel).min(axis=1)  # object below gripper
    low_box = (R_grp @ gf.corners.T)[:, 2, :].min(axis=1)
    height_rest = -low_obj  # gripper height when the object touches the table
    need = np.maximum(-low_obj + lift_clearance, -low_box + table_clearance + lift_clearance)
    h_air = float(need.max())
    h_air = max(h_air, float(height_rest[0]), float(height_rest[-1]))
    idx = np.concatenate([[0], np.arange(len(R_obj)), [len(R_obj) - 1]])
    z = np.concatenate([[height_rest[0]], np.full(len(R_obj), h_air), [height_rest[-1]]])
    gripper = np.column_stack([np.tile(start_xy, (len(idx), 1)), z])
    obj = gripper - np.einsum("nij,j->ni", R_obj[idx], m)
    out = np.any((gripper < workspace_min - 1e-9) | (gripper > workspace_max + 1e-9), axis=1)
    if out.any():
        return (
            Placed(
                None,
                None,
                f"Cartesian planning: lifting needs the gripper at z = {h_air:.3g} m, "
                "outside the workspace box",
            ),
            idx,
        )
    return Placed(obj, gripper), idx
