"""Joint-space moves of the open hand between two grasps, and what they must not hit.

Where a free motion's middle leg changes IK branch (:func:`~pivotplan.robots.follow.follow_poses`,
step 5), the arm goes straight in joint space from one configuration to the other, or,
where that would hit something, lifted over the object (:func:`transit_path`). Such a
move does not follow a Cartesian path, so it is checked sample by sample: the open hand's
boxes above the table and outside the object (resting where it was released), and every
moving link above the table and outside the object. The exporter times it; the arm-aware
planner asks the same question of a whole plan before it returns it.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry.distance import segments_to_convex_hull_distance
from .arms import Arm
from .follow import lowest_link, object_clearance
from .kinematics import fk

__all__ = ["BOX_EDGES", "LIFT_GAP", "MAX_LIFT", "joint_move", "joint_move_collision", "transit_path"]

#: The 12 edges of a box by its 8 corners (``itertools.product((-1, 1), repeat=3)`` order).
BOX_EDGES = np.array([(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1])


def joint_move(q_a: np.ndarray, q_b: np.ndarray, step: np.ndarray) -> np.ndarray:
    """The samples of a straight joint-space move, ``q_a`` excluded, ``q_b`` last, ``(m, j)``:
    no joint changes by more than ``step (j,)`` between two samples."""
    q_a, q_b = np.asarray(q_a, dtype=float), np.asarray(q_b, dtype=float)
    m = max(1, math.ceil(float(np.max(np.abs(q_b - q_a) / step)) - 1e-9))
    return q_a + (np.arange(1, m + 1) / m)[:, None] * (q_b - q_a)


def joint_move_collision(
    arm: Arm,
    q: np.ndarray,
    T_world_base: np.ndarray,
    T_flange_gripper: np.ndarray,
    *,
    hand_corners: np.ndarray | None,
    T_world_object: np.ndarray | None = None,
    object_points: np.ndarray | None = None,
    clearance: float = 0.0,
) -> str | None:
    """What the samples ``q (m, j)`` of a joint-space move hit, or None.

    Parameters
    ----------
    arm : Arm
    q : (m, j) float
    T_world_base, T_flange_gripper : (4, 4) float
    hand_corners : (8 b, 3) float or None
        The open hand's boxes, 8 corners each, gripper frame.
    T_world_object : (4, 4) float, optional
        Where the object rests.
    object_points : (k, 3) float, optional
        Points whose convex hull holds the object, object frame (None: not checked).
    clearance : float
        Height the links keep above the table, metres.
    """
    if float(lowest_link(arm, q, T_world_base).min()) < clearance:
        return "a link of the arm would reach below the table on a joint-space move"
    world = None
    if hand_corners is not None:
        T = T_world_base @ fk(arm, q) @ T_flange_gripper  # (m, 4, 4) gripper poses
        world = np.einsum("mij,cj->mci", T[:, :3, :3], hand_corners) + T[:, None, :3, 3]
        if float(world[..., 2].min()) < 0:
            return "the open hand would reach below the table on a joint-space move"
    if object_points is None or T_world_object is None:
        return None
    if float(object_clearance(arm, q, T_world_base, T_world_object, object_points).min()) < 0:
        return "a link of the arm would pass through the object on a joint-space move"
    if world is not None:
        T_ow = np.linalg.inv(T_world_object)
        boxes = (world @ T_ow[:3, :3].T + T_ow[:3, 3]).reshape(len(q), -1, 8, 3)  # object frame
        a, b = boxes[:, :, BOX_EDGES[:, 0]], boxes[:, :, BOX_EDGES[:, 1]]
        d = segments_to_convex_hull_distance(a.reshape(-1, 3), b.reshape(-1, 3), object_points, cutoff=0.0)
        if float(d.min()) <= 0:
            return "the open hand would pass through the object on a joint-space move"
    return None


#: Highest lift a transit tries, metres.
MAX_LIFT = 0.3
#: Gap the lifted open hand keeps over the object's top, metres.
LIFT_GAP = 0.01


def _track(arm: Arm, T_bf: np.ndarray, q0: np.ndarray) -> np.ndarray | None:
    """Joint positions along flange poses ``(m, 4, 4)`` from ``q0`` on its branch, or None."""
    from .batch_ik import track_poses
    from .follow import JUMP_RAD
    from .ur_ik import ur_follow

    if arm.kinematics == "ur-dh":
        q, fail = ur_follow(arm, T_bf, q0, max_step=JUMP_RAD)
        return q if fail is None else None
    q, reached, _ = track_poses(arm, T_bf, q0, jump=JUMP_RAD)
    return q if reached == len(T_bf) else None


def transit_path(
    arm: Arm,
    T_world_base: np.ndarray,
    T_flange_gripper: np.ndarray,
    q_from: np.ndarray,
    q_to: np.ndarray,
    *,
    step: np.ndarray,
    rise_step: float,
    hand_corners: np.ndarray | None,
    T_world_object: np.ndarray | None = None,
    object_points: np.ndarray | None = None,
    clearance: float = 0.0,
) -> np.ndarray | str:
    """The samples of a transit from ``q_from`` to ``q_to`` (``q_from`` excluded, ``q_to``
    last), or why there is none.

    First a straight joint-space move. Where that hits the table or the object, the move
    is lifted: the open hand rises straight up on ``q_from``'s branch until its lowest
    corner is :data:`LIFT_GAP` over the object's top, moves in joint space at that height,
    and comes straight down onto ``q_to`` (on its branch), each part checked as the
    straight move is. A lift over :data:`MAX_LIFT` is not tried.

    Parameters
    ----------
    step : (j,) float
        Largest joint change between two samples, radians.
    rise_step : float
        Largest gripper rise between two samples of the lift, metres.
    hand_corners, T_world_object, object_points, clearance
        As :func:`joint_move_collision`.
    """

    def hits(q: np.ndarray) -> str | None:
        return joint_move_collision(
            arm,
            q,
            T_world_base,
            T_flange_gripper,
            hand_corners=hand_corners,
            T_world_object=T_world_object,
            object_points=object_points,
            clearance=clearance,
        )

    straight = joint_move(q_from, q_to, step)
    why = hits(straight)
    if why is None:
        return straight
    if hand_corners is None or object_points is None or T_world_object is None:
        return why
    T_wo = np.asarray(T_world_object, dtype=float)
    top = float((np.asarray(object_points) @ T_wo[:3, :3].T + T_wo[:3, 3])[:, 2].max())
    ends = T_world_base @ fk(arm, np.array([q_from, q_to])) @ T_flange_gripper  # (2, 4, 4) gripper poses
    lowest = (np.einsum("nij,cj->nci", ends[:, :3, :3], hand_corners) + ends[:, None, :3, 3])[..., 2].min(
        axis=1
    )
    lift = float(np.max(top + LIFT_GAP - lowest))
    if not 0.0 < lift <= MAX_LIFT:
        return why
    m = max(2, math.ceil(lift / rise_step))
    u = np.arange(1, m + 1) / m
    T_bw = np.linalg.inv(T_world_base)
    legs = []
    for q_end, T_g in ((q_from, ends[0]), (q_to, ends[1])):
        T = np.repeat(T_g[None], m, axis=0)
        T[:, 2, 3] += lift * u  # straight up in the world
        q = _track(arm, T_bw @ T @ np.linalg.inv(T_flange_gripper), q_end)
        if q is None:
            return why + "; lifted over the object, the arm cannot rise straight up"
        legs.append(q)
    up, down = legs
    middle = joint_move(up[-1], down[-1], step)
    path = np.vstack([up, middle, down[::-1][1:], q_to[None]])
    worst = float(np.max(np.abs(np.diff(np.vstack([q_from, path]), axis=0)) / step))
    if worst > 1.0 + 1e-9:  # a rise that turns a joint too fast per sample: sampled finer
        path = np.vstack(
            [joint_move(a, b, step) for a, b in zip(np.vstack([q_from, path[:-1]]), path, strict=True)]
        )
    lifted = hits(path)
    return path if lifted is None else f"{why}; lifted {lift * 100:.0f} cm: {lifted}"
