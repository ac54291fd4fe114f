"""The waypoints of a plan: one :class:`Waypoint` per state, or a :class:`WaypointTable` of arrays.

A plan read from a file holds a tuple of :class:`Waypoint`. The planner keeps its
waypoints as arrays (:class:`WaypointTable`): a sequence of :class:`Waypoint` all the
same, made one at a time when asked for, so that planning does not pay for objects no
one reads.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import overload

import numpy as np

__all__ = ["Waypoint", "WaypointTable"]


@dataclass(frozen=True, eq=False)
class Waypoint:
    """One state of a plan (world frame, metres, ``[w, x, y, z]`` quaternions)."""

    mode: str
    grasp: str | None
    object_pos: np.ndarray
    object_quat_wxyz: np.ndarray
    gripper_pos: np.ndarray
    gripper_quat_wxyz: np.ndarray

    def to_dict(self) -> dict:
        return {
            "mode": self.mode,
            "grasp": self.grasp,
            "object_pos": [round(float(v), 9) for v in self.object_pos],
            "object_quat_wxyz": [round(float(v), 9) for v in self.object_quat_wxyz],
            "gripper_pos": [round(float(v), 9) for v in self.gripper_pos],
            "gripper_quat_wxyz": [round(float(v), 9) for v in self.gripper_quat_wxyz],
        }


@dataclass(frozen=True, eq=False)
class WaypointTable(Sequence):
    """``n`` waypoints as arrays; indexing gives :class:`Waypoint` (a slice: a tuple of them).

    Attributes
    ----------
    modes : tuple of str, (n,)
    grasps : tuple of (str or None), (n,)
    object_pos, gripper_pos : (n, 3) float
        World frame, metres.
    object_quat_wxyz, gripper_quat_wxyz : (n, 4) float
        Unit quaternions, ``w >= 0``.
    """

    modes: tuple
    grasps: tuple
    object_pos: np.ndarray
    object_quat_wxyz: np.ndarray
    gripper_pos: np.ndarray
    gripper_quat_wxyz: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.modes)
        shapes = [
            a.shape
            for a in (self.object_pos, self.object_quat_wxyz, self.gripper_pos, self.gripper_quat_wxyz)
        ]
        if len(self.grasps) != n or shapes != [(n, 3), (n, 4), (n, 3), (n, 4)]:
            raise ValueError(
                f"waypoint table of {n} modes has {len(self.grasps)} grasps and arrays of shapes {shapes}"
            )

    def __len__(self) -> int:
        return len(self.modes)

    @overload
    def __getitem__(self, k: int) -> Waypoint: ...

    @overload
    def __getitem__(self, k: slice) -> tuple[Waypoint, ...]: ...

    def __getitem__(self, k):
        if isinstance(k, slice):
            return tuple(self._one(i) for i in range(*k.indices(len(self))))
        n = len(self)
        i = k + n if k < 0 else k
        if not 0 <= i < n:
            raise IndexError(f"waypoint {k} of {n}")
        return self._one(i)

    def __iter__(self) -> Iterator[Waypoint]:
        return (self._one(i) for i in range(len(self)))

    def _one(self, i: int) -> Waypoint:
        return Waypoint(
            self.modes[i],
            self.grasps[i],
            self.object_pos[i],
            self.object_quat_wxyz[i],
            self.gripper_pos[i],
            self.gripper_quat_wxyz[i],
        )

    def json_lines(self) -> list[str]:
        """Each waypoint as the JSON text ``json.dumps(waypoint.to_dict())`` gives, made
        straight from the arrays (no dicts): the plan file's waypoint lines."""
        rows = np.concatenate(
            [self.object_pos, self.object_quat_wxyz, self.gripper_pos, self.gripper_quat_wxyz], axis=1
        ).tolist()
        names: dict = {}  # the JSON of each mode and grasp name, made once
        out = []
        for mode, grasp, r in zip(self.modes, self.grasps, rows, strict=True):
            m = names.get(mode) or names.setdefault(mode, json.dumps(mode))
            g = names.get(grasp) or names.setdefault(grasp, json.dumps(grasp))
            v = [repr(round(x, 9)) for x in r]  # json.dumps writes a float as its repr
            out.append(
                f'{{"mode": {m}, "grasp": {g}, "object_pos": [{v[0]}, {v[1]}, {v[2]}], '
                f'"object_quat_wxyz": [{v[3]}, {v[4]}, {v[5]}, {v[6]}], '
                f'"gripper_pos": [{v[7]}, {v[8]}, {v[9]}], '
                f'"gripper_quat_wxyz": [{v[10]}, {v[11]}, {v[12]}, {v[13]}]}}'
            )
        return out

    def to_dicts(self) -> list[dict]:
        """The waypoints in file form, as :meth:`Waypoint.to_dict` gives them."""
        # Python's round of each float, not numpy's: the same text as a Waypoint writes.
        rows = np.concatenate(
            [self.object_pos, self.object_quat_wxyz, self.gripper_pos, self.gripper_quat_wxyz], axis=1
        ).tolist()
        out = []
        for mode, grasp, r in zip(self.modes, self.grasps, rows, strict=True):
            v = [round(x, 9) for x in r]
            out.append(
                {
                    "mode": mode,
                    "grasp": grasp,
                    "object_pos": v[0:3],
                    "object_quat_wxyz": v[3:7],
                    "gripper_pos": v[7:10],
                    "gripper_quat_wxyz": v[10:14],
                }
            )
        return out
