"""The waypoints of a plan: one :class:`Waypoint` per state, or a :class:`WaypointTable` of arrays.

The planner keeps its waypoints as arrays (:class:`WaypointTable`), and a plan read
from a file holds them so too: a sequence of :class:`Waypoint` all the same, made one
at a time when asked for, so that planning and reading do not pay for objects no one
reads. A plan built in Python from :class:`Waypoint` objects holds their tuple.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import overload

import numpy as np

__all__ = ["Waypoint", "WaypointTable"]


# A waypoint line's poses after its mode and grasp: fourteen numbers, nine decimals each.
_POSE_FORMAT = (
    ', "object_pos": [%.9f, %.9f, %.9f], "object_quat_wxyz": [%.9f, %.9f, %.9f, %.9f], '
    '"gripper_pos": [%.9f, %.9f, %.9f], "gripper_quat_wxyz": [%.9f, %.9f, %.9f, %.9f]}'
)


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


class WaypointTable(Sequence):
    """``n`` waypoints as arrays; indexing gives :class:`Waypoint` (a slice: a tuple of them).

    Read-only attributes
    --------------------
    modes : tuple of str, (n,)
    grasps : tuple of (str or None), (n,)
    object_pos, gripper_pos : (n, 3) float
        World frame, metres.
    object_quat_wxyz, gripper_quat_wxyz : (n, 4) float
        Unit quaternions, ``w >= 0``.

    A planner's table (:meth:`from_rotations`) makes its mode and grasp names and its
    quaternions the first time one of them is read: a plan that is only checked for
    its status, or planned again, does not pay for them.
    """

    def __init__(
        self,
        modes,
        grasps,
        object_pos: np.ndarray,
        object_quat_wxyz: np.ndarray,
        gripper_pos: np.ndarray,
        gripper_quat_wxyz: np.ndarray,
    ) -> None:
        n = len(modes)
        shapes = [a.shape for a in (object_pos, object_quat_wxyz, gripper_pos, gripper_quat_wxyz)]
        if len(grasps) != n or shapes != [(n, 3), (n, 4), (n, 3), (n, 4)]:
            raise ValueError(
                f"waypoint table of {n} modes has {len(grasps)} grasps and arrays of shapes {shapes}"
            )
        self._n = n
        self._modes: tuple | None = tuple(modes)
        self._grasps: tuple | None = tuple(grasps)
        self._object_pos, self._gripper_pos = object_pos, gripper_pos
        self._quats: tuple | None = (object_quat_wxyz, gripper_quat_wxyz)
        self._lazy: tuple | None = None

    @classmethod
    def from_rotations(
        cls,
        mode_codes: np.ndarray,
        mode_names: np.ndarray,
        grasp_runs: list,
        object_pos: np.ndarray,
        rotations: np.ndarray,
        gripper_pos: np.ndarray,
        quaternions: Callable[[np.ndarray], np.ndarray],
    ) -> WaypointTable:
        """A planner's table, its names and quaternions made when first read.

        Parameters
        ----------
        mode_codes : (n,) int
            Each waypoint's mode as an index into ``mode_names`` (object array of str).
        grasp_runs : list of (str or None, int)
            The waypoints' grasps as runs: a name and how many waypoints in a row hold it.
        object_pos, gripper_pos : (n, 3) float
        rotations : (2n, 3, 3) float
            The object-to-world rotations, then the gripper-to-world ones.
        quaternions : callable
            ``(m, 3, 3) -> (m, 4)`` unit ``[w, x, y, z]`` quaternions, ``w >= 0``.
        """
        n = len(mode_codes)
        counted = sum(m for _, m in grasp_runs)
        shapes = [object_pos.shape, rotations.shape, gripper_pos.shape]
        if counted != n or shapes != [(n, 3), (2 * n, 3, 3), (n, 3)]:
            raise ValueError(
                f"waypoint table of {n} modes has {counted} grasps and arrays of shapes {shapes}"
            )
        t = cls.__new__(cls)
        t._n = n
        t._modes = t._grasps = t._quats = None
        t._object_pos, t._gripper_pos = object_pos, gripper_pos
        t._lazy = (mode_codes, mode_names, grasp_runs, rotations, quaternions)
        return t

    @property
    def modes(self) -> tuple:
        if self._modes is None:
            assert self._lazy is not None  # a table of the planner's
            codes, names = self._lazy[0], self._lazy[1]
            self._modes = tuple(names[codes].tolist())
        return self._modes

    @property
    def grasps(self) -> tuple:
        if self._grasps is None:
            assert self._lazy is not None
            runs = self._lazy[2]
            self._grasps = tuple(itertools.chain.from_iterable(itertools.repeat(g, m) for g, m in runs))
        return self._grasps

    @property
    def object_pos(self) -> np.ndarray:
        return self._object_pos

    @property
    def gripper_pos(self) -> np.ndarray:
        return self._gripper_pos

    @property
    def object_quat_wxyz(self) -> np.ndarray:
        return self._quaternions()[0]

    @property
    def gripper_quat_wxyz(self) -> np.ndarray:
        return self._quaternions()[1]

    def _quaternions(self) -> tuple:
        if self._quats is None:
            assert self._lazy is not None
            q = self._lazy[4](self._lazy[3])
            self._quats = (q[: self._n], q[self._n :])
        return self._quats

    def __len__(self) -> int:
        return self._n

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
        """Each waypoint as JSON text, made straight from the arrays (no dicts): the plan
        file's waypoint lines. Each number is written with nine decimals (``%.9f``): the
        same correctly rounded decimal as ``round(x, 9)``, which ``json.dumps`` of
        :meth:`Waypoint.to_dict` writes, so that both read back as the same floats; one
        format call per waypoint is 4-5 times faster than ``round`` and ``repr`` per number."""
        rows = np.concatenate(
            [self.object_pos, self.object_quat_wxyz, self.gripper_pos, self.gripper_quat_wxyz], axis=1
        ).tolist()
        formats: dict = {}  # the line's format for each mode and grasp, made once
        out = []
        for mode, grasp, r in zip(self.modes, self.grasps, rows, strict=True):
            fmt = formats.get((mode, grasp))
            if fmt is None:
                head = json.dumps({"mode": mode, "grasp": grasp})[:-1].replace("%", "%%")
                fmt = formats[(mode, grasp)] = head + _POSE_FORMAT
            out.append(fmt % tuple(r))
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
