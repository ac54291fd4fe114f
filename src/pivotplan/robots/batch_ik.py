"""Numerical inverse kinematics of many poses at once (reach maps, the arm-aware planner).

The same damped least squares as :mod:`pivotplan.robots.numeric_ik` (Levenberg-Marquardt
damping ``lambda = e^T e / 2 + bias``, steps clamped into the joint limits, a redundant
arm's spare motion pulled towards the seed in the Jacobian's null space), run as one
NumPy computation over a batch of targets: every iteration does the forward kinematics,
the Jacobians and the ``n x n`` solves of all unfinished targets together. It has no
restarts, so it answers "is there a solution near this seed?", which
is what a path (each sample seeded by the one before) and a reach map swept in small
steps ask. A target it does not reach may still be reachable from another seed: callers
that need the general answer use :func:`pivotplan.robots.ik.solve_ik`.

About 4 us per target and iteration for the Panda (batches of 1,000 or more, one core);
a target 5 degrees from its seed converges in 3-5 iterations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arms import Arm
from .kinematics import _jacobian_from_frames, dh_terms, link_frames, pose_error

__all__ = ["BatchIKResult", "numeric_ik_batch", "track_poses", "warm_up_tracker"]

#: Iterations without a 0.1 % drop of a target's squared error that end its search.
_PATIENCE = 8


@dataclass(frozen=True, eq=False)
class BatchIKResult:
    """Joint vectors of a batch of targets.

    Attributes
    ----------
    q : (N, n) float
        The last iterate per target (a solution where ``ok``), within the joint limits.
    ok : (N,) bool
        Converged within the tolerances.
    iterations : int
        Iterations run (the batch stops when every target has converged).
    """

    q: np.ndarray
    ok: np.ndarray
    iterations: int


def numeric_ik_batch(
    arm: Arm,
    T_base_flange: np.ndarray,
    q_seed: np.ndarray,
    *,
    max_iterations: int = 40,
    position_tol: float = 1e-5,
    rotation_tol: float = 1e-4,
    max_step: float = 0.3,
    null_gain: float = 0.1,
    damping_bias: float = 1e-6,
) -> BatchIKResult:
    """Joint vectors putting the flange at each target, found from each seed.

    Parameters
    ----------
    arm : Arm
    T_base_flange : (N, 4, 4) float
        Target flange poses, base frame.
    q_seed : (N, n) or (n,) float
        Where each search starts (clamped into the limits).
    max_iterations : int
        Iteration cap.
    position_tol, rotation_tol : float
        Largest flange errors of a solution, metres and radians.
    max_step : float
        Largest change of any joint of a target in one iteration, radians.
    null_gain : float
        Fraction of the distance to the seed removed per iteration in the null space of
        a redundant arm (0 turns it off).
    damping_bias : float
        The constant part of the damping.

    Returns
    -------
    BatchIKResult
    """
    T = np.asarray(T_base_flange, dtype=float).reshape(-1, 4, 4)
    N, n = len(T), arm.n_joints
    seed = np.clip(np.broadcast_to(np.asarray(q_seed, dtype=float), (N, n)), arm.q_min, arm.q_max)
    q = seed.copy()
    ok = np.zeros(N, dtype=bool)
    todo = np.arange(N)
    eye = np.eye(n)
    redundant = n > 6 and null_gain > 0
    best = np.full(N, np.inf)  # smallest squared error so far, and iterations since
    stalled = np.zeros(N, dtype=np.int64)
    it = 0
    for it in range(1, max_iterations + 1):
        frames = link_frames(arm, q[todo])
        flange = frames[:, -1] @ arm.T_last_flange
        e = pose_error(T[todo], flange)  # (m, 6)
        done = (np.linalg.norm(e[:, :3], axis=1) <= position_tol) & (
            np.linalg.norm(e[:, 3:], axis=1) <= rotation_tol
        )
        ok[todo[done]] = True
        # Stop a target whose error has not dropped by 0.1 % in _PATIENCE iterations: a
        # local minimum (out of reach, or held by a limit) that more steps will not leave.
        err = np.einsum("mi,mi->m", e, e)
        better = err < best[todo] * (1.0 - 1e-3)
        best[todo] = np.where(better, err, best[todo])
        stalled[todo] = np.where(better, 0, stalled[todo] + 1)
        keep = ~done & (stalled[todo] < _PATIENCE)
        todo, e, frames, err = todo[keep], e[keep], frames[keep], err[keep]
        if not len(todo):
            it -= 1
            break
        J = _jacobian_from_frames(arm, frames)  # (m, 6, n)
        lam = 0.5 * err + damping_bias
        qt = q[todo]
        free = np.ones((len(todo), n), dtype=bool)
        # Active set: a joint at a limit that the step pushes further out is held there
        # and the others solve the task without it (plain clamping would throw the step
        # away and stall), as in numeric_ik.
        for _ in range(3):
            Jf = J * free[:, None, :]
            Jt = np.swapaxes(Jf, 1, 2)
            dq = np.linalg.solve(Jt @ Jf + lam[:, None, None] * eye, (Jt @ e[:, :, None]))[:, :, 0]
            if redundant:
                P = eye - Jt @ np.linalg.solve(Jf @ Jt + 1e-8 * np.eye(6), Jf)  # null-space projector
                dq += np.einsum("mij,mj->mi", P, null_gain * (seed[todo] - qt) * free)
            blocked = free & (((qt <= arm.q_min + 1e-9) & (dq < 0)) | ((qt >= arm.q_max - 1e-9) & (dq > 0)))
            if not blocked.any():
                break
            free &= ~blocked
        step = np.abs(dq).max(axis=1)
        dq *= np.minimum(1.0, max_step / np.maximum(step, 1e-300))[:, None]
        q[todo] = np.clip(q[todo] + dq, arm.q_min, arm.q_max)
    return BatchIKResult(q, ok, it)


def track_poses(
    arm: Arm,
    T_base_flange: np.ndarray,
    q_start: np.ndarray,
    *,
    jump: float,
    max_iterations: int = 40,
    position_tol: float = 1e-6,
    rotation_tol: float = 1e-5,
    max_step: float = 0.3,
) -> tuple[np.ndarray, int, bool]:
    """Follow flange poses ``(m, 4, 4)`` from ``q_start (n,)``, each solved from the one
    before, in compiled code (:mod:`._track_kernel`).

    Returns
    -------
    q : (k, n) float
        The solutions of the first ``k`` poses (``k == m`` when all were reached).
    reached : int
        ``k``.
    jumped : bool
        The stop was a joint jumping more than ``jump`` (else no convergence).
    """
    from ._track_kernel import track_path

    # Writable contiguous float64 copies and plain scalars: one compiled signature (and one
    # cache entry) for every caller.
    K0, Kc, Ks = (np.array(K, dtype=np.float64) for K in dh_terms(arm))
    T = np.array(np.asarray(T_base_flange, dtype=float).reshape(-1, 4, 4), dtype=np.float64)
    q0 = np.array(np.clip(np.asarray(q_start, dtype=float).reshape(arm.n_joints), arm.q_min, arm.q_max))
    arrays = [
        np.array(a, dtype=np.float64) for a in (arm.dh_theta_offset, arm.T_last_flange, arm.q_min, arm.q_max)
    ]
    offset, T_last, q_min, q_max = arrays
    q, reached, jumped = track_path(
        K0, Kc, Ks, offset, T_last, bool(arm.dh_convention == "standard"), q_min, q_max, T, q0,
        int(max_iterations), float(position_tol), float(rotation_tol), float(max_step), float(jump), 1e-6,
    )  # fmt: skip
    return q[:reached], int(reached), bool(jumped)


_WARM = False


def warm_up_tracker(notice=None) -> None:
    """Load (or compile) the tracker's kernel once. ``notice()`` is called if that takes more
    than a second: numba compiles it on a fresh install (about 11 s; later runs load it from
    numba's cache in well under a second), so a command line can say so instead of going
    silent."""
    global _WARM
    if _WARM:
        return
    from .._slow import notice_if_slow
    from .arms import PANDA

    with notice_if_slow(notice):
        track_poses(PANDA, np.eye(4)[None], PANDA.q_home, jump=1.0, max_iterations=1)
    _WARM = True
