"""Quasi-static mechanics of pivoting on the table (Sec. IV-A) and its robust form (IV-C).

Pivoting is analysed in the plane perpendicular to the grasp axis n. In that
plane ``x`` is the horizontal direction ``x_p = unit(n x Z)`` and ``y`` the
projection of the world vertical, ``y_p = unit(Z - (Z.n) n)``; gravity acts along
``-y`` scaled by ``s = |n x Z|`` (1 for a horizontal axis). Points are O (contact
with the table), C (centre of mass) and Q (the grasp axis, a point in the plane).

* Theorem 1 (condition (3)): pivoting is stable when ``(Q_x - C_x)(Q_x - O_x) > 0``,
  i.e. Q is not between O and C along x.
* Theorem 2: under (3) the contact can slide when Q lies outside the friction cone
  at O; inside it, O can only move towards Q.
* Theorem 3: with a simplified hull P^ at Hausdorff distance d_H, the real contact
  lies within d_H of the bottom of P^ (see :func:`contact_sets` for the exact set we
  use). Every condition on O is checked against that whole set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry.rotations import cross3

__all__ = [
    "CONTACT_TIE_FRACTION",
    "ContactSet",
    "PivotPlane",
    "absorbs_height_error",
    "contact_sets",
    "hull_edges",
    "jam_vectors",
    "pivot_plane",
    "slide_allowed",
    "stable_pivot",
]

_Z = np.array([0.0, 0.0, 1.0])

# Points within this share of the object's diagonal of the lowest one touch the table
# too (a face or an edge resting on it). The floating-point heights of a face's corners
# differ by rounding, so without a band a face on the table reads as one vertex, and a
# face straddling the grasp axis passes condition (3). The checker counts points within
# 1e-6 D as touching; the planner's band is ten times wider, so whatever the checker
# sees on the table the planner has already tested.
CONTACT_TIE_FRACTION = 1e-5


@dataclass(frozen=True)
class PivotPlane:
    """Frame of the pivoting plane for a grasp axis (world frame).

    Attributes
    ----------
    x : (3,) float
        Horizontal in-plane direction ``unit(n x Z)``.
    y : (3,) float
        In-plane up direction ``unit(Z - (Z.n) n)``.
    s : float
        ``|n x Z|``: the share of gravity acting in the plane (0 for a vertical axis).
    """

    x: np.ndarray
    y: np.ndarray
    s: float


def pivot_plane(axis_world: np.ndarray) -> PivotPlane:
    """The pivoting plane of a unit grasp axis ``(3,)`` in the world."""
    n = np.asarray(axis_world, dtype=float)
    c = cross3(n, _Z)
    s = math.sqrt(c.dot(c))  # np.linalg.norm's arithmetic, without its overhead
    if s < 1e-9:
        return PivotPlane(np.array([1.0, 0, 0]), np.array([0.0, 1.0, 0]), 0.0)
    y = _Z - (_Z @ n) * n
    return PivotPlane(c / s, y / math.sqrt(y.dot(y)), s)


@dataclass(frozen=True, eq=False)
class ContactSet:
    """Where the object may touch the table, in pivot-plane coordinates, per pose.

    Attributes
    ----------
    x_lo, x_hi : (k,) float
        Range of the contact's x coordinate.
    y_lo, y_hi : (k,) float
        Range of the contact's in-plane y (for the friction tests); ``y_hi``
        defaults to ``y_lo``.
    """

    x_lo: np.ndarray
    x_hi: np.ndarray
    y_lo: np.ndarray
    y_hi: np.ndarray | None = None


def contact_sets(
    vertices_world: np.ndarray,
    plane: PivotPlane,
    hausdorff: float,
    *,
    edges: np.ndarray | None = None,
    robust: bool = True,
    tie: float = 0.0,
) -> ContactSet:
    """Possible contacts of the real object with the table, for many poses (Theorem 3).

    The real lowest point e lies within d_H of some point p of P^ (the polytope, not
    only its vertices), and since P^ lies inside P, ``p_z <= e_z + d_H <= a + d_H`` with
    a the lowest height of P^. So e lies in the slice of P^ below ``a + d_H``, grown by
    d_H. The slice's extent comes from the vertices below that level and the points
    where the edges of P^ cross it. (The paper's set, balls about the vertices within
    2 d_H of the bottom, can miss a contact near the middle of a facet of P^.)

    Parameters
    ----------
    vertices_world : (k, v, 3) float
        Vertices of the simplified hull P^ for k object rotations (world frame,
        any common translation).
    plane : PivotPlane
    hausdorff : float
        d_H between P and P^, metres.
    edges : (e, 2) int, optional
        Edges of P^ (vertex index pairs); needed when ``robust``.
    robust : bool
        False uses the lowest vertices of P^ only (within ``tie``), the non-robust
        planner of the paper, for comparison.
    tie : float
        Height band, metres, within which points count as touching the table as well
        as the lowest one (``CONTACT_TIE_FRACTION`` of the object's diagonal in the
        planner): a face or an edge on the table is all contact, whatever rounding
        says about which of its corners is lowest.
    """
    z = vertices_world[..., 2]
    a = z.min(axis=1, keepdims=True)
    px = vertices_world @ plane.x
    py = vertices_world @ plane.y
    if not robust or edges is None or len(edges) == 0:
        band = (hausdorff if robust else 0.0) + max(tie, 0.0) + 1e-12 * (1.0 + np.abs(a))
        low = z <= a + band
        r = hausdorff if robust else 0.0
        x_lo = np.where(low, px, np.inf).min(axis=1) - r
        x_hi = np.where(low, px, -np.inf).max(axis=1) + r
        y_lo = np.where(low, py, np.inf).min(axis=1) - r
        y_hi = np.where(low, py, -np.inf).max(axis=1) + r
        return ContactSet(x_lo, x_hi, y_lo, y_hi)
    level = a + hausdorff + max(tie, 0.0)
    low = z <= level
    x_lo = np.where(low, px, np.inf).min(axis=1)
    x_hi = np.where(low, px, -np.inf).max(axis=1)
    y_lo = np.where(low, py, np.inf).min(axis=1)
    y_hi = np.where(low, py, -np.inf).max(axis=1)
    i, j = edges[:, 0], edges[:, 1]
    zi, zj = z[:, i], z[:, j]
    cross = (zi <= level) != (zj <= level)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.clip((level - zi) / (zj - zi), 0.0, 1.0)
    cx = px[:, i] + f * (px[:, j] - px[:, i])
    cy = py[:, i] + f * (py[:, j] - py[:, i])
    x_lo = np.minimum(x_lo, np.where(cross, cx, np.inf).min(axis=1)) - hausdorff
    x_hi = np.maximum(x_hi, np.where(cross, cx, -np.inf).max(axis=1)) + hausdorff
    y_lo = np.minimum(y_lo, np.where(cross, cy, np.inf).min(axis=1)) - hausdorff
    y_hi = np.maximum(y_hi, np.where(cross, cy, -np.inf).max(axis=1)) + hausdorff
    return ContactSet(x_lo, x_hi, y_lo, y_hi)


def hull_edges(faces: np.ndarray) -> np.ndarray:
    """Unique edges ``(e, 2)`` of a triangle mesh ``faces (f, 3)``."""
    e = np.sort(np.vstack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0)


def absorbs_height_error(lever, height, dz_plane: float, max_turn_deg: float):
    """Whether a pivot absorbs an error of the axis height within a small turn.

    While pivoting, the object's angle is set by the height of the grasp axis Q over
    the table. Raising Q by dz (``dz_plane = dz / s`` in the pivot plane, s = |axis x
    Z|) turns the object about Q until its contact O is back on the table. With O at
    horizontal distance L from Q and h below it, turning by t towards the vertical
    lowers O by ``L sin t - h (1 - cos t)``. That grows until O is right under Q
    (``t = atan(L / h)``, a drop of ``|O - Q| - h``, about ``L^2 / 2h``) and falls
    after: a larger dz carries O under the axis and the object swings over. So the
    error is absorbed within ``max_turn_deg`` when the drop at
    ``min(max_turn, atan(L / h))`` reaches dz. For small turns this is the familiar
    ``t = dz / L``. (Lowering Q raises O, which is never harder.)

    Parameters
    ----------
    lever, height : (k,) float
        L and h, metres (L > 0; h >= 0).
    dz_plane : float
        The height error in the pivot plane, metres.
    max_turn_deg : float
        Largest object-angle error accepted while pivoting, degrees.

    Returns
    -------
    (k,) bool
    """
    L = np.asarray(lever, dtype=float)
    h = np.maximum(np.asarray(height, dtype=float), 0.0)
    t = np.minimum(np.radians(max_turn_deg), np.arctan2(L, h))
    return L * np.sin(t) - h * (1.0 - np.cos(t)) >= dz_plane


def stable_pivot(
    q_x: np.ndarray,
    c_x: np.ndarray,
    contacts: ContactSet,
    *,
    com_margin: float = 0.0,
    grasp_margin: float = 0.0,
    lever_margin: float = 0.0,
    max_normal_force: float = np.inf,
    q_y: np.ndarray | None = None,
    height_error: float = 0.0,
    max_turn_deg: float = 5.0,
) -> np.ndarray:
    """Condition (3) for every possible contact, centre of mass and grasp point.

    Parameters
    ----------
    q_x, c_x : (k,) float
        x of the grasp axis and of the centre of mass in the pivot plane.
    contacts : ContactSet
    com_margin, grasp_margin : float
        Uncertainty radii of the centre of mass and the grasp position, metres.
    lever_margin : float
        Smallest horizontal distance between the grasp axis and any contact, metres.
    max_normal_force : float
        Largest table normal force, in object weights. With the hinge free about the
        axis, moments about it give ``N = W |Q_x - C_x| / |Q_x - O_x|`` (for any axis
        tilt: gravity and the normal force are both vertical), which grows without
        bound as the contact nears the axis; the gripper must push the object down by
        ``N - W`` through its pinch. Required for the worst contact, centre of mass
        and grasp point.
    q_y : (k,) float, optional
        In-plane height of the grasp axis (needed with ``height_error``).
    height_error : float
        Error of the axis height over the table, in the pivot plane, metres: it must
        be absorbed within ``max_turn_deg`` (:func:`absorbs_height_error`) with the
        nearest contact and the highest axis the sets allow. This is the test of a
        state where a pivot ends; the grid search (``_gridsearch.grid_search``) also
        lets a pivot pass through states that absorb it within the larger
        ``pivot_swing_deg`` when every state within that swing is stable.
    max_turn_deg : float

    Returns
    -------
    (k,) bool
        True where Q lies strictly on one side of both O and C, for all O, C, Q in
        their sets, at least ``lever_margin`` from every O, and with the normal force
        within bounds: ``Q_x > max(C_x, O_x + lever)`` or ``Q_x < min(C_x, O_x - lever)``.
    """
    k = float(max_normal_force)
    lever_r = (q_x - grasp_margin) - contacts.x_hi  # worst lever, Q right of every O
    arm_r = (q_x + grasp_margin) - (c_x - com_margin)  # worst gravity arm
    lever_l = contacts.x_lo - (q_x + grasp_margin)
    arm_l = (c_x + com_margin) - (q_x - grasp_margin)
    right = (q_x - grasp_margin > c_x + com_margin) & (lever_r > lever_margin)
    left = (q_x + grasp_margin < c_x - com_margin) & (lever_l > lever_margin)
    if np.isfinite(k):
        right &= lever_r * k >= arm_r
        left &= lever_l * k >= arm_l
    if height_error > 0.0:
        assert q_y is not None, "q_y is needed with height_error"
        h = (q_y + grasp_margin) - contacts.y_lo
        right &= absorbs_height_error(np.maximum(lever_r, 0.0), h, height_error, max_turn_deg)
        left &= absorbs_height_error(np.maximum(lever_l, 0.0), h, height_error, max_turn_deg)
    return right | left


def jam_vectors(q_x: np.ndarray, q_y: np.ndarray, contacts: ContactSet, plane: PivotPlane, axis: np.ndarray):
    """Moment directions ``n = a x (O - Q)`` at the four corners of each contact set.

    Theorem 2 in 3D. With the hinge at Q free about the grasp axis a, only the
    table force's moment about a, ``f . n``, must balance gravity's. Under condition
    (3) a normal force alone does it (``N n_z > 0``), so sticking is always possible;
    sliding in the horizontal direction v brings friction ``-mu N v`` and needs
    ``N (n_z - mu v.n)`` of the same sign, i.e. ``(n_z - mu v.n) / n_z > 0``. Where
    this fails the contact jams: the gripper would press the object into the table.
    For a horizontal axis this is the paper's Theorem 2 (with Q inside the friction
    cone, O may only slide towards Q). The four corners bound the contact set, and
    both tests are linear in O, so they hold for the whole set if they hold there.

    Parameters
    ----------
    q_x, q_y : (k,) float
        Grasp point in pivot-plane coordinates.
    contacts : ContactSet
    plane : PivotPlane
    axis : (3,) float
        Unit grasp axis in the world (the plane's normal).

    Returns
    -------
    (k, 4, 3) float
    """
    y_hi = contacts.y_lo if contacts.y_hi is None else contacts.y_hi
    xs = np.stack([contacts.x_lo, contacts.x_hi, contacts.x_lo, contacts.x_hi], axis=1) - q_x[:, None]
    ys = np.stack([contacts.y_lo, contacts.y_lo, y_hi, y_hi], axis=1) - q_y[:, None]
    d = xs[..., None] * plane.x + ys[..., None] * plane.y
    return np.cross(np.asarray(axis, dtype=float), d)


def slide_allowed(
    jam: np.ndarray, v: np.ndarray, friction: float | tuple[float, float], min_ratio: float = 0.0
) -> np.ndarray:
    """Whether the contact may slide in horizontal direction ``v`` (see :func:`jam_vectors`).

    Parameters
    ----------
    jam : (k, c, 3) float
    v : (k, 2) or (2,) float
        Horizontal sliding direction of the contact (normalised here).
    friction : float or (lo, hi)
        The friction coefficient, or the interval it is known within: the ratio is
        linear in mu, so it holds for the interval if it holds at both ends.
    min_ratio : float
        Required ``(n_z - mu v.n) / n_z``: the normal force while sliding is at most
        ``1 / min_ratio`` times the static one.

    Returns
    -------
    (k,) bool
    """
    v = np.broadcast_to(np.asarray(v, dtype=float), (jam.shape[0], 2))
    v = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-300)
    nz = jam[..., 2]
    vn = jam[..., 0] * v[:, None, 0] + jam[..., 1] * v[:, None, 1]
    ok = np.ones(jam.shape[0], dtype=bool)
    for mu in np.atleast_1d(np.asarray(friction, dtype=float)):
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(nz != 0.0, (nz - mu * vn) / nz, -np.inf)
        ok &= np.all(ratio >= max(min_ratio, 1e-12), axis=1)
    return ok
