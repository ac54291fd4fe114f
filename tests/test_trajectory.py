"""Plans made executable by an arm: export, the trajectory file, and its independent checker.

A real plan of an 8 x 5 x 3 cm box is exported for the UR5e and the Panda; the
trajectory must pass every rule of TRAJECTORY_FORMAT.md, survive a round trip through
its file, and each deliberately broken copy must be caught by the rule it breaks.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import trimesh

from pivotplan.cli.main import main
from pivotplan.execute.export import ExportError, ExportSettings, export_trajectory
from pivotplan.judges.trajectory import check_trajectory
from pivotplan.model.gripper import Gripper
from pivotplan.plans.planfile import Plan
from pivotplan.plans.trajectory import Trajectory, TrajectoryError
from pivotplan.robots import arm, fk


@pytest.fixture(scope="module")
def box_plan(tmp_path_factory):
    """A solved plan of a real-size box with the Robotiq 2F-85 (a regrasp: pivot, roll, free)."""
    folder = tmp_path_factory.mktemp("traj")
    mesh = folder / "box.stl"
    trimesh.creation.box(extents=[0.08, 0.05, 0.03]).export(mesh)
    for seed in range(12):
        out = folder / f"plans-{seed}"
        code = main(
            [
                "plan",
                str(mesh),
                "--random",
                "--seed",
                str(seed),
                "--gripper",
                "robotiq-2f85",
                "--out-dir",
                str(out),
            ]
        )
        files = sorted(out.glob("*.json"))
        if code == 0 and files:
            plan = Plan.load(files[0])
            if {"pivot", "free"} <= {w.mode for w in plan.waypoints}:
                return files[0], plan
    pytest.fail("no solved plan with a pivot and a regrasp among 12 seeds")


def _export(plan, name="ur5e", **kw):
    return export_trajectory(
        plan,
        arm(name),
        Gripper.preset("robotiq-2f85").flange_to_gripper(),
        object_size=float(np.linalg.norm([0.08, 0.05, 0.03])),
        settings=ExportSettings(**kw),
    )


@pytest.mark.parametrize("name", ["ur5e", "panda"])
def test_an_exported_plan_passes_every_rule(box_plan, name):
    _, plan = box_plan
    traj = _export(plan, name)
    report = check_trajectory(traj, plan)
    assert report.ok, report.violations
    # Every waypoint exactly once, in order; samples at the rate from 0.
    assert np.array_equal(traj.waypoint[traj.waypoint >= 0], np.arange(len(plan.waypoints)))
    assert np.allclose(np.diff(traj.t), 1 / 125) and traj.t[0] == 0
    # Rolling is compliant in z with a pressing force; pivoting pinches.
    modes = {plan.waypoints[int(k)].mode for k in traj.waypoint[traj.control == "compliant_z"] if k >= 0}
    assert modes <= {"roll"}
    assert np.all(traj.force_z[traj.control == "compliant_z"] < 0)
    assert set(traj.gripper[traj.waypoint >= 0]) <= {"open", "pivot", "firm"}


def test_the_file_round_trips(box_plan, tmp_path):
    _, plan = box_plan
    traj = _export(plan)
    path = traj.save(tmp_path / "t.json")
    from pivotplan.plans.schema import validate

    pytest.importorskip("jsonschema")
    assert validate(json.loads(path.read_text())) == []
    back = Trajectory.load(path)
    assert len(back) == len(traj) and back.robot.name == "ur5e"
    assert np.allclose(back.q, traj.q, atol=1e-9) and np.array_equal(back.waypoint, traj.waypoint)
    assert check_trajectory(back, plan).ok
    csv = traj.save(tmp_path / "t.csv").read_text().splitlines()
    assert len(csv) == len(traj) + 1 and csv[0].startswith("t,shoulder_pan")


def _broken(traj, **arrays):
    return dataclasses.replace(traj, **arrays)


def test_each_broken_copy_is_caught_by_its_rule(box_plan):
    _, plan = box_plan
    traj = _export(plan)
    q = traj.q.copy()
    mid = len(q) // 2
    # A branch jump: the elbow flips in one sample.
    jumped = q.copy()
    jumped[mid:, 2] = -jumped[mid:, 2]
    rules = check_trajectory(_broken(traj, q=jumped), plan).by_rule()
    assert "branch-jump" in rules
    # A pose off its joints: the written gripper pose is 3 mm off what the joints give.
    pos = traj.gripper_pos.copy()
    pos[mid] += [0.003, 0, 0]
    assert "fk" in check_trajectory(_broken(traj, gripper_pos=pos), plan).by_rule()
    # Too fast: the same samples closer in time, so that the fastest joint is 1.5 x its limit.
    used = (np.abs(np.diff(q, axis=0)) * traj.rate_hz / traj.robot.qd_max).max()
    assert 0 < used <= 0.5 + 1e-9  # the export keeps to half the limit
    f = 1.5 / used
    fast = dataclasses.replace(traj, rate_hz=traj.rate_hz * f, t=traj.t / f)
    assert "speed" in check_trajectory(fast, plan).by_rule()
    # Outside the joint range.
    over = q.copy()
    over[:, 2] += 4.0
    assert (
        "joint-limit" in check_trajectory(_broken(traj, q=over, gripper_pos=traj.gripper_pos), plan).by_rule()
    )
    # The wrong gripper command at a pivot waypoint.
    k = int(np.flatnonzero([w.mode == "pivot" for w in plan.waypoints])[0])
    cmd = traj.gripper.copy()
    cmd[np.flatnonzero(traj.waypoint == k)[0]] = "firm"
    assert "command" in check_trajectory(_broken(traj, gripper=cmd), plan).by_rule()
    # A waypoint never reached.
    wp = traj.waypoint.copy()
    wp[wp == 3] = -1
    assert "waypoint" in check_trajectory(_broken(traj, waypoint=wp), plan).by_rule()


def test_a_plan_the_wrist_cannot_follow_is_refused(box_plan):
    _, plan = box_plan
    ur = arm("ur5e")
    # Wrist 3 allowed 2 degrees only: the plan turns the gripper further.
    tight = dataclasses.replace(ur, q_min=np.r_[ur.q_min[:5], -0.02], q_max=np.r_[ur.q_max[:5], 0.02])
    with pytest.raises(ExportError) as exc:
        export_trajectory(
            plan,
            tight,
            Gripper.preset("robotiq-2f85").flange_to_gripper(),
            object_size=0.1,
        )
    assert exc.value.rule in ("joint-limit", "unreachable") and exc.value.waypoint >= 0


def test_a_base_out_of_reach_is_refused_with_the_first_waypoint(box_plan):
    _, plan = box_plan
    far = np.eye(4)
    far[:3, 3] = (5.0, 0.0, 0.0)
    with pytest.raises(ExportError) as exc:
        export_trajectory(
            plan,
            arm("ur5e"),
            Gripper.preset("robotiq-2f85").flange_to_gripper(),
            object_size=0.1,
            world_base=far,
        )
    assert exc.value.waypoint == 0 and exc.value.rule == "unreachable"


def test_the_cli_exports_and_checks(box_plan, tmp_path, capsys):
    path, _ = box_plan
    out = tmp_path / "traj.json"
    code = main(["export", str(path), "--robot", "ur5e", "--gripper", "robotiq-2f85", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    capsys.readouterr()
    # The trajectory names its plan by file name: check it beside a copy of the plan.
    (tmp_path / path.name).write_bytes(path.read_bytes())
    assert main(["check", str(out)]) == 0
    assert "valid trajectory" in capsys.readouterr().out
    data = json.loads(out.read_text())
    data["samples"][5]["q"][0] += 0.2
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    assert main(["check", str(bad), "--json"]) == 1
    row = json.loads(capsys.readouterr().out)
    assert not row["valid"] and "fk" in {v["rule"] for v in row["violations"]}
    assert main(["export", str(path), "--robot", "ur5", "--gripper", "robotiq-2f85", "--out", str(out)]) == 2
    assert "did you mean 'ur5e'" in capsys.readouterr().err
    assert main(["export", str(path), "--robot", "ur5e", "--out", str(out)]) == 2  # not the plan's gripper
    assert "another gripper" in capsys.readouterr().err
    # The CSV table is for drivers: `check` says to check the JSON instead.
    table = tmp_path / "traj.csv"
    to_csv = ["export", str(path), "--robot", "ur5e", "--gripper", "robotiq-2f85", "--out", str(table)]
    assert main(to_csv) == 0
    capsys.readouterr()
    assert main(["check", str(table)]) == 2
    assert "check the .json trajectory" in capsys.readouterr().out


def test_malformed_trajectory_files_are_one_line_errors(tmp_path):
    with pytest.raises(TrajectoryError, match="schema"):
        Trajectory.from_dict({"schema": "pivotplan.plan/1"})
    with pytest.raises(TrajectoryError, match="samples must be a non-empty list"):
        Trajectory.from_dict(
            {
                "schema": "pivotplan.trajectory/1",
                "plan": {"file": "p.json", "sha256": ""},
                "robot": {
                    "name": "ur5e",
                    "kinematics": "ur-dh",
                    "joint_names": ["a"],
                    "base_pos": [0, 0, 0],
                    "base_quat_wxyz": [1, 0, 0, 0],
                    "flange_to_gripper": {"pos": [0, 0, 0], "quat_wxyz": [1, 0, 0, 0]},
                    "q_min": [0],
                    "q_max": [1],
                    "qd_max": [1],
                },
                "rate_hz": 125,
                "samples": [],
            }
        )


def test_fk_of_the_ur5e_zero_pose():
    T = fk(arm("ur5e"), np.zeros(6))
    assert np.allclose(T[:3, 3], [-0.8172, -0.2329, 0.0628], atol=1e-9)


def test_arm_aware_planning_gives_plans_the_arm_can_execute(tmp_path, capsys):
    # `plan --robot ur5e`: every held motion is followed by the arm's IK while planning, the
    # plan names the arm and its base, and `export` needs no --robot.
    mesh = tmp_path / "box.stl"
    trimesh.creation.box(extents=[0.08, 0.05, 0.03]).export(mesh)
    args = ["plan", str(mesh), "--gripper", "robotiq-2f85", "--robot", "ur5e"]
    solved = None
    for seed in range(8):
        out = tmp_path / f"p{seed}"
        if main([*args, "--random", "--seed", str(seed), "--out-dir", str(out)]) == 0:
            solved = next(out.glob("*.json"))
            break
    assert solved is not None, "no arm-aware plan of the box in 8 seeds"
    plan = Plan.load(solved)
    assert plan.settings["robot"] == "ur5e" and len(plan.settings["robot_base"]) == 4
    traj = tmp_path / "t.json"
    assert main(["export", str(solved), "--gripper", "robotiq-2f85", "--out", str(traj)]) == 0
    assert check_trajectory(Trajectory.load(traj), plan).ok
    # The same problem with the arm standing 3 m away: the arm cannot reach, and says so.
    capsys.readouterr()
    far = [
        *args,
        "--robot-base",
        "3,0,0",
        "--problem",
        json.dumps(plan.problem),
        "--out-dir",
        str(tmp_path / "far"),
    ]
    assert main(far) == 1
    lines = capsys.readouterr().out
    assert "infeasible" in lines and "ur5e cannot reach the initial grasp" in lines, lines


def test_view_draws_the_arm_at_every_waypoint(box_plan, tmp_path):
    # `view --robot ur5e`: the page carries the arm's capsules at each waypoint, world
    # frame, as `export` moves it; the last link ends at the flange.
    path, plan = box_plan
    out = tmp_path / "v.html"
    assert main(["view", str(path), "--robot", "ur5e", "--gripper", "robotiq-2f85", "--out", str(out)]) == 0
    html = out.read_text()
    data = json.loads(
        html[html.index("const D = ") + len("const D = ") : html.index(";\nconst W = D.waypoints")]
    )
    segs = np.array(data["arm"]["segments"])
    assert data["arm"]["name"] == "ur5e" and segs.shape[:2] == (
        len(plan.waypoints),
        len(arm("ur5e").capsules),
    )
    traj = _export(plan)
    reached = np.flatnonzero(traj.waypoint >= 0)
    T_wf = arm("ur5e").T_world_base @ fk(arm("ur5e"), traj.q[reached])
    # Every capsule lies within a link's reach of the flange, and the hand's end of the
    # arm moves with the flange from waypoint to waypoint.
    dist = np.linalg.norm(segs[:, -1, 1] - T_wf[:, :3, 3], axis=1)
    assert dist.max() < 0.2 and np.ptp(dist) < 1e-3
    assert 'id="showArm"' in html
    # Without --robot no arm; --gripper alone is refused.
    assert main(["view", str(path), "--out", str(tmp_path / "w.html")]) == 0
    assert main(["view", str(path), "--gripper", "robotiq-2f85", "--out", str(tmp_path / "x.html")]) == 2
