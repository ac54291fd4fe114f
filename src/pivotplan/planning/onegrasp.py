"""What the one-grasp planners share: the grasp frame, their limits and results, rolling.

The two one-grasp planners are :mod:`.pivoting` (Sec. IV-B: pivoting with compliant
rolling, the paper's planner) and :mod:`.pick_and_place` (the baseline). The three
levels of the paper run bottom up:

* bottom -- object rotation (Algorithm 1): for every object angle, 1 degree apart in
  both directions, is pivoting stable there (robust Theorem 1) and does the gripper
  stay within the workspace height;
* middle -- gripper rotation, in the phi/psi plane of Fig. 4: a cell is usable when
  the gripper is within the tilt band, clear of the object (the collision-free angle
  table) and of the table. Between stable columns the path may move in psi freely
  (pivoting); through unstable columns (rolling zones) it must keep psi - phi
  fixed. Instead of the paper's greedy heuristic, a dynamic programme over the whole
  1-degree grid finds the path with the least gripper rotation (stage 2 included)
  whenever a path exists on the grid;
* top -- Cartesian: gripper translations step by step (see :mod:`pivotplan.planning.cartesian`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..geometry.rotations import cross3

__all__ = ["GraspFrame", "Limits", "Motion", "OneGraspResult", "held_ok", "tilt_of"]


@dataclass(frozen=True, eq=False)
class GraspFrame:
    """A grasp as the planner uses it, with the contact order of the plan.

    Attributes
    ----------
    key : str
        Grasp id in plan files.
    index : int or None
        Index into the model's grasps (None for a grasp not in the model).
    p1, p2 : (3,) float
        Contacts, object frame; the gripper x axis runs p1 -> p2.
    reference, side : (3,) float
        The model grasp's gripper z at angle 0 and ``axis x reference``.
    free : (360,) bool
        Collision-free gripper angles (degrees, about the model grasp's axis).
    corners : (24, 3) float
        Corners of the three gripper boxes, gripper frame.
    boxes : tuple of dict
        The boxes in plan-file form.
    """

    key: str
    index: int | None
    p1: np.ndarray
    p2: np.ndarray
    reference: np.ndarray
    side: np.ndarray
    free: np.ndarray
    corners: np.ndarray
    boxes: tuple

    @functools.cached_property
    def center(self) -> np.ndarray:
        """The grasp's midpoint ``(p1 + p2) / 2``, object frame ``(3,)``, made once (read-only)."""
        c = (self.p1 + self.p2) / 2.0
        c.flags.writeable = False
        return c

    @functools.cached_property
    def x_obj(self) -> np.ndarray:
        """The grasp axis p1 -> p2, unit, object frame ``(3,)``."""
        d = self.p2 - self.p1
        return d / np.linalg.norm(d)

    @functools.cached_property
    def kernel_grasp(self) -> tuple:
        """The grasp as ``_gridsearch.one_grasp_search`` takes it, made once:
        ``(x_obj, reference, side, center (3,), corners (24, 3), free (360,) bool)``,
        writable copies (the compiled kernels are typed on writable arrays, a cached
        model's are read-only; the kernels only read them)."""
        x, r, s, c = (np.array(v, dtype=float) for v in (self.x_obj, self.reference, self.side, self.center))
        return x, r, s, c, np.array(self.corners, dtype=float), np.array(self.free, dtype=bool)

    @functools.cached_property
    def plan_grasp(self):
        """The grasp as a plan file names it (:class:`~pivotplan.plans.planfile.PlanGrasp`),
        made once."""
        from ..plans.planfile import PlanGrasp

        return PlanGrasp(self.p1, self.p2, self.boxes)

    def rotation(self, theta: np.ndarray) -> np.ndarray:
        """Gripper-to-object rotations at relative angles ``theta`` (radians), ``(n, 3, 3)``."""
        t = np.atleast_1d(np.asarray(theta, dtype=float))[:, None]
        z = np.cos(t) * self.reference + np.sin(t) * self.side
        if len(z) == 1:  # one angle: the same arithmetic, without the batch overhead
            return np.column_stack([self.x_obj, cross3(z[0], self.x_obj), z[0]])[None]
        x = np.broadcast_to(self.x_obj, z.shape)
        y = np.cross(z, x)
        return np.stack([x, y, z], axis=2)

    def rotation_at(self, theta: float) -> np.ndarray:
        """``rotation([theta])[0]`` (radians) for one angle: ``(3, 3)``, the same arithmetic."""
        (x0, x1, x2), (r0, r1, r2), (s0, s1, s2) = self._frame_floats
        c, s = math.cos(theta), math.sin(theta)
        z0, z1, z2 = c * r0 + s * s0, c * r1 + s * s1, c * r2 + s * s2
        # columns x, y = z cross x (cross3's arithmetic), z
        return np.array(
            [[x0, z1 * x2 - z2 * x1, z0], [x1, z2 * x0 - z0 * x2, z1], [x2, z0 * x1 - z1 * x0, z2]]
        )

    @functools.cached_property
    def _frame_floats(self) -> tuple:
        """``x_obj``, ``reference`` and ``side`` as Python floats (rotation_at's arithmetic)."""
        vectors = (self.x_obj, self.reference, self.side)
        return tuple(tuple(np.asarray(v, dtype=float).tolist()) for v in vectors)

    def rotation_deg(self, k: int) -> np.ndarray:
        """``rotation_at(k degrees)`` for a whole degree ``k`` in 0..359, ``(3, 3)``, made
        once per angle (read-only: shared by the callers)."""
        cache = self._by_degree
        R = cache.get(k)
        if R is None:
            R = cache[k] = self.rotation_at(k * (math.pi / 180.0))
            R.flags.writeable = False
        return R

    @functools.cached_property
    def _by_degree(self) -> dict:
        return {}

    def angle(self, R_grp2obj: np.ndarray) -> float:
        """Relative angle (radians) of a gripper-to-object rotation on this grasp."""
        z = R_grp2obj[:, 2]
        return float(np.arctan2(z @ self.side, z @ self.reference))

    def free_at(self, theta_deg: np.ndarray | float) -> np.ndarray | np.bool_:
        """Collision-free lookup at angles in degrees (a bool for one angle); between
        table entries both neighbours must be free (conservative)."""
        if np.ndim(theta_deg) == 0:  # one angle: the same rule on Python floats
            t1 = float(theta_deg) % 360.0
            r1 = round(t1)  # half to even, as np.rint
            if abs(t1 - r1) < 1e-6:
                return np.bool_(self.free[int(r1) % 360])
            return np.bool_(self.free[math.floor(t1) % 360] and self.free[math.ceil(t1) % 360])
        t = np.mod(np.asarray(theta_deg, dtype=float), 360.0)
        r = np.rint(t)
        exact = np.abs(t - r) < 1e-6
        lo = np.floor(t).astype(int) % 360
        hi = np.ceil(t).astype(int) % 360
        return np.where(exact, self.free[r.astype(int) % 360], self.free[lo] & self.free[hi])


@dataclass(frozen=True, eq=False)
class Motion:
    """Object and gripper rotations along one held segment, and the mode of each.

    ``mode_codes[k]`` is the mode of the motion arriving at state k (state 0: leaving
    it), as its place in :data:`~pivotplan.plans.modes.MODES` (0 pivot, 1 roll, 2 carry).
    """

    R_obj: np.ndarray  # (n, 3, 3) object-to-world
    R_grp: np.ndarray  # (n, 3, 3) gripper-to-world
    mode_codes: np.ndarray  # (n,) uint8
    pivot: np.ndarray | None = None  # (n,) bool: the mode is "pivot", when the planner has it


@dataclass(frozen=True, eq=False)
class OneGraspResult:
    """A one-grasp plan or the reason there is none."""

    motion: Motion | None
    reason: str | None = None
    level: str | None = None
    gripper_rotation_deg: float = 0.0


@dataclass(frozen=True)
class Limits:
    """The geometric limits a one-grasp plan must respect (world frame, metres)."""

    tilt: float  # radians
    z_min: float
    z_max: float
    table_clearance: float
    friction_range: tuple[float, float]
    hausdorff: float
    robust: bool
    com_margin: float
    grasp_margin: float
    lever_margin: float
    height_error: float
    pivot_error_deg: float
    pivot_swing_deg: float
    max_normal_force: float
    min_gravity_share: float
    max_turn_deg: int
    contact_tie: float = 0.0  # metres: points this close to the lowest also touch

    @functools.cached_property
    def kernel_limits(self) -> tuple:
        """The limits as ``_gridsearch.one_grasp_search`` takes them, made once (radians,
        metres): the axis height is off by the arm's height error plus the grasp's
        position error on the object; the largest turn that may absorb it at a pivot's
        end, and the largest while it goes on."""
        return (
            float(self.tilt),
            float(np.cos(self.tilt)),
            float(self.table_clearance),
            float(self.z_min),
            float(self.z_max),
            float(self.hausdorff),
            bool(self.robust),
            float(self.com_margin),
            float(self.grasp_margin),
            float(self.lever_margin),
            float(self.contact_tie),
            float(self.max_normal_force),
            float(self.height_error) + float(self.grasp_margin),
            float(np.radians(self.pivot_error_deg)),
            float(np.radians(max(self.pivot_swing_deg, self.pivot_error_deg))),
            float(self.min_gravity_share),
        )

    @functools.cached_property
    def kernel_table(self) -> tuple[float, bool, float, float, float]:
        """``(hausdorff, robust, contact_tie, friction lo, friction hi)`` as
        ``cartesian.place_on_table`` hands them to its kernel, made once."""
        lo, hi = self.friction_range
        return float(self.hausdorff), bool(self.robust), float(self.contact_tie), float(lo), float(hi)


def tilt_of(R_grp: np.ndarray) -> np.ndarray:
    """Tilt (radians) of gripper-to-world rotations ``(n, 3, 3)``: angle of z from -Z."""
    return np.arccos(np.clip(-R_grp[..., 2, 2], -1.0, 1.0))


def held_ok(ctx, gf: GraspFrame, R_obj: np.ndarray, R_grp: np.ndarray, lim: Limits):
    """Tilt, table clearance and workspace height of held states; per-state bools and why."""
    tilt_ok = tilt_of(R_grp) <= lim.tilt + 1e-9
    h = _gripper_height(ctx, gf, R_obj)
    low = (R_grp @ gf.corners.T)[:, 2, :].min(axis=1)
    clear_ok = h + low >= lim.table_clearance - 1e-12
    ws_ok = (h >= lim.z_min - 1e-12) & (h <= lim.z_max + 1e-12)
    return tilt_ok, clear_ok, ws_ok


def _gripper_height(ctx, gf: GraspFrame, R_obj: np.ndarray) -> np.ndarray:
    """Height of the gripper origin when the object (real hull P) rests on z = 0, ``(n,)``."""
    hull = ctx.hull_vertices
    z_rows = R_obj[:, 2, :]  # (n, 3): world z of object-frame directions
    return z_rows @ gf.center - (z_rows @ hull.T).min(axis=1)
