"""Compiled path tracking for numerical arms: damped least squares pose after pose.

One call follows a whole path of flange poses from a start configuration, each pose
solved from the solution at the one before, as :mod:`pivotplan.robots.numeric_ik` does
for one pose (Levenberg-Marquardt damping ``lambda = e^T e / 2 + bias``, steps clamped
into the joint limits, a joint at a limit held there while the others solve the task),
without restarts and without the null-space pull (a path's next pose is a few degrees
away: the damped step from the previous solution stays on its branch). It stops at the
first pose that does not converge or whose solution jumps by more than ``jump`` in a
joint. About 2-5 us per pose for the Panda, against about 1.5 ms per pose for the NumPy
batch, whose per-call overhead dominates on one candidate.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _chain(K0, Kc, Ks, offset, T_last, standard, q, frames):
    """Fill ``frames (n + 1, 4, 4)`` with the DH frames at ``q``; return the flange pose."""
    n = q.shape[0]
    frames[0] = np.eye(4)
    for i in range(n):
        th = q[i] + offset[i]
        A = K0[i] + math.cos(th) * Kc[i] + math.sin(th) * Ks[i]
        frames[i + 1] = frames[i] @ A
    return frames[n] @ T_last


@numba.njit(cache=True)
def _error(T_target, T, e):
    """Pose error ``e (6,)``: position and rotation vector of ``R_target R^T``."""
    for k in range(3):
        e[k] = T_target[k, 3] - T[k, 3]
    R = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            R[a, b] = T_target[a, 0] * T[b, 0] + T_target[a, 1] * T[b, 1] + T_target[a, 2] * T[b, 2]
    vx = 0.5 * (R[2, 1] - R[1, 2])
    vy = 0.5 * (R[0, 2] - R[2, 0])
    vz = 0.5 * (R[1, 0] - R[0, 1])
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    angle = math.atan2(s, c)
    k = angle / s if s > 1e-12 else 1.0
    e[3], e[4], e[5] = k * vx, k * vy, k * vz


@numba.njit(cache=True)
def track_path(
    K0, Kc, Ks, offset, T_last, standard, q_min, q_max, T_targets, q_start,
    max_iterations, position_tol, rotation_tol, max_step, jump, damping_bias,
):  # fmt: skip
    """Follow ``T_targets (m, 4, 4)`` from ``q_start (n,)``.

    Returns
    -------
    q : (m, n) float
        Solutions of the poses reached (rows after ``reached`` are undefined).
    reached : int
        How many poses were reached in order (``m`` when all).
    jumped : bool
        Whether the stop was a jump (else the pose did not converge).
    """
    n = q_start.shape[0]
    m = T_targets.shape[0]
    out = np.empty((m, n))
    frames = np.empty((n + 1, 4, 4))
    J = np.empty((6, n))
    e = np.empty(6)
    q_prev = q_start.copy()
    for i in range(m):
        q = q_prev.copy()
        ok = False
        for _ in range(max_iterations):
            T = _chain(K0, Kc, Ks, offset, T_last, standard, q, frames)
            _error(T_targets[i], T, e)
            ep = math.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2)
            er = math.sqrt(e[3] ** 2 + e[4] ** 2 + e[5] ** 2)
            if ep <= position_tol and er <= rotation_tol:
                ok = True
                break
            # Geometric Jacobian: joint j turns about z of frame j (standard) or j + 1.
            for j in range(n):
                F = frames[j] if standard else frames[j + 1]
                zx, zy, zz = F[0, 2], F[1, 2], F[2, 2]
                rx, ry, rz = T[0, 3] - F[0, 3], T[1, 3] - F[1, 3], T[2, 3] - F[2, 3]
                J[0, j] = zy * rz - zz * ry
                J[1, j] = zz * rx - zx * rz
                J[2, j] = zx * ry - zy * rx
                J[3, j], J[4, j], J[5, j] = zx, zy, zz
            lam = 0.5 * (ep * ep + er * er) + damping_bias
            free = np.ones(n)
            dq = np.zeros(n)
            for _pass in range(3):
                Jf = J * free
                A = Jf.T @ Jf + lam * np.eye(n)
                dq = np.linalg.solve(A, Jf.T @ e)
                blocked = False
                for j in range(n):
                    if free[j] > 0 and (
                        (q[j] <= q_min[j] + 1e-9 and dq[j] < 0) or (q[j] >= q_max[j] - 1e-9 and dq[j] > 0)
                    ):
                        free[j] = 0.0
                        blocked = True
                if not blocked:
                    break
            big = 0.0
            for j in range(n):
                big = max(big, abs(dq[j]))
            scale = max_step / big if big > max_step else 1.0
            for j in range(n):
                q[j] = min(max(q[j] + scale * dq[j], q_min[j]), q_max[j])
        if not ok:
            return out, i, False
        for j in range(n):
            if abs(q[j] - q_prev[j]) > jump:
                return out, i, True
        out[i] = q
        q_prev = q
    return out, m, False
