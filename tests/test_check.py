"""The plan checker catches broken plans, each with the right rule."""

import dataclasses

import numpy as np
import pytest

from pivotplan.check import check_plan
from pivotplan.planfile import PlanGrasp
from pivotplan.rotations import (
    matrix_from_axis_angle,
    matrix_from_quaternion,
    quaternion_from_matrix,
)

from .conftest import solved_dexnet_plans


@pytest.fixture(scope="module")
def mug_plans():
    m, plans = solved_dexnet_plans("mug", 12, 40, 11)
    assert plans
    return m, plans


def _check(m, p):
    return check_plan(p, m.mesh.vertices, m.mesh.faces)


def _rules(m, p):
    return set(_check(m, p).by_rule())


def _with_waypoint(p, k, **changes):
    wps = list(p.waypoints)
    wps[k] = dataclasses.replace(wps[k], **changes)
    return dataclasses.replace(p, waypoints=tuple(wps))


def test_valid_plans_pass(mug_plans):
    m, plans = mug_plans
    for p in plans:
        assert _check(m, p).ok


def test_tilt_over_the_limit(mug_plans):
    m, plans = mug_plans
    p = plans[0]
    tight = dataclasses.replace(
        p, settings={**p.settings, "tilt_limit_deg": 0.0}, problem={**p.problem, "tilt_limit_deg": 0.0}
    )
    assert "tilt" in _rules(m, tight)
    # The problem's limit holds over the settings: a plan may not relax it.
    loose = dataclasses.replace(p, problem={**p.problem, "tilt_limit_deg": 1.0})
    assert {"tilt", "format"} <= _rules(m, loose)


def test_unstable_pivot(mug_plans):
    # Relabel rolling waypoints as pivoting: where the grasp lies between the contact
    # and the centre of mass (the rolling zones), Theorem 1 must flag them.
    m, plans = mug_plans
    found = False
    for p in plans:
        for k, w in enumerate(p.waypoints):
            if w.mode == "roll" and k > 0 and p.waypoints[k - 1].mode == "roll":
                bad = _with_waypoint(p, k, mode="pivot")
                if "pivot-stable" in _rules(m, bad):
                    found = True
                    break
        if found:
            break
    assert found


def test_grasp_change_without_release(mug_plans):
    m, plans = mug_plans
    p = plans[0]
    gid = p.waypoints[1].grasp
    g = p.grasps[gid]
    other = PlanGrasp(g.p1, g.p2, g.gripper_boxes)
    bad = dataclasses.replace(p, grasps={**p.grasps, "other": other})
    bad = _with_waypoint(bad, 1, grasp="other")
    assert "grasp-change" in _rules(m, bad)


def test_gripper_through_the_object(mug_plans):
    m, plans = mug_plans
    p = plans[0]

    # A bar from finger to finger through the contacts must cross the object's surface.
    def bar(g):
        half = float(np.linalg.norm(g.p2 - g.p1)) / 2 + 0.05
        return {"center": [0, 0, 0], "half_extents": [half, 0.02, 0.02]}

    grasps = {k: PlanGrasp(g.p1, g.p2, (*g.gripper_boxes, bar(g))) for k, g in p.grasps.items()}
    assert "object-collision" in _rules(m, dataclasses.replace(p, grasps=grasps))


def test_floating_object(mug_plans):
    m, plans = mug_plans
    p = plans[0]
    k = next(i for i, w in enumerate(p.waypoints) if w.mode in ("roll", "pivot") and i > 0)
    w = p.waypoints[k]
    lift = np.array([0, 0, 0.05])
    bad = _with_waypoint(p, k, object_pos=w.object_pos + lift, gripper_pos=w.gripper_pos + lift)
    assert "contact" in _rules(m, bad)


def test_big_steps_and_off_grasp_gripper(mug_plans):
    m, plans = mug_plans
    p = plans[0]
    k = len(p.waypoints) // 2
    w = p.waypoints[k]
    R = matrix_from_quaternion(w.object_quat_wxyz)
    turned = quaternion_from_matrix(matrix_from_axis_angle(np.array([0, 0, 1.0]), np.radians(5)) @ R)
    rules = _rules(m, _with_waypoint(p, k, object_quat_wxyz=turned))
    assert "step" in rules and "on-grasp" in rules


def test_stats_must_match_the_waypoints(mug_plans):
    m, plans = mug_plans
    p = plans[0]
    bad = dataclasses.replace(p, stats={**p.stats, "grasp_changes": p.stats["grasp_changes"] + 1})
    assert "stats" in _rules(m, bad)


def test_released_object_must_rest(mug_plans):
    m, plans = mug_plans
    multi = [p for p in plans if any(w.mode == "free" for w in p.waypoints)]
    if not multi:
        pytest.skip("no plan with a release among the samples")
    p = multi[0]
    k = next(i for i, w in enumerate(p.waypoints) if w.mode == "free")
    w = p.waypoints[k]
    tipped = quaternion_from_matrix(
        matrix_from_axis_angle(np.array([1.0, 0, 0]), np.radians(1.5))
        @ matrix_from_quaternion(w.object_quat_wxyz)
    )
    rules = _rules(m, _with_waypoint(p, k, object_quat_wxyz=tipped))
    assert rules & {"free-still", "free-stable", "contact"}


def test_start_must_match_the_problem(mug_plans):
    m, plans = mug_plans
    p = plans[0]
    w = p.waypoints[0]
    turned = quaternion_from_matrix(
        matrix_from_axis_angle(np.array([0, 0, 1.0]), np.radians(1.0))
        @ matrix_from_quaternion(w.object_quat_wxyz)
    )
    assert "start" in _rules(m, _with_waypoint(p, 0, object_quat_wxyz=turned))
