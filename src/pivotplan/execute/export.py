"""A plan made executable by one arm: timed joint samples with gripper and control commands.

``export_trajectory`` follows the plan's gripper poses with the arm's inverse
kinematics and samples them at a fixed rate:

1. **One IK branch for the whole plan.** At the first waypoint every IK solution is a
   candidate (all 8 branches of a UR arm; for a 7-axis arm, solutions from the home
   pose and a few seeded restarts). Each is followed along the waypoints, each step's
   solution the one nearest the step before; a candidate fails at the first waypoint
   the arm cannot reach (``unreachable``), only reaches outside its joint range
   (``joint-limit``), reaches with a jump of more than :data:`JUMP_RAD` in a joint
   (``branch-jump``: near a singularity the nearest solution is on another branch), or
   reaches with a link below the table (``arm-collision``). Of the candidates that
   reach the last waypoint, the one with the least joint motion is kept; when none
   does, the refusal names the failure that got furthest. When one branch cannot
   follow the whole plan, the middle leg of a free motion (open hand, from where it
   left one grasp to where it waits for the next) may change branch: the arm makes
   that leg as a straight move in joint space, checked for the hand and the links
   against the table and the object (:func:`~pivotplan.robots.follow.follow_poses`,
   step 5).
2. **Timing.** Each motion between waypoints takes the time of the quasi-static speeds
   that the physics replay uses (:mod:`.timing`), or longer when a joint would exceed
   ``joint_speed_fraction`` of its speed limit; it is rounded up to whole samples, so
   that every waypoint falls on exactly one sample. The gripper pose is interpolated
   between waypoints (linearly, and by slerp), and each sample solved by IK from the one
   before.
3. **The object.** Given the object's shape (``object_points``), every waypoint's links,
   and every sample of a free motion, keep clear of the object where it is then
   (``arm-collision`` otherwise).
4. **Commands.** The fingers pinch (``pivot``) on pivot motions, grip (``firm``) on
   roll and carry, and are ``open`` on free motions (a grasp closes at the first
   waypoint of its run and opens after its last). Where the plan rolls, the arm is
   compliant in world z, pressing down with ``press_force`` newtons (``compliant_z``),
   as the paper's robot does. Where the command changes, the arm stands still for
   ``pause_s`` (the fingers close or open) before it moves on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import ConvexHull

from ..errors import PivotplanError
from ..geometry.rotations import (
    quaternion_from_matrix,
)
from ..plans.planfile import Plan
from ..plans.trajectory import RobotInfo, Trajectory
from ..robots import Arm, fk, solve_ik
from ..robots.batch_ik import track_poses
from ..robots.follow import JUMP_RAD, follow_poses, interpolate_poses, lowest_link, object_clearance
from ..robots.transit import transit_path
from ..robots.ur_ik import ur_follow
from .timing import MotionSpeeds, segment_duration

__all__ = ["JUMP_RAD", "ExportError", "ExportSettings", "export_trajectory"]

#: The command of each mode's fingers.
_COMMAND = {"pivot": "pivot", "roll": "firm", "carry": "firm", "free": "open"}


class ExportError(PivotplanError):
    """The arm cannot follow the plan: ``waypoint`` is the first one it fails at, ``rule`` why.

    Attributes
    ----------
    waypoint : int
    rule : str
        ``"unreachable"``, ``"joint-limit"``, ``"branch-jump"`` or ``"arm-collision"``.
    detail : str
        The message without the waypoint and the rule.
    """

    def __init__(self, waypoint: int, rule: str, message: str):
        super().__init__(f"waypoint {waypoint}: {rule}: {message}")
        self.waypoint = waypoint
        self.rule = rule
        self.detail = message


@dataclass(frozen=True)
class ExportSettings:
    """How a plan is timed and commanded.

    Attributes
    ----------
    rate_hz : float
        Sample rate (UR controllers: 125 or 500 Hz; Franka: 1 kHz).
    speeds : MotionSpeeds
        The quasi-static speed limits (those of the physics replay).
    joint_speed_fraction : float
        The largest share of each joint's speed limit the trajectory uses.
    pause_s : float
        Standing still where the gripper command changes.
    press_force : float
        Newtons pressed down while rolling (the replay presses half the object's weight).
    table_clearance : float
        How far every moving link must stay above the table, metres.
    """

    rate_hz: float = 125.0
    speeds: MotionSpeeds = field(default_factory=MotionSpeeds)
    joint_speed_fraction: float = 0.5
    pause_s: float = 0.15
    press_force: float = 1.0
    table_clearance: float = 0.0


def export_trajectory(
    plan: Plan,
    arm: Arm,
    flange_to_gripper: np.ndarray,
    *,
    object_size: float,
    world_base: np.ndarray | None = None,
    settings: ExportSettings | None = None,
    plan_file: str = "plan.json",
    plan_sha256: str = "",
    object_points: np.ndarray | None = None,
) -> Trajectory:
    """The trajectory of ``arm`` executing ``plan``.

    Parameters
    ----------
    plan : Plan
        A solved plan.
    arm : Arm
    flange_to_gripper : (4, 4) float
        The plan's gripper frame in the flange frame (``Gripper.flange_to_gripper()``).
    object_size : float
        The object's bounding-box diagonal, metres (the speeds are in sizes per second).
    world_base : (4, 4) float, optional
        The arm's base in the world; default ``arm.T_world_base``.
    settings : ExportSettings, optional
    plan_file, plan_sha256 : str
        What the trajectory file records of the plan.
    object_points : (k, 3) float, optional
        Points whose convex hull holds the object (its mesh vertices), object frame: the
        links and the hand's joint-space moves keep clear of it. None: not checked.

    Returns
    -------
    Trajectory

    Raises
    ------
    ExportError
        With the first waypoint the arm cannot follow and why.
    """
    s = settings or ExportSettings()
    if not plan.solved or not plan.waypoints:
        raise ExportError(0, "unreachable", f"the plan is {plan.status.value}: there is nothing to execute")
    T_wb = np.asarray(arm.T_world_base if world_base is None else world_base, dtype=float)
    T_fg = np.asarray(flange_to_gripper, dtype=float)
    to_flange = np.linalg.inv(T_wb)
    from_gripper = np.linalg.inv(T_fg)
    T_wg = plan.gripper_poses()
    T_bf = to_flange @ T_wg @ from_gripper  # (n, 4, 4) flange targets in the base frame
    held = plan.arrives_held()
    modes = [w.mode for w in plan.waypoints]
    transit_mask = np.array(
        [k > 0 and modes[k - 1] == "free" and modes[k] == "free" for k in range(len(modes))]
    )
    if object_points is not None:  # the hull's vertices are all the tests need
        pts = np.asarray(object_points, dtype=float)
        object_points = pts[ConvexHull(pts).vertices]
    scene = _Scene(arm, T_wb, T_fg, plan, object_points, s)

    dt = 1.0 / s.rate_hz
    step = s.joint_speed_fraction * arm.qd_max * dt
    rise = s.speeds.translation_speed_sizes * object_size * dt  # the free motions' speed

    def transit(q_a: np.ndarray, q_b: np.ndarray, k: int) -> np.ndarray | str:
        return transit_path(
            arm,
            T_wb,
            T_fg,
            q_a,
            q_b,
            step=step,
            rise_step=rise,
            hand_corners=plan.open_hand_corners(k),
            T_world_object=scene.object_pose(k),
            object_points=scene.object_points,
            clearance=s.table_clearance,
        )

    follow = follow_poses(
        arm,
        T_bf,
        T_wb,
        fine=~np.array(held),
        table_clearance=s.table_clearance,
        transit=transit_mask,
        transit_path=transit,
    )
    if not follow.ok:
        raise ExportError(max(follow.index, 0), follow.rule, follow.message)
    assert follow.q is not None
    return _sample(
        plan,
        scene,
        to_flange,
        from_gripper,
        T_wg,
        follow.q,
        (set(follow.branch_changes), transit),
        object_size,
        plan_file,
        plan_sha256,
    )


@dataclass(frozen=True)
class _Scene:
    """What the samples are checked against: the arm, its base and hand, the object."""

    arm: Arm
    T_wb: np.ndarray
    T_fg: np.ndarray
    plan: Plan
    object_points: np.ndarray | None
    s: ExportSettings
    queued: list = field(default_factory=list)
    T_wo: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_wo", self.plan.object_poses())

    def object_pose(self, k: int) -> np.ndarray:
        """``T_world_object`` at waypoint ``k``, ``(4, 4)``."""
        return self.T_wo[k]

    def require_links_clear(self, q: np.ndarray, k: int) -> None:
        """Queue ``q (m, j)`` to be checked against the object in its pose at waypoint ``k``
        (:meth:`check_links`: one batched test for the whole trajectory)."""
        if self.object_points is not None and len(q):
            self.queued.append((np.asarray(q, dtype=float), k))

    def check_links(self) -> None:
        """``arm-collision`` at the first queued waypoint whose links meet the object."""
        if self.object_points is None or not self.queued:
            return
        q = np.vstack([qs for qs, _ in self.queued])
        ks = np.concatenate([np.full(len(qs), k) for qs, k in self.queued])
        poses = self.T_wo[ks]
        gap = object_clearance(self.arm, q, self.T_wb, poses, self.object_points)
        bad = np.flatnonzero(gap < 0)
        if len(bad):
            i = int(bad[np.argmin(ks[bad])])
            raise ExportError(
                int(ks[i]),
                "arm-collision",
                f"a link of the arm comes {-float(gap[i]) * 1000:.1f} mm into the object",
            )


def _sample(plan, scene, to_flange, from_gripper, T_wg, q_wp, transits, size, plan_file, plan_sha256):
    """Samples at ``s.rate_hz`` through every waypoint, with pauses where the command changes;
    ``transits``: the waypoints reached on another branch and the transit planner."""
    changes, transit = transits
    arm, T_wb, T_fg, s = scene.arm, scene.T_wb, scene.T_fg, scene.s
    wps = plan.waypoints
    dt = 1.0 / s.rate_hz
    held_in = plan.arrives_held()
    motion_cmd = [_COMMAND[w.mode] if held_in[k] else "open" for k, w in enumerate(wps)]
    motion_roll = [bool(held_in[k] and w.mode == "roll") for k, w in enumerate(wps)]
    rows: list[tuple] = []  # (q, gripper command, compliant, waypoint or -1)
    scene.require_links_clear(q_wp[:1], 0)
    rows.append((q_wp[0], _COMMAND[wps[0].mode], wps[0].mode == "roll", 0))
    pause = max(0, math.ceil(s.pause_s * s.rate_hz - 1e-9))
    q_prev = q_wp[0]
    for k in range(1, len(wps)):
        here = _COMMAND[wps[k - 1].mode], wps[k - 1].mode == "roll"
        nxt = motion_cmd[k], motion_roll[k]
        if nxt != here or (k - 1 and (motion_cmd[k - 1], motion_roll[k - 1]) != here):
            rows += [(q_prev, nxt[0], nxt[1], -1)] * pause  # the fingers close or open
        # The samples are tracked from the one before, the waypoint's too: a redundant arm's
        # IK depends on the path, so the branch-level solution q_wp[k] only sizes the motion.
        corners = None if held_in[k] else plan.open_hand_corners(k)  # a free motion: the open hand
        if k in changes:  # onto another branch: the transit, from where the arm really is
            moved = transit(q_prev, q_wp[k], k)
            if isinstance(moved, str):
                raise ExportError(k, "arm-collision", moved)
            qs = moved
        else:
            qs = _segment(
                arm, to_flange, from_gripper, T_wg[k - 1], T_wg[k], q_prev, q_wp[k], wps, k, size, s, corners
            )
            # Held: the links at the waypoint, where the object's pose is known; free: on
            # the way too (the object rests).
            scene.require_links_clear(qs if not held_in[k] else qs[-1:], k)
        rows += [(q, nxt[0], nxt[1], -1) for q in qs[:-1]]
        q_prev = qs[-1]
        rows.append((q_prev, _COMMAND[wps[k].mode], wps[k].mode == "roll", k))
    last = (_COMMAND[wps[-1].mode], wps[-1].mode == "roll")
    rows += [(q_prev, last[0], last[1], -1)] * pause
    q = np.array([r[0] for r in rows])
    _require_above_table(arm, q, T_wb, np.array([r[3] for r in rows]), s)
    scene.check_links()
    T = T_wb @ fk(arm, q) @ T_fg
    compliant = np.array([r[2] for r in rows], dtype=bool)
    return Trajectory(
        plan_file=plan_file,
        plan_sha256=plan_sha256,
        robot=RobotInfo(
            name=arm.name,
            kinematics=arm.kinematics,
            joint_names=arm.joint_names,
            base_pos=T_wb[:3, 3].copy(),
            base_quat_wxyz=quaternion_from_matrix(T_wb[:3, :3]),
            flange_to_gripper_pos=T_fg[:3, 3].copy(),
            flange_to_gripper_quat_wxyz=quaternion_from_matrix(T_fg[:3, :3]),
            q_min=arm.q_min.copy(),
            q_max=arm.q_max.copy(),
            qd_max=arm.qd_max.copy(),
        ),
        rate_hz=float(s.rate_hz),
        t=np.arange(len(rows)) * dt,
        q=q,
        gripper_pos=T[:, :3, 3],
        gripper_quat_wxyz=quaternion_from_matrix(T[:, :3, :3]),
        gripper=np.array([r[1] for r in rows]),
        control=np.where(compliant, "compliant_z", "position"),
        force_z=np.where(compliant, -abs(s.press_force), 0.0),
        waypoint=np.array([r[3] for r in rows], dtype=np.int64),
    )


#: How far a lifted free motion keeps the open gripper's boxes above the table, metres.
FREE_CLEARANCE = 0.005


def _lift(T_a: np.ndarray, T_b: np.ndarray, corners: np.ndarray, m: int, k: int) -> np.ndarray:
    """How far to raise the gripper at each of the ``m + 1`` samples of a free motion, metres.

    The plan's free waypoints are where the open gripper waits; between them the straight
    motion may turn a box corner into the table (a retreat that turns the gripper). The
    path is then raised by a smooth arch, ``h sin(pi u)``, zero at both waypoints, with
    ``h`` the least that keeps every box :data:`FREE_CLEARANCE` above the table (or as high
    as the straight line between its heights at the two waypoints, where those are lower).
    """
    u = np.arange(m + 1) / m
    T = interpolate_poses(T_a, T_b, u)
    low = (T[:, 2, :3] @ corners.T).min(axis=1) + T[:, 2, 3]
    # The boxes may touch the table at the waypoints (a grasp or a release): on the way
    # they keep at least the height the straight line between the two ends would give,
    # up to the clearance.
    target = np.minimum(FREE_CLEARANCE, np.maximum((1 - u) * low[0] + u * low[-1], 0.0))
    need = np.maximum(target - low, 0.0)
    if not np.any(need > 1e-6):
        return np.zeros(m + 1)
    arch = np.sin(np.pi * u)
    inner = arch > 1e-9
    h = float((need[inner] / arch[inner]).max())
    if h > 0.3:
        raise ExportError(
            k,
            "arm-collision",
            f"between waypoints {k - 1} and {k} the open gripper would need {h:.2f} m of lift",
        )
    return h * arch


def _track(arm: Arm, T_bf: np.ndarray, q_a: np.ndarray, k: int) -> np.ndarray:
    """Joint positions along flange poses ``(m, 4, 4)``, each solved from the one before, ``(m, j)``.

    A UR arm is followed by the vectorised closed form (:func:`~pivotplan.robots.ur_ik.ur_follow`,
    the same solutions as :func:`~pivotplan.robots.solve_ik` pose after pose), another arm by
    the compiled tracker (:func:`~pivotplan.robots.batch_ik.track_poses`); where they stop,
    pose after pose by :func:`~pivotplan.robots.solve_ik`, which also says why the arm
    cannot go on.
    """
    if arm.kinematics == "ur-dh":
        q, fail = ur_follow(arm, T_bf, q_a, max_step=JUMP_RAD)
        if fail is None and len(q) == len(T_bf) and np.abs(q[0] - q_a).max() <= JUMP_RAD:
            return q
    else:  # the compiled tracker; where it stops, the general solver says why
        q, reached, _ = track_poses(arm, T_bf, q_a, jump=JUMP_RAD)
        if reached == len(T_bf):
            return q
    qs, q_prev = [], q_a
    for T in T_bf:
        res = solve_ik(arm, T, q_prev)
        if not res.ok or res.q is None or np.abs(res.q - q_prev).max() > JUMP_RAD:
            raise ExportError(
                k,
                res.reason if not res.ok else "branch-jump",
                f"between waypoints {k - 1} and {k}: "
                + (res.message if not res.ok else "the IK branch changes (a singularity on the way)"),
            )
        qs.append(res.q)
        q_prev = res.q
    return np.array(qs)


def _require_above_table(arm: Arm, q: np.ndarray, T_wb: np.ndarray, waypoint: np.ndarray, s) -> None:
    """Raise ``arm-collision`` at the first sample whose moving links reach below the table."""
    low = lowest_link(arm, q, T_wb)
    bad = np.flatnonzero(low < s.table_clearance)
    if len(bad):
        i = int(bad[0])
        ahead = waypoint[i:][waypoint[i:] >= 0]
        k = int(ahead[0]) if len(ahead) else int(waypoint.max())
        raise ExportError(
            k, "arm-collision", f"a link of the arm reaches {-low[i] * 1000:.1f} mm below the table"
        )


def _segment(arm, to_flange, from_gripper, T_a, T_b, q_a, q_b, wps, k, size, s, corners=None) -> np.ndarray:
    """Joint samples of the motion into waypoint ``k``, ``(m, joints)``, tracked from ``q_a``; the
    last reaches the waypoint (``q_b``, the branch-level solution there, sizes the motion).

    ``corners`` (gripper frame, ``(c, 3)``): for a free motion, the open gripper's boxes; where
    the straight motion would turn a box into the table, the path is lifted (see :func:`_lift`).
    """
    dt = 1.0 / s.rate_hz
    limit = s.joint_speed_fraction * arm.qd_max * dt  # per sample
    duration = segment_duration(wps[k - 1], wps[k], s.speeds, size)
    m = max(1, math.ceil(duration / dt - 1e-9), math.ceil(float(np.max(np.abs(q_b - q_a) / limit)) - 1e-9))
    for _ in range(6):  # lengthen until no joint is too fast (near singularities)
        lift = _lift(T_a, T_b, corners, m, k) if corners is not None else np.zeros(m + 1)
        T_w = interpolate_poses(T_a, T_b, np.arange(1, m + 1) / m)
        T_w[-1] = T_b  # the waypoint exactly
        T_w[:, 2, 3] += lift[1:]
        T_bf = to_flange @ T_w @ from_gripper
        qs = _track(arm, T_bf, q_a, k)
        steps = np.abs(np.diff(np.vstack([q_a, *qs]), axis=0)) / limit
        over = float(steps.max())
        if over <= 1.0 + 1e-9:
            return np.array(qs)
        m = math.ceil(m * over * 1.05)
    raise ExportError(
        k, "branch-jump", f"between waypoints {k - 1} and {k}: a joint cannot keep within its speed"
    )
