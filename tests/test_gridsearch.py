"""The grid dynamic programme (``_gridsearch.grid_search``) against an independent shortest path.

The kernel fills its grid from geometry as it goes, so a synthetic grid is made with
geometry that switches every check but the ones we choose:

* the grasp axis is vertical (world z) and the object starts at the identity, so
  column j is the object turned by ``d j`` degrees about z;
* the tilt, table and workspace limits are open (cos_tilt -2, clearance and z_min -inf,
  z_max inf), so a cell is usable exactly when its row is in ``band`` and its relative
  angle ``(i - row0) - d j`` is free in ``free_table`` (theta0 = base = 0);
* no margins, no height error (dz 0), no force bound; the grasp centre is at the origin,
  the centre of mass at angle alpha and the only hull vertex (the contact) at angle beta
  in the horizontal plane, and the pivot plane's x is world x. Condition (3) then holds
  in column j exactly when ``cos(alpha + d j)`` and ``cos(beta + d j)`` have the same
  sign: the angles set where the rolling zones are.

The reference is the lattice of the module docstring, searched with scipy's Dijkstra:
within a stable column the gripper turns one row for cost 1; between two stable columns
the row stays (cost 0) or moves one (cost 1); into or out of a column that is not stable
(a rolling zone) the row must move with the object (``+d``, cost 1). The goal adds the
stage-2 roll to the final pose (degrees), as the kernel does.
"""

import itertools

import numpy as np
import pytest
from scipy.sparse import coo_array
from scipy.sparse.csgraph import dijkstra

from pivotplan.planning._gridrecords import GraspGeometry, GridCells, GridLimits, GridStart
from pivotplan.planning._gridsearch import backtrack, grid_search

from .conftest import random_rotation

_DEG = np.pi / 180.0


def _rz(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _run_kernel(g: dict, bound: float = np.inf):
    """Call grid_search on the synthetic grid ``g`` (a path must cost less than ``bound``);
    (outputs, the filled cells record).

    Every value has the type the planner passes (float, int, bool, C-contiguous float64
    and bool arrays), so the kernel's cached compilation is used.
    """
    J1, nr, row0 = g["J1"], g["nr"], g["row0"]
    a, b = np.radians(g["alpha"]), np.radians(g["beta"])
    x, y, z = np.eye(3)
    geom = GraspGeometry(
        x.copy(),
        y.copy(),
        z.copy(),
        np.zeros((24, 3)),
        np.zeros(3),
        np.array([[np.cos(b), np.sin(b), 0.0]]),  # P^: one vertex, the contact
        np.zeros((0, 2), dtype=np.int64),
        np.array([np.cos(a), np.sin(a), 0.0]),  # centre of mass
        z.copy(),  # grasp axis: world z
        x.copy(),  # pivot plane x
        y.copy(),
        np.eye(3),  # R_s
        np.ascontiguousarray(g["R_f"], dtype=float),
        np.eye(3),  # F_f
    )
    lim = GridLimits(
        -2.0, -np.inf, -np.inf, np.inf, 0.0, True, True, 0.0, 0.0, 0.0, 0.0, np.inf, 0.0, 4 * _DEG, 10 * _DEG
    )
    goal_set = g["goal_lookup"] is not None
    cells = GridCells(
        np.zeros((J1, nr), dtype=bool),
        np.zeros(J1, dtype=bool),
        np.zeros((J1, nr) if goal_set else (0, 0), dtype=bool),
        np.empty((J1, 3, 3)),
        np.array(g["sources"], dtype=bool),
        np.array(g["band"], dtype=bool),
        np.zeros(nr),
        np.array(g["free"], dtype=bool),
        np.array(g["goal_lookup"] if goal_set else np.zeros(360), dtype=bool),
    )
    delta = float(g["delta"])
    exact = bool(abs(delta - round(delta)) < 1e-6)
    start = GridStart(int(g["d"]), delta, exact, 0.0, _DEG, float(bound), int(row0), 0, 180 - row0)
    return grid_search(cells, geom, lim, start), cells


def _masks(g: dict):
    """The usable cells (J1, nr) and the stable columns (J1,), computed here from the set-up."""
    J1, nr, d, row0 = g["J1"], g["nr"], g["d"], g["row0"]
    j, i = np.meshgrid(np.arange(J1), np.arange(nr), indexing="ij")
    rel = (i - row0) - d * j  # relative angle of each cell, degrees
    feasible = np.asarray(g["band"], bool)[i] & np.asarray(g["free"], bool)[rel % 360]
    turn = d * np.arange(J1)
    stable = np.sign(np.cos(np.radians(g["alpha"] + turn))) == np.sign(np.cos(np.radians(g["beta"] + turn)))
    goal = None
    if g["goal_lookup"] is not None:
        goal = feasible & np.asarray(g["goal_lookup"], bool)[rel % 360]
    return feasible, stable, goal


def _moves(j0, i0, j1, i1, d, feasible, stable):
    """Cost of one move of the lattice between two cells, or None if it is no move."""
    if not (feasible[j0, i0] and feasible[j1, i1]):
        return None
    if j1 == j0 and stable[j0] and abs(i1 - i0) == 1:
        return 1.0  # turn the gripper in place while the object pivots
    if j1 == j0 + 1:
        if stable[j0] and stable[j1]:
            return float(abs(i1 - i0)) if abs(i1 - i0) <= 1 else None
        return 1.0 if i1 - i0 == d else None  # rolling: the gripper turns with the object
    return None


def _reference(g: dict):
    """Least cost to every goal, by Dijkstra on the lattice: {(j, r): total cost}."""
    J1, nr, d, row0 = g["J1"], g["nr"], g["d"], g["row0"]
    feasible, stable, goal = _masks(g)
    rows, cols, costs = [], [], []
    for j in range(J1):
        for i in range(nr):
            for j1, i1 in ((j, i - 1), (j, i + 1), (j + 1, i - 1), (j + 1, i), (j + 1, i + 1)):
                if 0 <= j1 < J1 and 0 <= i1 < nr:
                    c = _moves(j, i, j1, i1, d, feasible, stable)
                    if c is not None:
                        rows.append(j * nr + i)
                        cols.append(j1 * nr + i1)
                        costs.append(c)
    graph = coo_array((costs, (rows, cols)), shape=(J1 * nr, J1 * nr)).tocsr()  # keeps the 0-cost moves
    starts = [i for i in range(nr) if g["sources"][i] and feasible[0, i]]
    if not starts:
        return {}, feasible, stable
    dist = dijkstra(graph, indices=starts, min_only=True).reshape(J1, nr)
    R_f = np.asarray(g["R_f"], dtype=float)
    totals = {}
    for j in range(J1):
        A = _rz(g["d"] * j)
        if goal is None:  # single goal: the row where the relative angle is the final one
            gpsi = (g["delta"] + d * j + 180.0) % 360.0 - 180.0
            r = round(gpsi) + row0
            exact = abs(g["delta"] - round(g["delta"])) < 1e-6
            # The last fraction of a degree is a pivot: only in a stable column.
            if not (0 <= r < nr) or not np.isfinite(dist[j, r]) or (not exact and not stable[j]):
                continue
            roll = np.degrees(np.arccos(np.clip((np.trace(A.T @ R_f) - 1.0) / 2.0, -1.0, 1.0)))
            totals[(j, r)] = dist[j, r] + abs(gpsi - (r - row0)) + roll
        else:  # goal set: roll to the final placement turned to the nearest yaw
            N = R_f @ A.T
            # max over y of trace(Rz(y) N) = |(N00 + N11, N01 - N10)| + N22
            tr = np.hypot(N[0, 0] + N[1, 1], N[0, 1] - N[1, 0]) + N[2, 2]
            roll = np.degrees(np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0)))
            for r in np.flatnonzero(goal[j] & np.isfinite(dist[j])):
                totals[(j, int(r))] = dist[j, r] + roll
    return totals, feasible, stable


def _check_against_reference(g: dict):
    (best, j_goal, r_goal, _, pre, post, _, _, _, last), cells = _run_kernel(g)
    totals, feasible, stable = _reference(g)
    # The kernel's grid is the one set up (for the columns it reached).
    # (With no usable start cell it returns before the search, after column 0.)
    assert last == -1 or np.isfinite(post[last]).any()
    assert np.array_equal(cells.feasible[: max(last, 0) + 1], feasible[: max(last, 0) + 1])
    if last >= 0:
        assert np.array_equal(cells.stable[: last + 1], stable[: last + 1])
    if not totals:
        assert best == np.inf and j_goal == -1, (best, j_goal, r_goal)
        return best
    want = min(totals.values())
    assert best == pytest.approx(want, abs=1e-6), (best, want, g)
    # The path ends in a goal cell of least cost (ties: any of them) ...
    assert (j_goal, r_goal) in totals and totals[(j_goal, r_goal)] == pytest.approx(want, abs=1e-6)
    # ... and the path read back from the cost tables is a path of the lattice that
    # starts at a source and costs what the table says.
    path = [
        tuple(c) for c in backtrack(j_goal, r_goal, g["d"], pre, post, cells.feasible, cells.stable).tolist()
    ]
    assert path[0][0] == 0 and g["sources"][path[0][1]] and path[-1] == (j_goal, r_goal)
    steps = [_moves(*a, *b, g["d"], feasible, stable) for a, b in itertools.pairwise(path)]
    assert None not in steps, (path, steps)
    assert sum(steps) == post[j_goal, r_goal]
    return best


def _hand_grid(alpha, beta, free_blocked=()):
    # 4 columns (the object turns 0..3 degrees, d = +1), 4 rows (gripper -2..+1 degrees,
    # row0 = 2), starting at row 2 (gripper angle 0). delta = -5: the goal row of column
    # j is j - 3, inside the grid only in the last column (row 0). R_f is the object
    # turned 3 degrees, so stage 2 from the last column rolls 0 degrees.
    free = np.ones(360, dtype=bool)
    for k in free_blocked:
        free[k % 360] = False
    return {
        "J1": 4,
        "nr": 4,
        "d": 1,
        "row0": 2,
        "sources": [False, False, True, False],
        "band": [True] * 4,
        "free": free,
        "alpha": alpha,
        "beta": beta,
        "delta": -5.0,
        "goal_lookup": None,
        "R_f": _rz(3.0),
    }


def test_hand_worked_grid():
    # Every column stable (alpha = beta = 45 degrees: both cosines stay positive): the
    # object pivots while the gripper turns down one row in two of the three steps, cost 2.
    g = _hand_grid(45.0, 45.0)
    (best, j, r, *_), _ = _run_kernel(g)
    assert best == pytest.approx(2.0, abs=1e-6) and (j, r) == (3, 0)
    assert _check_against_reference(g) == pytest.approx(2.0, abs=1e-6)
    # Column 2 a rolling zone: cos(88.5 + j) changes sign between columns 1 and 2 and
    # cos(87.5 + j) between 2 and 3, so only column 2 has them of opposite signs. The
    # moves into and out of it must turn the gripper with the object (+1 row each, cost
    # 1 each), so the gripper must turn down 4 rows elsewhere: 2 + 4 = 6, e.g. turning
    # to row 0 in column 0, pivoting into column 1, rolling through column 2 to row 2
    # of column 3 and turning down to row 0 there.
    g = _hand_grid(88.5, 87.5)
    (best, j, r, *_), cells = _run_kernel(g)
    assert list(cells.stable) == [True, True, False, True]
    assert best == pytest.approx(6.0, abs=1e-6) and (j, r) == (3, 0)
    assert _check_against_reference(g) == pytest.approx(6.0, abs=1e-6)
    # Blocking the relative angle -4 (cells (2, 0) and (3, 1)) cuts column 3's rows 0
    # and 2 apart, and nothing rolls into (3, 0) (it would come from row -1): no path.
    g = _hand_grid(88.5, 87.5, free_blocked=(-4,))
    (best, j, r, *_), _ = _run_kernel(g)
    assert best == np.inf and j == -1
    assert _check_against_reference(g) == np.inf


def _random_grid(rng, goal_set: bool) -> dict:
    J1 = int(rng.integers(2, 13))
    nr = int(rng.integers(2, 9))
    d = int(rng.choice([-1, 1]))
    # Sign changes of the two cosines at half-degree columns (never on a column), inside
    # the grid or just outside it; a half turn on one of them swaps stable and rolling.
    zc, zo = rng.integers(-1, J1 + 1, size=2) + 0.5
    alpha = 90.0 - d * zc
    beta = 90.0 - d * zo + (180.0 if rng.random() < 0.3 else 0.0)
    sources = rng.random(nr) < 0.4
    sources[rng.integers(nr)] = True
    g = {
        "J1": J1,
        "nr": nr,
        "d": d,
        "row0": int(rng.integers(nr)),
        "sources": sources,
        "band": rng.random(nr) < 0.9,
        "free": rng.random(360) < 0.8,
        "alpha": alpha,
        "beta": beta,
        "goal_lookup": (rng.random(360) < 0.3) if goal_set else None,
        "R_f": random_rotation(rng) if rng.random() < 0.5 else _rz(float(rng.uniform(-20, 20))),
    }
    # Single goal: the final relative angle of a random cell, a whole number of degrees
    # mostly, sometimes with a fraction (a final pivot).
    delta = float(rng.integers(nr) - g["row0"] - d * rng.integers(J1))
    g["delta"] = delta + (float(rng.uniform(-0.45, 0.45)) if rng.random() < 0.3 else 0.0)
    return g


@pytest.mark.parametrize("goal_set", [False, True], ids=["single-goal", "goal-set"])
def test_random_grids_match_dijkstra(goal_set):
    rng = np.random.default_rng(20240612 + goal_set)
    solved = 0
    for _ in range(150):
        g = _random_grid(rng, goal_set)
        solved += np.isfinite(_check_against_reference(g))
    # Both outcomes occur: the comparison covers paths and their absence.
    assert 30 <= solved <= 140, solved


@pytest.mark.parametrize("goal_set", [False, True], ids=["single-goal", "goal-set"])
def test_a_bound_above_the_best_path_keeps_that_path(goal_set):
    # search_both may search either direction first and bounds the second by the first's
    # cost (the next float up for direction +1, which wins ties): that gives the same
    # path only if a bound above a direction's best path leaves the path itself, among
    # paths of equal cost too, as it is; a bound at its cost leaves no path.
    rng = np.random.default_rng(20261225 + goal_set)
    bounded = 0
    for _ in range(150):
        g = _random_grid(rng, goal_set)
        (best, j, r, psi, *_), _ = _run_kernel(g)
        if not np.isfinite(best):
            continue
        for bound in (np.nextafter(best, np.inf), best + 0.5, best + 7.0):
            (b2, j2, r2, psi2, *_), _ = _run_kernel(g, bound)
            assert (b2, j2, r2, psi2) == (best, j, r, psi), (bound, g)
        (b3, j3, *_), _ = _run_kernel(g, best)
        assert j3 == -1 and b3 == best
        bounded += 1
    assert bounded >= 30, bounded


def test_one_angle_free_lookup_is_the_array_lookup():
    # The scalar path of GraspFrame.free_at (used at a problem's ends) reads the table
    # as the vectorised one does: exact degrees, and both neighbours in between.
    from pivotplan.planning.onegrasp import GraspFrame

    rng = np.random.default_rng(0)
    free = rng.random(360) < 0.6
    g = GraspFrame("k", 0, np.zeros(3), np.ones(3), np.eye(3)[0], np.eye(3)[1], free, np.zeros((24, 3)), ())
    angles = np.concatenate(
        [
            rng.uniform(-720, 720, 2000),
            np.arange(-400, 400) + 0.0,
            np.arange(-400, 400) + 0.5,
            np.arange(-9, 9) + 3e-7,
        ]
    )
    assert [bool(g.free_at(a)) for a in angles] == g.free_at(angles).tolist()


def test_the_rotation_angle_alone_is_relative_axis_angles_bit_for_bit():
    # The angle alone, and axis and angle into given arrays, as relative_axis_angle makes
    # them: no turn, random turns, and turns within 1e-7 rad of a half turn (the axis from
    # the columns of M + I).
    from pivotplan.geometry.rotations import matrix_from_axis_angle, matrix_from_quaternion
    from pivotplan.planning._gridsearch import (
        _relative_axis_angle_into,
        _rotation_angle_at,
        relative_axis_angle,
    )

    rng = np.random.default_rng(1)
    R = matrix_from_quaternion(rng.normal(size=(4000, 4)))
    R[1] = R[0]  # no turn at all
    turn_axes = rng.normal(size=(100, 3))
    turn_axes /= np.linalg.norm(turn_axes, axis=1)[:, None]
    for k in range(2, 200, 2):  # a half turn, less up to 1e-7 rad, about a random axis
        R[k + 1] = matrix_from_axis_angle(turn_axes[k // 2 - 1], np.pi - rng.uniform(0, 1e-7)) @ R[k]
    M, axis = np.empty((3, 3)), np.empty(3)
    for a, b in zip(R[::2], R[1::2], strict=True):
        want_axis, want = relative_axis_angle(a, b)
        assert _rotation_angle_at(a[None], 0, b) == want
        assert _relative_axis_angle_into(a, b, M, axis) == want
        np.testing.assert_array_equal(axis, want_axis)
    for k in range(2, 200, 2):  # the half turns' axes, up to their sign
        axis, angle = relative_axis_angle(R[k], R[k + 1])
        assert angle > np.pi - 2e-7
        assert abs(abs(axis @ turn_axes[k // 2 - 1]) - 1.0) < 1e-6


def _grid_rows_by_rotation(n_axis, G_s, tilt):
    """The rows inside the tilt band by the exact test at every one of the 360 rows."""
    from pivotplan.planning._gridsearch import _rotate_axis_angle

    R = np.empty((3, 3))
    inside = []
    for a in range(360):
        _rotate_axis_angle(n_axis, (a - 180) * np.pi / 180.0, R)
        zz = R[2, 0] * G_s[0, 2] + R[2, 1] * G_s[1, 2] + R[2, 2] * G_s[2, 2]
        inside.append(np.arccos(min(1.0, max(-1.0, -zz))) <= tilt + 1e-9)
    return np.array(inside)


def test_grid_rows_screen_keeps_the_exact_band():
    # grid_rows tells clear rows by a cosine formula and tests only those near the band's
    # edges exactly: the band must be the exact test's, row for row, also at the tilts
    # where it is all or nothing and for axes along the world axes.
    from pivotplan.geometry.rotations import matrix_from_quaternion
    from pivotplan.planning._gridsearch import grid_rows

    rng = np.random.default_rng(3)
    corners = rng.normal(size=(8, 3)) * 0.05
    for k in range(400):
        n = rng.normal(size=3)
        n = n / np.linalg.norm(n) if k % 5 else np.eye(3)[k % 3]
        G_s = np.ascontiguousarray(matrix_from_quaternion(rng.normal(size=4)))
        tilt = float(rng.uniform(0, np.pi)) if k % 7 else float(rng.choice([0.0, np.pi / 2, np.pi]))
        inside = _grid_rows_by_rotation(n, G_s, tilt)
        lo, band, low_off = grid_rows(n, G_s, corners, tilt)
        if not inside.any():
            assert lo == -1 and len(band) == 0
            continue
        first, last = np.flatnonzero(inside)[[0, -1]]
        assert lo == first
        assert band.tolist() == inside[first : last + 1].tolist()
        assert low_off.shape == band.shape


def test_the_start_angles_table_by_lookup_is_free_ats_at_every_degree():
    # The search reads the collision-free table at k + frac by _lookup (whole tables)
    # wherever that agrees with GraspFrame.free_at's 1e-6 rule: fractions just off a whole
    # degree either way (the start angles of placements), in between, and near 1e-6.
    from pivotplan.planning._gridsearch import _lookup
    from pivotplan.planning.onegrasp import GraspFrame
    from pivotplan.planning.pivoting import CLEAR_OF_EDGES

    rng = np.random.default_rng(4)
    free = rng.random(360) < 0.6
    g = GraspFrame("k", 0, np.zeros(3), np.ones(3), np.eye(3)[0], np.eye(3)[1], free, np.zeros((24, 3)), ())
    near = np.linspace(-1e-8, 1e-8, 201)
    tiny = 10.0 ** -np.arange(3, 16)
    fracs = np.concatenate([rng.uniform(0, 1, 500), 1e-6 + near, 1 - 1e-6 + near, tiny, 1 - tiny])
    used = 0
    for f in fracs[(fracs > 0) & (fracs < 1)]:
        if abs(f - 1e-6) > CLEAR_OF_EDGES and abs(1 - f - 1e-6) > CLEAR_OF_EDGES:
            used += 1
            assert np.array_equal(_lookup(free, f), g.free_at(np.arange(360) + f)), f
    assert used > 700


def _column_rolls(n, R_s, R_f, d, J1, goal_set):
    """Stage 2's roll (degrees) from each column 0 .. J1 - 1 of direction ``d`` as the
    kernel computes it from the column's rotation matrix (the object turned about ``n``
    from ``R_s``): to ``R_f``, or to the yaw of placement ``R_f`` nearest the column."""
    from pivotplan.planning._gridsearch import _matmul3, _roll_to_yaw, _rotate_axis_angle, _rotation_angle_at

    R, Rj, M, R_t = (np.empty((3, 3)) for _ in range(4))
    axis_t = np.zeros(3)
    roll = np.empty(J1)
    for j in range(J1):
        _rotate_axis_angle(n, d * j * _DEG, R)
        _matmul3(R, R_s, Rj)
        roll[j] = _roll_to_yaw(R_f, Rj, M, R_t, axis_t) if goal_set else _rotation_angle_at(Rj[None], 0, R_f)
    return np.degrees(roll)


@pytest.mark.parametrize("goal_set", [False, True])
def test_the_roll_floor_bounds_every_later_columns_roll(goal_set):
    """``_roll_floor`` (the search's early stop) is at most the stage-2 roll the kernel
    computes at every later column, in both directions, and tight: within 0.01 degree
    of the least of them (goals on the path itself included, where the roll is 0)."""
    from pivotplan.planning._gridsearch import _matmul3, _roll_cosine, _roll_floor, _rotate_axis_angle

    rng = np.random.default_rng(7)
    J1 = 361
    R = np.empty((3, 3))
    for trial in range(40):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        R_s = random_rotation(rng)
        R_f = random_rotation(rng)
        if trial % 4 == 0:  # the goal lies on the path: column 37 of direction +1
            _rotate_axis_angle(n, 37 * _DEG, R)
            _matmul3(R, R_s, R_f)
            if goal_set:
                R_f = _rz(rng.uniform(-180, 180)) @ R_f
        k0, rho, phi0 = _roll_cosine(n, R_s, R_f, goal_set)
        for d in (1, -1):
            roll = _column_rolls(n, R_s, R_f, d, J1, goal_set)
            later = np.minimum.accumulate(roll[::-1])[::-1]
            floor = np.array([_roll_floor(j, d, J1, k0, rho, phi0) for j in range(J1)])
            assert np.all(floor <= later)
            assert np.all(later - floor < 1e-2)


@pytest.mark.parametrize("goal_set", [False, True])
def test_the_cost_floor_counts_the_rolls_ahead_and_bounds_every_later_path(goal_set):
    """``_floor_to_go`` (the bound with the columns' basic known) is at most, for every
    column j, the least over later columns j' of the rolls entered on the way (columns
    m in (j, j'] without basic at m - 1 and m) plus the stage-2 roll at j', which is what
    any path through j' adds to column j's least cost; within a degree of that least (it
    counts whole degrees); equal to the roll floor's whole degrees when every column is
    basic; and with no basic column, the rolls are counted one per column."""
    from pivotplan.planning._gridsearch import (
        _floor_to_go,
        _matmul3,
        _roll_cosine,
        _roll_floor,
        _rotate_axis_angle,
    )

    rng = np.random.default_rng(11)
    J1 = 361
    R = np.empty((3, 3))
    out = np.empty(J1)
    for trial in range(24):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        R_s, R_f = random_rotation(rng), random_rotation(rng)
        if trial % 4 == 0:  # the goal on the path, 200 columns on in direction -1
            _rotate_axis_angle(n, -200 * _DEG, R)
            _matmul3(R, R_s, R_f)
        k0, rho, phi0 = _roll_cosine(n, R_s, R_f, goal_set)
        kinds = [rng.random(360) < 0.6, np.ones(360, dtype=bool), np.zeros(360, dtype=bool)]
        for d in (1, -1):
            roll = _column_rolls(n, R_s, R_f, d, J1, goal_set)
            for basic in kinds:
                col = basic[(d * np.arange(J1)) % 360]
                rolled = np.concatenate([[0], np.cumsum(~(col[:-1] & col[1:]))])  # rolls entered by column j
                truth = np.array([np.min(rolled[j:] - rolled[j] + roll[j:]) for j in range(J1)])
                _floor_to_go(d, J1, k0, rho, phi0, basic, out)
                assert np.all(out <= truth) and np.all(truth - out < 1.0 + 1e-3)
                assert np.all(out == np.round(out))  # whole degrees
                if basic.all():
                    floor = np.array([_roll_floor(j, d, J1, k0, rho, phi0) for j in range(J1)])
                    assert np.array_equal(out, np.floor(floor + 1e-9))
                if not basic.any():
                    whole = np.maximum(0.0, np.floor(roll - 1e-4))
                    assert np.array_equal(out, [np.min(whole[j:] + np.arange(J1 - j)) for j in range(J1)])


def _grasp_frame(rng, free_all=False):
    """A GraspFrame on a random axis with a random collision-free table (or all free)."""
    from pivotplan.planning.onegrasp import GraspFrame

    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    ref = np.cross(axis, rng.normal(size=3))
    ref /= np.linalg.norm(ref)
    p1 = rng.normal(size=3) * 0.01
    return GraspFrame(
        key="g",
        index=0,
        p1=p1,
        p2=p1 + 0.05 * axis,
        reference=ref,
        side=np.cross(axis, ref),
        free=np.ones(360, dtype=bool) if free_all else rng.random(360) < 0.7,
        corners=rng.normal(size=(24, 3)),
        boxes=(),
    )


def test_end_pose_is_the_snap_angle_tilt_and_lookup_of_the_python_arithmetic(rng):
    # The problem's ends as one kernel call: the gripper snapped onto the grasp axis, its
    # relative angle, its tilt and the collision-free lookup, against numpy's arithmetic
    # and GraspFrame's own methods.
    from pivotplan.planning._gridsearch import end_pose, end_poses
    from pivotplan.planning.onegrasp import tilt_of

    for _ in range(200):
        gf = _grasp_frame(rng)
        R = random_rotation(rng)
        theta = rng.uniform(0, 2 * np.pi)
        # A gripper on the grasp, then tilted off it by up to about a degree.
        G = random_rotation(rng) if rng.random() < 0.1 else R @ gf.rotation_at(theta)
        off = _matrix_about(rng.normal(size=3), np.radians(rng.uniform(0, 1)))
        G = off @ G
        G_snap, theta_deg, tilt, free = end_pose(R, np.ascontiguousarray(G), gf.kernel_grasp)
        x = R @ gf.x_obj
        z = G[:, 2] - (G[:, 2] @ x) * x
        z /= np.linalg.norm(z)
        want = np.column_stack([x, np.cross(z, x), z])
        np.testing.assert_allclose(G_snap, want, atol=1e-12)
        np.testing.assert_allclose(G_snap.T @ G_snap, np.eye(3), atol=1e-12)
        assert theta_deg == pytest.approx(np.degrees(gf.angle(R.T @ want)), abs=1e-9)
        assert tilt == pytest.approx(float(tilt_of(want[None])[0]), abs=1e-12)
        if abs(theta_deg % 1.0 - 0.5) < 0.499:  # clear of a whole degree: one answer
            assert bool(free) == bool(gf.free_at(theta_deg))
        # Both ends in one call (the planner's): each end's numbers, bit for bit.
        other = _grasp_frame(rng)
        R2, G2 = random_rotation(rng), random_rotation(rng)
        both = end_poses(R, np.ascontiguousarray(G), gf.kernel_grasp, R2, G2, other.kernel_grasp)
        for got, want_end in zip(
            (both[:4], both[4:]),
            (end_pose(R, np.ascontiguousarray(G), gf.kernel_grasp), end_pose(R2, G2, other.kernel_grasp)),
            strict=True,
        ):
            np.testing.assert_array_equal(got[0], want_end[0])
            assert got[1:] == want_end[1:]


def test_pivot_search_makes_the_axis_plane_and_angles_as_python_does(rng):
    # pivot_search builds one_grasp_search's states itself; the angles it returns are
    # GraspFrame.angle's, and (a degenerate vertical axis aside) a held start on a free
    # angle within the tilt limit gives the same answer as one_grasp_search given states
    # made with mechanics.pivot_plane.
    from pivotplan.planning._gridsearch import one_grasp_search, pivot_search
    from pivotplan.planning.mechanics import pivot_plane

    none = np.zeros(0, dtype=np.int64)
    hull = np.array([[0.0, 0.0, -0.05], [0.03, 0.0, 0.02], [-0.03, 0.02, 0.02], [0.0, -0.03, 0.02]])
    obj = (hull, np.zeros((0, 2), dtype=np.int64), np.zeros(3), none, none, hull)
    lim = (np.pi, -1.0, -np.inf, -np.inf, np.inf, 0.0, False, 0.0, 0.0, 0.0, 0.0, np.inf, 0.0, 0.1, 0.2, 0.1)
    no_table = np.zeros(0, dtype=bool)
    no_columns = (np.zeros(0), no_table, np.zeros(0))
    solved = 0
    for k in range(30):
        gf = _grasp_frame(rng, free_all=k % 2 == 0)  # all free: a path, to compare
        R_s, R_f = random_rotation(rng), random_rotation(rng)
        G_s = R_s @ gf.rotation_at(rng.uniform(0, 2 * np.pi))
        G_f = R_f @ gf.rotation_at(rng.uniform(0, 2 * np.pi))
        args = (lim, 360, np.radians(2.0), 1e-9, no_columns)
        out = pivot_search(gf.kernel_grasp, obj, R_s, G_s, R_f, G_f, (no_table, no_table), *args)
        theta_s, theta_f = out[9], out[10]
        assert theta_s == pytest.approx(np.degrees(gf.angle(R_s.T @ G_s)), abs=1e-9)
        assert theta_f == pytest.approx(np.degrees(gf.angle(R_f.T @ G_f)), abs=1e-9)
        n = R_s @ gf.x_obj
        plane = pivot_plane(n)
        states = (n, plane.x, plane.y, float(plane.s), R_s, G_s, R_f, R_f.T @ G_f, G_f, theta_s, theta_f)
        ref = one_grasp_search(gf.kernel_grasp, obj, states, (no_table, no_table), *args)
        assert out[0] == ref[0]
        if ref[0] == 0:
            solved += 1
            np.testing.assert_allclose(out[1], ref[1], atol=1e-9)
            np.testing.assert_allclose(out[2], ref[2], atol=1e-9)
            assert out[4] == pytest.approx(ref[4], abs=1e-6)
    assert solved >= 10  # the comparison of paths is not vacuous


def _matrix_about(axis, angle):
    from pivotplan.geometry.rotations import matrix_from_axis_angle

    axis = np.asarray(axis, dtype=float)
    return matrix_from_axis_angle(axis / np.linalg.norm(axis), angle)


def test_the_goal_cells_heap_and_column_order_are_the_sorts_they_stand_for(rng):
    # The goal cells set aside are settled cheapest first, the first met among equal
    # costs (their row in the table is the order met): the heap gives them in the order of
    # a stable sort by cost; a settle with many failures checks them column by column,
    # each column cheapest first.
    from pivotplan.planning._gridsearch import _heap_pop, _heap_push, _sort_by_column

    for n in (1, 2, 7, 64, 300):
        pending = np.zeros((n, 5))
        pending[:, 0] = rng.integers(0, 12, n)  # column
        pending[:, 2] = rng.integers(0, 9, n) + rng.choice([0.0, 0.25], n)  # cost, with ties
        heap = np.zeros(n, dtype=np.int64)
        size = 0
        for row in rng.permutation(n):  # pushed in any order
            size = _heap_push(heap, size, int(row), pending)
        popped = []
        while size > 0:
            row, size = _heap_pop(heap, size, pending)
            popped.append(int(row))
        assert popped == sorted(range(n), key=lambda r: (pending[r, 2], r))
        order = rng.permutation(n).astype(np.int64)
        _sort_by_column(order, n, pending)
        assert order.tolist() == sorted(range(n), key=lambda r: (pending[r, 0], pending[r, 2], r))
