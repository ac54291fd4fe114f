"""One pivoting edge of the regrasp graph in one compiled call: the grid search, then the
object and gripper positions on the table.

``pivoting.plan_pivoting`` (the grid search, :func:`._gridsearch.pivot_search`) and
``cartesian.place_on_table`` (:func:`._positions.table_positions`) made in one call from
Python instead of two, with nothing built in between. It calls the kernels of two other
files: :func:`._kernelcache.guard_cache` keeps its cached code in step with them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import _gridsearch, _positions
from ._gridsearch import pivot_search
from ._kernelcache import guard_cache
from ._positions import table_positions

__all__ = ["pivot_edge"]


@njit(cache=True)
def pivot_edge(
    grasp, obj, R_s, G_s, R_f, G_f, tables, lim, J, step, clear_of_edges, columns, table, table_lim,
    min_ratio, t_xy,
):  # fmt: skip
    """:func:`._gridsearch.pivot_search`, and on a path the positions of its states on the table.

    Parameters
    ----------
    grasp, obj, R_s, G_s, R_f, G_f, tables, lim, J, step, clear_of_edges, columns
        As :func:`._gridsearch.pivot_search`.
    table : tuple
        ``cartesian.table_object`` of the context.
    table_lim : tuple
        ``Limits.kernel_table``.
    min_ratio : float
        ``cartesian.SLIDE_MIN_RATIO``.
    t_xy : (2,) float, or (0,)
        The object's origin xy at the start (world frame, metres); (0,): the gripper
        starts over the workspace centre (``table``'s centre).

    Returns
    -------
    ``pivot_search``'s eleven values, then ``t, gripper`` ((n, 3) object and gripper
    origins, world frame, metres; (0, 3) without a path) and ``out`` (the first state
    whose gripper leaves the workspace box; -1: none, or no path).
    """
    found = pivot_search(grasp, obj, R_s, G_s, R_f, G_f, tables, lim, J, step, clear_of_edges, columns)
    code, R_obj, rolls = found[0], found[1], found[3]
    if code != 0:
        none = np.empty((0, 3))
        return found + (none, none, -1)  # noqa: RUF005 (tuple concatenation: what numba compiles)
    hull, corner_tie, hull_ptr, hull_idx, P_hat, edges, adjacency, centre, slide_step, ws_min, ws_max = table
    hausdorff, robust, tie, mu_lo, mu_hi = table_lim
    n = R_obj.shape[0]
    # place_on_table's pivot: the motion arriving at state k may slide (state 0: none).
    pivot = np.empty(n, dtype=np.bool_)
    for k in range(n):
        pivot[k] = not rolls[k]
    pivot[0] = False
    x_obj, center = grasp[0], grasp[3]
    start_xy = np.empty(2)
    for c in range(2):
        if t_xy.shape[0] == 0:
            start_xy[c] = centre[c]
        else:  # the gripper over the grasp centre of the state the edge starts in
            m = R_obj[0, c, 0] * center[0] + R_obj[0, c, 1] * center[1] + R_obj[0, c, 2] * center[2]
            start_xy[c] = m + t_xy[c]
    t, gripper, out = table_positions(
        R_obj, pivot, hull, corner_tie, hull_ptr, hull_idx, x_obj, center, P_hat, edges, adjacency, hausdorff,
        robust, tie, mu_lo, mu_hi, min_ratio, centre, slide_step, start_xy, ws_min, ws_max,
    )  # fmt: skip
    return found + (t, gripper, out)  # noqa: RUF005


guard_cache(pivot_edge, _gridsearch, _positions)
