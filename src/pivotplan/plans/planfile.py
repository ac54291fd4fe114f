"""Plans and their file format ``pivotplan.plan/1`` (see PLAN_FORMAT.md).

A plan is a list of waypoints, each with a mode, the grasp it uses, and the object
and gripper poses. Waypoint modes follow the contract: ``pivot`` (the object may
turn about the grasp axis, touching the table), ``roll`` (firm grasp, touching),
``carry`` (firm grasp, lifted or touching), ``free`` (released, at rest).

The mode of waypoint k is the mode of the motion that arrives at it from waypoint
k - 1 (waypoint 0 takes the mode of the motion that leaves it). So every pivot
waypoint is a state in which pivoting happens and must be stable, and every roll
or carry waypoint keeps the relative pose of the one before it when that one is
held with the same grasp.
"""

from __future__ import annotations

import enum
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np

from ..errors import PivotplanError
from ..geometry.rotations import matrix_from_quaternion
from .modes import HELD_MODES, MODES
from .waypoints import Waypoint, WaypointTable

__all__ = [
    "HELD_MODES",
    "MODES",
    "PLANNERS",
    "PLAN_SCHEMA",
    "Plan",
    "PlanError",
    "PlanGrasp",
    "PlanStatus",
    "Waypoint",
    "WaypointTable",
    "load_plan_mesh",
]

PLAN_SCHEMA = "pivotplan.plan/1"
#: The planners a plan may name.
PLANNERS = ("pivoting", "pick_and_place")


class PlanError(PivotplanError):
    """A plan file cannot be read: the message says what is wrong."""


class PlanStatus(enum.StrEnum):
    SOLVED = "solved"
    INFEASIBLE = "infeasible"
    ERROR = "error"


@dataclass(frozen=True, eq=False)
class PlanGrasp:
    """A grasp named by the waypoints: contacts (object frame) and gripper boxes."""

    p1: np.ndarray
    p2: np.ndarray
    gripper_boxes: tuple[dict, ...]

    def to_dict(self) -> dict:
        """The grasp as its JSON dict, as the plan file's ``grasps`` holds it."""
        return {
            "p1": [float(v) for v in self.p1],
            "p2": [float(v) for v in self.p2],
            "gripper_boxes": [dict(b) for b in self.gripper_boxes],
        }


@dataclass(frozen=True, eq=False)
class Plan:
    """A reorientation plan, solved or not.

    Attributes
    ----------
    planner : str
        ``"pivoting"`` or ``"pick_and_place"``.
    status : PlanStatus
    reason : str or None
        Which level failed (infeasible) or what is wrong with the input (error).
    problem : dict
        The problem, as given.
    object : dict
        ``mesh``, ``mesh_sha256``, ``mesh_to_object``, ``com``, ``hull_hausdorff``.
    settings : dict
        ``tilt_limit_deg``, ``friction_table``, ``workspace_min``, ``workspace_max``.
    grasps : dict of str to PlanGrasp
    waypoints : tuple of Waypoint, or WaypointTable
        A sequence of :class:`Waypoint` either way; the planner and :meth:`load` give
        a :class:`WaypointTable` (arrays, waypoints made when asked for).
    stats : dict
        ``planning_ms``, ``grasp_changes``, ``breaking_contacts``,
        ``gripper_rotation_deg``, ``gripper_translation``.
    """

    planner: str
    status: PlanStatus
    reason: str | None
    problem: dict
    object: dict
    settings: dict
    grasps: dict = field(default_factory=dict)
    waypoints: tuple | WaypointTable = ()
    stats: dict = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        return self.status is PlanStatus.SOLVED

    def __repr__(self) -> str:
        pid = self.problem.get("id") if isinstance(self.problem, dict) else None
        named = f"{pid!r}, " if pid else ""
        head = f"Plan({named}{self.planner}, {self.status.value}"
        if not self.solved:
            reason = self.reason or ""
            return f"{head}: {reason[:80]}{'...' if len(reason) > 80 else ''})"
        changes = int(self.stats.get("grasp_changes", 0))
        ms = float(self.stats.get("planning_ms", 0.0))
        return (
            f"{head}, {len(self.waypoints):,} waypoints, {changes} grasp "
            f"change{'' if changes == 1 else 's'}, planned in {ms:.1f} ms)"
        )

    def to_dict(self, *, waypoints: bool = True) -> dict:
        """The plan as its JSON dict (``waypoints=False``: with the waypoints left None,
        for a writer that encodes them itself)."""
        return {
            "schema": PLAN_SCHEMA,
            "planner": self.planner,
            "status": self.status.value,
            "reason": self.reason,
            "problem": self.problem,
            "object": self.object,
            "settings": self.settings,
            "grasps": {k: g.to_dict() for k, g in self.grasps.items()},
            "waypoints": _waypoint_dicts(self.waypoints) if waypoints else None,
            "stats": self.stats,
        }

    def save(self, path: str | Path) -> Path:
        """Write the plan as JSON (atomically); returns the path.

        One top-level field per line and one waypoint per line: as readable as an
        indented file, and written by the C encoder (``indent`` forces the pure-Python
        one: a 163-waypoint plan took 4.9 ms to encode indented, 1.9 ms so); a planner's
        waypoints (a :class:`WaypointTable`) are written straight from their arrays.
        """
        from .._files import write_atomic

        wps = self.waypoints
        if isinstance(wps, WaypointTable):
            return write_atomic(path, _layout(self.to_dict(waypoints=False), wps.json_lines()))
        return write_atomic(path, _layout(self.to_dict()))

    @classmethod
    def load(cls, path: str | Path) -> Plan:
        """Read a plan file.

        Raises
        ------
        PlanError
            When the file is not readable JSON or not a ``pivotplan.plan/1`` plan.
        """
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, UnicodeDecodeError) as exc:
            raise PlanError(f"cannot read plan file {path}: {exc}") from None
        except json.JSONDecodeError as exc:
            raise PlanError(f"plan file {path} is not valid JSON ({exc.msg}, line {exc.lineno})") from None
        return cls.from_dict(data, where=str(path))

    @classmethod
    def from_dict(cls, data, *, where: str = "plan") -> Plan:
        """Validate and build a plan from its JSON dict: the one typed boundary of plan files.

        Every field a consumer reads is checked here (PLAN_FORMAT.md and
        ``schemas/plan.schema.json``), so that no reader fails later on a malformed one.

        Raises
        ------
        PlanError
            Naming the field and what is wrong with it.
        """
        if not isinstance(data, dict):
            raise PlanError(f"{where}: a plan must be a JSON object")
        if data.get("schema") != PLAN_SCHEMA:
            raise PlanError(f"{where}: schema is {data.get('schema')!r}, expected {PLAN_SCHEMA!r}")
        for key in ("planner", "status", "problem", "object", "settings", "waypoints", "stats"):
            if key not in data:
                raise PlanError(f"{where}: field '{key}' is missing")
        if data["planner"] not in PLANNERS:
            raise PlanError(f"{where}: planner is {data['planner']!r}, expected one of {list(PLANNERS)}")
        try:
            status = PlanStatus(data["status"])
        except ValueError:
            raise PlanError(f"{where}: unknown status {data['status']!r}") from None
        reason = data.get("reason")
        if reason is not None and not isinstance(reason, str):
            raise PlanError(f"{where}: reason must be a string or null, got {reason!r}")
        for key in ("problem", "object", "settings", "stats"):
            if not isinstance(data[key], dict):
                raise PlanError(
                    f"{where}: field '{key}' must be a JSON object, got {type(data[key]).__name__}"
                )
        if status is PlanStatus.SOLVED:
            _check_object(data["object"], where)
            _check_settings(data["settings"], where)
        grasps = _grasps(data.get("grasps"), where)
        if not isinstance(data["waypoints"], list):
            raise PlanError(f"{where}: field 'waypoints' must be a list")
        waypoints = _waypoints(data["waypoints"], grasps, where)
        return cls(
            planner=str(data["planner"]),
            status=status,
            reason=reason,
            problem=data["problem"],
            object=data["object"],
            settings=data["settings"],
            grasps=grasps,
            waypoints=waypoints,
            stats=data["stats"],
        )

    def arrives_held(self) -> list[bool]:
        """Whether the motion arriving at each waypoint holds the object (waypoint 0: its mode).

        The first waypoint of a grasp is reached by the open gripper's approach, so it is
        not held on the way in, though the grasp closes there.
        """
        wps = self.waypoints
        return [
            w.mode in HELD_MODES
            and (k == 0 or (wps[k - 1].mode in HELD_MODES and wps[k - 1].grasp == w.grasp))
            for k, w in enumerate(wps)
        ]

    def gripper_poses(self) -> np.ndarray:
        """``T_world_gripper`` of every waypoint, ``(n, 4, 4)``."""
        t = self.waypoints
        if isinstance(t, WaypointTable):
            return _poses(t.gripper_pos, t.gripper_quat_wxyz)
        return _poses([w.gripper_pos for w in t], [w.gripper_quat_wxyz for w in t])

    def object_poses(self) -> np.ndarray:
        """``T_world_object`` of every waypoint, ``(n, 4, 4)``."""
        t = self.waypoints
        if isinstance(t, WaypointTable):
            return _poses(t.object_pos, t.object_quat_wxyz)
        return _poses([w.object_pos for w in t], [w.object_quat_wxyz for w in t])

    def open_hand_corners(self, k: int) -> np.ndarray | None:
        """The open hand's boxes on the free motion into waypoint ``k``, as their corners in
        the gripper frame, ``(8 b, 3)`` (``itertools.product((-1, 1), repeat=3)`` order per
        box), or None: as wide as the grasp the hand left, else the one it goes to."""
        wps = self.waypoints
        gid = next((w.grasp for w in reversed(wps[:k]) if w.grasp is not None), None) or next(
            (w.grasp for w in wps[k:] if w.grasp is not None), None
        )
        boxes = list(self.grasps[gid].gripper_boxes or []) if gid is not None and gid in self.grasps else []
        if not boxes:
            return None
        c = np.array([b["center"] for b in boxes], dtype=float)
        h = np.array([b["half_extents"] for b in boxes], dtype=float)
        signs = np.array(list(itertools.product((-1, 1), repeat=3)), dtype=float)
        return (c[:, None, :] + signs[None] * h[:, None, :]).reshape(-1, 3)

    def held_segments(self) -> list[tuple[int, int, str]]:
        """Runs of held waypoints with one grasp, as ``(first, last, grasp)`` (inclusive indices).

        A run ends at a free waypoint or where the grasp changes.
        """
        runs: list[tuple[int, int, str]] = []
        for k, w in enumerate(self.waypoints):
            if w.mode not in HELD_MODES:
                continue
            if runs and runs[-1][1] == k - 1 and runs[-1][2] == w.grasp:
                runs[-1] = (runs[-1][0], k, w.grasp)
            else:
                runs.append((k, k, w.grasp))
        return runs


def _numbers(value, shape: tuple, what: str, where: str, *, nonnegative: bool = False) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if isinstance(value, str) or arr is None or arr.shape != shape or not np.all(np.isfinite(arr)):
        n = "x".join(map(str, shape))
        raise PlanError(f"{where}: {what} must be {n} finite numbers, got {value!r}")
    if nonnegative and np.any(arr < 0):
        raise PlanError(f"{where}: {what} must not be negative, got {value!r}")
    return arr


def _check_object(obj: dict, where: str) -> None:
    for key in ("mesh", "mesh_to_object", "com"):
        if key not in obj:
            raise PlanError(f"{where}: object.{key} is missing")
    if not isinstance(obj["mesh"], str) or not obj["mesh"]:
        raise PlanError(f"{where}: object.mesh must name the mesh file, got {obj['mesh']!r}")
    _numbers(obj["mesh_to_object"], (4, 4), "object.mesh_to_object", where)
    _numbers(obj["com"], (3,), "object.com", where)


def _check_settings(settings: dict, where: str) -> None:
    for key in ("tilt_limit_deg", "friction_table"):
        value = settings.get(key)
        if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
            raise PlanError(f"{where}: settings.{key} must be a number, got {value!r}")
    for key in ("workspace_min", "workspace_max"):
        if key in settings:
            _numbers(settings[key], (3,), f"settings.{key}", where)


def _grasps(raw, where: str) -> dict:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise PlanError(f"{where}: field 'grasps' must be a JSON object keyed by grasp id")
    grasps = {}
    for gid, g in raw.items():
        at = f"{where}: grasp {gid!r}"
        if not isinstance(g, dict):
            raise PlanError(f"{at} must be a JSON object")
        boxes = g.get("gripper_boxes", [])
        if not isinstance(boxes, list):
            raise PlanError(f"{at}: gripper_boxes must be a list of boxes, got {boxes!r}")
        for i, b in enumerate(boxes):
            if not isinstance(b, dict):
                raise PlanError(f"{at}: gripper box {i} must be a JSON object with center and half_extents")
            _numbers(b.get("center"), (3,), f"gripper box {i} center", at)
            _numbers(b.get("half_extents"), (3,), f"gripper box {i} half_extents", at, nonnegative=True)
        p1 = _numbers(g.get("p1"), (3,), "p1", at)
        p2 = _numbers(g.get("p2"), (3,), "p2", at)
        grasps[str(gid)] = PlanGrasp(p1, p2, tuple(boxes))
    return grasps


def _waypoints(raw: list, grasps: dict, where: str) -> WaypointTable | tuple:
    """A plan file's waypoints: a :class:`WaypointTable` of their arrays.

    Each waypoint's mode and grasp are checked as :func:`_waypoint` checks them, and the
    numbers of all waypoints at once. Waypoints that JSON cannot give as such (not lists
    of numbers: a dict built in Python may hold arrays or tuples), and any that fail a
    check, are read one by one by :func:`_waypoint` instead, which names the first bad
    one; then the plan holds a tuple of :class:`Waypoint`, as it did before."""
    if not raw:
        return ()
    rows = [_pose_row(w, grasps) for w in raw]
    if all(r is not None for r in rows):
        try:
            arr = np.array(rows, dtype=float)
        except (TypeError, ValueError, OverflowError):  # a number that is not one
            arr = None
        if arr is not None and arr.shape == (len(rows), 14) and np.isfinite(arr).all():
            modes = [w["mode"] for w in raw]
            gids = [None if w.get("grasp") is None else str(w["grasp"]) for w in raw]
            cols = (arr[:, 0:3], arr[:, 3:7], arr[:, 7:10], arr[:, 10:14])
            return WaypointTable(modes, gids, *(c.copy() for c in cols))
    return tuple(_waypoint(w, k, grasps, where) for k, w in enumerate(raw))


_POSE_FIELDS = (("object_pos", 3), ("object_quat_wxyz", 4), ("gripper_pos", 3), ("gripper_quat_wxyz", 4))


def _pose_row(w, grasps: dict) -> list | None:
    """A JSON waypoint's 14 pose numbers in file order, unconverted, or None when it is not
    a JSON object with a known mode, a listed grasp (when held) and four lists of 3, 4, 3
    and 4 entries."""
    if type(w) is not dict:
        return None
    mode, gid = w.get("mode"), w.get("grasp")
    if type(mode) is not str or mode not in MODES:
        return None
    if mode != "free" and (gid is None or str(gid) not in grasps):
        return None
    row: list = []
    for key, width in _POSE_FIELDS:
        v = w.get(key)
        if type(v) is not list or len(v) != width:
            return None
        row += v
    return row


def _waypoint(w, k: int, grasps: dict, where: str) -> Waypoint:
    try:
        if not isinstance(w, dict):
            raise ValueError("a waypoint must be a JSON object")
        mode = w["mode"]
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}")
        gid = w.get("grasp")
        if mode != "free" and gid is None:
            raise ValueError(f"a {mode} waypoint must name its grasp")
        if mode != "free" and str(gid) not in grasps:
            raise ValueError(f"grasp {gid!r} is not listed in 'grasps'")
        return Waypoint(
            mode,
            None if gid is None else str(gid),
            _vec(w["object_pos"], 3),
            _vec(w["object_quat_wxyz"], 4),
            _vec(w["gripper_pos"], 3),
            _vec(w["gripper_quat_wxyz"], 4),
        )
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        raise PlanError(f"{where}: waypoint {k} is malformed ({exc})") from None


def _vec(value, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"expected {n} finite numbers, got {value!r}")
    return arr


def load_plan_mesh(plan: Plan, cache: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The ORIGINAL mesh that a plan names, mapped into the object frame.

    The file's bytes are checked against ``object.mesh_sha256`` so that a plan is
    never checked or simulated against a different object.

    Parameters
    ----------
    plan : Plan
    cache : dict, optional
        Reused between calls, keyed by (path, digest).

    Returns
    -------
    vertices_obj : (n, 3) float
        Vertices in the object frame (the file mapped by ``mesh_to_object``).
    faces : (m, 3) int

    Raises
    ------
    PlanError
        When the mesh file is missing, changed or unreadable.
    """
    import hashlib

    import trimesh

    cache = {} if cache is None else cache
    obj = plan.object or {}
    path = Path(str(obj.get("mesh", "")))
    key = (str(path), obj.get("mesh_sha256"))
    if key in cache:
        return cache[key]
    if not path.is_file():
        raise PlanError(f"the plan's mesh file {path} is not there; the original mesh is needed")
    data = path.read_bytes()
    if obj.get("mesh_sha256") and hashlib.sha256(data).hexdigest() != obj["mesh_sha256"]:
        raise PlanError(f"{path} has changed since the plan was made (its SHA-256 differs)")
    try:
        T = np.asarray(obj["mesh_to_object"], dtype=float).reshape(4, 4)
        # force="mesh" gives a Trimesh; trimesh.load is annotated with the Geometry base class.
        mesh = cast("trimesh.Trimesh", trimesh.load(str(path), force="mesh"))
    except Exception as exc:
        raise PlanError(f"cannot read the plan's mesh {path}: {exc}") from None
    V = np.asarray(mesh.vertices) @ T[:3, :3].T + T[:3, 3]
    cache[key] = (V, np.asarray(mesh.faces))
    return cache[key]


def _waypoint_dicts(waypoints) -> list[dict]:
    if isinstance(waypoints, WaypointTable):
        return waypoints.to_dicts()
    return [w.to_dict() for w in waypoints]


def _poses(pos, quat_wxyz) -> np.ndarray:
    """Poses ``(n, 4, 4)`` of positions ``(n, 3)`` and unit quaternions ``(n, 4)``."""
    T = np.zeros((len(pos), 4, 4))
    if len(pos):
        T[:, :3, :3] = matrix_from_quaternion(np.asarray(quat_wxyz, dtype=float))
        T[:, :3, 3] = np.asarray(pos, dtype=float)
    T[:, 3, 3] = 1.0
    return T


def _layout(d: dict, waypoint_lines: list[str] | None = None) -> str:
    """``d`` as JSON text: one top-level field per line, its waypoints one per line (given
    as ``waypoint_lines``, their JSON text, or encoded here)."""
    parts = []
    for key, value in d.items():
        if key == "waypoints" and waypoint_lines is not None:
            lines = waypoint_lines
        elif key == "waypoints" and value:
            lines = [json.dumps(w) for w in value]
        else:
            lines = []
        if lines:
            body = "[\n" + ",\n".join("  " + w for w in lines) + "\n ]"
        elif key == "waypoints":
            body = "[]"
        else:
            body = json.dumps(value)
        parts.append(f" {json.dumps(key)}: {body}")
    return "{\n" + ",\n".join(parts) + "\n}\n"
