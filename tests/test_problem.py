import json

import numpy as np
import pytest

from pivotplan.problem import ProblemError, load_problems, problem_from_dict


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
