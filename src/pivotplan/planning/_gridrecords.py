"""The grid kernel's argument records (named tuples, which numba compiles as typed records) and its warm-up.

:func:`~._gridsearch.grid_search` takes four of them: the grid (:class:`GridCells`), the object
and grasp (:class:`GraspGeometry`), the limits (:class:`GridLimits`) and the search's start
(:class:`GridStart`). :func:`warm_up` loads (or compiles) the kernels with the argument types
the planner uses."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from .._slow import notice_if_slow


class GridCells(NamedTuple):
    """The grid of one search direction: ``J+1`` object-angle columns, ``n`` gripper-angle rows.

    The first four arrays are outputs, filled column by column as the search reaches them.
    """

    feasible: np.ndarray  # (J+1, n) bool
    stable: np.ndarray  # (J+1,) bool
    goal_cells: np.ndarray  # (J+1, n) bool, or (0, 0) for a single goal
    R_col: np.ndarray  # (J+1, 3, 3) object rotation per column
    sources: np.ndarray  # (n,) bool
    band: np.ndarray  # (n,) bool: rows within the tilt band
    low_off: np.ndarray  # (n,) float: lowest box corner below the gripper origin, metres; -inf off the band
    free_table: np.ndarray  # (360,) bool: collision-free relative angles (floor + fraction)
    goal_lookup: np.ndarray  # (360,) bool: usable release angles at the goal placement
    # The columns' object-only part made beforehand (_gridsearch.start_columns), or (0,).
    pre_h: np.ndarray = np.zeros(0)
    pre_basic: np.ndarray = np.zeros(0, dtype=np.bool_)
    pre_tneed: np.ndarray = np.zeros(0)


class GraspGeometry(NamedTuple):
    """The object and the grasp (object frame unless said otherwise; metres)."""

    x_obj: np.ndarray  # (3,) grasp axis
    ref: np.ndarray  # (3,) gripper z at relative angle 0
    side: np.ndarray  # (3,) gripper z at 90 degrees
    corners: np.ndarray  # (24, 3) gripper box corners, gripper frame
    center: np.ndarray  # (3,) grasp centre
    simplified_vertices: np.ndarray  # (k, 3) vertices of the simplified hull P^ (not P)
    edges: np.ndarray  # (e, 2) int64 edges of P^
    com: np.ndarray  # (3,) centre of mass
    n_axis: np.ndarray  # (3,) grasp axis, world frame
    plane_x: np.ndarray  # (3,) pivot plane's horizontal direction, world frame
    plane_y: np.ndarray  # (3,) pivot plane's in-plane up direction, world frame
    R_s: np.ndarray  # (3, 3) start object-to-world rotation
    R_f: np.ndarray  # (3, 3) final object-to-world rotation
    F_f: np.ndarray  # (3, 3) final gripper-to-object rotation (single goal)
    # The edges of P^ as adjacency lists (CSR: the neighbours of vertex v are
    # adj_idx[adj_ptr[v]:adj_ptr[v + 1]]), to find its lowest vertex by descent; empty:
    # look at every vertex.
    adj_ptr: np.ndarray = np.zeros(0, dtype=np.int64)
    adj_idx: np.ndarray = np.zeros(0, dtype=np.int64)


class GridLimits(NamedTuple):
    """What a cell must respect (metres, radians, object weights)."""

    cos_tilt: float
    clearance: float
    z_min: float
    z_max: float
    hausdorff: float
    robust: bool
    gravity_ok: bool
    com_margin: float
    grasp_margin: float
    lever_margin: float
    tie: float
    max_force: float
    dz_plane: float
    max_turn: float
    max_swing: float


class GridStart(NamedTuple):
    """Where and how this search runs."""

    d: int  # direction of object rotation, +1 or -1
    delta: float  # single goal: final minus reference relative angle, degrees
    exact_goal: bool
    theta0: float  # relative angle of row row0 in column 0, degrees
    step: float  # one grid step, radians
    bound: float  # cost of the best path so far (prunes)
    row0: int
    base: int  # floor of the start relative angle, degrees
    row_lo: int  # first row's offset in the 360-degree tables


_WARM = False


def warm_up(notice: Callable[[], None] | None = None) -> None:
    """Load (or compile) the kernels once, with the argument types the planner uses, so that
    planning times exclude it (one signature each: the single goal and the goal set).

    ``notice`` is called once if this takes more than a second, which happens when numba
    compiles the kernels (a fresh install, one to two minutes; later runs load them from numba's
    cache in well under a second): the command line says so instead of going silent.
    """
    global _WARM
    if _WARM:
        return
    with notice_if_slow(notice):
        _compile()
    _WARM = True


def _compile() -> None:
    """Call every kernel the planner calls from Python once, on tiny inputs of its
    argument types (the kernels they call are compiled with them)."""
    from ._gridsearch import end_poses, pivot_search, start_columns, yaw_towards
    from ._pivotedge import pivot_edge
    from ._pivotproblem import pivot_problem
    from ._positions import held_motion, plan_arrays, quaternions_from_matrices, table_positions

    eye = np.eye(3)
    v3 = np.array([1.0, 0.0, 0.0])
    none = np.zeros(0, dtype=np.int64)
    grasp = (v3, v3, v3, np.zeros(3), np.zeros((1, 3)), np.ones(360, dtype=bool))
    obj = (np.zeros((1, 3)), np.zeros((1, 2), dtype=np.int64), np.zeros(3), none, none, np.zeros((1, 3)))
    limits = (0.5, 0.9, 0.0, -1.0, 1.0, 0.0, True, 0.0, 0.0, 0.0, 0.0, np.inf, 0.0, 0.1, 0.2, 0.1)
    no_columns = (np.zeros(0), np.zeros(0, dtype=bool), np.zeros(0))
    no_table = np.zeros(0, dtype=bool)
    pivot_search(grasp, obj, eye, eye, eye, eye, (no_table, no_table), limits, 2, 0.1, 1e-9, no_columns)
    columns = start_columns(grasp, obj, v3, v3, v3, 1.0, eye, limits)
    assert columns[0].shape == (360,)
    yaw_towards(eye, eye)
    end_poses(eye, eye, grasp, eye, eye, grasp)
    held_motion(np.stack([eye, eye]), np.zeros((2, 3)), False)
    quaternions_from_matrices(np.stack([eye, eye]))
    lo, hi = np.zeros(1, dtype=np.int64), np.ones(1, dtype=np.int64)
    plan_arrays(np.stack([eye, eye]), np.zeros((1, 3)), lo, hi, np.zeros(1, dtype=bool), 0.1)
    two = np.stack([eye, eye])
    table_positions(
        two, np.ones(2, dtype=bool), np.zeros((1, 3)), 0.0, none, none, v3, v3, np.zeros((2, 3)),
        np.zeros((1, 2), dtype=np.int64), (none, none, none), 0.0, True, 0.0, 0.5, 0.5, 0.25, np.zeros(2),
        0.1, np.zeros(2), -np.ones(3), np.ones(3),
    )  # fmt: skip
    table = (
        np.zeros((1, 3)), 0.0, none, none, np.zeros((2, 3)), np.zeros((1, 2), dtype=np.int64),
        (none, none, none), np.zeros(2), 0.1, -np.ones(3), np.ones(3),
    )  # fmt: skip
    kernel_table = (0.0, True, 0.0, 0.5, 0.5)
    pivot_edge(
        grasp, obj, eye, eye, eye, eye, (no_table, no_table), limits, 2, 0.1, 1e-9, no_columns, table,
        kernel_table, 0.25, np.zeros(0),
    )  # fmt: skip
    # One placement, one grasp (PlanningContext.compiled_tables, compiled_graph); the
    # usable tilts read-only, as the context keeps them.
    usable = np.zeros((1, 1, 360))
    usable.flags.writeable = False
    one = np.zeros((1, 1))
    no_row = -np.ones((1, 1), dtype=np.int64)
    grasps = (
        v3[None],
        v3[None],
        v3[None],
        np.zeros((1, 3)),
        np.zeros((1, 1, 3)),
        np.ones((1, 360), dtype=bool),
    )
    columns = (np.zeros((0, 360)), np.zeros((0, 360), dtype=bool), np.zeros((0, 360)))
    tables = (usable, one, np.zeros((1, 1), dtype=np.int64), one, no_row, *columns, eye[None])
    graph = (np.zeros(2, dtype=np.int64), none, none, np.zeros(1, dtype=np.int64), none)
    ends = (eye, eye, grasp, 0, True, eye, eye, grasp, 0, True, True)
    search = (limits, kernel_table, 0.5, 2, 0.1, 1e-9, 0.25, 3, 0.1)
    assert pivot_problem(ends, grasps, tables, graph, obj, table, search)[0] == 1  # the initial tilt
