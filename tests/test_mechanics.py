import numpy as np
import pytest

from pivotplan.planning.mechanics import ContactSet, jam_vectors, pivot_plane, slide_allowed, stable_pivot


def _contact(lo, hi, y=0.0):
    return ContactSet(np.array([lo], float), np.array([hi], float), np.array([y], float))


@pytest.mark.parametrize(
    "q, expected",
    [(2.0, True), (-1.0, True), (0.5, False), (1.0, False), (0.0, False)],
)
def test_theorem1_by_hand(q, expected):
    # O at x = 0, C at x = 1: stable unless Q lies between them (closed interval).
    assert stable_pivot(np.array([q]), np.array([1.0]), _contact(0.0, 0.0))[0] == expected


def test_theorem1_robust_to_the_contact_set_and_margins():
    c = np.array([1.0])
    assert stable_pivot(np.array([-0.05]), c, _contact(0.0, 0.0))[0]
    # The real contact may be anywhere in [-0.1, 0.1]: Q = -0.05 could be between.
    assert not stable_pivot(np.array([-0.05]), c, _contact(-0.1, 0.1))[0]
    assert stable_pivot(np.array([1.2]), c, _contact(-0.1, 0.1))[0]
    assert not stable_pivot(np.array([1.2]), c, _contact(-0.1, 0.1), com_margin=0.3)[0]
    assert not stable_pivot(np.array([1.2]), c, _contact(-0.1, 0.1), grasp_margin=0.25)[0]


def test_lever_margin_keeps_the_contact_away_from_under_the_axis():
    # O at x = 0, C at x = 1. Q = -0.05 is 0.05 from O: enough for a lever of 0.04,
    # not for 0.06. The margin bounds the table's normal force W |Q - C| / |Q - O|:
    # here 21 W at a lever of 0.05.
    c = np.array([1.0])
    o = _contact(0.0, 0.0)
    assert stable_pivot(np.array([-0.05]), c, o, lever_margin=0.04)[0]
    assert not stable_pivot(np.array([-0.05]), c, o, lever_margin=0.06)[0]
    # It concerns the contact only: Q = 1.2 beyond C keeps a lever of 1.2 to O, so a
    # lever margin of 0.5 passes where a grasp margin of 0.25 (C too) does not.
    assert stable_pivot(np.array([1.2]), c, o, lever_margin=0.5)[0]
    assert not stable_pivot(np.array([1.2]), c, o, grasp_margin=0.25)[0]
    # With the contact set [1.1, 1.15] beyond C, Q = 1.2 is 0.05 from its far end.
    assert stable_pivot(np.array([1.2]), c, _contact(1.1, 1.15), lever_margin=0.04)[0]
    assert not stable_pivot(np.array([1.2]), c, _contact(1.1, 1.15), lever_margin=0.06)[0]


def test_pivot_plane_of_a_horizontal_axis():
    plane = pivot_plane(np.array([1.0, 0, 0]))
    assert plane.s == pytest.approx(1.0)
    assert np.allclose(plane.x, [0, -1, 0]) and np.allclose(plane.y, [0, 0, 1])
    tilted = pivot_plane(np.array([np.sqrt(0.5), 0, np.sqrt(0.5)]))
    assert tilted.s == pytest.approx(np.sqrt(0.5))
    assert abs(tilted.x @ [0, 0, 1]) < 1e-12  # x stays horizontal


def _slides(q_x, q_y, contacts, axis, v, mu=0.5):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    jam = jam_vectors(np.array([q_x]), np.array([q_y]), contacts, pivot_plane(axis), axis)
    return bool(slide_allowed(jam, np.asarray(v, float), mu)[0])


def test_theorem2_by_hand_for_a_horizontal_axis():
    # Axis along world x: plane x = -y (world), plane y = z. O at the origin.
    o = _contact(0.0, 0.0, 0.0)
    # Q = (1, 1) in the plane lies outside the cone |dx| <= 0.5 dy: both ways slide.
    assert _slides(1.0, 1.0, o, [1, 0, 0], [0, 1])
    assert _slides(1.0, 1.0, o, [1, 0, 0], [0, -1])
    # Q = (0.4, 1) is inside: O may only move towards Q (world -y), else it jams.
    # By hand: n = a x (O - Q) = (0, 1, 0.4), ratio (0.4 -/+ 0.5) / 0.4.
    assert _slides(0.4, 1.0, o, [1, 0, 0], [0, -1])
    assert not _slides(0.4, 1.0, o, [1, 0, 0], [0, 1])
    # Sliding along the axis brings no moment about it: always possible.
    assert _slides(0.4, 1.0, o, [1, 0, 0], [1, 0])
    # A wide contact set: every possible contact must allow the slide.
    assert not _slides(1.0, 1.0, _contact(0.0, 0.8), [1, 0, 0], [0, 1])


def test_theorem2_for_a_tilted_axis():
    # Axis at 45 deg: the 2D cone test finds no cone in the pivot plane and would let
    # the contact slide every way. By hand, with Q at (0.2, 1) in the plane,
    # n = (-0.1414, 1, 0.1414): the ratio (0.1414 - 0.5 v_y) / 0.1414 forbids +y.
    o = _contact(0.0, 0.0, 0.0)
    tilted = [1, 0, 1]
    assert _slides(0.2, 1.0, o, tilted, [0, -1])
    assert not _slides(0.2, 1.0, o, tilted, [0, 1])
    jam = jam_vectors(
        np.array([0.2]),
        np.array([1.0]),
        o,
        pivot_plane(np.array(tilted) / np.sqrt(2)),
        np.array(tilted) / np.sqrt(2),
    )
    assert np.allclose(jam[0, 0], [-0.2 / np.sqrt(2), 1.0, 0.2 / np.sqrt(2)])


def test_theorem3_set_contains_the_real_contact(rng):
    # A bumpy ball and its simplified hull: for random poses the real lowest point
    # must lie in the contact set built from the simplified hull alone.
    from pivotplan.model.hull import build_hulls
    from pivotplan.planning.mechanics import contact_sets, hull_edges

    from .conftest import random_rotation

    pts = rng.normal(size=(500, 3))
    pts /= np.linalg.norm(pts, axis=1, keepdims=True)
    pts *= rng.uniform(0.7, 1.3, size=(500, 1)) * [1.0, 0.7, 0.5]
    h = build_hulls(pts, 0.08)
    edges = hull_edges(h.simplified_faces)
    plane = pivot_plane(np.array([1.0, 0.2, 0.1]) / np.linalg.norm([1.0, 0.2, 0.1]))
    outside_vertex_set = 0
    for _ in range(300):
        R = random_rotation(rng)
        real = h.vertices @ R.T
        e = real[np.argmin(real[:, 2])]
        cs = contact_sets((h.simplified_vertices @ R.T)[None], plane, h.hausdorff, edges=edges)
        assert cs.x_lo[0] - 1e-12 <= e @ plane.x <= cs.x_hi[0] + 1e-12
        assert e @ plane.y >= cs.y_lo[0] - 1e-12
        old = contact_sets((h.simplified_vertices @ R.T)[None], plane, h.hausdorff)  # vertices only
        outside_vertex_set += not (old.x_lo[0] <= e @ plane.x <= old.x_hi[0])
    # The vertex-ball set alone misses some real contacts: the slice is needed.
    assert outside_vertex_set > 0


def test_a_height_error_is_absorbed_by_a_small_turn_only_with_lever():
    from pivotplan.planning.mechanics import absorbs_height_error

    # Small turns: t = dz / L. A 1 mm error over a 2 cm lever turns the object 2.9 deg.
    L, h = 0.02, 0.001
    assert absorbs_height_error([L], [h], 0.001, 3.0)[0]
    assert not absorbs_height_error([L], [h], 0.001, 2.5)[0]
    # Tall holds: the contact can drop at most |O - Q| - h (about L^2 / 2h) before it
    # passes under the axis, whatever turn is allowed: 2 mm over a 13 cm height needs
    # L > sqrt(2 h dz) = 2.3 cm.
    h = 0.13
    drop = np.hypot(0.02, h) - h
    assert absorbs_height_error([0.02], [h], 0.99 * drop, 89.0)[0]
    assert not absorbs_height_error([0.02], [h], 1.01 * drop, 89.0)[0]
    assert not absorbs_height_error([0.0225], [h], 0.002, 89.0)[0]
    assert absorbs_height_error([0.0235], [h], 0.002, 89.0)[0]
    # No error: any lever will do.
    assert absorbs_height_error([1e-9], [h], 0.0, 5.0)[0]


@pytest.mark.parametrize("robust", [True, False])
def test_compiled_slide_tests_agree_with_the_mechanics_formulas(rng, robust):
    # The top level's compiled Theorem 2 tests (``_positions.slide_tests``) against
    # contact_sets and jam_vectors, state by state, on a run of pivots about two axes
    # (two planes) with a roll between them.
    from pivotplan.geometry.rotations import matrix_from_axis_angle
    from pivotplan.model.hull import build_hulls
    from pivotplan.planning._positions import pivot_vertices, slide_tests
    from pivotplan.planning.mechanics import contact_sets, hull_edges, jam_vectors

    from .conftest import random_rotation

    pts = rng.normal(size=(300, 3)) * [0.04, 0.03, 0.02]
    h = build_hulls(pts, 0.004)
    edges = hull_edges(h.simplified_faces).astype(np.int64)
    x_obj, center = np.array([0.0, 1.0, 0.0]), np.array([0.001, 0.0, 0.002])
    R0, R1 = random_rotation(rng), random_rotation(rng)
    run = lambda R: matrix_from_axis_angle(R @ x_obj, np.radians(np.arange(12))) @ R  # noqa: E731
    R = np.concatenate([run(R0), run(R1)])
    pivot = np.ones(len(R), dtype=bool)
    pivot[[0, 12]] = False  # state 12: rolled into (a new axis)
    tie = 1e-5 * 0.1
    none = np.zeros(0, dtype=np.int64)
    P_hat = h.simplified_vertices
    no_adjacency = (none, none, none)
    slide, jam = slide_tests(R, pivot, x_obj, center, P_hat, edges, no_adjacency, h.hausdorff, robust, tie)
    assert not slide[0] and not slide[12] and slide[pivot].all()
    # Along P^'s edges (descent to the lowest vertex, the band, its crossing edges): the
    # same contact sets to the bit as the scan of every vertex and edge.
    from pivotplan.planning.context import _adjacency_with_edges

    adj_hat = _adjacency_with_edges(len(P_hat), edges)
    assert len(adj_hat[0]) == len(P_hat) + 1
    by_edges = slide_tests(R, pivot, x_obj, center, P_hat, edges, adj_hat, h.hausdorff, robust, tie)
    np.testing.assert_array_equal(by_edges[0], slide)
    np.testing.assert_array_equal(by_edges[1], jam)
    for k in np.flatnonzero(pivot):
        axis = R[k - 1] @ x_obj
        first = R[0 if k < 12 else 12] @ x_obj  # the plane of the run
        plane = pivot_plane(first)
        cs = contact_sets(
            (h.simplified_vertices @ R[k - 1].T)[None],
            plane,
            h.hausdorff,
            edges=edges,
            robust=robust,
            tie=tie,
        )
        q = R[k - 1] @ center
        want = jam_vectors(np.array([q @ plane.x]), np.array([q @ plane.y]), cs, plane, first)[0]
        np.testing.assert_allclose(jam[k], want, atol=1e-12)
        assert np.allclose(axis, first, atol=1e-9)
    # The corner each motion turns about: of the vertices lowest at k (within the tie),
    # the one lowest at k + 1.
    contact, z_off = pivot_vertices(R, h.vertices, 1e-9, none, none)
    # Along the hull's edges (descent, then the band) the same corners and heights.
    from pivotplan.planning.context import _adjacency

    adj = _adjacency(len(h.vertices), hull_edges(h.faces).astype(np.int64))
    assert len(adj[0]) == len(h.vertices) + 1
    by_edges = pivot_vertices(R, h.vertices, 1e-9, *adj)
    np.testing.assert_array_equal(by_edges[0], contact)
    np.testing.assert_array_equal(by_edges[1], z_off)
    z = R[:, 2, :] @ h.vertices.T
    np.testing.assert_allclose(z_off, z.min(axis=1))
    np.testing.assert_array_equal(contact[-1], h.vertices[np.argmin(z[-1])])
    for k in range(len(R) - 1):
        on = z[k] <= z_off[k] + 1e-9 + 1e-12 * (1 + abs(z_off[k]))
        # The corner's own height at k + 1, read from the same products as the band's
        # (a separate dot product may round differently by an ulp, numpy version to version).
        (v,) = np.flatnonzero((h.vertices == contact[k]).all(axis=1))
        assert on[v] and z[k + 1][v] == z[k + 1][on].min()


def test_held_motion_sums_the_angles_and_steps_of_a_screw_motion():
    # A gripper turning about z by 1 degree per step while moving 1 mm per step: 90
    # degrees and 90 mm over 91 states; with lifts, steps that do not turn are left out.
    from pivotplan.planning._positions import held_motion

    t = np.radians(np.arange(91.0))
    R = np.zeros((91, 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 2, 2] = np.cos(t), -np.sin(t), 1.0
    R[:, 1, 0], R[:, 1, 1] = np.sin(t), np.cos(t)
    p = np.zeros((91, 3))
    p[:, 0] = np.arange(91) * 1e-3
    rot, trans = held_motion(R, p, False)
    assert rot == pytest.approx(90.0, abs=1e-4)
    assert trans == pytest.approx(0.090, rel=1e-12)
    R[50:] = R[50]  # from state 50 on a straight move without turning
    rot, trans = held_motion(R, p, True)
    assert rot == pytest.approx(50.0, abs=1e-4)
    assert trans == pytest.approx(0.050, rel=1e-12)


def test_adjacency_names_each_entry_s_edge():
    # The CSR adjacency the Cartesian level walks: each vertex's neighbours in increasing
    # order, and for each entry the row of ``edges`` it comes from (read for the order of
    # the edge's ends). A tetrahedron by hand; a vertex with no edge: none at all.
    from pivotplan.planning.context import _adjacency, _adjacency_with_edges

    edges = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]], dtype=np.int64)[::-1]
    ptr, idx, row = _adjacency_with_edges(4, edges)
    np.testing.assert_array_equal(ptr, [0, 3, 6, 9, 12])
    for v in range(4):
        nbrs = idx[ptr[v] : ptr[v + 1]]
        np.testing.assert_array_equal(nbrs, sorted(set(range(4)) - {v}))
        for w, e in zip(nbrs, row[ptr[v] : ptr[v + 1]], strict=True):
            assert sorted(edges[e]) == sorted((v, w))
    np.testing.assert_array_equal(_adjacency(4, edges)[1], idx)
    assert all(len(a) == 0 for a in _adjacency_with_edges(5, edges))
