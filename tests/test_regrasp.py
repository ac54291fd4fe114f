import numpy as np
import pytest
import trimesh

from pivotplan.model.grasps import GraspSet
from pivotplan.model.gripper import Gripper
from pivotplan.model.regrasp import build_regrasp_graph, gripper_table_clearance, gripper_tilt


def _grasp_x(half_width=0.02, height=0.0):
    return GraspSet(
        p1=np.array([[-half_width, 0, height]]),
        p2=np.array([[half_width, 0, height]]),
        normal1=np.array([[-1.0, 0, 0]]),
        normal2=np.array([[1.0, 0, 0]]),
        reference=np.array([[0, 0, 1.0]]),
        cone_angle=np.zeros(1),
    )


def test_tilt_by_hand():
    # Axis x, reference z: z(theta) = cos(theta) z - sin(theta) y, so the tilt
    # (angle between gripper z and world -z) is pi - theta on [0, pi].
    angles = np.radians(np.arange(0, 181, 15))
    tilt = gripper_tilt(np.eye(3), _grasp_x(), angles)[0]
    assert tilt == pytest.approx(np.pi - angles)
    # Turning the object about the vertical does not change the tilt.
    yaw = trimesh.transformations.rotation_matrix(0.7, [0, 0, 1])[:3, :3]
    assert gripper_tilt(yaw, _grasp_x(), angles)[0] == pytest.approx(tilt)


def test_table_clearance_by_hand():
    g = Gripper.default()
    grasp = _grasp_x(height=0.0)
    # Object origin 0.05 m above the table; gripper from above (theta = 180 deg):
    # the fingertips reach tip_extension below the contacts.
    clear = gripper_table_clearance(np.eye(3), 0.05, grasp, g, np.radians([180.0, 0.0]))[0]
    assert clear[0] == pytest.approx(0.05 - g.tip_extension)
    # From below (theta = 0): the palm's far face is below the contacts.
    assert clear[1] == pytest.approx(0.05 - (g.finger_length - g.tip_extension + g.palm_thickness))


def _cube_model_parts():
    cube = trimesh.creation.box(extents=[0.06, 0.06, 0.06])
    from pivotplan.model.hull import build_hulls
    from pivotplan.model.placements import compute_placements

    h = build_hulls(cube.vertices, 0.0)
    placements = compute_placements(h.vertices, h.faces, np.zeros(3), margin=0.0)
    grasps = GraspSet(
        p1=np.array([[-0.03, 0, 0], [0, -0.03, 0], [0, 0, -0.03]]),
        p2=np.array([[0.03, 0, 0], [0, 0.03, 0], [0, 0, 0.03]]),
        normal1=-np.eye(3),
        normal2=np.eye(3),
        reference=np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]]),
        cone_angle=np.zeros(3),
    )
    free = np.ones((3, 360), bool)
    return placements, grasps, free


def test_graph_thresholds_are_consistent():
    placements, grasps, free = _cube_model_parts()
    graph = build_regrasp_graph(placements, grasps, free, Gripper.default())
    assert graph.usable.shape == (6, 3, 360)
    for v in range(6):
        # With one placement at both ends, "same angle" is just "some angle".
        assert graph.pair_min_tilt[v, v] == pytest.approx(graph.min_tilt[v])
    limits = np.radians([0, 10, 30, 60, 89])
    previous = np.zeros((6, 6), bool)
    for t in limits:
        m = graph.connectivity(t)
        pp = graph.connectivity(t, same_angle=True)
        assert np.array_equal(m, m.T) and not m.diagonal().any()
        assert np.all(previous <= m)  # more edges as the limit loosens
        assert np.all(pp <= m)  # a shared angle is a stronger requirement
        previous = m
        for v in range(6):
            assert set(graph.feasible_grasps(v, t)) <= set(graph.feasible_grasps(v, np.radians(89)))


def test_horizontal_grasps_on_a_cube_at_zero_tilt():
    placements, grasps, free = _cube_model_parts()
    graph = build_regrasp_graph(placements, grasps, free, Gripper.default())
    from pivotplan.geometry.rotations import matrix_from_quaternion

    for v, p in enumerate(placements):
        R = matrix_from_quaternion(p.quat_wxyz)
        axes_world = grasps.axis @ R.T
        horizontal = np.abs(axes_world[:, 2]) < 1e-9
        # Horizontal axes allow a palm-down approach (tilt 0) above the table...
        assert np.allclose(graph.min_tilt[v, horizontal], 0, atol=1e-6)
        # ...a vertical axis needs a 90 degree tilt, which also puts a finger into the table.
        assert np.all(graph.min_tilt[v, ~horizontal] > np.radians(80))
    # Cube faces opposite each other share two horizontal grasps; at tilt 0 all pairs connect.
    assert graph.connectivity(np.radians(1)).sum() == 6 * 5


def test_shortest_path_matches_a_search_over_the_sorted_edges(rng):
    # The regrasp search's breadth-first path, from neighbour lists kept across searches
    # and edges removed one by one, is the path of a search that walks the sorted edge
    # list each time (the order that decides between paths of equal length).
    from collections import deque

    from pivotplan.planning.regrasp_search import neighbours, shortest_path

    def by_sorted_edges(adjacency, removed, start, goal, n):
        nbr = {k: [] for k in range(n)}
        for a, b in sorted(adjacency):
            if (a, b) not in removed:
                nbr[a].append(b)
                nbr[b].append(a)
        prev, queue = {start: None}, deque([start])
        while queue:
            u = queue.popleft()
            if u == goal:
                path = [u]
                while prev[path[-1]] is not None:
                    path.append(prev[path[-1]])
                return path[::-1]
            for w in nbr[u]:
                if w not in prev:
                    prev[w], _ = u, queue.append(w)
        return None

    paths = 0
    for _ in range(200):
        n = int(rng.integers(3, 12))
        pairs = [(a, b) for a in range(n) for b in range(a + 1, n) if rng.random() < 0.3]
        adjacency = {e: [] for e in rng.permutation(len(pairs)).tolist() for e in [pairs[e]]} if pairs else {}
        nbr = neighbours(adjacency, n)
        removed: set = set()
        start, goal = n - 2, n - 1
        while True:
            want = by_sorted_edges(adjacency, removed, start, goal, n)
            assert shortest_path(adjacency, removed, start, goal, n, nbr) == want
            assert shortest_path(adjacency, removed, start, goal, n) == want
            if want is None:
                break
            paths += 1
            a, b = want[len(want) // 2 - 1], want[len(want) // 2]
            removed.add((min(a, b), max(a, b)))
    assert paths > 100  # the case is not vacuous
