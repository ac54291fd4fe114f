"""Where an arm reaches a gripper pose over the table: batched reachability and a reach map.

:func:`reachable` answers, for many world gripper poses at once, whether the arm has a
joint vector within its limits that puts the gripper there with every moving link
above the table (UR arms: all 8 closed-form branches; other arms: the batched numerical
IK from a few seeds, so a "no" may rarely be a pose reachable only from another seed).

:class:`ReachMap` is what the offline model needs: with the gripper at a fixed spot over
the table, which gripper orientations and heights the arm reaches *for some turn of the
whole pose about the vertical*. Turning a placed object about the vertical does not
change which grasps and gripper angles are usable on it (the model's tables), but the
planner does not know that turn in advance (it follows from the motions), so the
question the regrasp graph can ask is "at some turn". The answer depends only on the
world's up direction seen from the gripper, ``u = R_world_gripper^T e_z``, and on the
gripper's height: the map is a grid over the lower half of that sphere (gripper tilt
0-90 degrees) and over heights, each cell swept over turns about the vertical.

The map over-approximates on purpose: a cell counts as reachable when it or a
neighbour (one step in tilt, roll or height) is. A grasp it wrongly keeps costs the
planner one refused attempt (the online check is exact); a grasp it wrongly dropped
would cost coverage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .arms import Arm
from .batch_ik import numeric_ik_batch
from .follow import lowest_link
from .numeric_ik import reach_bound
from .ur_ik import ur_ik_batch

__all__ = ["ReachMap", "build_reach_map", "reachable"]


def _seeds(arm: Arm, T_base_flange: np.ndarray) -> list[np.ndarray]:
    """Starting joint vectors for the numerical IK, ``(N, n)`` each: the home
    configuration turned about the first joint to face each target, and that with the
    last joint a quarter turn either way."""
    n = len(T_base_flange)
    facing = np.arctan2(T_base_flange[:, 1, 3], T_base_flange[:, 0, 3])
    base = np.broadcast_to(arm.q_home, (n, arm.n_joints)).copy()
    base[:, 0] = np.clip(facing, arm.q_min[0], arm.q_max[0])
    seeds = [base]
    for turn in (math.pi / 2, -math.pi / 2):
        s = base.copy()
        s[:, -1] = np.clip(s[:, -1] + turn, arm.q_min[-1], arm.q_max[-1])
        seeds.append(s)
    return seeds


def reachable(
    arm: Arm,
    T_world_base: np.ndarray,
    T_world_flange: np.ndarray,
    *,
    clearance: float = 0.0,
    seeds: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Whether the arm reaches each flange pose with its links above the table.

    Parameters
    ----------
    arm : Arm
    T_world_base : (4, 4) float
    T_world_flange : (N, 4, 4) float
    clearance : float
        Height every moving link's capsule keeps above the table (world z = 0), metres.
    seeds : (N, n) float, optional
        For a numerical arm, a first seed per pose (a neighbour's solution), tried
        before the default seeds.

    Returns
    -------
    ok : (N,) bool
    q : (N, n) float
        A joint vector per reached pose (NaN rows elsewhere).
    """
    T_bf = np.linalg.inv(T_world_base) @ np.asarray(T_world_flange, dtype=float).reshape(-1, 4, 4)
    N, n = len(T_bf), arm.n_joints
    q_out = np.full((N, n), np.nan)
    ok = np.zeros(N, dtype=bool)
    if arm.kinematics == "ur-dh":
        q, valid = ur_ik_batch(arm, T_bf, q_ref=arm.q_home)  # (N, 8, 6), (N, 8)
        # Branches in ur_ik's order; the links' height only for poses not yet placed.
        for k in range(q.shape[1]):
            todo = np.flatnonzero(valid[:, k] & ~ok)
            if not len(todo):
                continue
            good = todo[lowest_link(arm, q[todo, k], T_world_base) >= clearance]
            ok[good] = True
            q_out[good] = q[good, k]
        return ok, q_out
    # Beyond the reach bound no seed helps (and the search would creep towards it).
    centre, radius = reach_bound(arm)
    within = np.linalg.norm(T_bf[:, :3, 3] - centre, axis=1) <= radius
    tries = ([] if seeds is None else [np.asarray(seeds, dtype=float)]) + _seeds(arm, T_bf)
    for seed in tries:
        todo = np.flatnonzero(~ok & within & np.all(np.isfinite(seed), axis=1))
        if not len(todo):
            continue
        res = numeric_ik_batch(arm, T_bf[todo], seed[todo])
        hit = todo[res.ok]
        q_hit = res.q[res.ok]
        above = lowest_link(arm, q_hit, T_world_base) >= clearance
        ok[hit[above]] = True
        q_out[hit[above]] = q_hit[above]
    return ok, q_out


@dataclass(frozen=True, eq=False)
class ReachMap:
    """Gripper orientations and heights an arm reaches at one spot, at some turn about
    the vertical.

    Attributes
    ----------
    arm_name : str
    xy : (2,) float
        The spot, world frame, metres: the gripper origin's horizontal position.
    tilt_deg : (t,) float
        Grid of gripper tilts (approach axis from straight down), degrees, 0 to 90.
    roll_deg : (r,) float
        Grid of the azimuth of ``u`` (world up in the gripper frame) about the gripper's
        approach axis, degrees, 0 to 360 (exclusive).
    z : (h,) float
        Grid of gripper origin heights over the table, metres.
    reach : (t, r, h) bool
        Reached at some turn about the vertical, after widening by one cell.
    exact : (t, r, h) bool
        Before widening.
    turns : int
        Turns about the vertical swept per cell.
    """

    arm_name: str
    xy: np.ndarray
    tilt_deg: np.ndarray
    roll_deg: np.ndarray
    z: np.ndarray
    reach: np.ndarray
    exact: np.ndarray
    turns: int

    def __repr__(self) -> str:
        t, r, h = self.reach.shape
        return (
            f"ReachMap({self.arm_name!r}, {t}x{r}x{h} cells, "
            f"{self.exact.mean():.0%} reached, z {self.z[0]:.3f}-{self.z[-1]:.3f} m)"
        )

    def lookup(self, up_in_gripper: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Whether gripper poses may be reachable (at some turn about the vertical).

        Parameters
        ----------
        up_in_gripper : (..., 3) float
            World up in each gripper frame, ``R_world_gripper^T @ [0, 0, 1]`` (unit).
        z : (...) float
            Gripper origin heights, metres; heights beyond the grid take its nearest
            level.

        Returns
        -------
        (...) bool
            False where the tilt exceeds 90 degrees (palm up: never usable).
        """
        u = np.asarray(up_in_gripper, dtype=float)
        tilt = np.degrees(np.arccos(np.clip(-u[..., 2], -1.0, 1.0)))
        roll = np.degrees(np.arctan2(u[..., 1], u[..., 0])) % 360.0
        dt = self.tilt_deg[1] - self.tilt_deg[0]
        dr = self.roll_deg[1] - self.roll_deg[0]
        it = np.clip(np.rint(tilt / dt).astype(np.int64), 0, len(self.tilt_deg) - 1)
        ir = np.rint(roll / dr).astype(np.int64) % len(self.roll_deg)
        if len(self.z) > 1:
            dz = self.z[1] - self.z[0]
            iz = np.clip(np.rint((np.asarray(z) - self.z[0]) / dz).astype(np.int64), 0, len(self.z) - 1)
        else:
            iz = np.zeros(np.shape(z), dtype=np.int64)
        return self.reach[it, ir, iz] & (tilt <= 90.0 + 1e-9)


def _orientations(tilt: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Gripper-to-world rotations ``(t, r, 3, 3)`` whose world up, seen from the gripper,
    is ``u(tilt, roll)``: ``u = (sin t cos r, sin t sin r, -cos t)``."""
    T, Rr = np.meshgrid(np.radians(tilt), np.radians(roll), indexing="ij")
    u = np.stack([np.sin(T) * np.cos(Rr), np.sin(T) * np.sin(Rr), -np.cos(T)], axis=-1)
    # Row 2 of R_world_gripper is u; rows 0 and 1 complete a right-handed frame.
    helper = np.where(np.abs(u[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    r0 = np.cross(helper, u)
    r0 /= np.linalg.norm(r0, axis=-1, keepdims=True)
    r1 = np.cross(u, r0)
    return np.stack([r0, r1, u], axis=-2)


def build_reach_map(
    arm: Arm,
    T_world_base: np.ndarray,
    T_flange_gripper: np.ndarray,
    xy: np.ndarray,
    z_range: tuple[float, float],
    *,
    tilt_step_deg: float = 5.0,
    roll_step_deg: float = 10.0,
    z_step: float | None = None,
    turns: int | None = None,
    clearance: float = 0.0,
) -> ReachMap:
    """Sweep the arm's reach at one spot over tilts, rolls, heights and turns.

    Parameters
    ----------
    arm : Arm
    T_world_base : (4, 4) float
    T_flange_gripper : (4, 4) float
        The gripper frame in the flange frame (the hand's mounting).
    xy : (2,) float
        Where the gripper origin stands, world frame.
    z_range : (lo, hi) float
        Gripper origin heights to cover, metres.
    tilt_step_deg, roll_step_deg : float
        Grid steps; tilt runs 0-90 degrees, roll 0-360.
    z_step : float, optional
        Height step; default an eighth of the range (at least 5 mm).
    turns : int, optional
        Turns about the vertical tried per cell (evenly over a full turn); default 24
        for a UR arm (closed form) and 12 for a numerical one (each turn seeded by the
        solutions of the one before).
    clearance : float
        Height every moving link keeps above the table, metres.

    Returns
    -------
    ReachMap
    """
    tilt = np.arange(0.0, 90.0 + 1e-9, tilt_step_deg)
    roll = np.arange(0.0, 360.0 - 1e-9, roll_step_deg)
    lo, hi = float(z_range[0]), float(max(z_range[1], z_range[0]))
    step = z_step if z_step is not None else max((hi - lo) / 8.0, 0.005)
    z = lo + step * np.arange(math.ceil((hi - lo) / step - 1e-9) + 1)
    if turns is None:
        turns = 24 if arm.kinematics == "ur-dh" else 12
    R0 = _orientations(tilt, roll).reshape(-1, 3, 3)  # (c, 3, 3)
    T_gf = np.linalg.inv(np.asarray(T_flange_gripper, dtype=float))
    exact = np.zeros((len(tilt) * len(roll), len(z)), dtype=bool)
    q_prev: np.ndarray | None = None
    for k in range(turns):
        psi = 2.0 * math.pi * k / turns
        Rz = np.array(
            [[math.cos(psi), -math.sin(psi), 0.0], [math.sin(psi), math.cos(psi), 0.0], [0.0, 0.0, 1.0]]
        )
        T = np.zeros((len(R0), len(z), 4, 4))
        T[..., :3, :3] = (Rz @ R0)[:, None]
        T[..., 0, 3], T[..., 1, 3] = xy[0], xy[1]
        T[..., 2, 3] = z[None, :]
        T[..., 3, 3] = 1.0
        T_wf = (T @ T_gf).reshape(-1, 4, 4)
        ok, q = reachable(arm, T_world_base, T_wf, clearance=clearance, seeds=q_prev)
        exact |= ok.reshape(exact.shape)
        q_prev = q  # a turn's solutions seed the next turn (numerical arms)
    cells = exact.reshape(len(tilt), len(roll), len(z))
    return ReachMap(arm.name, np.asarray(xy, dtype=float), tilt, roll, z, _widen(cells), cells, turns)


def _widen(exact: np.ndarray) -> np.ndarray:
    """A cell or any neighbour one step away in tilt, roll (cyclic) or height."""
    out = exact.copy()
    out[1:] |= exact[:-1]
    out[:-1] |= exact[1:]
    out |= np.roll(exact, 1, axis=1) | np.roll(exact, -1, axis=1)
    out[:, :, 1:] |= exact[:, :, :-1]
    out[:, :, :-1] |= exact[:, :, 1:]
    # Tilt 0 is one direction (straight down) whatever the roll.
    out[0] = out[0].any(axis=0, keepdims=True)
    return out
