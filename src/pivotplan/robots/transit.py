"""Joint-space moves of the open hand between two grasps, and what they must not hit.

Where a free motion's middle leg changes IK branch (:func:`~pivotplan.robots.follow.follow_poses`,
step 5), the arm goes straight in joint space from one configuration to the other. Such a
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

__all__ = ["BOX_EDGES", "joint_move", "joint_move_collision"]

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
