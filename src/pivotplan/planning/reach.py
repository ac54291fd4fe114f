"""Arm-aware planning: can the user's arm execute a planned motion, and a whole plan?

The paper stands in for the arm with a workspace box and a tilt cap (Sec. III,
assumption 6). With a robot given (``PlannerSettings(robot="ur5e")``), every one-grasp
segment the search places in the world is also followed by the arm's inverse
kinematics (:func:`pivotplan.robots.follow.follow_poses`): one IK branch through all of
its gripper poses, within the joint limits, without a jump between branches and with
every moving link above the table. A segment the arm cannot follow fails like any other
one-grasp attempt, with the arm's reason, and the regrasp search tries the next one.

Offline, :meth:`ArmReach.configurations` restricts the regrasp graph to the placements,
grasps and gripper angles the arm's reach map keeps (:mod:`pivotplan.model.arm_reach`),
so the search does not try grasps the arm cannot hold at any turn of the placement.

The arm's links are also kept clear of the held object (its simplified hull, less the
Hausdorff bound, so the test is conservative): a motion whose joint path brings a link
into the object is refused with ``arm-collision``.

Before a plan is returned, :meth:`ArmReach.plan_why_not` follows it whole, free motions
included, as the exporter will: the open hand's retreat and approach in small Cartesian
steps, and where one branch cannot go on, a joint-space transit onto another, checked
against the table and the resting object (:mod:`pivotplan.robots.transit`). A plan that
fails there sends the search on to another chain of placements.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..model.arm_reach import cached_reach_map, configuration_heights, reachable_configurations
from ..robots import Arm
from ..robots import arm as arm_named
from ..robots.follow import JUMP_RAD, follow_poses, lowest_link, object_clearance
from ..robots.reach_map import ReachMap
from ..robots.transit import transit_path
from ..robots.ur_ik import ur_follow_many, ur_ik_batch

__all__ = ["ArmReach", "base_pose"]


def _transforms(R: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """Poses ``(n, 4, 4)`` of rotations ``(n, 3, 3)`` and positions ``(n, 3)``."""
    T = np.zeros((len(R), 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = pos
    T[:, 3, 3] = 1.0
    return T


def base_pose(base: tuple[float, ...] | None, default: np.ndarray) -> np.ndarray:
    """The base pose in the world, ``(4, 4)``: ``x, y, z[, yaw_deg]`` (yaw about world z), or
    ``default`` when None."""
    if base is None:
        return np.asarray(default, dtype=float)
    x, y, z = base[:3]
    yaw = math.radians(base[3]) if len(base) == 4 else 0.0
    T = np.eye(4)
    T[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    T[:3, 3] = (x, y, z)
    return T


class ArmReach:
    """The arm's verdict on gripper paths, for one arm, base and hand.

    Parameters
    ----------
    robot : str
        ``"ur5e"`` or ``"panda"``.
    base : (3,) or (4,) floats, optional
        ``x, y, z[, yaw_deg]`` of the base in the world; default the arm's own.
    flange_to_gripper : (4, 4) float
        The plan's gripper frame in the flange frame.
    """

    def __init__(self, robot: str, base: tuple[float, ...] | None, flange_to_gripper: np.ndarray):
        self.arm: Arm = arm_named(robot)
        self.T_world_base = base_pose(base, self.arm.T_world_base)
        self.T_base_world = np.linalg.inv(self.T_world_base)
        self.T_gripper_flange = np.linalg.inv(np.asarray(flange_to_gripper, dtype=float))
        self.calls = 0
        self.object_points: np.ndarray | None = None  # set_object(): the hull the links keep clear of
        self.object_margin = 0.0
        self.reach_map: ReachMap | None = None  # set by configurations()
        self.spot = np.zeros(2)  # where the map was built: the planner's gripper spot, xy

    def set_object(self, points: np.ndarray, margin: float) -> None:
        """Keep the links ``margin`` metres clear of the convex hull of ``points (k, 3)``,
        object frame (the planner gives the simplified hull and its Hausdorff bound)."""
        self.object_points = np.asarray(points, dtype=float)
        self.object_margin = float(margin)

    def _object_gap(self, q: np.ndarray, T_world_object: np.ndarray | None) -> tuple[float, int]:
        """The least gap between the links and the object along ``q (n, j)`` and where."""
        if self.object_points is None or T_world_object is None:
            return np.inf, -1
        gap = (
            object_clearance(self.arm, q, self.T_world_base, T_world_object, self.object_points)
            - self.object_margin
        )
        i = int(np.argmin(gap))
        return float(gap[i]), i

    def _ur_follows(self, T_bf: np.ndarray, T_wo: np.ndarray | None) -> bool:
        """Whether some UR branch follows the poses ``(n, 4, 4)`` with no jump, every moving
        link above the table and clear of the object (vectorised closed-form IK: about
        2 ms for 300 poses)."""
        q0, ok = ur_ik_batch(self.arm, T_bf[:1], q_ref=self.arm.q_home)
        if not ok[0].any():
            return False
        q, reached = ur_follow_many(self.arm, T_bf, q0[0, ok[0]], max_step=JUMP_RAD)
        for i in np.flatnonzero(reached == len(T_bf)):
            if (
                float(lowest_link(self.arm, q[i], self.T_world_base).min()) >= 0.0
                and self._object_gap(q[i], T_wo)[0] >= 0
            ):
                return True
        return False

    def configurations(
        self, model, xy: np.ndarray, z_range: tuple[float, float], cache_dir: Path | None
    ) -> tuple:
        """The arm's reach map at ``xy`` (the planner's spot) and the model's configurations
        it keeps: ``(ReachMap, (v, g, a) bool)``. ``z_range``: the workspace's heights."""
        z = configuration_heights(model.placements, model.grasps)
        lo = max(float(z_range[0]), float(z.min())) if z.size else float(z_range[0])
        hi = min(float(z_range[1]), float(z.max())) if z.size else float(z_range[1])
        m = cached_reach_map(
            self.arm,
            self.T_world_base,
            np.linalg.inv(self.T_gripper_flange),
            xy,
            (lo, max(lo, hi)),
            cache_dir,
        )
        allowed = reachable_configurations(model.placements, model.grasps, model.collision_free.shape[1], m)
        self.reach_map, self.spot = m, np.asarray(xy, dtype=float)
        return m, allowed

    def plan_why_not(self, plan) -> tuple[int, str] | None:
        """Whether the arm can execute a whole solved ``plan`` (a :class:`Plan`): ``(the first
        waypoint it cannot follow, why)``, or None.

        The follower of the exporter (one branch, or a checked joint-space transit in the
        middle of a free motion, lifted over the object where a straight one would hit it),
        with the transits sampled as the exporter does by default (half the joint speed
        limits at 125 Hz; lifts in 2 mm steps), and the links at every free waypoint kept
        clear of the resting object.
        """
        wps = plan.waypoints
        T_wg, T_wo = plan.gripper_poses(), plan.object_poses()
        T_bf = self.T_base_world @ T_wg @ self.T_gripper_flange
        held = np.array(plan.arrives_held())
        modes = [w.mode for w in wps]
        transits = np.array(
            [k > 0 and modes[k - 1] == "free" and modes[k] == "free" for k in range(len(wps))]
        )
        step = 0.5 * self.arm.qd_max / 125.0
        T_fg = np.linalg.inv(self.T_gripper_flange)

        def transit(q_a: np.ndarray, q_b: np.ndarray, k: int) -> np.ndarray | str:
            return transit_path(
                self.arm,
                self.T_world_base,
                T_fg,
                q_a,
                q_b,
                step=step,
                rise_step=0.002,
                hand_corners=plan.open_hand_corners(k),
                T_world_object=T_wo[k],
                object_points=self.object_points,
            )

        res = follow_poses(
            self.arm, T_bf, self.T_world_base, fine=~held, transit=transits, transit_path=transit
        )
        cannot = f"the {self.arm.name} cannot execute the plan"
        if not res.ok or res.q is None:
            return max(res.index, 0), f"{cannot}: {res.rule}: {res.message}"
        free = np.flatnonzero(~held)
        if self.object_points is not None and len(free):
            gap = object_clearance(self.arm, res.q[free], self.T_world_base, T_wo[free], self.object_points)
            bad = np.flatnonzero(gap - self.object_margin < 0)
            if len(bad):
                k = int(free[bad[0]])
                return k, f"{cannot}: arm-collision: a link of the arm meets the object"
        return None

    def plan_settings(self) -> dict:
        """What a plan file records of the arm (extra ``settings`` fields): name and base."""
        T = self.T_world_base
        yaw = math.degrees(math.atan2(T[1, 0], T[0, 0]))
        return {
            "robot": self.arm.name,
            "robot_base": [*(round(float(v), 9) for v in T[:3, 3]), round(yaw, 9)],
        }

    def why_not(
        self,
        R_grp: np.ndarray,
        grp_pos: np.ndarray,
        R_obj: np.ndarray | None = None,
        obj_pos: np.ndarray | None = None,
    ) -> str | None:
        """Why the arm cannot follow the gripper poses ``R (n, 3, 3)``, ``pos (n, 3)``; None if it can.

        With the object's poses ``R_obj (n, 3, 3)``, ``obj_pos (n, 3)`` (and
        :meth:`set_object`), the links must also keep clear of the object.
        """
        self.calls += 1
        T_bf = self.T_base_world @ _transforms(R_grp, grp_pos) @ self.T_gripper_flange
        T_wo = None if R_obj is None or obj_pos is None else _transforms(R_obj, obj_pos)
        if self.arm.kinematics == "ur-dh" and self._ur_follows(T_bf, T_wo):
            return None  # the fast path found a branch; else the general follower says why
        res = follow_poses(self.arm, T_bf, self.T_world_base)
        if not res.ok or res.q is None:
            return (
                f"the {self.arm.name} cannot follow the grasp's motion: {res.rule} at its waypoint "
                f"{res.index}: {res.message}"
            )
        gap, i = self._object_gap(res.q, T_wo)
        if gap < 0:
            return (
                f"the {self.arm.name} cannot follow the grasp's motion: arm-collision at its waypoint "
                f"{i}: a link of the arm comes {-gap * 1000:.1f} mm into the object"
            )
        return None
