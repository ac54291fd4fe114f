import json

import numpy as np
import pytest

from pivotplan.errors import PivotplanError
from pivotplan.plans.problem import ProblemError, load_problems, problem_from_dict


def _problem(**over):
    # Grasp axis along object x; object identity; gripper x = world x, palm down (z = -Z).
    state = {
        "object_quat_wxyz": [1, 0, 0, 0],
        "grasp": {"p1": [-0.02, 0, 0], "p2": [0.02, 0, 0]},
        "gripper_quat_wxyz": [0, 1, 0, 0],  # half turn about x: z -> -z
    }
    d = {
        "schema": "pivotplan.problem/1",
        "id": "t1",
        "initial": state,
        "final": json.loads(json.dumps(state)),
    }
    d.update(over)
    return d


def test_valid_problem_round_trip():
    p = problem_from_dict(_problem(tilt_limit_deg=30))
    assert p.id == "t1" and p.tilt_limit_deg == 30
    assert np.allclose(p.initial.R_grp2world[:, 2], [0, 0, -1])
    assert problem_from_dict(p.to_dict()).to_dict() == p.to_dict()


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.pop("final"), "'final' is missing"),
        (lambda d: d["initial"].pop("grasp"), "grasp is missing"),
        (lambda d: d["initial"].update(object_quat_wxyz=[1, 0, 0]), "4 numbers"),
        (lambda d: d["initial"].update(object_quat_wxyz=[float("nan"), 0, 0, 1]), "NaN"),
        (
            lambda d: d["initial"].update(gripper_quat_wxyz=[0.7071, 0, 0, 0.7071]),
            "degrees off the grasp axis",
        ),
        (lambda d: d["initial"]["grasp"].update(p2=[-0.02, 0, 0]), "coincide"),
        (lambda d: d.update(tilt_limit_deg=120), "tilt_limit_deg"),
        (lambda d: d.update(schema="other/9"), "unknown problem schema"),
    ],
)
def test_malformed_problems_name_the_field(change, message):
    d = _problem()
    change(d)
    with pytest.raises(ProblemError, match=message):
        problem_from_dict(d)


def test_problem_files_keep_good_lines_next_to_bad_ones(tmp_path):
    path = tmp_path / "p.jsonl"
    good = json.dumps(_problem(id="a"))
    path.write_text(good + "\n{not json\n" + json.dumps(_problem(id="c", tilt_limit_deg=-1)) + "\n")
    out = load_problems(path)
    assert [type(x).__name__ for x in out] == ["Problem", "ProblemError", "ProblemError"]
    assert "line 2" in str(out[1])
    (tmp_path / "empty.json").write_text("  ")
    with pytest.raises(ProblemError, match="empty"):
        load_problems(tmp_path / "empty.json")
    with pytest.raises(ProblemError, match="cannot read"):
        load_problems(tmp_path / "missing.json")


# A quarter turn of the object about z, rounded to 4 decimals as people write it (norm
# 0.99999, 1e-5 off); the gripper then holds the grasp axis (object x = world y) palm
# down: a half turn about (1, 1, 0) / sqrt(2), rounded likewise.
ROUNDED = {
    "object_quat_wxyz": [0.7071, 0, 0, 0.7071],
    "grasp": {"p1": [-0.02, 0, 0], "p2": [0.02, 0, 0]},
    "gripper_quat_wxyz": [0, 0.7071, 0.7071, 0],
}


@pytest.mark.parametrize(
    "end, field, q",
    [
        ("initial", "object_quat_wxyz", [2, 0, 0, 0]),
        ("initial", "object_quat_wxyz", [0, 0, 0, 0]),
        ("final", "object_quat_wxyz", [0.5, 0, 0, 0]),
        ("final", "gripper_quat_wxyz", [0, 1.01, 0, 0]),
    ],
)
def test_quaternions_far_from_unit_are_refused(end, field, q):
    d = _problem()
    d[end][field] = q
    with pytest.raises(ProblemError, match=rf"{end}\.{field} .*norm .*unit quaternion") as info:
        problem_from_dict(d)
    assert isinstance(info.value, PivotplanError)
    assert "fix the file" in str(info.value)


def test_nearly_unit_quaternions_are_normalised_and_written_normalised():
    d = _problem(initial=json.loads(json.dumps(ROUNDED)), note="extra fields stay")
    d["initial"]["label"] = "start"
    given = json.loads(json.dumps(d))
    p = problem_from_dict(d)
    assert d == given  # the caller's dict is left as it was
    out = p.to_dict()
    for name in ("object_quat_wxyz", "gripper_quat_wxyz"):
        q = np.array(out["initial"][name])
        assert abs(np.linalg.norm(q) - 1) < 1e-12
        assert np.allclose(q, np.array(ROUNDED[name]) / np.linalg.norm(ROUNDED[name]), atol=1e-15)
        assert np.array_equal(q, getattr(p.initial, name))
    assert out["note"] == "extra fields stay" and out["initial"]["label"] == "start"
    assert out["initial"]["grasp"] == ROUNDED["grasp"]
    # Exactly unit quaternions are written as given, and reading is idempotent.
    assert out["final"]["object_quat_wxyz"] == [1, 0, 0, 0]
    assert problem_from_dict(out).to_dict() == out


def test_problem_files_refuse_a_far_off_quaternion_and_keep_the_rest(tmp_path):
    bad = _problem(id="b")
    bad["final"]["gripper_quat_wxyz"] = [0, 2, 0, 0]
    path = tmp_path / "p.jsonl"
    path.write_text(json.dumps(_problem(id="a", initial=ROUNDED)) + "\n" + json.dumps(bad) + "\n")
    good, refused = load_problems(path)
    assert abs(np.linalg.norm(good.to_dict()["initial"]["object_quat_wxyz"]) - 1) < 1e-12
    assert isinstance(refused, ProblemError) and "problem b: final.gripper_quat_wxyz" in str(refused)


def test_a_read_problem_keeps_the_rotations_its_quaternions_give():
    # The reader makes the rotations to validate the grasp and keeps them: they are the
    # ones the properties would make (bit for bit), read-only as theirs are.
    from pivotplan.geometry.rotations import matrix_from_quaternion, quaternion_from_matrix

    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R = matrix_from_quaternion(q)
        p1, p2 = rng.normal(size=3), rng.normal(size=3)
        x = R @ ((p2 - p1) / np.linalg.norm(p2 - p1))
        z = np.cross(x, rng.normal(size=3))
        z /= np.linalg.norm(z)
        G = np.column_stack([x, np.cross(z, x), z])
        end = {"object_quat_wxyz": q.tolist(), "grasp": {"p1": p1.tolist(), "p2": p2.tolist()},
               "gripper_quat_wxyz": quaternion_from_matrix(G).tolist()}  # fmt: skip
        st = problem_from_dict({"initial": end, "final": end}).initial
        assert "R_obj2world" in st.__dict__ and "R_grp2world" in st.__dict__
        np.testing.assert_array_equal(st.R_obj2world, matrix_from_quaternion(st.object_quat_wxyz))
        np.testing.assert_array_equal(st.R_grp2world, matrix_from_quaternion(st.gripper_quat_wxyz))
        assert not st.R_obj2world.flags.writeable and not st.R_grp2world.flags.writeable
