"""The checker reads the numbers it checks: unit quaternions, finite positions.

It must not normalise a quaternion silently (a zero one, or one scaled by 2, is not a
rotation as the contract writes them), nor crash or pass on NaN. Plans of a 5 cm box
(:mod:`pivotplan.objects.primitives`), so no data files are needed.
"""

import dataclasses
import json

import numpy as np
import pytest

from pivotplan.judges.check import QUAT_NORM_TOL, RULES, check_plan
from pivotplan.planning.planner import PlanningContext, plan
from pivotplan.plans.planfile import Plan, PlanError
from pivotplan.plans.problem import problem_from_dict

QUATS = ("object_quat_wxyz", "gripper_quat_wxyz")


@pytest.fixture(scope="module")
def box(primitive_plans):
    m, plans = primitive_plans("box", 0.05)
    assert plans
    return m, plans[0]


def _check(m, p):
    return check_plan(p, m.mesh.vertices, m.mesh.faces)


def _with_waypoint(p, k, **changes):
    wps = list(p.waypoints)
    wps[k] = dataclasses.replace(wps[k], **changes)
    return dataclasses.replace(p, waypoints=tuple(wps))


def _where(p, at):
    return {"first": 0, "middle": len(p.waypoints) // 2, "last": len(p.waypoints) - 1}[at]


def test_quaternion_is_a_rule():
    assert "quaternion" in RULES and "format" in RULES


def test_a_correct_plan_passes_after_a_round_trip_through_its_file(box, tmp_path):
    m, p = box
    assert _check(m, p).ok
    loaded = Plan.load(p.save(tmp_path / "plan.json"))
    # Written with 9 decimals: about 1e-9 off unit, well inside the tolerance.
    dev = max(abs(np.linalg.norm(getattr(w, f)) - 1) for w in loaded.waypoints for f in QUATS)
    assert dev < QUAT_NORM_TOL / 100
    report = _check(m, loaded)
    assert report.ok, report.violations[:3]
    assert report.checked_waypoints == len(p.waypoints)


@pytest.mark.parametrize("field", QUATS)
@pytest.mark.parametrize("at", ["first", "middle", "last"])
def test_zero_quaternion_is_flagged_without_a_crash(box, field, at):
    m, p = box
    k = _where(p, at)
    report = _check(m, _with_waypoint(p, k, **{field: np.zeros(4)}))
    assert report.by_rule() == {"quaternion": 1}
    (v,) = report.violations
    assert v.waypoint == k and field in v.message and "norm 0" in v.message
    assert report.checked_waypoints == 0  # no pose to judge the other rules on


@pytest.mark.parametrize("field", QUATS)
@pytest.mark.parametrize("at", ["first", "middle", "last"])
def test_scaled_quaternion_is_flagged_with_its_norm(box, field, at):
    m, p = box
    k = _where(p, at)
    w = p.waypoints[k]
    report = _check(m, _with_waypoint(p, k, **{field: 2 * getattr(w, field)}))
    # Only the scale is wrong: the rotation it denotes is right, so no other rule fires.
    assert report.by_rule() == {"quaternion": 1}
    (v,) = report.violations
    assert v.waypoint == k and field in v.message and "norm 2" in v.message
    assert v.size == pytest.approx(1.0)
    assert report.checked_waypoints == len(p.waypoints)


def test_the_norm_tolerance(box):
    m, p = box
    k = len(p.waypoints) // 2
    q = p.waypoints[k].object_quat_wxyz
    assert _check(m, _with_waypoint(p, k, object_quat_wxyz=q * (1 + QUAT_NORM_TOL / 10))).ok
    off = _check(m, _with_waypoint(p, k, object_quat_wxyz=q * (1 + QUAT_NORM_TOL * 10)))
    assert off.by_rule() == {"quaternion": 1}


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("field", QUATS)
def test_non_finite_quaternion_is_flagged(box, field, value):
    m, p = box
    k = len(p.waypoints) // 2
    q = np.array(getattr(p.waypoints[k], field), dtype=float)
    q[1] = value
    report = _check(m, _with_waypoint(p, k, **{field: q}))
    assert report.by_rule() == {"quaternion": 1}
    assert report.violations[0].waypoint == k and "not finite" in report.violations[0].message


@pytest.mark.parametrize("value", [np.nan, np.inf])
@pytest.mark.parametrize("field", ["object_pos", "gripper_pos"])
def test_non_finite_position_is_flagged(box, field, value):
    m, p = box
    k = len(p.waypoints) // 2
    pos = np.array(getattr(p.waypoints[k], field), dtype=float)
    pos[2] = value
    report = _check(m, _with_waypoint(p, k, **{field: pos}))
    assert report.by_rule() == {"format": 1}
    (v,) = report.violations
    assert v.waypoint == k and field in v.message and "not finite" in v.message
    assert np.isfinite(v.size)


def test_every_unreadable_waypoint_is_named(box):
    m, p = box
    last = len(p.waypoints) - 1
    bad = _with_waypoint(p, 1, gripper_quat_wxyz=np.zeros(4))
    bad = _with_waypoint(bad, last, object_pos=np.array([0.0, np.nan, 0.0]))
    bad = _with_waypoint(bad, 2, object_quat_wxyz=3 * p.waypoints[2].object_quat_wxyz)
    report = _check(m, bad)
    assert [(v.waypoint, v.rule) for v in report.violations] == [
        (1, "quaternion"),
        (2, "quaternion"),
        (last, "format"),
    ]


@pytest.mark.parametrize("end", ["initial", "final"])
@pytest.mark.parametrize("field", QUATS)
def test_problem_quaternions_in_the_plan_must_be_unit(box, end, field):
    m, p = box
    for scale, words in ((2.0, "norm 2"), (0.0, "norm 0")):
        state = {**p.problem[end], field: [scale * v for v in p.problem[end][field]]}
        report = _check(m, dataclasses.replace(p, problem={**p.problem, end: state}))
        # Scaled: the start (end) still matches the rotation it denotes; zero: the
        # comparison is left out, and the waypoints are checked as usual.
        assert report.by_rule() == {"quaternion": 1}, report.violations
        (v,) = report.violations
        assert f"problem.{end}.{field}" in v.message and words in v.message
        assert report.checked_waypoints == len(p.waypoints)


def test_missing_centre_of_mass_is_a_format_violation(box):
    m, p = box
    report = _check(m, dataclasses.replace(p, object={**p.object, "com": None}))
    assert report.by_rule() == {"format": 1} and "object.com" in report.violations[0].message


def test_plan_files_are_read_as_written(box, tmp_path):
    m, p = box
    d = p.to_dict()
    d["waypoints"][3]["gripper_quat_wxyz"] = [2 * v for v in d["waypoints"][3]["gripper_quat_wxyz"]]
    path = tmp_path / "scaled.json"
    path.write_text(json.dumps(d))
    report = _check(m, Plan.load(path))
    assert [(v.waypoint, v.rule) for v in report.violations] == [(3, "quaternion")]
    # A NaN in a file is refused when reading it, naming the waypoint.
    d["waypoints"][3]["object_pos"][0] = float("nan")
    path.write_text(json.dumps(d))
    with pytest.raises(PlanError, match="waypoint 3 is malformed"):
        Plan.load(path)


def test_plan_files_are_read_into_arrays_as_waypoint_by_waypoint(box, tmp_path):
    # A file's waypoints are read all at once into a WaypointTable; a dict built in
    # Python with tuples is read one by one (tuple of Waypoint): both give the same plan,
    # which writes the same file as the plan first written.
    from pivotplan.plans.waypoints import WaypointTable

    m, p = box
    path = tmp_path / "plan.json"
    p.save(path)
    text = path.read_text()
    fast = Plan.load(path)
    assert isinstance(fast.waypoints, WaypointTable) and len(fast.waypoints) == len(p.waypoints)
    d = json.loads(text)
    for w in d["waypoints"]:
        w["object_pos"] = tuple(w["object_pos"])
    slow = Plan.from_dict(d)
    assert isinstance(slow.waypoints, tuple)
    assert [w.to_dict() for w in slow.waypoints] == [w.to_dict() for w in fast.waypoints]
    fast.save(path)
    assert path.read_text() == text
    assert _check(m, fast).ok


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("mode", None),
        ("mode", "slide"),
        ("mode", ["pivot"]),
        ("grasp", None),
        ("grasp", "no-such-grasp"),
        ("object_pos", [0.0, 0.0]),
        ("object_pos", [[0.0], [0.0], [0.0]]),
        ("object_pos", "abc"),
        ("object_pos", {"x": 0.0, "y": 0.0, "z": 0.0}),
        ("gripper_quat_wxyz", [1.0, 0.0, None, 0.0]),
        ("gripper_quat_wxyz", [1.0, 0.0, "x", 0.0]),
        ("gripper_pos", [0.0, float("inf"), 0.0]),
        ("gripper_pos", [0.0, 10**400, 0.0]),  # an integer too large for a float
    ],
)
def test_a_malformed_waypoint_in_a_file_is_named(box, tmp_path, key, value):
    _, p = box
    d = p.to_dict()
    k = len(d["waypoints"]) // 2
    d["waypoints"][k][key] = value
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(d))
    with pytest.raises(PlanError, match=f"waypoint {k} is malformed"):
        Plan.load(path)


def test_the_array_reader_accepts_and_refuses_what_the_one_by_one_reader_does(box):
    # Random damage to a plan's waypoints: the reader of JSON lists (all waypoints at
    # once) and the one-by-one reader (the same dict with tuples, which only it takes)
    # accept the same plans, with the same waypoints, and refuse the same ones, naming
    # the same waypoint.
    import copy

    _, p = box
    base = p.to_dict()
    junk = [
        None,
        "x",
        "1.5",
        True,
        3,
        [],
        [0.0],
        [[0.0], [0.0], [0.0]],
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, 0.0],
        [0.0, float("nan"), 0.0],
        {"a": 1},
        "pivot",
        "free",
        "roll",
        "7",
    ]
    keys = ["mode", "grasp", "object_pos", "object_quat_wxyz", "gripper_pos", "gripper_quat_wxyz", "extra"]
    rng = np.random.default_rng(5)
    refused = 0
    for _ in range(100):
        d = copy.deepcopy(base)
        for _ in range(rng.integers(1, 3)):
            w = d["waypoints"][rng.integers(len(d["waypoints"]))]
            key = keys[rng.integers(len(keys))]
            if rng.random() < 0.15:
                w.pop(key, None)
            else:
                w[key] = copy.deepcopy(junk[rng.integers(len(junk))])
        slow = copy.deepcopy(d)
        slow["waypoints"] = [
            {k: tuple(v) if isinstance(v, list) else v for k, v in w.items()} for w in slow["waypoints"]
        ]
        try:
            fast_plan = Plan.from_dict(d)
        except PlanError as exc:
            with pytest.raises(PlanError) as slow_exc:
                Plan.from_dict(slow)
            assert str(exc).split(" (")[0] == str(slow_exc.value).split(" (")[0]
            refused += 1
            continue
        slow_plan = Plan.from_dict(slow)
        assert [w.to_dict() for w in fast_plan.waypoints] == [w.to_dict() for w in slow_plan.waypoints]
    assert 20 < refused < 100  # both kinds were met


def test_plan_of_a_rounded_problem_holds_unit_quaternions_and_passes(box):
    # Problems written with 4 decimals are about 1e-5 off unit: read, normalised, and
    # written normalised into the plan, which then passes the checker.
    m, p = box
    rounded = json.loads(json.dumps(p.problem))
    for end in ("initial", "final"):
        for field in QUATS:
            rounded[end][field] = [round(v, 4) for v in rounded[end][field]]
    assert max(abs(np.linalg.norm(rounded[e][f]) - 1) for e in ("initial", "final") for f in QUATS) > 1e-6
    q = plan(m, problem_from_dict(rounded), context=PlanningContext(m))
    assert q.solved
    for end in ("initial", "final"):
        for field in QUATS:
            assert abs(np.linalg.norm(q.problem[end][field]) - 1) < 1e-12
    report = _check(m, q)
    assert report.ok, report.violations[:3]
