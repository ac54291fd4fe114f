"""The pick-and-place one-grasp planner, the baseline: one firm grasp, a turn in the air."""

from __future__ import annotations

import numpy as np

from ..geometry.rotations import matrix_from_axis_angle
from ..plans.modes import MODES
from .onegrasp import GraspFrame, Limits, Motion, OneGraspResult, held_ok

__all__ = ["plan_pick_and_place"]

_DEG = np.pi / 180.0
_CARRY = MODES.index("carry")  # the mode's code in a Motion


def plan_pick_and_place(
    ctx,
    gf: GraspFrame,
    R_s: np.ndarray,
    G_s: np.ndarray,
    R_f: np.ndarray,
    G_f: np.ndarray,
    lim: Limits,
) -> OneGraspResult:
    """Lift, turn in the air, place: one firm grasp with the same relative pose at both ends.

    The gripper's approach axis moves along the great circle between its start and
    final directions (both inside the tilt cap, so the whole arc is), while the
    gripper spins about it to arrive at the final orientation.
    """
    F_s = R_s.T @ G_s
    F_f = R_f.T @ G_f
    if np.degrees(np.arccos(np.clip((np.trace(F_s.T @ F_f) - 1) / 2, -1, 1))) > 0.5:
        return OneGraspResult(None, "the grasp's relative pose differs between start and goal", "start")
    for R, G, where in ((R_s, G_s, "start"), (R_f, G_f, "goal")):
        t_ok, c_ok, w_ok = held_ok(ctx, gf, R[None], G[None], lim)
        if not bool(gf.free_at(np.degrees(gf.angle(R.T @ G)))):
            return OneGraspResult(None, f"the {where} gripper angle collides with the object", where)
        if not t_ok[0]:
            return OneGraspResult(None, f"the {where} state exceeds the tilt limit", where)
        if not c_ok[0] or not w_ok[0]:
            return OneGraspResult(
                None,
                f"the {where} state puts the gripper into the table or out of the workspace",
                where,
            )
    G_path = _air_path(G_s, G_f)
    R_path = G_path @ F_s.T
    return OneGraspResult(
        Motion(R_path, G_path, np.full(len(G_path), _CARRY, dtype=np.uint8)),
        gripper_rotation_deg=float(np.degrees(_path_angle(G_path))),
    )


def _path_angle(G: np.ndarray) -> float:
    rel = np.einsum("nji,njk->nik", G[:-1], G[1:])
    return float(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)).sum())


def _air_path(G_s: np.ndarray, G_f: np.ndarray, *, step: float = _DEG) -> np.ndarray:
    from ..geometry.rotations import rotation_between_vectors

    z_s, z_f = G_s[:, 2], G_f[:, 2]
    A = rotation_between_vectors(z_s, z_f)  # turns z_s onto z_f along the great circle
    c = np.clip(z_s @ z_f, -1, 1)
    alpha = float(np.arccos(c))
    G_mid = A @ G_s  # z equals z_f; x, y differ from G_f by a spin about z_f
    spin = G_mid.T @ G_f
    gamma = float(np.arctan2(spin[1, 0], spin[0, 0]))
    n = max(1, int(np.ceil((alpha + abs(gamma)) / step - 1e-9)))
    t = np.linspace(0.0, 1.0, n + 1)
    if alpha > 1e-12:
        axis = np.cross(z_s, z_f)
        axis = axis / np.linalg.norm(axis)
        Ra = matrix_from_axis_angle(axis, t * alpha)
    else:
        Ra = np.tile(np.eye(3), (n + 1, 1, 1))
    G = Ra @ G_s
    # The spin about each step's own approach axis z_t (Rodrigues, all steps at once).
    z_t = G[:, :, 2] / np.linalg.norm(G[:, :, 2], axis=1, keepdims=True)
    K = np.zeros((n + 1, 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -z_t[:, 2], z_t[:, 1], -z_t[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = z_t[:, 2], -z_t[:, 1], z_t[:, 0]
    a = (gamma * t)[:, None, None]
    spin_k = np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)
    out = spin_k @ G
    out[-1] = G_f
    return out
