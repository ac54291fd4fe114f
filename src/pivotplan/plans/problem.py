"""Reorientation problems (Sec. III) and their file format ``pivotplan.problem/1``.

A problem gives, at the start and at the end, the object's orientation, the grasp
(two contact points in the object frame) and the gripper's orientation, plus a
tilt limit. Object positions are not part of a problem: the object touches the
table and its horizontal position is the planner's choice.

Quaternions must be unit (PLAN_FORMAT.md). A file's quaternion whose norm is off 1 by
more than :data:`QUAT_NORM_TOL` is refused as malformed; a smaller deviation (rounded
decimals, e.g. ``[0.7071, 0, 0, 0.7071]``) is normalised, and the normalised value is
what :meth:`Problem.to_dict` writes back (into plan files too), so a plan's problem
always holds unit quaternions.
"""

from __future__ import annotations

import copy
import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import PivotplanError
from ..geometry.rotations import check_quaternion, matrix_from_quaternion, unit

__all__ = [
    "PROBLEM_SCHEMA",
    "QUAT_NORM_TOL",
    "GraspState",
    "Problem",
    "ProblemError",
    "load_problems",
    "problem_from_dict",
]

PROBLEM_SCHEMA = "pivotplan.problem/1"

#: Largest deviation of a quaternion's norm from 1 that a problem file may have; it is
#: normalised away. A larger one means a malformed file and is refused.
QUAT_NORM_TOL = 1e-3


class ProblemError(PivotplanError):
    """A problem (or problem file) is malformed: the message says which field and why."""


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class GraspState:
    """The object and gripper at one end of a problem.

    Attributes
    ----------
    object_quat_wxyz : (4,) float
        Object-to-world rotation.
    p1, p2 : (3,) float
        Contact points in the object frame, metres; the grasp axis runs p1 -> p2.
    gripper_quat_wxyz : (4,) float
        Gripper-to-world rotation; its x axis is the grasp axis in the world.
    """

    object_quat_wxyz: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    gripper_quat_wxyz: np.ndarray

    @functools.cached_property
    def R_obj2world(self) -> np.ndarray:
        """Object-to-world rotation ``(3, 3)``, made once (read-only)."""
        return _read_only(matrix_from_quaternion(self.object_quat_wxyz))

    @functools.cached_property
    def R_grp2world(self) -> np.ndarray:
        """Gripper-to-world rotation ``(3, 3)``, made once (read-only)."""
        return _read_only(matrix_from_quaternion(self.gripper_quat_wxyz))

    def _keeping(self, R_obj: np.ndarray, R_grp: np.ndarray) -> GraspState:
        """This state, with ``R_obj2world`` and ``R_grp2world`` already made (``(3, 3)``
        each, by ``matrix_from_quaternion`` of its quaternions, as the properties make
        them): the reader validates with them, and planning then need not make them again."""
        self.__dict__["R_obj2world"] = _read_only(R_obj)  # the cached properties' slots
        self.__dict__["R_grp2world"] = _read_only(R_grp)
        return self

    def to_dict(self) -> dict:
        return {
            "object_quat_wxyz": [float(v) for v in self.object_quat_wxyz],
            "grasp": {"p1": [float(v) for v in self.p1], "p2": [float(v) for v in self.p2]},
            "gripper_quat_wxyz": [float(v) for v in self.gripper_quat_wxyz],
        }


@dataclass(frozen=True, eq=False)
class Problem:
    """An any-pose reorientation problem.

    Attributes
    ----------
    id : str
    initial, final : GraspState
    tilt_limit_deg : float or None
        None means the planner's setting holds.
    raw : dict
        The problem as read, extra fields included, with its quaternions normalised
        (written back into plan files so).
    """

    id: str
    initial: GraspState
    final: GraspState
    tilt_limit_deg: float | None = None
    raw: dict | None = None

    def to_dict(self) -> dict:
        if self.raw is not None:
            return self.raw
        d: dict[str, object] = {
            "schema": PROBLEM_SCHEMA,
            "id": self.id,
            "initial": self.initial.to_dict(),
            "final": self.final.to_dict(),
        }
        if self.tilt_limit_deg is not None:
            d["tilt_limit_deg"] = float(self.tilt_limit_deg)
        return d


def _vector(value, n: int, where: str) -> np.ndarray:
    if not isinstance(value, list | tuple) or len(value) != n:
        raise ProblemError(f"{where} must be a list of {n} numbers, got {value!r}")
    try:
        arr = np.array([float(v) for v in value])
    except (TypeError, ValueError):
        raise ProblemError(f"{where} must hold numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise ProblemError(f"{where} has a NaN or infinite value: {value!r}")
    return arr


def _unit_quaternion(value, where: str) -> np.ndarray:
    """The unit quaternion of ``value``: normalised when its norm is within QUAT_NORM_TOL of 1."""
    q = _vector(value, 4, where)
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > QUAT_NORM_TOL:
        raise ProblemError(
            f"{where} is {value!r}, with norm {norm:.6g}: a rotation must be a unit quaternion "
            f"[w, x, y, z] (norm 1 within {QUAT_NORM_TOL:g}); fix the file, e.g. write "
            "[1, 0, 0, 0] for no rotation or divide the four numbers by their norm"
        )
    try:
        return check_quaternion(q, name=where)
    except ValueError as exc:
        raise ProblemError(str(exc)) from None


def _written(value, q: np.ndarray):
    """What to write for a quaternion read as ``value`` and normalised to ``q``.

    The value as given when it is unit to rounding (so reading a written problem again
    gives the same dict), else the normalised numbers.
    """
    return value if abs(float(np.linalg.norm(np.asarray(value, float))) - 1.0) <= 1e-12 else q.tolist()


def _state(data, where: str, *, axis_tol_deg: float = 1.0) -> GraspState:
    if not isinstance(data, dict):
        raise ProblemError(f"{where} must be an object with object_quat_wxyz, grasp, gripper_quat_wxyz")
    for key in ("object_quat_wxyz", "grasp", "gripper_quat_wxyz"):
        if key not in data:
            raise ProblemError(f"{where}.{key} is missing")
    q_obj = _unit_quaternion(data["object_quat_wxyz"], f"{where}.object_quat_wxyz")
    q_grp = _unit_quaternion(data["gripper_quat_wxyz"], f"{where}.gripper_quat_wxyz")
    grasp = data["grasp"]
    if not isinstance(grasp, dict) or "p1" not in grasp or "p2" not in grasp:
        raise ProblemError(f"{where}.grasp must be an object with p1 and p2")
    p1 = _vector(grasp["p1"], 3, f"{where}.grasp.p1")
    p2 = _vector(grasp["p2"], 3, f"{where}.grasp.p2")
    if np.linalg.norm(p2 - p1) < 1e-9:
        raise ProblemError(f"{where}.grasp: p1 and p2 coincide; a grasp needs two distinct contacts")
    # The gripper sits on the grasp: its x axis is the grasp axis mapped to the world.
    R_obj, R_grp = matrix_from_quaternion(q_obj), matrix_from_quaternion(q_grp)
    axis_world = R_obj @ unit(p2 - p1)
    x_grp = R_grp[:, 0]
    angle = math.degrees(math.acos(float(np.clip(axis_world @ x_grp, -1, 1))))
    if angle > axis_tol_deg:
        raise ProblemError(
            f"{where}: the gripper's x axis is {angle:.1f} degrees off the grasp axis p1->p2 "
            "(object_quat_wxyz applied to p2 - p1); the gripper frame must sit on the grasp"
        )
    return GraspState(q_obj, p1, p2, q_grp)._keeping(R_obj, R_grp)


def problem_from_dict(data, *, default_id: str = "problem") -> Problem:
    """Validate a problem dict (``pivotplan.problem/1``).

    Raises
    ------
    ProblemError
        Naming the field that is wrong.
    """
    if not isinstance(data, dict):
        raise ProblemError("a problem must be a JSON object")
    schema = data.get("schema", PROBLEM_SCHEMA)
    if schema != PROBLEM_SCHEMA:
        raise ProblemError(f"unknown problem schema {schema!r}; expected {PROBLEM_SCHEMA!r}")
    pid = str(data.get("id", default_id))
    for key in ("initial", "final"):
        if key not in data:
            raise ProblemError(f"problem {pid}: '{key}' is missing")
    tilt = data.get("tilt_limit_deg")
    if tilt is not None:
        if not isinstance(tilt, int | float) or not (0 <= float(tilt) <= 90):
            raise ProblemError(f"problem {pid}: tilt_limit_deg must be a number in [0, 90], got {tilt!r}")
        tilt = float(tilt)
    initial = _state(data["initial"], f"problem {pid}: initial")
    final = _state(data["final"], f"problem {pid}: final")
    # Keep the problem as given (extra fields too), but with unit quaternions: it is
    # copied into plan files, whose contract asks for them.
    raw = copy.deepcopy(data)
    for key, state in (("initial", initial), ("final", final)):
        for name in ("object_quat_wxyz", "gripper_quat_wxyz"):
            raw[key][name] = _written(raw[key][name], getattr(state, name))
    return Problem(id=pid, initial=initial, final=final, tilt_limit_deg=tilt, raw=raw)


def load_problems(path: str | Path) -> list[Problem | ProblemError]:
    """Read a problem file: one JSON object, a JSON list, or JSON Lines.

    Returns
    -------
    list
        One entry per problem: a :class:`Problem`, or the :class:`ProblemError` that
        says why that problem is malformed (so one bad line does not hide the others).

    Raises
    ------
    ProblemError
        When the file cannot be read at all.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ProblemError(f"cannot read problem file {path}: {exc}") from None
    stripped = text.strip()
    if not stripped:
        raise ProblemError(f"problem file {path} is empty")
    items: list = []
    try:
        whole = json.loads(stripped)
        items = whole if isinstance(whole, list) else [whole]
        labels = [f"{p.name}[{i}]" for i in range(len(items))]
    except json.JSONDecodeError:
        labels = []
        for n, line in enumerate(text.splitlines(), start=1):
            if not line.strip():
                continue
            try:
                items.append(json.loads(line))
            except json.JSONDecodeError as exc:
                items.append(ProblemError(f"{p.name} line {n}: not valid JSON ({exc.msg})"))
            labels.append(f"{p.name}:{n}")
    out: list[Problem | ProblemError] = []
    for item, label in zip(items, labels, strict=True):
        if isinstance(item, ProblemError):
            out.append(item)
            continue
        try:
            out.append(problem_from_dict(item, default_id=label))
        except ProblemError as exc:
            out.append(exc)
    return out
