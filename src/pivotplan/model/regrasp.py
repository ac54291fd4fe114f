"""Feasible grasps per placement (G_v) and the regrasp graph's connectivity (Algorithm 2).

For a placement ``v``, a grasp ``g`` and a gripper angle ``theta`` the gripper is
usable when it clears the object (the collision-free angle table), clears the
table, and is tilted less than the limit. The first two do not depend on the
tilt limit and are stored; the tilt of every configuration is stored too, so
that G_v and the connectivity for any tilt limit from 0 to 90 degrees are a
threshold away, with no geometry recomputed online.

Tilt is the angle between the gripper z axis (the approach direction) and the
world -z: 0 means the palm faces down. It does not change when the placed object
turns about the vertical, so one pose per placement suffices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._text import count
from ..geometry.rotations import matrix_from_quaternion
from .grasps import GraspSet
from .gripper import Gripper
from .placements import Placement

__all__ = ["RegraspGraph", "build_regrasp_graph", "gripper_table_clearance", "gripper_tilt"]


@dataclass(frozen=True, eq=False)
class RegraspGraph:
    """Placement-grasp-angle feasibility, answered for any tilt limit.

    Attributes
    ----------
    usable : (v, g, a) bool
        Gripper clear of the object and of the table, per placement, grasp and angle.
    tilt : (v, g, a) float32
        Gripper tilt, radians, per placement, grasp and angle.
    min_tilt : (v, g) float
        Smallest tilt over usable angles (``inf`` when none): grasp ``g`` is in
        G_v for every tilt limit at or above it.
    pair_min_tilt : (v, v, g) float
        For pick-and-place: smallest, over angles usable at both placements, of the
        larger of the two tilts (one firm grasp keeps its angle from one to the other).
    """

    usable: np.ndarray
    tilt: np.ndarray
    min_tilt: np.ndarray
    pair_min_tilt: np.ndarray

    def __repr__(self) -> str:
        v, g, a = self.usable.shape
        return f"RegraspGraph({count(v, 'placement')} x {count(g, 'grasp')} x {count(a, 'gripper angle')})"

    @property
    def n_placements(self) -> int:
        return self.usable.shape[0]

    def feasible_grasps(self, v: int, tilt_limit_rad: float) -> np.ndarray:
        """Grasps usable at placement ``v`` within ``tilt_limit_rad`` (radians), ``(k,)`` int."""
        return np.flatnonzero(self.min_tilt[v] <= tilt_limit_rad)

    def shared_grasps(self, v: int, w: int, tilt_limit_rad: float, *, same_angle: bool = False) -> np.ndarray:
        """Grasps linking placements ``v`` and ``w``, ``(k,)`` int.

        With ``same_angle`` (pick-and-place) one gripper angle must be usable at
        both; otherwise (pivoting) each placement may use its own angle.
        """
        if same_angle:
            return np.flatnonzero(self.pair_min_tilt[v, w] <= tilt_limit_rad)
        return np.flatnonzero((self.min_tilt[v] <= tilt_limit_rad) & (self.min_tilt[w] <= tilt_limit_rad))

    def restricted(self, allowed: np.ndarray) -> RegraspGraph:
        """The graph with only the configurations ``allowed (v, g, a)`` bool usable (an
        arm's reach: :func:`pivotplan.model.arm_reach.reachable_configurations`)."""
        allowed = np.asarray(allowed, dtype=bool)
        if allowed.shape != self.usable.shape:
            raise ValueError(f"allowed has shape {allowed.shape}; the graph's is {self.usable.shape}")
        return _graph(self.usable & allowed, self.tilt)

    def connectivity(self, tilt_limit_rad: float, *, same_angle: bool = False) -> np.ndarray:
        """Connectivity matrix M, ``(v, v)`` bool: placements sharing a grasp.

        The diagonal is False.
        """
        if same_angle:
            m = np.any(self.pair_min_tilt <= tilt_limit_rad, axis=2)
        else:
            ok = self.min_tilt <= tilt_limit_rad  # (v, g)
            m = (ok.astype(np.int32) @ ok.T.astype(np.int32)) > 0
        np.fill_diagonal(m, False)
        return m


def gripper_tilt(R_obj2world: np.ndarray, grasps: GraspSet, angles: np.ndarray) -> np.ndarray:
    """Tilt of the gripper for each grasp and angle when the object has this rotation.

    Parameters
    ----------
    R_obj2world : (3, 3) float
    grasps : GraspSet
    angles : (a,) float
        Gripper angles, radians.

    Returns
    -------
    (g, a) float
        Radians in [0, pi].
    """
    # z(theta) = cos(theta) ref + sin(theta) (axis x ref), in the object frame.
    up = R_obj2world[2]  # world z expressed in the object frame
    ref = grasps.reference @ up
    side = np.cross(grasps.axis, grasps.reference) @ up
    z_up = np.cos(angles)[None] * ref[:, None] + np.sin(angles)[None] * side[:, None]
    return np.arccos(np.clip(-z_up, -1.0, 1.0))


def gripper_table_clearance(
    R_obj2world: np.ndarray,
    height: float,
    grasps: GraspSet,
    gripper: Gripper,
    angles: np.ndarray,
) -> np.ndarray:
    """Height of the lowest gripper-box corner above the table, per grasp and angle.

    Parameters
    ----------
    R_obj2world : (3, 3) float
        Object rotation.
    height : float
        z of the object-frame origin in the world (object resting on z = 0).
    grasps : GraspSet
    gripper : Gripper
    angles : (a,) float

    Returns
    -------
    (g, a) float
        Metres; negative where a box goes into the table.
    """
    up = R_obj2world[2]
    # World up in the gripper frame of every grasp and angle, (g, a, 3): the gripper
    # axes are x = axis, z = cos(t) ref + sin(t) (axis x ref), y = z x x.
    x, r = np.asarray(grasps.axis), np.asarray(grasps.reference)
    s = np.cross(x, r)
    c_t, s_t = np.cos(angles)[None], np.sin(angles)[None]
    u_x = np.broadcast_to((x @ up)[:, None], (len(x), len(angles)))
    u_y = c_t * (np.cross(r, x) @ up)[:, None] + s_t * (np.cross(s, x) @ up)[:, None]
    u_z = c_t * (r @ up)[:, None] + s_t * (s @ up)[:, None]
    u = np.stack([u_x, u_y, u_z], axis=-1)
    boxes = [gripper.box_arrays(float(w)) for w in grasps.width]
    c = np.array([b[0] for b in boxes])  # (g, b, 3)
    h = np.array([b[1] for b in boxes])
    lowest = u @ c.transpose(0, 2, 1) - np.abs(u) @ h.transpose(0, 2, 1)  # (g, a, b)
    return height + (np.asarray(grasps.center) @ up)[:, None] + lowest.min(axis=2)


def build_regrasp_graph(
    placements: tuple[Placement, ...],
    grasps: GraspSet,
    collision_free: np.ndarray,
    gripper: Gripper,
    *,
    table_clearance: float = 0.0,
) -> RegraspGraph:
    """Feasibility of every (placement, grasp, angle) and the derived thresholds.

    Parameters
    ----------
    placements : tuple of Placement
    grasps : GraspSet
    collision_free : (g, a) bool
        Gripper angles clear of the object, per grasp.
    gripper : Gripper
    table_clearance : float
        Required gap between the gripper boxes and the table, metres.
    """
    n_v, (n_g, n_a) = len(placements), collision_free.shape
    angles = 2.0 * np.pi * np.arange(n_a) / n_a
    usable = np.zeros((n_v, n_g, n_a), dtype=bool)
    tilt = np.zeros((n_v, n_g, n_a))
    for v, p in enumerate(placements):
        R = matrix_from_quaternion(p.quat_wxyz)
        clear = gripper_table_clearance(R, float(p.position[2]), grasps, gripper, angles)
        usable[v] = collision_free & (clear >= table_clearance)
        tilt[v] = gripper_tilt(R, grasps, angles)
    return _graph(usable, tilt)


def _graph(usable: np.ndarray, tilt: np.ndarray) -> RegraspGraph:
    """The graph of ``usable (v, g, a)`` and ``tilt (v, g, a)`` (radians; stored as
    float32, the thresholds from the values given), with its thresholds."""
    n_v, n_g, n_a = usable.shape
    masked = np.where(usable, tilt, np.inf)
    min_tilt = masked.min(axis=2) if n_a else np.full((n_v, n_g), np.inf)
    pair = np.full((n_v, n_v, n_g), np.inf)
    for v in range(n_v):
        pair[v] = np.maximum(masked[v][None], masked).min(axis=2)
    return RegraspGraph(usable=usable, tilt=tilt.astype(np.float32), min_tilt=min_tilt, pair_min_tilt=pair)
