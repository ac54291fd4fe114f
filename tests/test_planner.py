"""The online planner: analytic cases on a box, and sampled problems on a real object."""

import json

import numpy as np
import pytest
import trimesh

import pivotplan
from pivotplan.geometry.rotations import matrix_from_axis_angle, quaternion_from_matrix
from pivotplan.judges.check import check_plan
from pivotplan.planning.planner import PlannerSettings, PlanningContext, plan
from pivotplan.planning.sampling import feasible_configurations, sample_problems
from pivotplan.plans.planfile import Plan, PlanStatus
from pivotplan.plans.problem import GraspState, Problem, problem_from_dict

from .conftest import needs_dexnet, solved_dexnet_plans


@pytest.fixture(scope="module")
def box_model(tmp_path_factory):
    path = tmp_path_factory.mktemp("box") / "box.stl"
    trimesh.creation.box(extents=[0.08, 0.05, 0.04]).export(path)
    return pivotplan.prepare(path, cache=False)


def _state(model, R, g, k):
    F = model.grasps.grp2obj_rotations(g, np.array([np.radians(k)]))[0]
    return GraspState(
        quaternion_from_matrix(R),
        model.grasps.p1[g],
        model.grasps.p2[g],
        quaternion_from_matrix(R @ F),
    )


def _first_feasible(model, R, tilt_deg=40):
    options = feasible_configurations(model, R, np.radians(tilt_deg))
    assert len(options), "the test object must have a usable grasp here"
    # Prefer a palm-down grasp (smallest tilt) for a clear, deterministic case.
    from pivotplan.model.regrasp import gripper_tilt

    tilt = gripper_tilt(R, model.grasps, np.radians(np.arange(360)))
    g, k = min(options, key=lambda gk: tilt[gk[0], gk[1]])
    return int(g), int(k)


def _assert_valid(model, p):
    report = check_plan(p, model.mesh.vertices, model.mesh.faces)
    assert report.ok, report.violations[:5]


def test_usable_angles_and_end_placements_are_those_of_the_tilt_tables(box_model):
    # The context keeps each (placement, grasp)'s least usable tilt and its first angle;
    # what usable_angles and end_placements give from them is what a scan of the
    # per-angle tilts gives, at tilt limits between, on and off the tables' values.
    ctx = PlanningContext(box_model)
    V, G = box_model.graph.usable.shape[:2]
    values = np.unique(ctx._least_tilt[np.isfinite(ctx._least_tilt)])
    limits = [0.0, *values[:: max(1, len(values) // 5)].tolist(), np.radians(45.0), np.radians(90.0)]
    for tilt in limits:
        for g in range(G):
            gf = ctx.grasp_frame(g)
            rests = []
            for v in range(V):
                tilts = ctx.usable_tilt(gf, v)
                got = ctx.usable_angles(gf, v, tilt)
                if not (tilts <= tilt).any():
                    assert got is None
                else:
                    assert got is not None
                    np.testing.assert_array_equal(got[0], tilts <= tilt)
                    assert got[1] == int(np.argmin(tilts))
                if ctx.placement_ok[v] and tilts.min() <= tilt:
                    rests.append(v)
            assert ctx.end_placements(gf, tilt, None) == rests


def test_nothing_to_do(box_model):
    R = np.eye(3)
    g, k = _first_feasible(box_model, R)
    s = _state(box_model, R, g, k)
    p = plan(box_model, Problem("same", s, s, 40.0))
    assert p.status is PlanStatus.SOLVED
    assert p.stats["grasp_changes"] == 0 and p.stats["gripper_rotation_deg"] == pytest.approx(0, abs=1e-6)
    _assert_valid(box_model, p)


def test_turning_about_the_vertical_is_pure_rolling(box_model):
    R = np.eye(3)
    g, k = _first_feasible(box_model, R)
    yaw = matrix_from_axis_angle(np.array([0, 0, 1.0]), np.radians(30))
    prob = Problem("yaw", _state(box_model, R, g, k), _state(box_model, yaw @ R, g, k), 40.0)
    for planner in ("pivoting", "pick_and_place"):
        p = plan(box_model, prob, planner)
        assert p.solved, p.reason
        _assert_valid(box_model, p)
        assert p.stats["grasp_changes"] == 0
    p = plan(box_model, prob, "pivoting")
    assert {w.mode for w in p.waypoints} == {"roll"}
    assert p.stats["gripper_rotation_deg"] == pytest.approx(30, abs=0.01)
    assert plan(box_model, prob, "pick_and_place").stats["breaking_contacts"] == 1  # the lift


def test_changing_the_relative_angle_needs_pivoting_or_a_regrasp(box_model):
    R = np.eye(3)
    g, k = _first_feasible(box_model, R, tilt_deg=20)
    prob = Problem("turn", _state(box_model, R, g, k), _state(box_model, R, g, (k + 15) % 360), 20.0)
    p = plan(box_model, prob, "pivoting")
    assert p.solved, p.reason
    _assert_valid(box_model, p)
    assert p.stats["grasp_changes"] == 0  # one grasp suffices: the object pivots in the fingers
    assert "pivot" in {w.mode for w in p.waypoints}
    assert p.stats["gripper_rotation_deg"] >= 15 - 1e-6
    pp = plan(box_model, prob, "pick_and_place")
    if pp.solved:  # pick-and-place can only do it by putting the object down and regrasping
        assert pp.stats["grasp_changes"] >= 1
        _assert_valid(box_model, pp)


def test_infeasible_and_bad_problems_say_why(box_model):
    R = np.eye(3)
    g, k = _first_feasible(box_model, R, tilt_deg=40)
    s = _state(box_model, R, g, k)
    from pivotplan.model.regrasp import gripper_tilt

    tilt = np.degrees(gripper_tilt(R, box_model.grasps, np.radians(np.arange(360))))[g]
    steep = int(np.argmax(np.where(box_model.collision_free[g], tilt, -1)))
    p = plan(box_model, Problem("tilt", _state(box_model, R, g, steep), s, 10.0))
    assert p.status is PlanStatus.INFEASIBLE and "over the limit" in p.reason and not p.waypoints
    wide = GraspState(s.object_quat_wxyz, np.array([-1.0, 0, 0]), np.array([1.0, 0, 0]), s.gripper_quat_wxyz)
    p = plan(box_model, Problem("wide", wide, s, 40.0))
    assert p.status is PlanStatus.ERROR and "more than the gripper opens" in p.reason
    inward = 0.01 * (s.p2 - s.p1) / np.linalg.norm(s.p2 - s.p1)
    off = GraspState(s.object_quat_wxyz, s.p1 + inward, s.p2 - inward, s.gripper_quat_wxyz)
    p = plan(box_model, Problem("off", off, s, 40.0))  # contacts 1 cm inside the box
    assert p.status is PlanStatus.ERROR and "from the object's surface" in p.reason


def test_plan_files_round_trip_and_follow_the_contract(box_model, tmp_path):
    R = np.eye(3)
    g, k = _first_feasible(box_model, R)
    yaw = matrix_from_axis_angle(np.array([0, 0, 1.0]), np.radians(50))
    prob = problem_from_dict(
        Problem("rt", _state(box_model, R, g, k), _state(box_model, yaw, g, k), 40.0).to_dict()
    )
    p = plan(box_model, prob)
    path = p.save(tmp_path / "plan.json")
    data = json.loads(path.read_text())
    for key in (
        "schema",
        "planner",
        "status",
        "reason",
        "problem",
        "object",
        "settings",
        "grasps",
        "waypoints",
        "stats",
    ):
        assert key in data
    for key in ("mesh", "mesh_sha256", "mesh_to_object", "com", "hull_hausdorff"):
        assert key in data["object"]
    for key in ("tilt_limit_deg", "friction_table", "workspace_min", "workspace_max"):
        assert key in data["settings"]
    for key in (
        "planning_ms",
        "grasp_changes",
        "breaking_contacts",
        "gripper_rotation_deg",
        "gripper_translation",
    ):
        assert key in data["stats"]
    assert data["schema"] == "pivotplan.plan/1" and data["problem"] == prob.to_dict()
    back = Plan.load(path)
    assert back.to_dict() == data
    _assert_valid(box_model, back)
    # Readable: one top-level field per line, one waypoint per line; the same JSON as ever.
    lines = path.read_text().splitlines()
    assert lines[0] == "{" and lines[-1] == "}" and lines[1] == ' "schema": "pivotplan.plan/1",'
    assert sum(line.startswith('  {"mode": ') for line in lines) == len(p.waypoints)
    assert json.loads(path.read_text()) == json.loads(json.dumps(p.to_dict(), indent=1))
    # The planner's waypoint table is written straight from its arrays (nine decimals a
    # number): the same JSON as the waypoints one by one, read back into a table that
    # writes the same file.
    from pivotplan.plans.planfile import WaypointTable, _layout

    assert isinstance(p.waypoints, WaypointTable) and isinstance(back.waypoints, WaypointTable)
    assert json.loads(path.read_text()) == json.loads(_layout(p.to_dict()))
    assert [w.to_dict() for w in back.waypoints] == [w.to_dict() for w in p.waypoints]
    assert back.save(tmp_path / "again.json").read_text() == path.read_text()


@pytest.fixture(scope="module")
def mug():
    try:
        return pivotplan.prepare("dexnet:mug", normalize=True, cache=False)
    except pivotplan.PivotplanError as exc:  # Dex-Net meshes not available
        pytest.skip(str(exc))


@needs_dexnet
@pytest.mark.parametrize("tilt", [20, 50])
def test_sampled_problems_give_valid_deterministic_plans(mug, tilt):
    problems = sample_problems(mug, 8, tilt_limit_deg=tilt, rng=np.random.default_rng(tilt))
    ctx = PlanningContext(mug)
    solved = {"pivoting": 0, "pick_and_place": 0}
    for prob in problems:
        for planner in solved:
            p = plan(mug, prob, planner, context=ctx)
            assert p.status in (PlanStatus.SOLVED, PlanStatus.INFEASIBLE)
            if not p.solved:
                assert p.reason and not p.waypoints
                continue
            solved[planner] += 1
            _assert_valid(mug, p)
            again = plan(mug, prob, planner, context=ctx)
            assert [w.to_dict() for w in again.waypoints] == [w.to_dict() for w in p.waypoints]
    assert solved["pivoting"] > solved["pick_and_place"]


def _pivots_pass_condition_3(model, p, robust: bool) -> np.ndarray:
    """Condition (3) (no margins) at every pivot waypoint of plan ``p``, recomputed from
    the waypoint's poses: on Theorem 3's contact set (``robust``) or on the lowest
    vertices of P^ only; ``(k,)`` bool."""
    from pivotplan.geometry.rotations import matrix_from_quaternion
    from pivotplan.planning.mechanics import (
        CONTACT_TIE_FRACTION,
        contact_sets,
        hull_edges,
        pivot_plane,
        stable_pivot,
    )

    V, hull = model.hull.simplified_vertices, model.hull
    edges = hull_edges(np.asarray(hull.simplified_faces))
    tie = CONTACT_TIE_FRACTION * model.mesh.diagonal
    ok = []
    for w in p.waypoints:
        if w.mode != "pivot":
            continue
        R = matrix_from_quaternion(w.object_quat_wxyz)
        plane = pivot_plane(matrix_from_quaternion(w.gripper_quat_wxyz)[:, 0])  # the grasp axis
        V_w = (V @ R.T + w.object_pos)[None]
        cs = contact_sets(V_w, plane, hull.hausdorff, edges=edges, robust=robust, tie=tie)
        q_x = np.array([w.gripper_pos @ plane.x])  # the gripper origin is on the grasp axis
        c_x = np.array([(R @ model.mesh.com + w.object_pos) @ plane.x])
        ok.append(bool(stable_pivot(q_x, c_x, cs)[0]))
    return np.array(ok, dtype=bool)


def test_robustness_switch_changes_the_pivots_accepted(tmp_path):
    # A 10 cm capsule: its round ends make P^ (86 of the hull's 258 vertices, d_H 0.9% of
    # D) differ from the real hull, so Theorem 3's contact set (the slice of P^ within d_H
    # of its bottom, grown by d_H) is wider than P^'s lowest vertices. robust=False plans
    # on those vertices alone and pivots in states where Q lies inside the wider set;
    # robust=True refuses them, and loses a problem for it (sampled problems, seed 1).
    from pivotplan.objects.primitives import primitive

    path = tmp_path / "capsule.stl"
    primitive("capsule", 0.1).export(path)
    m = pivotplan.prepare(path, cache=False)
    assert len(m.hull.simplified_vertices) < len(m.hull.vertices) and m.hull.hausdorff > 0
    probs = sample_problems(m, 8, tilt_limit_deg=40.0, rng=np.random.default_rng(1))
    plans = {}
    for robust in (True, False):
        ctx = PlanningContext(m, PlannerSettings(robust=robust))
        plans[robust] = [plan(m, prob, context=ctx) for prob in probs]
        assert all(p.settings["robust"] is robust for p in plans[robust])
    refused = 0
    for p in plans[True]:
        if p.solved:  # every pivot holds for every contact Theorem 3 allows
            assert _pivots_pass_condition_3(m, p, robust=True).all()
    for p in plans[False]:
        if p.solved:
            assert _pivots_pass_condition_3(m, p, robust=False).all()  # what it checks
            refused += int((~_pivots_pass_condition_3(m, p, robust=True)).sum())
    assert refused >= 10, refused  # pivot states that only the non-robust planner accepts
    solved = {robust: [p.solved for p in plans[robust]] for robust in plans}
    assert sum(solved[False]) > sum(solved[True]) >= 5
    assert any(b and not a for a, b in zip(solved[True], solved[False], strict=True))


def _pivot_levers(plans, vertices, com):
    """Per pivot waypoint of ``plans``: the horizontal distance, in the pivot plane, from
    the grasp axis to the real mesh's lowest point, and the table normal force it needs
    (``|Q_x - C_x| / |Q_x - O_x|`` object weights); ``(k, 2)``."""
    from pivotplan.geometry.rotations import matrix_from_quaternion

    out = []
    D = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    for p in plans:
        for w in p.waypoints:
            if w.mode != "pivot":
                continue
            R = matrix_from_quaternion(w.object_quat_wxyz)
            V_w = vertices @ R.T + w.object_pos
            axis = matrix_from_quaternion(w.gripper_quat_wxyz)[:, 0]
            x_p = np.cross(axis, [0.0, 0.0, 1.0])
            x_p /= np.linalg.norm(x_p)
            low = V_w[:, 2] <= V_w[:, 2].min() + 1e-9 * D
            lever = float(np.abs((V_w[low] - w.gripper_pos) @ x_p).min())
            arm = abs(float((R @ com + w.object_pos - w.gripper_pos) @ x_p))
            out.append((lever, arm / lever))
    return np.array(out).reshape(-1, 2)


def test_pivots_keep_the_contact_away_from_under_the_axis():
    # On the Dex-Net endstop holder, condition (3) alone runs pivots until the real
    # contact is a few 0.01% of the diagonal from under the grasp axis: the table force
    # grows as 1/lever, and in physics the object swung past the plan. The defaults
    # bound that force (10 weights); a lever margin of 2% of D must hold on the
    # ORIGINAL mesh at every pivot waypoint.
    m, _ = solved_dexnet_plans("endstop_holder", 1, 40.0, 1)
    D, com = m.mesh.diagonal, m.mesh.com
    probs = sample_problems(m, 10, tilt_limit_deg=40.0, rng=np.random.default_rng(1))

    def solve(**kw):
        ctx = PlanningContext(m, PlannerSettings(**kw))
        return [p for p in (plan(m, pr, context=ctx) for pr in probs) if p.solved]

    bare = solve(max_normal_force=np.inf, height_error=0.0, grasp_margin=0.0)
    assert bare and bare[0].settings["max_normal_force"] is None
    assert _pivot_levers(bare, m.mesh.vertices, com)[:, 0].min() < 0.005 * D
    default = solve()
    assert len(default) >= 5 and default[0].settings["max_normal_force"] == 10.0
    assert _pivot_levers(default, m.mesh.vertices, com)[:, 1].max() <= 10.0
    plans = solve(lever_margin=0.02 * D)
    assert len(plans) >= 5
    assert plans[0].settings["lever_margin"] == pytest.approx(0.02 * D)
    assert _pivot_levers(plans, m.mesh.vertices, com)[:, 0].min() >= 0.0199 * D


def _start_refusal_by_numpy(ctx, gf, R_s, G_s, lim):
    """The start test as the planner made it in Python (onegrasp.held_ok and free_at)."""
    from pivotplan.planning.onegrasp import held_ok

    t_ok, c_ok, w_ok = held_ok(ctx, gf, R_s[None], G_s[None], lim)
    if not bool(gf.free_at(np.degrees(gf.angle(R_s.T @ G_s)))):
        return "the start gripper angle collides with the object"
    if not (t_ok[0] and c_ok[0] and w_ok[0]):
        why = "tilt limit" if not t_ok[0] else ("table" if not c_ok[0] else "workspace height")
        return f"the start state violates the {why}"
    return None


def test_the_compiled_start_test_refuses_as_held_ok_does(box_model):
    # Every gripper angle of a few grasps on a resting box, with the default limits, a
    # table clearance no state meets, and a workspace too low: the compiled search refuses
    # the start for the reason the numpy test gives, and only then.
    import dataclasses

    from pivotplan.geometry.rotations import matrix_from_quaternion
    from pivotplan.planning.pivoting import plan_pivoting
    from pivotplan.planning.planner import PlanningContext

    ctx = PlanningContext(box_model)
    R_s = matrix_from_quaternion(box_model.placements[0].quat_wxyz)
    R_f = matrix_from_quaternion(box_model.placements[-1].quat_wxyz)
    base = ctx.limits(40.0)
    variants = [base, dataclasses.replace(base, table_clearance=1.0), dataclasses.replace(base, z_max=0.0)]
    seen = set()
    for lim in variants:
        for g in range(0, len(box_model.grasps), max(1, len(box_model.grasps) // 6)):
            gf = ctx.grasp_frame(g)
            for k in range(0, 360, 7):
                G_s = R_s @ gf.rotation_at(np.radians(k + 0.25))
                want = _start_refusal_by_numpy(ctx, gf, R_s, G_s, lim)
                got = plan_pivoting(ctx, gf, R_s, G_s, R_f, R_f @ gf.rotation_at(0.0), lim)
                if want is not None:
                    assert got.motion is None and got.reason == want and got.level == "start", (g, k)
                else:
                    assert got.level != "start", (g, k, got.reason)
                seen.add(want)
    assert {"the start gripper angle collides with the object", None} <= seen
    assert {f"the start state violates the {w}" for w in ("tilt limit", "table", "workspace height")} <= seen


def test_the_air_paths_spin_is_the_per_step_rodrigues_turn():
    # _air_path spins every step about its own approach axis in one batch; each step
    # must be that step's own Rodrigues turn (as it was made one at a time), the path
    # must run from G_s to G_f in steps of at most a degree plus the spin's share.
    from pivotplan.geometry.rotations import matrix_from_axis_angle, matrix_from_quaternion
    from pivotplan.planning.pick_and_place import _air_path

    rng = np.random.default_rng(7)
    for _ in range(20):
        G_s, G_f = (matrix_from_quaternion(rng.normal(size=4)) for _ in range(2))
        out = _air_path(G_s, G_f)
        z_s, z_f = G_s[:, 2], G_f[:, 2]
        alpha = np.arccos(np.clip(z_s @ z_f, -1, 1))
        axis = np.cross(z_s, z_f) / np.linalg.norm(np.cross(z_s, z_f))
        t = np.linspace(0.0, 1.0, len(out))
        G = matrix_from_axis_angle(axis, t * alpha) @ G_s
        spin = (matrix_from_axis_angle(axis, alpha) @ G_s).T @ G_f
        gamma = np.arctan2(spin[1, 0], spin[0, 0])
        for k in range(len(out) - 1):
            want = matrix_from_axis_angle(G[k, :, 2], gamma * t[k]) @ G[k]
            assert np.allclose(out[k], want, atol=1e-12)
        assert np.allclose(out[0], G_s, atol=1e-12)
        assert np.array_equal(out[-1], G_f)


@pytest.mark.parametrize("same_angle", [False, True])
def test_placement_edges_are_the_pairs_sharing_grasps_easiest_first(box_model, same_angle):
    # Every pair of usable placements that shares a grasp within the limit, and only
    # those, in increasing order, each with its shared grasps by their worst tilt at the
    # two ends (ties in grasp order): the scan of every pair gives the same dict.
    ctx = PlanningContext(box_model)
    graph, V = ctx.graph, len(box_model.placements)
    for tilt_deg in (5.0, 20.0, 45.0, 90.0):
        tilt = np.radians(tilt_deg)
        want = {}
        for a in range(V):
            for b in range(a + 1, V):
                if ctx.placement_ok[a] and ctx.placement_ok[b]:
                    shared = graph.shared_grasps(a, b, tilt, same_angle=same_angle)
                    if len(shared):
                        order = np.argsort(graph.pair_min_tilt[a, b, shared], kind="stable")
                        want[(a, b)] = [int(g) for g in shared[order]]
        got = ctx.placement_edges(tilt_deg, same_angle)
        assert list(got) == list(want)
        assert {e: [gf.index for gf in gfs] for e, gfs in got.items()} == want
        assert all(not gf.key.endswith("r") for gfs in got.values() for gf in gfs)
    assert len(ctx.placement_edges(90.0, same_angle)) > 0  # the test is not empty


def test_the_compiled_edge_places_what_plan_pivoting_and_place_on_table_give(box_model):
    # RegraspSearch plans a pivoting edge in one compiled call (_pivotedge.pivot_edge): for
    # every placement edge of the box and its shared grasps, from the placement turned
    # to a yaw and shifted (and from the workspace centre), to the other placement and to
    # a single goal pose, it gives the reason or the positions of plan_pivoting followed
    # by place_on_table.
    from pivotplan.geometry.rotations import matrix_from_axis_angle
    from pivotplan.planning.cartesian import place_on_table
    from pivotplan.planning.pivoting import plan_pivoting
    from pivotplan.planning.planner import PlanningContext
    from pivotplan.planning.regrasp_search import EndPose, RegraspSearch, Segment, _EdgeStart

    ctx = PlanningContext(box_model)
    lim = ctx.limits(60.0)
    R0 = ctx.placement_rotation(0)
    end = EndPose(R0, R0 @ ctx.grasp_frame(0).rotation_at(0.0), ctx.grasp_frame(0), 0.0)
    search = RegraspSearch(ctx, "pivoting", lim, end, end)
    kinds: dict[str, int] = {}
    for (a, b), grasps in ctx.placement_edges(60.0, False).items():
        R_a = matrix_from_axis_angle(np.array([0.0, 0.0, 1.0]), 0.4 + a) @ ctx.placement_rotation(a)
        for gf in grasps[:3]:
            for t_xy in (None, np.array([0.013, -0.021])):
                st = _EdgeStart(R_a, t_xy)
                pairs = search._edge_pairs(a, b, gf, st)
                usable = ctx.usable_angles(gf, a, lim.tilt)
                if usable is not None:  # a single goal: the goal placement at a gripper angle
                    G_g = ctx.placement_rotation(b) @ gf.rotation_deg(int(np.argmin(ctx.usable_tilt(gf, b))))
                    pairs.append((pairs[0][0], ctx.placement_rotation(b), G_g, usable[0], None, None))
                for G_s, R_g, G_g, start_table, goal_table, columns in pairs:
                    got = search._pivot(gf, st, G_s, R_g, G_g, start_table, goal_table, columns)
                    res = plan_pivoting(
                        ctx, gf, R_a, G_s, R_g, G_g, lim,
                        start_table=start_table, goal_table=goal_table, start_columns=columns,
                    )  # fmt: skip
                    if res.motion is None:
                        assert got == res.reason
                        kinds["no motion"] = kinds.get("no motion", 0) + 1
                        continue
                    m = res.motion
                    xy = ctx.workspace_centre_xy if t_xy is None else (m.R_obj[0] @ gf.center)[:2] + t_xy
                    placed = place_on_table(ctx, gf, m.R_obj, m.pivot, xy, lim)
                    if placed.reason is not None:
                        assert got == placed.reason
                        kinds["off the workspace"] = kinds.get("off the workspace", 0) + 1
                        continue
                    assert isinstance(got, Segment)
                    assert np.array_equal(got.R_obj, m.R_obj) and np.array_equal(got.R_grp, m.R_grp)
                    assert np.array_equal(got.mode_codes, m.mode_codes)
                    assert np.allclose(got.obj_pos, placed.object_pos, rtol=0.0, atol=1e-15)
                    assert np.allclose(got.grp_pos, placed.gripper_pos, rtol=0.0, atol=1e-15)
                    kinds["placed"] = kinds.get("placed", 0) + 1
    # 156 placed, 20 off the workspace, 4 without a motion when written
    assert kinds.get("placed", 0) >= 50, kinds
    assert kinds.get("no motion", 0) and kinds.get("off the workspace", 0), kinds


def _flipped(state):
    """The same end held with its contacts swapped (p2 -> p1 is the gripper's x axis: the
    gripper turned half a turn about its approach axis)."""
    from pivotplan.geometry.rotations import matrix_from_quaternion

    G = matrix_from_quaternion(state.gripper_quat_wxyz) @ np.diag([-1.0, -1.0, 1.0])
    return GraspState(state.object_quat_wxyz, state.p2, state.p1, quaternion_from_matrix(G))


def _same_plans_compiled_and_in_python(model, ctx, problems) -> set:
    """Plan every problem with the compiled search (``compiled_search.plan_compiled``, which
    planner.plan takes where it applies) and with the Python search (RegraspSearch): the
    same statuses, reasons, stats, modes, grasps and poses. Returns the reasons seen."""
    from pivotplan.planning import compiled_search

    reasons = set()
    for p in problems:
        gf_i, gf_f = (ctx.match_grasp(s.p1, s.p2) for s in (p.initial, p.final))
        assert compiled_search.applies(ctx, "pivoting", gf_i, gf_f)
        fast = plan(model, p, "pivoting", context=ctx)
        try:
            compiled_search.applies, keep = (lambda *a: False), compiled_search.applies
            slow = plan(model, p, "pivoting", context=ctx)
        finally:
            compiled_search.applies = keep
        assert (fast.status, fast.reason) == (slow.status, slow.reason), p.id
        assert fast.stats.keys() == slow.stats.keys()
        for key in ("grasp_changes", "breaking_contacts", "gripper_rotation_deg", "gripper_translation"):
            assert fast.stats[key] == slow.stats[key], (p.id, key)
        assert list(fast.grasps) == list(slow.grasps)
        reasons.add(fast.reason or "solved")
        if not fast.solved:
            assert fast.waypoints == slow.waypoints == ()
            continue
        assert fast.waypoints.modes == slow.waypoints.modes and fast.waypoints.grasps == slow.waypoints.grasps
        for field in ("object_pos", "gripper_pos", "object_quat_wxyz", "gripper_quat_wxyz"):
            a, b = getattr(fast.waypoints, field), getattr(slow.waypoints, field)
            assert np.allclose(a, b, rtol=0.0, atol=1e-12), (p.id, field)
    return reasons


def _seen(reasons: set, *starts: str) -> bool:
    return all(any(r.startswith(s) for r in reasons) for s in starts)


@pytest.mark.parametrize(
    "settings",
    [
        {},
        {"max_attempts": 3},  # the attempts run out
        {"workspace_min": (-0.06, -0.06, 0.0), "workspace_max": (0.06, 0.06, 0.3)},  # tight box
    ],
)
def test_the_compiled_search_plans_what_the_python_search_plans(box_model, settings):
    # The 8 x 5 x 4 cm box in metres, sampled problems at three tilt limits, some with the
    # final end held by its contacts swapped, some with an end over a tilt limit or its
    # gripper turned into the box: the two searches give the same plans and reasons.
    import dataclasses

    from pivotplan.geometry.rotations import matrix_from_quaternion
    from pivotplan.planning.planner import PlannerSettings, PlanningContext
    from pivotplan.planning.sampling import sample_problems

    ctx = PlanningContext(box_model, PlannerSettings(**settings))
    problems = []
    for tilt in (15.0, 40.0, 80.0):
        rng = np.random.default_rng(int(tilt))
        problems += sample_problems(box_model, 12, tilt_limit_deg=tilt, rng=rng)
    problems += [dataclasses.replace(p, final=_flipped(p.final)) for p in problems[::3]]
    for p in problems[:24]:
        t_i, t_f = (
            np.degrees(np.arccos(-matrix_from_quaternion(s.gripper_quat_wxyz)[2, 2]))
            for s in (p.initial, p.final)
        )
        if abs(t_i - t_f) > 1.0:  # the end tilted more over a limit between the two
            problems.append(dataclasses.replace(p, tilt_limit_deg=(t_i + t_f) / 2))
        for end in ("initial", "final"):  # the gripper turned into the box
            st = getattr(p, end)
            gf = ctx.match_grasp(st.p1, st.p2)
            if not gf.free.all():
                k = int(np.flatnonzero(~gf.free)[0])
                R = matrix_from_quaternion(st.object_quat_wxyz)
                problems.append(
                    dataclasses.replace(p, tilt_limit_deg=180.0, **{end: _state(box_model, R, gf.index, k)})
                )
    reasons = _same_plans_compiled_and_in_python(box_model, ctx, problems)
    assert _seen(reasons, "solved", "the initial gripper orientation", "the final gripper orientation")
    assert _seen(reasons, "the initial gripper collides", "the final gripper collides")
    last = "; last one-grasp failure: "
    if settings.get("max_attempts"):
        assert _seen(reasons, "gave up after 3 one-grasp plans" + last)
    else:
        assert _seen(reasons, "regrasp graph: every chain of placements failed" + last)
    if settings.get("workspace_min"):
        assert any(last + "Cartesian planning: the gripper leaves the workspace box" in r for r in reasons)
    else:
        assert any(last + "reorienting stage" in r for r in reasons)


@needs_dexnet
def test_the_compiled_search_plans_what_the_python_search_plans_on_the_mug():
    # The Dex-Net mug at the file's size (metres), 15 problems at each of three tilt
    # limits: among them problems whose ends no chain of shared grasps joins.
    from pivotplan.planning.planner import PlanningContext
    from pivotplan.planning.sampling import sample_problems

    model = pivotplan.prepare("dexnet:mug")
    ctx = PlanningContext(model)
    problems = []
    for tilt in (10.0, 40.0, 80.0):
        problems += sample_problems(model, 15, tilt_limit_deg=tilt, rng=np.random.default_rng(int(tilt)))
    reasons = _same_plans_compiled_and_in_python(model, ctx, problems)
    assert _seen(reasons, "solved", "regrasp graph: no chain of shared grasps", "regrasp graph: every chain")
