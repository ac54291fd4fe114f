"""Which placements, grasps and gripper angles of an object model an arm can reach.

The model's tables say which gripper angles of a grasp clear the object and the table
at each placement (:mod:`pivotplan.model.regrasp`); with an arm, a configuration is
usable only if the arm also reaches it. With the placed object's grasp centre at the
planner's spot (the workspace centre) and the placement turned about the vertical by
whatever the motions make it, that is a lookup in the arm's
:class:`~pivotplan.robots.reach_map.ReachMap` by the gripper's view of world up and its
height. The answer over-approximates (see the map): it prunes the regrasp graph and the
problem sampler; the planner's online check of every motion stays the authority.

Building a reach map takes 1-2 s for a UR arm and about 12 s for the Panda on one core;
:func:`cached_reach_map` keeps each one in the model cache folder (``reach-*.npz``,
written atomically, keyed by every input; an unreadable file is rebuilt).
"""

from __future__ import annotations

import hashlib
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._files import write_atomic
from ..geometry.rotations import matrix_from_quaternion
from ..robots import Arm
from ..robots.reach_map import ReachMap, build_reach_map
from .grasps import GraspSet
from .placements import Placement

__all__ = ["REACH_MAP_VERSION", "cached_reach_map", "configuration_heights", "reachable_configurations"]

#: Bumped whenever the map's grid or rule changes (older files are rebuilt).
REACH_MAP_VERSION = 1


@dataclass(frozen=True)
class _Key:
    arm: str
    T_world_base: tuple
    T_flange_gripper: tuple
    xy: tuple
    z_range: tuple

    def digest(self) -> str:
        blob = json.dumps({**self.__dict__, "version": REACH_MAP_VERSION}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:20]


def _rounded(a) -> tuple:
    return tuple(round(float(v), 9) for v in np.ravel(a))


def cached_reach_map(
    arm: Arm,
    T_world_base: np.ndarray,
    T_flange_gripper: np.ndarray,
    xy: np.ndarray,
    z_range: tuple[float, float],
    cache_dir: Path | None,
) -> ReachMap:
    """:func:`~pivotplan.robots.reach_map.build_reach_map`, read from ``cache_dir`` when
    built before (None: always build, store nothing)."""
    key = _Key(arm.name, _rounded(T_world_base), _rounded(T_flange_gripper), _rounded(xy), _rounded(z_range))
    path = None if cache_dir is None else Path(cache_dir) / f"reach-{arm.name}-{key.digest()}.npz"
    if path is not None and path.is_file():
        try:
            with np.load(path, allow_pickle=False) as f:
                if str(f["key"]) == key.digest():
                    return ReachMap(
                        arm.name,
                        f["xy"],
                        f["tilt_deg"],
                        f["roll_deg"],
                        f["z"],
                        f["reach"],
                        f["exact"],
                        int(f["turns"]),
                    )
        except (OSError, ValueError, KeyError):
            pass  # unreadable or of another layout: rebuilt below and replaced
    m = build_reach_map(arm, T_world_base, T_flange_gripper, np.asarray(xy, dtype=float), z_range)
    if path is not None:
        buf = io.BytesIO()
        np.savez(
            buf,
            key=key.digest(),
            xy=m.xy,
            tilt_deg=m.tilt_deg,
            roll_deg=m.roll_deg,
            z=m.z,
            reach=m.reach,
            exact=m.exact,
            turns=m.turns,
        )
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(path, buf.getvalue())
        except OSError:
            pass  # a read-only cache folder costs the next run a rebuild, nothing else
    return m


def _up_in_placements(placements: tuple[Placement, ...]) -> tuple[np.ndarray, np.ndarray]:
    """World up in each placement's object frame ``(v, 3)`` and the placements' heights ``(v,)``."""
    R = np.array([matrix_from_quaternion(p.quat_wxyz) for p in placements]).reshape(-1, 3, 3)
    return R[:, 2, :], np.array([float(p.position[2]) for p in placements])


def configuration_heights(placements: tuple[Placement, ...], grasps: GraspSet) -> np.ndarray:
    """Height of the gripper origin (the grasp centre) over the table, ``(v, g)`` metres,
    per placement and grasp (the same at every gripper angle)."""
    w, h = _up_in_placements(placements)
    return w @ np.asarray(grasps.center).T + h[:, None]


def reachable_configurations(
    placements: tuple[Placement, ...], grasps: GraspSet, n_angles: int, reach_map: ReachMap
) -> np.ndarray:
    """Whether the arm may reach each placement, grasp and gripper angle, ``(v, g, a)`` bool.

    Parameters
    ----------
    placements : tuple of Placement
    grasps : GraspSet
    n_angles : int
        Gripper angles per grasp, evenly over a turn (the model's table).
    reach_map : ReachMap
        The arm's map at the planner's spot, covering the configurations' heights.
    """
    w, _ = _up_in_placements(placements)  # (v, 3)
    z = configuration_heights(placements, grasps)  # (v, g)
    x = np.asarray(grasps.axis)  # (g, 3) gripper x: the grasp axis
    r = np.asarray(grasps.reference)  # gripper z at angle 0
    s = np.cross(x, r)  # gripper z at a quarter turn
    a = 2.0 * np.pi * np.arange(n_angles) / n_angles
    ca, sa = np.cos(a)[None, :], np.sin(a)[None, :]
    out = np.zeros((len(placements), len(x), n_angles), dtype=bool)
    for v in range(len(placements)):
        # Components of world up along the gripper axes (grp2obj_rotations' columns):
        # z = cos r + sin s, y = z x x, so y.w = cos r.(x x w) + sin s.(x x w).
        xw = np.cross(x, w[v])
        u = np.empty((len(x), n_angles, 3))
        u[..., 0] = (x @ w[v])[:, None]
        u[..., 1] = ca * np.einsum("gi,gi->g", r, xw)[:, None] + sa * np.einsum("gi,gi->g", s, xw)[:, None]
        u[..., 2] = ca * (r @ w[v])[:, None] + sa * (s @ w[v])[:, None]
        out[v] = reach_map.lookup(u, np.broadcast_to(z[v][:, None], (len(x), n_angles)))
    return out
