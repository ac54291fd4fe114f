"""The physics replay with a robot arm: a real plan executed by the UR5e's (and Panda's) joints.

A real-size plan (an 8 x 5 x 3 cm box with the Robotiq 2F-85) is exported for the arm
and replayed with the arm's links in the physics: it must succeed with the links above
the table and off the object, and a trajectory whose arm is pushed through the table
or the object must be reported, by the link and the time.
"""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np
import pytest
import trimesh

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering, before MuJoCo loads
pytest.importorskip("mujoco")

from pivotplan.cli.main import main
from pivotplan.execute.export import export_trajectory
from pivotplan.judges.replay import (
    build_arm_scene,
    simulate_plan,
    simulate_trajectory,
    trajectory_arm,
)
from pivotplan.judges.replay.arm_scene import lowest_link, pose_arm
from pivotplan.model.gripper import Gripper
from pivotplan.plans.planfile import Plan, PlanError
from pivotplan.robots import arm

pytestmark = pytest.mark.sim

BOX = (0.08, 0.05, 0.03)


@pytest.fixture(scope="module")
def box_plan(tmp_path_factory):
    """A solved plan of a real-size box with the Robotiq 2F-85 (a regrasp: pivot, roll, free)."""
    folder = tmp_path_factory.mktemp("arm")
    mesh = folder / "box.stl"
    trimesh.creation.box(extents=BOX).export(mesh)
    for seed in range(12):
        out = folder / f"plans-{seed}"
        argv = ["plan", str(mesh), "--random", "--seed", str(seed), "--gripper", "robotiq-2f85"]
        code = main([*argv, "--out-dir", str(out)])
        files = sorted(out.glob("*.json"))
        if code == 0 and files:
            plan = Plan.load(files[0])
            if {"pivot", "free"} <= {w.mode for w in plan.waypoints}:
                box = trimesh.load(mesh)
                return files[0], plan, np.asarray(box.vertices), np.asarray(box.faces)
    pytest.fail("no solved plan with a pivot and a regrasp among 12 seeds")


def _export(plan, name="ur5e"):
    return export_trajectory(
        plan,
        arm(name),
        Gripper.preset("robotiq-2f85").flange_to_gripper(),
        object_size=float(np.linalg.norm(BOX)),
    )


@pytest.fixture(scope="module")
def ur5e(box_plan):
    """The UR5e's trajectory of the box plan, and its replay."""
    _, plan, V, F = box_plan
    traj = _export(plan)
    return traj, simulate_trajectory(plan, traj, V, F)


def _free_bump(traj, amplitude):
    """``traj`` with a smooth excursion of the joints (rad, per joint) in the middle of its
    first free motion (the gripper open, the object resting on the table)."""
    open_ = np.flatnonzero(traj.gripper == "open")
    mid, half = (open_.min() + open_.max()) // 2, 250
    n = np.arange(len(traj))
    bump = np.where(np.abs(n - mid) < half, 0.5 * (1 + np.cos(np.pi * (n - mid) / half)), 0.0)
    assert np.all(traj.gripper[np.abs(n - mid) < half] == "open")
    return dataclasses.replace(traj, q=traj.q + bump[:, None] * np.asarray(amplitude))


def test_a_real_plan_executed_by_the_ur5e_succeeds(box_plan, ur5e):
    _, plan, V, F = box_plan
    traj, r = ur5e
    assert r.success, r.reasons
    assert len(r.waypoints) == len(plan.waypoints)
    assert [w.index for w in r.waypoints] == list(range(len(plan.waypoints)))
    a = r.arm
    assert a is not None and a.robot == "ur5e" and a.samples == len(traj)
    # The links never reach the table, and never touch the object.
    assert a.lowest_z > 0.0
    assert a.contact_steps == 0 and a.contact_link is None
    # Every sample's lowest link, by the capsules the trajectory was checked with.
    z, _ = lowest_link(arm("ur5e"), trajectory_arm(traj)[1], traj.q)
    assert a.lowest_z == pytest.approx(z.min(), abs=1e-4)
    # Compliant rolling: the hand follows the flange within a millimetre.
    assert a.max_compliance < 1e-3
    # On the trajectory's clock: the settling holds around its samples.
    assert r.sim_time_s == pytest.approx(traj.duration + 2 * r.settings.settle_s, abs=0.01)
    # The same object as the plain replay within a fraction of the thresholds.
    plain = simulate_plan(plan, V, F)
    assert plain.success
    assert abs(r.final_orientation_error_deg - plain.final_orientation_error_deg) < 1.0
    out = r.to_dict(per_waypoint=False)
    assert out["arm"]["object_contact_steps"] == 0 and "arm" not in plain.to_dict()


def test_the_panda_too(box_plan):
    _, plan, V, F = box_plan
    r = simulate_trajectory(plan, _export(plan, "panda"), V, F)
    assert r.success, r.reasons
    assert r.arm is not None and r.arm.robot == "panda" and r.arm.lowest_z > 0.0


def test_the_capsules_in_the_physics_are_where_the_kinematics_puts_them(box_plan, ur5e, rng):
    import mujoco

    from pivotplan.judges.replay import SimSettings

    _, plan, V, F = box_plan
    traj, _ = ur5e
    ur, T_wb, T_fg = trajectory_arm(traj)
    sc = build_arm_scene(plan, V, F, SimSettings(), ur, T_wb, T_fg)
    for q in traj.q[rng.choice(len(traj), 5, replace=False)]:
        pose_arm(sc, q)
        mujoco.mj_kinematics(sc.model, sc.data)
        caps = ur.capsules
        z = np.full(len(caps), np.inf)
        for i, g in enumerate(sc.arm_geoms):
            axis = sc.data.geom_xmat[g].reshape(3, 3)[:, 2] * sc.model.geom_size[g, 1]
            centre = sc.data.geom_xpos[g]
            z[i] = min(centre[2] - axis[2], centre[2] + axis[2]) - sc.model.geom_size[g, 0]
            assert sc.model.geom_size[g, 0] == pytest.approx(caps.radius[i])
        moving = caps.frame > 0
        assert z[moving].min() == pytest.approx(lowest_link(ur, T_wb, q[None])[0][0], abs=1e-9)


def test_an_arm_swept_through_the_table_fails(box_plan, ur5e):
    _, plan, V, F = box_plan
    traj, nominal = ur5e
    # Shoulder turned aside and lowered while the gripper is open: the forearm goes
    # through the table beside the box, never touching it.
    low = _free_bump(traj, [-0.7, 0.9, 0, 0, 0, 0])
    r = simulate_trajectory(plan, low, V, F)
    assert not r.success
    assert r.arm is not None and r.arm.lowest_z < -0.05 and r.arm.contact_steps == 0
    assert len(r.reasons) == 1 and "below the table" in r.reasons[0] and r.arm.lowest_link in r.reasons[0]
    # The object never knew: the links change the physics only where they touch it.
    assert r.waypoints == nominal.waypoints


def test_an_arm_swept_through_the_object_pushes_it_and_fails(box_plan, ur5e):
    _, plan, V, F = box_plan
    traj, _ = ur5e
    # Shoulder lowered while the gripper is open: the flange comes down onto the box.
    r = simulate_trajectory(plan, _free_bump(traj, [0, 0.6, 0, 0, 0, 0]), V, F)
    assert not r.success
    a = r.arm
    assert a is not None and a.contact_steps > 0 and a.contact_depth > 0.001
    assert a.first_contact_s is not None and a.contact_link is not None
    assert any("hit the object" in x and a.contact_link in x for x in r.reasons)
    # And the box, pushed, is off the plan by the end.
    assert r.final_position_error > r.settings.final_position_error_sizes * r.size


def test_a_trajectory_of_another_plan_is_refused(box_plan, ur5e):
    _, plan, V, F = box_plan
    traj, _ = ur5e
    shorter = dataclasses.replace(plan, waypoints=plan.waypoints[:-1])
    with pytest.raises(PlanError, match="not made for this plan"):
        simulate_trajectory(shorter, traj, V, F)


def test_cli_simulate_with_the_arm(box_plan, tmp_path, capsys):
    path, _, _, _ = box_plan
    assert main(["simulate", str(path), "--robot", "ur5e", "--gripper", "robotiq-2f85", "--json"]) == 0
    row = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert row["success"] and row["arm"]["robot"] == "ur5e" and row["arm"]["lowest_link_z"] > 0
    # Out of reach: the export's refusal is the replay's failure.
    far = ["--robot-base", "5,0,0"]
    assert main(["simulate", str(path), "--robot", "ur5e", "--gripper", "robotiq-2f85", *far, "--json"]) == 1
    row = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert not row["success"] and "cannot follow the plan" in row["reasons"][0]
    # Arm options without an arm, and a plan made with another gripper.
    assert main(["simulate", str(path), "--gripper", "robotiq-2f85"]) == 2
    assert main(["simulate", str(path), "--robot", "ur5e"]) == 2
    assert "another gripper" in capsys.readouterr().err


def test_the_video_shows_the_arm(box_plan, ur5e, tmp_path):
    import imageio.v3 as iio

    from pivotplan.show.replay_video import simulate_trajectory_video

    _, plan, V, F = box_plan
    traj, nominal = ur5e
    out = tmp_path / "arm.mp4"
    r = simulate_trajectory_video(plan, traj, V, F, out, max_frames=6, frame_size=(320, 240))
    assert r.waypoints == nominal.waypoints  # filming changes nothing
    frames = iio.imread(out)
    assert len(frames) == 6 and frames.shape[1:] == (240, 320, 3)
    # The arm's view in the bottom-right corner: the dark joint housings are in it.
    corner = frames[len(frames) // 2, -85:, -115:].astype(float)
    dark = (corner.max(axis=2) < 90).mean()
    assert 0.005 < dark < 0.5, dark
    assert corner.std() > 10


def test_cli_render_with_the_arm(box_plan, tmp_path):
    path, _, _, _ = box_plan
    out = tmp_path / "r.gif"
    argv = ["render", str(path), "--robot", "ur5e", "--gripper", "robotiq-2f85", "--out", str(out)]
    assert main([*argv, "--max-frames", "4", "--size", "320x240"]) == 0
    assert out.stat().st_size > 1000
