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


def test_table_json_is_the_json_of_its_waypoints():
    # The fast writer gives exactly the text json.dumps gives of each waypoint's dict,
    # for small, negative and zero numbers too.
    for seed in range(20):
        t = _table(40, np.random.default_rng(seed))
        want = [json.dumps(w.to_dict()) for w in t]
        assert t.json_lines() == want
        assert t.to_dicts() == [w.to_dict() for w in t]
