"""Rotations: unit quaternions ``[w, x, y, z]`` (scalar first) and 3x3 matrices.

One convention, stated once: quaternions are scalar first, as in the plan file
format, and a pose maps body points into the world, ``p_world = R p_body + t``.
scipy uses ``[x, y, z, w]``; conversions to and from it happen only here.

The product rule is Hamilton's: ``quaternion_multiply(q_a, q_b)`` is the
rotation ``R(q_a) @ R(q_b)`` (first ``q_b``, then ``q_a``).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "check_quaternion",
    "cross3",
    "matrix_from_axis_angle",
    "matrix_from_quaternion",
    "perpendicular",
    "quaternion_angle",
    "quaternion_from_matrix",
    "quaternion_multiply",
    "quaternion_slerp",
    "rotation_between_vectors",
    "transform_from_pose",
    "unit",
]


def unit(v: np.ndarray, *, axis: int = -1) -> np.ndarray:
    """Normalise vectors along ``axis``.

    Parameters
    ----------
    v : (..., 3) float
        Vectors; zero vectors are returned unchanged (no division by zero).
    """
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v, axis=axis, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def check_quaternion(q_wxyz: np.ndarray, *, name: str = "quaternion") -> np.ndarray:
    """Validate and normalise a ``[w, x, y, z]`` quaternion.

    Parameters
    ----------
    q_wxyz : (4,) float
        Quaternion, scalar first; any non-zero norm is accepted and removed.

    Returns
    -------
    (4,) float
        Unit quaternion.

    Raises
    ------
    ValueError
        If the input has the wrong shape, is not finite or has zero norm.
    """
    q = np.asarray(q_wxyz, dtype=float)
    if q.shape != (4,):
        raise ValueError(f"{name} must have 4 components [w, x, y, z], got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{name} has non-finite components: {q.tolist()}")
    n = np.linalg.norm(q)
    if n < 1e-9:
        raise ValueError(f"{name} has zero norm")
    return q / n


def matrix_from_quaternion(q_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrix of ``[w, x, y, z]`` quaternions.

    Parameters
    ----------
    q_wxyz : (4,) or (n, 4) float

    Returns
    -------
    (3, 3) or (n, 3, 3) float
    """
    q = np.asarray(q_wxyz, dtype=float)
    if q.shape == (4,):  # one quaternion: the same arithmetic on Python floats, faster
        return _matrix_from_one_quaternion(*q.tolist())
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    R = np.stack(
        [
            np.stack([1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)], axis=-1),
            np.stack([2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)], axis=-1),
            np.stack([2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)], axis=-1),
        ],
        axis=-2,
    )
    return R


def _matrix_from_one_quaternion(w: float, x: float, y: float, z: float) -> np.ndarray:
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    return np.array(
        [
            [1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)],
            [2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)],
            [2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)],
        ]
    )


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two ``(3,)`` vectors, the same arithmetic without its overhead."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def quaternion_from_matrix(R: np.ndarray) -> np.ndarray:
    """``[w, x, y, z]`` quaternion of rotation matrices, with ``w >= 0``.

    Parameters
    ----------
    R : (3, 3) or (n, 3, 3) float

    Returns
    -------
    (4,) or (n, 4) float
    """
    R = np.asarray(R, dtype=float)
    single = R.ndim == 2
    M = R.reshape(-1, 3, 3)
    # Shepperd's method, vectorised: take the largest of 4w^2, 4x^2, 4y^2, 4z^2 to
    # divide by, so the result is accurate for every rotation. The input is
    # assumed orthonormal (scipy's from_matrix would re-orthonormalise, slowly).
    m00, m11, m22 = M[:, 0, 0], M[:, 1, 1], M[:, 2, 2]
    cand = np.stack(
        [1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], axis=1
    )
    k = np.argmax(cand, axis=1)
    r = np.sqrt(np.maximum(cand[np.arange(len(M)), k], 1e-300))
    q = np.empty((len(M), 4))
    a = M
    # w largest
    s = 0.5 / r
    qw = np.stack(
        [
            0.5 * r,
            (a[:, 2, 1] - a[:, 1, 2]) * s,
            (a[:, 0, 2] - a[:, 2, 0]) * s,
            (a[:, 1, 0] - a[:, 0, 1]) * s,
        ],
        axis=1,
    )
    qx = np.stack(
        [
            (a[:, 2, 1] - a[:, 1, 2]) * s,
            0.5 * r,
            (a[:, 0, 1] + a[:, 1, 0]) * s,
            (a[:, 0, 2] + a[:, 2, 0]) * s,
        ],
        axis=1,
    )
    qy = np.stack(
        [
            (a[:, 0, 2] - a[:, 2, 0]) * s,
            (a[:, 0, 1] + a[:, 1, 0]) * s,
            0.5 * r,
            (a[:, 1, 2] + a[:, 2, 1]) * s,
        ],
        axis=1,
    )
    qz = np.stack(
        [
            (a[:, 1, 0] - a[:, 0, 1]) * s,
            (a[:, 0, 2] + a[:, 2, 0]) * s,
            (a[:, 1, 2] + a[:, 2, 1]) * s,
            0.5 * r,
        ],
        axis=1,
    )
    q = np.choose(k[:, None], [qw, qx, qy, qz])
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    # q and -q are the same rotation; pick the hemisphere w >= 0 for stable output.
    q = np.where(q[:, :1] < 0, -q, q)
    return q[0] if single else q.reshape((*R.shape[:-2], 4))


def quaternion_multiply(q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    """Hamilton product ``q_a * q_b`` of ``[w, x, y, z]`` quaternions."""
    aw, ax, ay, az = np.moveaxis(np.asarray(q_a, dtype=float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(q_b, dtype=float), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quaternion_angle(q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    """Angle in radians of the rotation between two quaternions (q ~ -q)."""
    d = np.abs(np.sum(np.asarray(q_a) * np.asarray(q_b), axis=-1))
    return 2.0 * np.arccos(np.clip(d, -1.0, 1.0))


def quaternion_slerp(q_a: np.ndarray, q_b: np.ndarray, s) -> np.ndarray:
    """Spherical interpolation from ``q_a`` (s = 0) to ``q_b`` (s = 1), shortest way.

    Parameters
    ----------
    q_a, q_b : (4,) float
        Unit ``[w, x, y, z]`` quaternions.
    s : float or (n,) float
        Interpolation parameters in [0, 1].

    Returns
    -------
    (4,) or (n, 4) float
        Unit quaternions.
    """
    a = np.asarray(q_a, dtype=float)
    b = np.asarray(q_b, dtype=float)
    u = np.asarray(s, dtype=float)
    if a @ b < 0.0:
        b = -b
    theta = float(np.arccos(np.clip(a @ b, -1.0, 1.0)))
    uu = u[..., None]
    if theta < 1e-6:  # nearly equal: linear interpolation is exact to rounding
        q = a + uu * (b - a)
    else:
        q = (np.sin((1.0 - uu) * theta) * a + np.sin(uu * theta) * b) / np.sin(theta)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def matrix_from_axis_angle(axis: np.ndarray, angle: float | np.ndarray) -> np.ndarray:
    """Rotation matrices about one unit axis by one or many angles (Rodrigues).

    Parameters
    ----------
    axis : (3,) float
        Rotation axis (normalised here).
    angle : float or (n,) float
        Angles in radians.

    Returns
    -------
    (3, 3) or (n, 3, 3) float
    """
    k = unit(axis)
    a = np.asarray(angle, dtype=float)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    s = np.sin(a)[..., None, None]
    c = np.cos(a)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def rotation_between_vectors(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector ``a`` to unit vector ``b``.

    Parameters
    ----------
    a, b : (3,) float

    Returns
    -------
    (3, 3) float
        ``R`` with ``R @ a == b``. For opposite vectors the half turn is about
        an axis perpendicular to ``a`` chosen deterministically.
    """
    a = unit(a)
    b = unit(b)
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        return matrix_from_axis_angle(perpendicular(a), np.pi)
    return matrix_from_axis_angle(v / s, np.arctan2(s, c))


def perpendicular(a: np.ndarray) -> np.ndarray:
    """A deterministic unit vector perpendicular to unit vector ``a`` (3,)."""
    a = unit(a)
    e = np.zeros(3)
    e[int(np.argmin(np.abs(a)))] = 1.0
    return unit(e - np.dot(e, a) * a)


def transform_from_pose(pos: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    """The ``(..., 4, 4)`` homogeneous transform of poses: position ``(..., 3)`` and ``[w, x, y, z]``
    quaternion ``(..., 4)`` (``p_world = R p_body + pos``)."""
    pos = np.asarray(pos, dtype=float)
    R = matrix_from_quaternion(np.asarray(quat_wxyz, dtype=float))
    T = np.zeros((*R.shape[:-2], 4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = pos
    T[..., 3, 3] = 1.0
    return T
