import json

import numpy as np
import pytest

from pivotplan.plans.waypoints import Waypoint, WaypointTable


def _table(n=5, rng=None):
    rng = rng or np.random.default_rng(0)
    q = rng.normal(size=(2, n, 4))
    q /= np.linalg.norm(q, axis=2, keepdims=True)
    pos = rng.normal(size=(2, n, 3)) * 10.0 ** rng.integers(-6, 1, size=(2, n, 1))  # tiny and large
    modes = tuple(rng.choice(["pivot", "roll", "carry", "free"], size=n).tolist())
    grasps = tuple(None if m == "free" else f"{k}r" for k, m in enumerate(modes))
    return WaypointTable(modes, grasps, pos[0], q[0], pos[1], q[1])


def test_a_table_is_a_sequence_of_waypoints():
    t = _table()
    assert len(t) == 5 and isinstance(t[0], Waypoint) and t[-1].mode == t.modes[4]
    assert [w.mode for w in t] == list(t.modes) and [w.grasp for w in t[1:3]] == list(t.grasps[1:3])
    np.testing.assert_array_equal(t[2].gripper_quat_wxyz, t.gripper_quat_wxyz[2])
    with pytest.raises(IndexError):
        t[5]
    with pytest.raises(ValueError, match="arrays of shapes"):
        WaypointTable(
            t.modes, t.grasps, t.object_pos[:4], t.object_quat_wxyz, t.gripper_pos, t.gripper_quat_wxyz
        )


def test_table_json_reads_back_as_the_json_of_its_waypoints():
    # The fast writer (nine decimals per number) reads back as exactly the floats
    # json.dumps writes of each waypoint's dict (round(x, 9)), for tiny, large, negative
    # and zero numbers too, with the same keys in the same order.
    for seed in range(20):
        t = _table(40, np.random.default_rng(seed))
        want = [w.to_dict() for w in t]
        got = [json.loads(line) for line in t.json_lines()]
        assert got == want
        assert [list(g) for g in got] == [list(w) for w in want]
        assert t.to_dicts() == want
    edge = np.array([[0.0, -0.0, -4e-10], [5e-10, -5.000000001e-10, 123456.1234567895]])
    quat = np.array([[1.0, 0.0, 0.0, 0.0]] * 2)
    t = WaypointTable(("free", "pivot"), (None, "7"), edge, quat, edge[::-1].copy(), quat)
    assert [json.loads(line) for line in t.json_lines()] == [w.to_dict() for w in t]


def test_a_planner_table_makes_its_names_and_quaternions_when_read():
    # from_rotations keeps codes, grasp runs and rotation matrices; what it gives when
    # read is what the eager table of the same names and quaternions gives.
    from pivotplan.geometry.rotations import matrix_from_quaternion, quaternion_from_matrix
    from pivotplan.plans.modes import MODES

    rng = np.random.default_rng(3)
    runs = [("4", 3), (None, 2), ("7r", 4)]
    n = 9
    codes = np.array([0, 1, 0, 3, 3, 2, 2, 1, 0], dtype=np.uint8)
    q = rng.normal(size=(2 * n, 4))
    R = matrix_from_quaternion(q / np.linalg.norm(q, axis=1, keepdims=True))
    pos = rng.normal(size=(2, n, 3))
    calls = []

    def quaternions(Rs):
        calls.append(len(Rs))
        return quaternion_from_matrix(Rs)

    names = np.array(MODES, dtype=object)
    t = WaypointTable.from_rotations(codes, names, runs, pos[0], R, pos[1], quaternions)
    assert len(t) == n and calls == []  # nothing made yet
    assert t.modes == tuple(MODES[c] for c in codes)
    assert t.grasps == ("4",) * 3 + (None,) * 2 + ("7r",) * 4
    qs = quaternion_from_matrix(R)
    np.testing.assert_array_equal(t.object_quat_wxyz, qs[:n])
    np.testing.assert_array_equal(t.gripper_quat_wxyz, qs[n:])
    assert calls == [2 * n]  # made once, for both
    eager = WaypointTable(t.modes, t.grasps, pos[0], qs[:n], pos[1], qs[n:])
    assert t.json_lines() == eager.json_lines()
    with pytest.raises(ValueError, match="8 grasps"):
        WaypointTable.from_rotations(codes, names, [*runs[:2], ("7r", 3)], pos[0], R, pos[1], quaternions)
