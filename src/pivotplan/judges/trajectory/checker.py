"""check_trajectory: every rule of TRAJECTORY_FORMAT.md on a trajectory and its plan."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ...geometry.rotations import (
    matrix_from_quaternion,
    quaternion_angle,
    quaternion_from_matrix,
    transform_from_pose,
)
from ...plans.planfile import Plan
from ...plans.trajectory import Trajectory
from ...robots import Arm, capsule_segments, fk
from ...robots import arm as arm_named
from .report import TrajectoryReport, TrajectoryViolation

__all__ = ["BRANCH_JUMP_RAD", "POSE_TOL_DEG", "POSE_TOL_M", "TRAJECTORY_RULES", "check_trajectory"]

#: The contract's pose tolerance: 1 mm and 0.5 degrees.
POSE_TOL_M = 1e-3
POSE_TOL_DEG = 0.5
#: A joint that moves more than this in one sample has jumped between IK branches (at
#: 125 Hz even a joint at 10 rad/s moves 0.08 rad).
BRANCH_JUMP_RAD = 0.3
#: How far below the table a part of the arm may reach, metres (numerical slack only).
TABLE_TOL_M = 5e-4

#: The command of a held mode's fingers.
_COMMAND = {"pivot": "pivot", "roll": "firm", "carry": "firm", "free": "open"}


def check_trajectory(traj: Trajectory, plan: Plan, *, plan_sha256: str | None = None) -> TrajectoryReport:
    """Check a trajectory against the plan it executes and the arm's published kinematics.

    Parameters
    ----------
    traj : Trajectory
    plan : Plan
        The plan the trajectory names.
    plan_sha256 : str, optional
        Hex digest of the plan file's bytes, compared with the trajectory's ``plan.sha256``.

    Returns
    -------
    TrajectoryReport
    """
    out: list[TrajectoryViolation] = []
    if plan_sha256 is not None and traj.plan_sha256 != plan_sha256:
        out.append(
            TrajectoryViolation(
                None, None, "plan", 1.0, "the trajectory was made for other plan bytes (plan.sha256 differs)"
            )
        )
    robot, problem = _robot(traj)
    if robot is None:
        out.append(TrajectoryViolation(None, None, "robot", 1.0, problem))
        return TrajectoryReport(tuple(out), 0)
    out += _declared_limits(traj, robot)
    T_world_base = transform_from_pose(traj.robot.base_pos, traj.robot.base_quat_wxyz)
    T_flange_gripper = transform_from_pose(
        traj.robot.flange_to_gripper_pos, traj.robot.flange_to_gripper_quat_wxyz
    )
    reached = _waypoint_of_samples(traj, plan, out)
    for rule in TRAJECTORY_RULES.values():
        out += rule(traj, plan, robot, T_world_base, T_flange_gripper, reached)
    out.sort(key=lambda v: -1 if v.sample is None else v.sample)
    return TrajectoryReport(tuple(out), len(traj))


def _robot(traj: Trajectory) -> tuple[Arm | None, str]:
    try:
        robot = arm_named(traj.robot.name)
    except ValueError as exc:
        return None, str(exc)
    if robot.kinematics != traj.robot.kinematics:
        return (
            None,
            f"{robot.name} uses the {robot.kinematics!r} kinematics, the file says {traj.robot.kinematics!r}",
        )
    if traj.q.shape[1] != robot.n_joints:
        return None, f"{robot.name} has {robot.n_joints} joints, the samples have {traj.q.shape[1]}"
    return robot, ""


def _declared_limits(traj: Trajectory, robot: Arm) -> list[TrajectoryViolation]:
    """The file's limits must lie within the arm's published ones."""
    r = traj.robot
    wider = np.maximum.reduce(
        [robot.q_min - r.q_min, r.q_max - robot.q_max, r.qd_max - robot.qd_max, np.zeros_like(r.q_min)]
    )
    if np.any(wider > 1e-6):
        j = int(np.argmax(wider))
        return [
            TrajectoryViolation(
                None,
                None,
                "robot",
                float(wider[j]),
                f"joint {r.joint_names[j]}: the declared limits are wider than {robot.name}'s published ones",
            )
        ]
    return []


def _waypoint_of_samples(traj: Trajectory, plan: Plan, out: list) -> np.ndarray:
    """For each sample, the plan waypoint whose motion it belongs to, ``(s,)`` int: the waypoint it
    reaches, or the next one it is heading for (the last one's after it). Reports ``waypoint``."""
    n_wp = len(plan.waypoints)
    hits = np.flatnonzero(traj.waypoint >= 0)
    order = traj.waypoint[hits]
    if len(order) != n_wp or not np.array_equal(order, np.arange(n_wp)):
        missing = sorted(set(range(n_wp)) - set(order.tolist()))
        dup = len(order) - len(set(order.tolist()))
        first = int(hits[0]) if len(hits) else None
        what = []
        if missing:
            what.append(f"{len(missing)} waypoints never reached (first {missing[0]})")
        if dup:
            what.append(f"{dup} reached twice")
        if not what:
            what.append("waypoints reached out of order")
        out.append(TrajectoryViolation(first, None, "waypoint", float(len(missing) + dup), "; ".join(what)))
    # heading[i]: the first waypoint index reached at or after sample i.
    heading = np.full(len(traj), max(n_wp - 1, 0), dtype=np.int64)
    nxt = max(n_wp - 1, 0)
    for i in range(len(traj) - 1, -1, -1):
        if traj.waypoint[i] >= 0:
            nxt = min(int(traj.waypoint[i]), max(n_wp - 1, 0))
        heading[i] = nxt
    return heading


def _time(traj, plan, robot, T_wb, T_fg, reached) -> list[TrajectoryViolation]:
    dt = 1.0 / traj.rate_hz
    out = []
    if abs(float(traj.t[0])) > 1e-9:
        out.append(
            TrajectoryViolation(0, None, "time", float(traj.t[0]), "the first sample must be at t = 0")
        )
    steps = np.diff(traj.t)
    bad = np.flatnonzero(np.abs(steps - dt) > 1e-6)
    if len(bad):
        i = int(bad[0]) + 1
        out.append(
            TrajectoryViolation(
                i,
                None,
                "time",
                float(steps[bad[0]]),
                f"samples must be {dt:.6g} s apart (rate {traj.rate_hz:g} Hz); {steps[bad[0]]:.6g} s here",
                len(bad),
            )
        )
    return out


def _fk(traj, plan, robot, T_wb, T_fg, reached) -> list[TrajectoryViolation]:
    T = T_wb @ fk(robot, traj.q) @ T_fg  # (s, 4, 4)
    d_pos = np.linalg.norm(T[:, :3, 3] - traj.gripper_pos, axis=1)
    d_ang = np.degrees(quaternion_angle(quaternion_from_matrix(T[:, :3, :3]), traj.gripper_quat_wxyz))
    out = _first(
        d_pos > POSE_TOL_M,
        d_pos,
        reached,
        "fk",
        lambda i: f"the joints put the gripper {d_pos[i] * 1000:.2f} mm from the sample's gripper_pos",
    )
    out += _first(
        d_ang > POSE_TOL_DEG,
        d_ang,
        reached,
        "fk",
        lambda i: f"the joints turn the gripper {d_ang[i]:.2f} deg from the sample's gripper_quat_wxyz",
    )
    # At the waypoint samples the joints' pose is the plan's gripper pose.
    hits = np.flatnonzero((traj.waypoint >= 0) & (traj.waypoint < len(plan.waypoints)))
    if len(hits):
        wps = plan.waypoints
        want_p = np.array([wps[int(traj.waypoint[i])].gripper_pos for i in hits], dtype=float)
        want_q = np.array([wps[int(traj.waypoint[i])].gripper_quat_wxyz for i in hits], dtype=float)
        e_p = np.linalg.norm(T[hits, :3, 3] - want_p, axis=1)
        e_a = np.degrees(quaternion_angle(quaternion_from_matrix(T[hits, :3, :3]), want_q))
        bad = (e_p > POSE_TOL_M) | (e_a > POSE_TOL_DEG)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            i = int(hits[k])
            out.append(
                TrajectoryViolation(
                    i,
                    int(traj.waypoint[i]),
                    "waypoint",
                    float(max(e_p[k], e_a[k] * np.pi / 180)),
                    f"the joints reach waypoint {int(traj.waypoint[i])} {e_p[k] * 1000:.2f} mm and "
                    f"{e_a[k]:.2f} deg off its gripper pose",
                    int(bad.sum()),
                )
            )
    return out


def _limits(traj, plan, robot, T_wb, T_fg, reached) -> list[TrajectoryViolation]:
    r = traj.robot
    over = np.maximum(r.q_min - traj.q, traj.q - r.q_max)  # (s, n), > 0 outside
    worst = over.max(axis=1)
    return _first(
        worst > 1e-9,
        worst,
        reached,
        "joint-limit",
        lambda i: f"joint {r.joint_names[int(np.argmax(over[i]))]} is {worst[i]:.4f} rad outside its range",
    )


def _speed(traj, plan, robot, T_wb, T_fg, reached) -> list[TrajectoryViolation]:
    if len(traj) < 2:
        return []
    dq = np.abs(np.diff(traj.q, axis=0))  # (s - 1, n)
    dt = 1.0 / traj.rate_hz
    names = traj.robot.joint_names
    jump = dq.max(axis=1)
    ratio = (dq / (traj.robot.qd_max * dt)).max(axis=1)
    idx = np.arange(1, len(traj))
    out = _first(
        np.r_[False, jump > BRANCH_JUMP_RAD],
        np.r_[0.0, jump],
        reached,
        "branch-jump",
        lambda i: (
            f"joint {names[int(np.argmax(dq[i - 1]))]} jumps {jump[i - 1]:.3f} rad in one sample "
            "(a change of IK branch)"
        ),
    )
    slow_ok = jump <= BRANCH_JUMP_RAD
    out += _first(
        np.r_[False, (ratio > 1.0 + 1e-9) & slow_ok],
        np.r_[0.0, ratio],
        reached,
        "speed",
        lambda i: (
            f"joint {names[int(np.argmax(dq[i - 1] / traj.robot.qd_max))]} moves at "
            f"{ratio[i - 1]:.2f} x its speed limit"
        ),
    )
    del idx
    return out


def _commands(traj, plan, robot, T_wb, T_fg, reached) -> list[TrajectoryViolation]:
    """Waypoint samples carry their mode's command; samples on the way to waypoint ``k`` carry
    the command of the motion into ``k`` (or, standing still, that of the waypoint before)."""
    wps = plan.waypoints
    if not wps:
        return []
    held_in = plan.arrives_held()
    motion_cmd = [_COMMAND[w.mode] if held_in[k] else "open" for k, w in enumerate(wps)]
    motion_roll = [held_in[k] and w.mode == "roll" for k, w in enumerate(wps)]
    s = len(traj)
    want_cmd = np.empty(s, dtype=object)
    alt_cmd = np.empty(s, dtype=object)
    want_roll = np.zeros(s, dtype=bool)
    alt_roll = np.zeros(s, dtype=bool)
    moving = np.r_[False, np.any(np.abs(np.diff(traj.q, axis=0)) > 1e-12, axis=1)]
    for i in range(s):
        w = int(traj.waypoint[i])
        if 0 <= w < len(wps):
            want_cmd[i] = alt_cmd[i] = _COMMAND[wps[w].mode]
            want_roll[i] = alt_roll[i] = wps[w].mode == "roll"
            continue
        k = int(reached[i])
        want_cmd[i], want_roll[i] = motion_cmd[k], motion_roll[k]
        if moving[i] or k == 0:
            alt_cmd[i], alt_roll[i] = want_cmd[i], want_roll[i]
        else:  # a pause at waypoint k - 1: its own command, or the next motion's
            alt_cmd[i], alt_roll[i] = _COMMAND[wps[k - 1].mode], wps[k - 1].mode == "roll"
    cmd_bad = (traj.gripper != want_cmd) & (traj.gripper != alt_cmd)
    compliant = traj.control == "compliant_z"
    ctl_bad = (compliant != want_roll) & (compliant != alt_roll)
    out = _first(
        cmd_bad,
        np.ones(s),
        reached,
        "command",
        lambda i: f"gripper {traj.gripper[i]!r} where the plan's mode asks for {want_cmd[i]!r}",
    )
    out += _first(
        ctl_bad,
        np.ones(s),
        reached,
        "command",
        lambda i: (
            f"control {traj.control[i]!r} where the plan "
            + ("rolls (compliant_z)" if want_roll[i] else "does not roll (position)")
        ),
    )
    out += _first(
        compliant & ~(traj.force_z < 0),
        traj.force_z,
        reached,
        "command",
        lambda i: f"compliant_z needs a pressing force (force_z < 0), got {traj.force_z[i]:g} N",
    )
    return out


def _table(traj, plan, robot, T_wb, T_fg, reached) -> list[TrajectoryViolation]:
    """Arm capsules (those that move) and gripper boxes stay above the table."""
    p0, p1 = capsule_segments(robot, traj.q)  # (s, m, 3), base frame
    R, t = T_wb[:3, :3], T_wb[:3, 3]
    z0 = p0 @ R[2] + t[2]
    z1 = p1 @ R[2] + t[2]
    # The base's own capsule stands on its mount; the capsules rigid with the flange are
    # the arm only behind the flange's face (beyond it is the hand, whose boxes are checked
    # below), so they are cut there.
    flange_side = robot.capsules.frame == robot.n_joints
    moving = (robot.capsules.frame > 0) & ~flange_side
    low = np.minimum(z0, z1)[:, moving] - robot.capsules.radius[moving]
    arm_low = low.min(axis=1) if low.shape[1] else np.full(len(traj), np.inf)
    if flange_side.any():
        T_f = T_wb @ fk(robot, traj.q)  # (s, 4, 4) flange poses
        for c in np.flatnonzero(flange_side):
            for u in np.linspace(0.0, 1.0, 9):
                centre = ((1 - u) * p0[:, c] + u * p1[:, c]) @ R.T + t
                arm_low = np.minimum(arm_low, _cut_sphere_low(centre, robot.capsules.radius[c], T_f))
    out = _first(
        arm_low < -TABLE_TOL_M,
        -arm_low,
        reached,
        "table",
        lambda i: f"a link of the arm reaches {-arm_low[i] * 1000:.1f} mm below the table",
    )
    g_low = _gripper_lowest(traj, plan, reached)
    # The plan checker lets a box touch the table at the waypoints; between them the pose is
    # interpolated: the contract's 1 mm.
    out += _first(
        g_low < -POSE_TOL_M,
        -g_low,
        reached,
        "table",
        lambda i: f"the gripper reaches {-g_low[i] * 1000:.1f} mm below the table",
    )
    return out


def _cut_sphere_low(centre: np.ndarray, r: float, T_flange: np.ndarray) -> np.ndarray:
    """World height of the lowest point of spheres ``(s, 3)`` of radius ``r`` kept only
    behind their flange's face (``T_flange (s, 4, 4)``, its z axis pointing out), ``(s,)``."""
    n = T_flange[:, :3, 2]
    depth = np.einsum("sj,sj->s", T_flange[:, :3, 3] - centre, n)  # of the centre behind the face
    bottom = centre[:, 2] - r
    # The bottom point is kept if it lies behind the face; else the lowest kept point is on
    # the circle where the face cuts the sphere (radius sqrt(r^2 - depth^2) about the foot
    # of the centre on the face), at the circle's lowest point.
    kept = np.einsum("sj,sj->s", centre - [0.0, 0.0, r] - T_flange[:, :3, 3], n) <= 0
    foot_z = centre[:, 2] + depth * n[:, 2]
    circle = foot_z - np.sqrt(np.maximum(r * r - depth**2, 0.0)) * np.sqrt(
        np.maximum(1.0 - n[:, 2] ** 2, 0.0)
    )
    return np.where(kept, bottom, np.maximum(circle, bottom))


def _gripper_lowest(traj: Trajectory, plan: Plan, reached: np.ndarray) -> np.ndarray:
    """Height of the lowest gripper box corner at each sample, ``(s,)`` metres (inf: no boxes).

    A sample takes the boxes of the grasp of its motion: the grasp of the waypoint it
    reaches or heads to, else (a free motion) of the grasp it has just released, else of
    the one it goes to.
    """
    wps = plan.waypoints
    grasp_of = [w.grasp for w in wps]
    released: list[str | None] = []
    last = None
    for g in grasp_of:
        last = g if g is not None else last
        released.append(last)
    corners = {gid: _corners(g) for gid, g in plan.grasps.items()}
    low = np.full(len(traj), np.inf)
    Rz = matrix_from_quaternion(traj.gripper_quat_wxyz)[:, 2, :]  # world z in gripper axes, (s, 3)
    for i in range(len(traj)):
        k = int(reached[i])
        gid = grasp_of[k] if 0 <= k < len(wps) else None
        if gid is None and 0 < k <= len(wps):
            gid = released[k - 1]
        if gid is None or corners.get(gid) is None:
            continue
        low[i] = float((corners[gid] @ Rz[i]).min()) + traj.gripper_pos[i, 2]
    return low


def _corners(grasp) -> np.ndarray | None:
    """The corners of a plan grasp's gripper boxes (gripper frame), ``(8 b, 3)``, or None."""
    boxes = getattr(grasp, "gripper_boxes", None) or []
    if not boxes:
        return None
    c = np.array([b["center"] for b in boxes], dtype=float)
    h = np.array([b["half_extents"] for b in boxes], dtype=float)
    signs = np.array([(i, j, k) for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
    return (c[:, None, :] + signs[None] * h[:, None, :]).reshape(-1, 3)


def _first(bad: np.ndarray, size: np.ndarray, reached: np.ndarray, rule: str, say: Callable[[int], str]):
    """One violation at the first bad sample, counting all of them."""
    idx = np.flatnonzero(bad)
    if not len(idx):
        return []
    i = int(idx[0])
    return [TrajectoryViolation(i, int(reached[i]), rule, float(size[i]), say(i), len(idx))]


#: The rules after the file-wide ones, each a function of the trajectory, the plan and the arm.
TRAJECTORY_RULES: dict[str, Callable] = {
    "time": _time,
    "fk": _fk,
    "joint-limit": _limits,
    "speed": _speed,
    "command": _commands,
    "table": _table,
}
