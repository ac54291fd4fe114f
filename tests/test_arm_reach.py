"""The arm's reach offline and the arm kept clear of the object.

Batched numerical IK, the reach map (what it keeps, what it must never drop), its use
by the regrasp graph and the problem sampler, segment-to-hull distances, the links
against the object, and the follower's joint-space moves at free-motion transits.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

import pivotplan
from pivotplan.geometry.distance import points_to_convex_hull_distance, segments_to_convex_hull_distance
from pivotplan.geometry.rotations import matrix_from_axis_angle
from pivotplan.model.arm_reach import cached_reach_map, configuration_heights
from pivotplan.model.gripper import Gripper
from pivotplan.planning.planner import PlannerSettings, PlanningContext, plan
from pivotplan.planning.sampling import sample_problems
from pivotplan.robots import arm, fk, solve_ik
from pivotplan.robots.batch_ik import numeric_ik_batch, track_poses
from pivotplan.robots.follow import capsule_segments, follow_poses, object_clearance
from pivotplan.robots.reach_map import build_reach_map, reachable

CUBE = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
HAND = Gripper.preset("robotiq-2f85")


def _down(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    """A world gripper pose pointing straight down, turned ``yaw`` about the vertical."""
    T = np.eye(4)
    T[:3, :3] = matrix_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw) @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = (x, y, z)
    return T


# -- batched IK -------------------------------------------------------------------
@pytest.mark.parametrize("name", ["panda", "ur5e"])
def test_batched_ik_round_trips_from_a_nearby_seed(name, rng):
    a = arm(name)
    q_true = rng.uniform(a.q_min + 0.2, a.q_max - 0.2, size=(300, a.n_joints))
    q_true = np.clip(q_true, -3.0, 3.0)
    T = fk(a, q_true)
    res = numeric_ik_batch(a, T, q_true + rng.normal(scale=0.05, size=q_true.shape))
    assert res.ok.mean() > 0.99
    # Every answer is a solution, inside the limits.
    err = np.abs(fk(a, res.q[res.ok]) - T[res.ok]).max()
    assert err < 1e-4
    assert np.all((res.q >= a.q_min) & (res.q <= a.q_max))


def test_batched_ik_gives_up_on_a_pose_out_of_reach_quickly():
    a = arm("panda")
    T = np.repeat(np.eye(4)[None], 4, axis=0)
    T[:, 0, 3] = 3.0  # 3 m away: beyond the Panda's reach
    res = numeric_ik_batch(a, T, a.q_home, max_iterations=200)
    assert not res.ok.any() and res.iterations < 200  # stalled targets stop early


# -- segments against a convex hull ---------------------------------------------
def test_segment_to_cube_distances_worked_by_hand():
    p0 = np.array([[2, -5, 0], [3, 3, 3], [0, 0, 0], [1.5, 0, -5], [-3, 0.5, 2]], dtype=float)
    p1 = np.array([[2, 5, 0], [4, 4, 4], [0, 0, 5], [1.5, 0, 5], [3, 0.5, 2]], dtype=float)
    d = segments_to_convex_hull_distance(p0, p1, CUBE)
    # Passing a face at 1; corner to corner sqrt(3) * 2; starting inside; 0.5 off a face.
    assert np.allclose(d, [1.0, 2 * math.sqrt(3.0), 0.0, 0.5, 1.0], atol=1e-6)


def test_segment_distance_matches_dense_sampling_and_cutoff_bounds_from_below(rng):
    p0, p1 = rng.normal(size=(120, 3)) * 3, rng.normal(size=(120, 3)) * 3
    t = np.linspace(0.0, 1.0, 1501)
    brute = np.array(
        [
            points_to_convex_hull_distance(a + t[:, None] * (b - a), CUBE).min()
            for a, b in zip(p0, p1, strict=True)
        ]
    )
    d = segments_to_convex_hull_distance(p0, p1, CUBE)
    assert np.abs(d - brute).max() < 1e-3  # the sampling's own resolution
    cut = segments_to_convex_hull_distance(p0, p1, CUBE, cutoff=0.5)
    assert np.all(cut <= brute + 1e-4)  # a lower bound everywhere
    assert np.allclose(cut[brute < 0.4], d[brute < 0.4])  # exact below the cutoff


# -- the links against the object -------------------------------------------------
def test_a_link_through_the_object_is_a_negative_gap_and_far_away_positive():
    a = arm("ur5e")
    q = a.q_home[None]
    p0, p1 = capsule_segments(a, q)
    mid = a.T_world_base[:3, :3] @ (0.5 * (p0[0, 3] + p1[0, 3])) + a.T_world_base[:3, 3]
    T_obj = np.eye(4)
    T_obj[:3, 3] = mid  # a 4 cm cube around the middle of a link
    gap = object_clearance(a, q, a.T_world_base, T_obj, 0.02 * CUBE)
    assert gap[0] < -0.02
    T_obj[:3, 3] = mid + np.array([0.0, 0.0, 2.0])  # 2 m above it
    assert object_clearance(a, q, a.T_world_base, T_obj, 0.02 * CUBE)[0] > 0.0


# -- reachability and the reach map --------------------------------------------------
@pytest.mark.parametrize("name", ["ur5e", "panda"])
def test_reachable_agrees_with_solve_ik(name):
    a = arm(name)
    T_fg = HAND.flange_to_gripper()
    poses = np.array([_down(0.0, 0.0, 0.1, yaw) for yaw in np.linspace(0, 2 * np.pi, 6, endpoint=False)])
    poses = np.concatenate([poses, [_down(2.5, 0.0, 0.1)]])  # the last one is 3 m from the base
    ok, q = reachable(a, a.T_world_base, poses @ np.linalg.inv(T_fg))
    assert ok[:-1].all() and not ok[-1]
    T_bf = np.linalg.inv(a.T_world_base) @ poses[:-1] @ np.linalg.inv(T_fg)
    assert np.allclose(fk(a, q[:-1]), T_bf, atol=1e-4)
    assert not solve_ik(a, np.linalg.inv(a.T_world_base) @ poses[-1] @ np.linalg.inv(T_fg)).ok


def test_reach_map_far_from_the_base_is_empty_and_near_it_gripper_down_is_reached():
    a = arm("ur5e")
    T_fg = HAND.flange_to_gripper()
    near = build_reach_map(a, a.T_world_base, T_fg, np.zeros(2), (0.02, 0.1), turns=8)
    assert near.exact[0].all()  # straight down over the table centre, any height here
    assert np.all(near.reach >= near.exact)  # the widening only adds
    far = build_reach_map(a, a.T_world_base, T_fg, np.array([3.0, 0.0]), (0.02, 0.1), turns=8)
    assert not far.reach.any()
    # Lookup: world up seen from a gripper pointing down is -z of the gripper frame.
    assert near.lookup(np.array([0.0, 0.0, -1.0]), np.array(0.05))
    assert not near.lookup(np.array([0.0, 0.0, 1.0]), np.array(0.05))  # palm up: never


def test_reach_map_cache_round_trips_and_survives_a_corrupt_file(tmp_path):
    a = arm("ur5e")
    T_fg = HAND.flange_to_gripper()
    args = (a, a.T_world_base, T_fg, np.zeros(2), (0.02, 0.08))
    first = cached_reach_map(*args, tmp_path)
    (path,) = tmp_path.glob("reach-ur5e-*.npz")
    again = cached_reach_map(*args, tmp_path)
    assert np.array_equal(again.reach, first.reach) and np.array_equal(again.z, first.z)
    path.write_bytes(b"not a numpy file")
    rebuilt = cached_reach_map(*args, tmp_path)
    assert np.array_equal(rebuilt.reach, first.reach)
    assert np.load(path)["reach"].shape == first.reach.shape  # replaced by a good file


@pytest.fixture(scope="module")
def box_model(tmp_path_factory):
    mesh = tmp_path_factory.mktemp("box") / "box.stl"
    trimesh.creation.box(extents=[0.08, 0.05, 0.03]).export(mesh)
    return pivotplan.prepare(str(mesh), gripper=HAND, cache=False)


def test_the_map_never_drops_a_configuration_the_arm_reaches_at_a_swept_turn(box_model, rng):
    # The regrasp graph keeps (v, g, a) when the map says the arm may reach it at some
    # turn about the vertical; an exact IK sweep must never find one it dropped.
    m = box_model
    ctx = PlanningContext(m, PlannerSettings(robot="ur5e"), reach_cache=None)
    a, T_wb = ctx.reach.arm, ctx.reach.T_world_base
    T_gf = ctx.reach.T_gripper_flange
    z = configuration_heights(m.placements, m.grasps)
    usable = np.argwhere(m.graph.usable & (m.graph.tilt <= np.radians(90)))
    pick = usable[rng.choice(len(usable), size=min(120, len(usable)), replace=False)]
    n_a = m.collision_free.shape[1]
    turns = np.linspace(0.0, 2 * np.pi, ctx.reach_map.turns, endpoint=False)
    for v, g, k in pick:
        R_v = pivotplan.geometry.rotations.matrix_from_quaternion(m.placements[v].quat_wxyz)
        F = m.grasps.grp2obj_rotations(int(g), np.array([2 * np.pi * k / n_a]))[0]
        T = np.array([_down(0, 0, 0) for _ in turns])
        for i, psi in enumerate(turns):
            T[i, :3, :3] = matrix_from_axis_angle(np.array([0.0, 0.0, 1.0]), psi) @ R_v @ F
            T[i, :3, 3] = (*ctx.reach.spot, z[v, g])
        ok, _ = reachable(a, T_wb, T @ T_gf)
        if ok.any():
            assert ctx.graph.usable[v, g, k], (v, g, k)


def test_arm_aware_sampler_draws_ends_the_arm_reaches(box_model, tmp_path_factory):
    m = box_model
    ctx = PlanningContext(
        m, PlannerSettings(robot="ur5e"), reach_cache=tmp_path_factory.getbasetemp() / "reach"
    )
    probs = sample_problems(m, 4, tilt_limit_deg=60, rng=np.random.default_rng(2), arm=ctx.reach)
    for p in probs:
        for st in (p.initial, p.final):
            gf = ctx.match_grasp(st.p1, st.p2)
            R = st.R_obj2world
            z = float(R[2] @ gf.center - np.min(ctx.hull_vertices @ R[2]))
            assert ctx.reach.why_not(st.R_grp2world[None], np.array([[*ctx.reach.spot, z]])) is None
    # The same seed draws the same problems (the arm's rejections are seeded too).
    again = sample_problems(m, 4, tilt_limit_deg=60, rng=np.random.default_rng(2), arm=ctx.reach)
    assert [p.to_dict() for p in again] == [p.to_dict() for p in probs]


def test_an_arm_out_of_reach_makes_every_problem_infeasible_up_front(box_model):
    m = box_model
    (prob,) = sample_problems(m, 1, tilt_limit_deg=60, rng=np.random.default_rng(0))
    ctx = PlanningContext(m, PlannerSettings(robot="panda", robot_base=(3.0, 0.0, 0.0)), reach_cache=None)
    assert not ctx.graph.usable.any()  # nothing reached from 3 m
    p = plan(m, prob, context=ctx)
    assert p.status.value == "infeasible" and "panda cannot reach the initial grasp" in p.reason


# -- joint-space moves at transits ----------------------------------------------------
def test_panda_unwinds_its_wrist_in_a_transit_it_cannot_turn_through():
    # Two held chains, each turning the hand 160 degrees about the vertical, joined by a
    # free transit that turns it back by 320: one branch would need 480 degrees of the
    # last joint (it has 332). With the transit the follower changes branch there.
    a = arm("panda")
    T_fg = HAND.flange_to_gripper()
    yaws = np.radians(np.concatenate([np.arange(0, 161, 2), np.arange(-160, 1, 2)]))
    poses = np.array([_down(0.0, 0.0, 0.1, y) for y in yaws])
    T_bf = np.linalg.inv(a.T_world_base) @ poses @ np.linalg.inv(T_fg)
    cut = np.zeros(len(yaws), dtype=bool)
    cut[81] = True  # the first pose of the second chain
    fine = cut.copy()
    plain = follow_poses(a, T_bf, a.T_world_base, fine=fine)
    assert not plain.ok and plain.rule in ("branch-jump", "joint-limit", "unreachable")
    res = follow_poses(a, T_bf, a.T_world_base, fine=fine, transit=cut)
    assert res.ok and res.branch_changes == (81,)
    assert np.allclose(fk(a, res.q), T_bf, atol=1e-4)
    steps = np.abs(np.diff(res.q, axis=0)).max(axis=1)
    assert steps[np.arange(len(steps)) != 80].max() < 0.5  # continuous but at the transit


def test_compiled_tracker_follows_a_smooth_path_and_stops_at_a_jump(rng):
    a = arm("panda")
    q_path = np.clip(a.q_home + np.cumsum(rng.normal(scale=0.01, size=(200, 7)), axis=0), a.q_min, a.q_max)
    T = fk(a, q_path)
    q, reached, jumped = track_poses(a, T, q_path[0], jump=0.5)
    assert reached == 200 and not jumped
    assert np.abs(fk(a, q) - T).max() < 1e-5
    # A pose whose nearest solution is far from the one before: the tracker stops there.
    T_far = T.copy()
    T_far[120:] = fk(a, q_path[120:] + np.array([0, 0, 0, 0, 0, 0, 1.5]))  # the hand turned 86 deg at once
    q, reached, jumped = track_poses(a, T_far, q_path[0], jump=0.5)
    assert reached == 120 and len(q) == 120


@pytest.mark.parametrize("name", ["ur5e", "panda"])
def test_the_vectorised_follower_agrees_with_solving_pose_after_pose(name):
    # follow_poses tracks all starts at once (ur_follow_many, or the compiled tracker);
    # _follow solves each pose with solve_ik from the one before. Same branch, same joints.
    from pivotplan.robots.follow import _follow

    a = arm(name)
    T_fg = HAND.flange_to_gripper()
    yaws = np.radians(np.arange(0, 121, 2))
    poses = np.array([_down(0.05 * math.cos(y), 0.05 * math.sin(y), 0.1 + 0.05 * y, y) for y in yaws])
    T_bf = np.linalg.inv(a.T_world_base) @ poses @ np.linalg.inv(T_fg)
    fine = np.zeros(len(yaws), dtype=bool)
    fine[30] = True  # one far move followed in small steps
    T_bf[30:, :3, 3] += np.array([0.0, 0.08, 0.0])
    res = follow_poses(a, T_bf, a.T_world_base, fine=fine)
    assert res.ok
    ref = _follow(a, T_bf, a.T_world_base, res.q[0], fine, 0.0)
    assert ref.ok and np.abs(ref.q - res.q).max() < (1e-9 if name == "ur5e" else 1e-4)


@pytest.mark.parametrize("name", ["ur5e", "panda"])
def test_every_arm_aware_plan_exports_and_passes_the_checker(box_model, name, tmp_path_factory):
    # The planner follows the whole plan as the exporter will: what it returns, the
    # exporter does not refuse, and the trajectory passes the independent checker.
    from pivotplan.execute.export import export_trajectory
    from pivotplan.judges.trajectory import check_trajectory

    m = box_model
    ctx = PlanningContext(
        m, PlannerSettings(robot=name), reach_cache=tmp_path_factory.getbasetemp() / "reach"
    )
    probs = sample_problems(m, 4, tilt_limit_deg=60, rng=np.random.default_rng(5), arm=ctx.reach)
    solved = [p for p in (plan(m, pr, context=ctx) for pr in probs) if p.solved]
    assert solved, "no arm-aware plan among 4 problems"
    for p in solved:
        traj = export_trajectory(
            p, arm(name), HAND.flange_to_gripper(), object_size=m.mesh.diagonal, object_points=m.mesh.vertices
        )
        report = check_trajectory(traj, p)
        assert report.ok, [v.message for v in report.violations[:3]]


def test_prepare_with_a_robot_says_what_the_arm_reaches(tmp_path, capsys):
    import json as _json

    from pivotplan.cli.main import main

    mesh = tmp_path / "box.stl"
    trimesh.creation.box(extents=[0.08, 0.05, 0.03]).export(mesh)
    args = ["prepare", str(mesh), "--gripper", "robotiq-2f85", "--json"]
    assert main([*args, "--robot", "ur5e"]) == 0
    near = _json.loads(capsys.readouterr().out)["arm_reach"]
    assert 0 < near["reached"] <= near["usable"] and near["robot"] == "ur5e"
    assert main([*args, "--robot", "ur5e", "--robot-base", "3,0,0"]) == 0
    far = _json.loads(capsys.readouterr().out)["arm_reach"]
    assert far["reached"] == 0 and far["usable"] == near["usable"]
    assert main([*args, "--robot", "ur6"]) == 2
    assert "did you mean 'ur5e'" in capsys.readouterr().err


def test_a_slow_tracker_warm_up_says_so(monkeypatch):
    # A fresh install compiles the tracker (about 10 s): the command line is told after 1 s.
    import time as _time

    import pivotplan.robots.batch_ik as bik

    monkeypatch.setattr(bik, "_WARM", False)
    monkeypatch.setattr(bik, "track_poses", lambda *a, **k: _time.sleep(1.3))
    said = []
    bik.warm_up_tracker(lambda: said.append(True))
    assert said == [True] and bik._WARM
    bik.warm_up_tracker(lambda: said.append(True))  # once only
    assert said == [True]


def test_a_transit_through_the_object_is_lifted_over_it():
    # The open hand moves from one side of a 10 cm tall block to the other, 5 cm over the
    # table: straight in joint space it sweeps through the block; lifted, it clears it.
    from pivotplan.robots.transit import LIFT_GAP, joint_move, joint_move_collision, transit_path

    a = arm("ur5e")
    T_fg = HAND.flange_to_gripper()
    T_gf = np.linalg.inv(T_fg)
    hand = 0.01 * CUBE  # a 2 cm hand around the gripper origin
    block = np.array([0.03, 0.03, 0.05]) * CUBE + [0.0, 0.0, 0.05]  # 6 x 6 x 10 cm on the table
    q = []
    for x in (-0.12, 0.12):
        T_bf = np.linalg.inv(a.T_world_base) @ _down(x, 0.0, 0.05) @ T_gf
        q.append(solve_ik(a, T_bf, a.q_home).q)
    step = 0.5 * a.qd_max / 125.0
    kw = {"hand_corners": hand, "T_world_object": np.eye(4), "object_points": block}
    straight = joint_move(q[0], q[1], step)
    assert "through the object" in joint_move_collision(a, straight, a.T_world_base, T_fg, **kw)
    path = transit_path(a, a.T_world_base, T_fg, q[0], q[1], step=step, rise_step=0.002, **kw)
    assert not isinstance(path, str), path
    assert np.allclose(path[-1], q[1]) and joint_move_collision(a, path, a.T_world_base, T_fg, **kw) is None
    z = (a.T_world_base @ fk(a, path) @ T_fg)[:, 2, 3]
    assert z.max() >= 0.10 + LIFT_GAP - 0.01 - 1e-6  # the hand's lowest corner over the top
    assert np.all(np.abs(np.diff(np.vstack([q[0], path]), axis=0)) <= step + 1e-9)  # within the speeds


def test_an_arm_refusal_drops_the_edge_of_the_segment_it_falls_in(box_model):
    # The planner follows each plan it found whole; a failure at waypoint k drops the
    # regrasp-graph edge of the segment k is in, or of the one after the free motion it
    # is in. Checked on a real two-segment plan, with the arm's verdict given.
    from types import SimpleNamespace

    from pivotplan.planning.planner import _arm_refusal

    m = box_model
    ctx = PlanningContext(m)
    probs = sample_problems(m, 12, tilt_limit_deg=60, rng=np.random.default_rng(3))
    p = next((q for q in (plan(m, pr, context=ctx) for pr in probs) if len(q.held_segments()) == 2), None)
    assert p is not None, "no two-segment plan among 12 problems"
    (a0, b0, _), (a1, b1, _) = p.held_segments()
    path = [7, 3, 8]  # INIT, a placement, FINAL: segment j is edge (path[j], path[j + 1])
    search = SimpleNamespace(last_reason=None)
    for k, edge in ((a0, (3, 7)), (b0, (3, 7)), (b0 + 1, (3, 8)), (a1, (3, 8)), (b1, (3, 8))):
        ctx.reach = SimpleNamespace(plan_why_not=lambda plan, k=k: (k, f"fails at {k}"))
        assert _arm_refusal(ctx, search, p, path) == edge
        assert search.last_reason == f"fails at {k}"
    ctx.reach = SimpleNamespace(plan_why_not=lambda plan: None)
    assert _arm_refusal(ctx, search, p, path) is None


@pytest.mark.parametrize("name", ["ur5e", "panda"])
def test_beyond_the_flange_face_is_the_hands(name):
    # The round end of the capsule on the flange passes the flange's face, where the hand
    # is mounted: the table and object tests count only what lies behind that face.
    a = arm(name)
    T_bf = fk(a, a.q_home)
    T = a.T_world_base @ T_bf
    cube = 0.01 * CUBE
    T_obj = T.copy()
    T_obj[:3, 3] = T[:3, 3] + 0.012 * T[:3, 2]  # a 2 cm cube just beyond the face
    assert object_clearance(a, a.q_home[None], a.T_world_base, T_obj, cube)[0] > 0.0
    T_obj[:3, 3] = T[:3, 3] - 0.03 * T[:3, 2]  # inside the flange's body
    assert object_clearance(a, a.q_home[None], a.T_world_base, T_obj, cube)[0] < 0.0


def test_lowest_point_of_a_sphere_cut_by_the_flange_face_by_hand():
    from pivotplan.robots.follow import _clipped_sphere_bottom

    c, r, f = np.array([0.0, 0.0, 0.01]), 0.03, np.zeros(3)
    down = np.array([0.0, 0.0, -1.0])  # the face looks down: beyond it is below z = 0
    assert np.isclose(_clipped_sphere_bottom(c, r, f, down), 0.0)
    assert np.isclose(_clipped_sphere_bottom(c, r, f, -down), -0.02)  # looks up: the whole bottom
    tilted = np.array([math.sin(math.pi / 4), 0.0, -math.cos(math.pi / 4)])
    # The plane through the centre, 45 degrees: the lowest point is on the cut circle.
    assert np.isclose(_clipped_sphere_bottom(c, r, c, tilted), 0.01 - r * math.sin(math.pi / 4))
