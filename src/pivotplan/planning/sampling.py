"""Sample reorientation problems as the paper's study does (Sec. V-A).

Initial and final object orientations are uniform on SO(3); at each, a grasp and
a gripper angle are drawn uniformly among those that are feasible there: clear of
the object (the collision-free angle table), clear of the table with the object
resting on it, and within the tilt limit. With an arm (``arm=``), also reachable by
it with the gripper at the planner's spot (the workspace centre): candidates its reach
map drops are never drawn, and a drawn one that the arm's inverse kinematics refuses
is set aside and another drawn, so the choice stays uniform among the reachable ones.
Problems are not filtered by whether they can be solved.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import SamplingError
from ..geometry.rotations import quaternion_from_matrix
from ..model.regrasp import gripper_table_clearance, gripper_tilt
from ..plans.problem import PROBLEM_SCHEMA, GraspState, Problem

__all__ = ["feasible_configurations", "sample_problems"]


def feasible_configurations(model, R_obj2world: np.ndarray, tilt_limit: float) -> np.ndarray:
    """Grasp-angle pairs usable with the object at this rotation, resting on the table.

    Parameters
    ----------
    model : ObjectModel
    R_obj2world : (3, 3) float
    tilt_limit : float
        Radians.

    Returns
    -------
    (k, 2) int
        Rows ``(grasp index, angle in degrees)``.
    """
    n_a = model.collision_free.shape[1]
    angles = 2.0 * np.pi * np.arange(n_a) / n_a
    height = -float(np.min(model.hull.vertices @ R_obj2world[2]))
    clear = gripper_table_clearance(R_obj2world, height, model.grasps, model.gripper, angles)
    tilt = gripper_tilt(R_obj2world, model.grasps, angles)
    ok = model.collision_free & (clear >= model.settings.table_clearance) & (tilt <= tilt_limit)
    return np.argwhere(ok)


def _state(model, R: np.ndarray, g: int, k: int) -> GraspState:
    gs = model.grasps
    F = gs.grp2obj_rotations(g, np.array([2.0 * np.pi * k / model.collision_free.shape[1]]))[0]
    return GraspState(
        object_quat_wxyz=quaternion_from_matrix(R),
        p1=np.asarray(gs.p1[g]),
        p2=np.asarray(gs.p2[g]),
        gripper_quat_wxyz=quaternion_from_matrix(R @ F),
    )


def _reachable_choice(model, R: np.ndarray, options: np.ndarray, arm, rng: np.random.Generator):
    """A uniform draw among ``options (k, 2)`` that ``arm`` (ArmReach, with its reach map
    and spot) reaches with the object at ``R``; None when it reaches none."""
    n_a = model.collision_free.shape[1]
    gs = model.grasps
    height = -float(np.min(model.hull.vertices @ R[2]))
    z = np.asarray(gs.center)[options[:, 0]] @ R[2] + height
    F = np.array([gs.grp2obj_rotations(int(g), np.array([2.0 * np.pi * k / n_a]))[0] for g, k in options])
    G = R @ F  # (k, 3, 3) gripper to world
    # Row 2 of R_world_gripper is world up in the gripper frame: the map's key.
    keep = arm.reach_map.lookup(G[:, 2, :], z) if arm.reach_map is not None else np.ones(len(G), dtype=bool)
    left = list(np.flatnonzero(keep))
    while left:
        i = left.pop(int(rng.integers(len(left))))
        pos = np.array([[arm.spot[0], arm.spot[1], z[i]]])
        if arm.why_not(G[i : i + 1], pos) is None:
            return options[i]
    return None


def sample_problems(
    model,
    n: int,
    *,
    tilt_limit_deg: float,
    rng: np.random.Generator,
    prefix: str = "p",
    max_tries: int = 1000,
    arm=None,
) -> list[Problem]:
    """Draw ``n`` problems.

    Parameters
    ----------
    arm : ArmReach, optional
        The arm (with its reach map built: a :class:`PlanningContext`'s ``reach``) that
        must reach both ends of every problem.

    Raises
    ------
    ValueError
        When no orientation admits a feasible grasp within ``max_tries`` draws (for
        instance a tilt limit of 0 on an object with no horizontal grasp axis).
    """
    tilt = np.radians(tilt_limit_deg)
    problems = []
    for i in range(n):
        ends = []
        for _ in range(2):
            for _ in range(max_tries):
                R = Rotation.random(random_state=rng).as_matrix()
                options = feasible_configurations(model, R, tilt)
                if not len(options):
                    continue
                if arm is None:
                    choice = options[rng.integers(len(options))]
                else:
                    choice = _reachable_choice(model, R, options, arm, rng)
                    if choice is None:
                        continue
                ends.append(_state(model, R, int(choice[0]), int(choice[1])))
                break
            else:
                by = "" if arm is None else f" that the {arm.arm.name} reaches from its base"
                raise SamplingError(
                    f"no object orientation out of {max_tries} admits a feasible grasp{by} within a tilt "
                    f"limit of {tilt_limit_deg:g} degrees; raise the tilt limit"
                    + ("" if arm is None else " or move the base (--robot-base)")
                )
        pid = f"{prefix}{i:04d}"
        problems.append(
            Problem(
                pid,
                ends[0],
                ends[1],
                float(tilt_limit_deg),
                raw={
                    "schema": PROBLEM_SCHEMA,
                    "id": pid,
                    "initial": ends[0].to_dict(),
                    "final": ends[1].to_dict(),
                    "tilt_limit_deg": float(tilt_limit_deg),
                },
            )
        )
    return problems
