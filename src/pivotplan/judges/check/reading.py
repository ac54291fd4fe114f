"""Reading a plan for the checker: its numbers as written, and the arrays the rules use.

Every ``*_quat_wxyz`` must be a unit quaternion (rule ``quaternion``): the checker reads
the numbers as written and does not normalise them silently. A finite, non-zero
quaternion off unit is flagged with its norm, and the other rules are then checked with
the rotation it denotes (the quaternion normalised), so they report only what is wrong
besides the scale. A zero or non-finite quaternion, or a non-finite position
(``format``), denotes no pose: each one is flagged and the geometric rules are not
checked, rather than judged on a made-up pose. A zero or non-finite quaternion in the
problem skips only the ``start`` or ``end`` comparison that needs it.

The waypoints are read as arrays, ``(n, 3)`` and ``(n, 4)`` (a planner's
:class:`~pivotplan.plans.waypoints.WaypointTable` holds them so already); only the
waypoints whose numbers may be at fault are then read one by one, to word what is wrong.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...geometry.rotations import matrix_from_quaternion, unit
from ...plans.modes import HELD_MODES, MODES
from ...plans.planfile import Plan
from ...plans.waypoints import WaypointTable
from .contacts import TableContacts, table_contacts
from .mesh import CheckMesh, check_mesh
from .report import Violation
from .segments import spread
from .tolerances import CheckTolerances

__all__ = ["EndState", "GripperBoxes", "PlanArrays", "read_plan"]


@dataclass(frozen=True)
class EndState:
    """The problem's initial or final state, to compare a waypoint with.

    Attributes
    ----------
    which : str
        ``initial`` or ``final``.
    waypoint : int
    rule : str
        ``start`` or ``end``.
    R_obj2world, R_grip2world : (3, 3) float
    p1_obj, p2_obj : (3,) float
        The problem's grasp contacts, object frame.
    """

    which: str
    waypoint: int
    rule: str
    R_obj2world: np.ndarray
    R_grip2world: np.ndarray
    p1_obj: np.ndarray
    p2_obj: np.ndarray


@dataclass(frozen=True, eq=False)
class GripperBoxes:
    """The gripper boxes of every held waypoint whose grasp the plan has (``b`` in all).

    Boxes are in waypoint order, and in the grasp's order within a waypoint.

    Attributes
    ----------
    waypoint : (b,) int
    index : (b,) int
        The box's place in its grasp's ``gripper_boxes``.
    half_extents : (b, 3) float
    centers_world : (b, 3) float
    centers_obj : (b, 3) float
        Object frame.
    R_box2obj : (b, 3, 3) float
        The gripper frame's rotation into the object frame.
    """

    waypoint: np.ndarray
    index: np.ndarray
    half_extents: np.ndarray
    centers_world: np.ndarray
    centers_obj: np.ndarray
    R_box2obj: np.ndarray


@dataclass(frozen=True, eq=False)
class PlanArrays:
    """A readable plan as the rules see it (``n`` waypoints), every field batched over waypoints.

    Attributes
    ----------
    plan : Plan
    mesh : CheckMesh
        The original mesh, object frame.
    diagonal : float
        The mesh's bounding-box diagonal, metres.
    tol : float
        The length tolerance, metres.
    tolerances : CheckTolerances
    tilt_limit_deg : float
    workspace_min, workspace_max : (3,) float
    frictions : list of float
        The nominal table friction and, when the plan gives an interval, both its ends.
    ends : list of EndState
        The problem's states that can be compared.
    com_obj : (3,) float
    modes : tuple of str, (n,)
    mode_index : (n,) int
        The place of each mode in :data:`~pivotplan.plans.modes.MODES`; -1 for another.
    grasp_names : tuple of (str or None), (n,)
    held : (n,) bool
        The waypoint's mode holds the object.
    prev_same : (n,) bool
        Held, and so is the previous waypoint, with the same grasp.
    grasp_row : (n,) int
        Held, the grasp it names in the plan's ``grasps`` (its place in their order); -1
        when free or not in the plan.
    R_obj2world, R_grip2world : (n, 3, 3) float
    t_obj_world, t_grip_world : (n, 3) float
        The object and gripper frames' origins.
    turn_obj_deg, turn_grip_deg, turn_rel_deg : (n,) float
        Rotation of the object, the gripper and the object relative to the gripper from
        the previous waypoint (0 at waypoint 0).
    com_world : (n, 3) float
    grasp_axis_world : (n, 3) float
        Unit grasp axis p1 -> p2 where ``grasp_row >= 0`` (else 0).
    grasp_mid_world : (n, 3) float
        Midpoint of the grasp's contacts (Q) where ``grasp_row >= 0`` (else 0).
    contacts : TableContacts
        The lowest point and the vertices on the table, per waypoint.
    boxes : GripperBoxes
    """

    plan: Plan
    mesh: CheckMesh
    diagonal: float
    tol: float
    tolerances: CheckTolerances
    tilt_limit_deg: float
    workspace_min: np.ndarray
    workspace_max: np.ndarray
    frictions: list
    ends: list
    com_obj: np.ndarray
    modes: tuple
    mode_index: np.ndarray
    grasp_names: tuple
    held: np.ndarray
    prev_same: np.ndarray
    grasp_row: np.ndarray
    R_obj2world: np.ndarray
    R_grip2world: np.ndarray
    t_obj_world: np.ndarray
    t_grip_world: np.ndarray
    turn_obj_deg: np.ndarray
    turn_grip_deg: np.ndarray
    turn_rel_deg: np.ndarray
    com_world: np.ndarray
    grasp_axis_world: np.ndarray
    grasp_mid_world: np.ndarray
    contacts: TableContacts
    boxes: GripperBoxes

    @property
    def n(self) -> int:
        return len(self.modes)

    @property
    def on_grasp(self) -> np.ndarray:
        """``(n,)`` bool: held, on a grasp of the plan."""
        return self.grasp_row >= 0

    def mode_is(self, *modes: str) -> np.ndarray:
        """``(n,)`` bool: the waypoint's mode is one of ``modes`` (of :data:`MODES`)."""
        return _mode_mask(self.mode_index, modes)


def numbers(value, n: int) -> np.ndarray | None:
    """``value`` as ``n`` floats (NaN and infinities kept), or None when it is not that."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None
    return arr if arr.shape == (n,) else None


def quaternion_fault(q: np.ndarray, norm_tol: float) -> tuple[float, str, bool] | None:
    """What is wrong with the quaternion ``q`` (4,): None when it is unit.

    Returns ``(size, message, usable)``: ``usable`` says whether ``q`` still denotes a
    rotation (finite and non-zero, so that normalising it is meaningful).
    """
    shown = np.round(q, 6).tolist()
    if not np.all(np.isfinite(q)):
        return float(np.sum(~np.isfinite(q))), f"{shown} is not finite (NaN or infinite)", False
    norm = float(np.linalg.norm(q))
    if norm < 1e-9:
        return 1.0, f"{shown} is zero (norm {norm:.3g}): it denotes no rotation", False
    if abs(norm - 1.0) > norm_tol:
        return (
            abs(norm - 1.0),
            f"{shown} has norm {norm:.9g}, not 1 (tolerance {norm_tol:g}): "
            "the contract needs unit quaternions",
            True,
        )
    return None


def after_first(first, rest: np.ndarray) -> np.ndarray:
    """``rest`` ``(n - 1, ...)`` after one more element ``first``, ``(n, ...)``: a quantity
    "from the previous waypoint", at every waypoint."""
    return np.concatenate((np.full((1, *rest.shape[1:]), first, dtype=rest.dtype), rest))


def step_angles_deg(R: np.ndarray) -> np.ndarray:
    """Angles (deg) between consecutive rotations ``R (n, 3, 3)``; element 0 is 0."""
    c = (np.einsum("nij,nij->n", R[:-1], R[1:]) - 1.0) / 2.0
    return after_first(0.0, np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _settings(plan: Plan, bad) -> tuple | None:
    """Tilt limit, workspace and frictions, or None when the settings lack them."""
    settings = plan.settings
    need = ("tilt_limit_deg", "friction_table", "workspace_min", "workspace_max")
    missing = [k for k in need if k not in settings]
    if missing:
        bad(None, "format", len(missing), f"settings lack {missing}: the rules cannot be checked")
        return None
    # The problem's tilt limit holds when it gives one (PLAN_FORMAT.md), else the setting.
    prob_tilt = (plan.problem or {}).get("tilt_limit_deg")
    tilt_limit = float(prob_tilt if prob_tilt is not None else settings["tilt_limit_deg"])
    if prob_tilt is not None and abs(float(settings["tilt_limit_deg"]) - tilt_limit) > 1e-9:
        bad(
            None,
            "format",
            abs(float(settings["tilt_limit_deg"]) - tilt_limit),
            "settings.tilt_limit_deg differs from the problem's tilt_limit_deg",
        )
    ws_min = np.asarray(settings["workspace_min"], dtype=float)
    ws_max = np.asarray(settings["workspace_max"], dtype=float)
    # A plan made for a friction known only within an interval must hold for all of it;
    # the friction rule is linear in mu, so both ends (and the nominal value) suffice.
    mus = [float(settings["friction_table"])]
    mu_range = numbers(settings.get("friction_table_range"), 2)
    if settings.get("friction_table_range") is not None:
        if mu_range is None or not (np.all(np.isfinite(mu_range)) and 0 < mu_range[0] <= mu_range[1]):
            bad(None, "format", 0, "settings.friction_table_range must be two numbers 0 < lo <= hi")
        else:
            mus += [float(mu_range[0]), float(mu_range[1])]
    return tilt_limit, ws_min, ws_max, mus


def _boxes(plan: Plan, bad) -> dict:
    boxes = {}
    for gid, g in plan.grasps.items():
        try:
            c = np.array([b["center"] for b in g.gripper_boxes], dtype=float).reshape(-1, 3)
            h = np.array([b["half_extents"] for b in g.gripper_boxes], dtype=float).reshape(-1, 3)
        except (KeyError, TypeError, ValueError):
            bad(None, "format", 0, f"grasp {gid}: gripper_boxes are malformed")
            c, h = np.zeros((0, 3)), np.zeros((0, 3))
        boxes[gid] = (c, h)
    return boxes


def _ends(plan: Plan, norm_tol: float, bad) -> list[EndState]:
    """The problem's initial and final states that can be compared with the waypoints."""
    prob = plan.problem or {}
    last = len(plan.waypoints) - 1
    ends = []
    for which, k in (("initial", 0), ("final", last)):
        rule = "start" if which == "initial" else "end"
        st = prob.get(which)
        if not isinstance(st, dict):
            bad(k, rule, 0, f"the plan's problem has no {which} state")
            continue
        try:
            quats = {name: numbers(st[name], 4) for name in ("object_quat_wxyz", "gripper_quat_wxyz")}
            p1 = np.asarray(st["grasp"]["p1"], float)
            p2 = np.asarray(st["grasp"]["p2"], float)
        except (KeyError, TypeError, ValueError):
            quats = {}
        if (
            len(quats) != 2
            or any(q is None for q in quats.values())
            or p1.shape != (3,)
            or p2.shape != (3,)
            or not np.all(np.isfinite(np.r_[p1, p2]))
        ):
            bad(k, rule, 0, f"the problem's {which} state is malformed")
            continue
        usable = True
        for name, q in quats.items():
            assert q is not None  # checked above
            fault = quaternion_fault(q, norm_tol)
            if fault is not None:
                bad(None, "quaternion", fault[0], f"problem.{which}.{name} {fault[1]}")
                usable = usable and fault[2]
        if usable:  # else there is no rotation to compare the waypoint with
            q_o, q_g = quats["object_quat_wxyz"], quats["gripper_quat_wxyz"]
            assert q_o is not None and q_g is not None  # checked above
            R_o = matrix_from_quaternion(unit(q_o))
            R_g = matrix_from_quaternion(unit(q_g))
            ends.append(EndState(which, k, rule, R_o, R_g, p1, p2))
    return ends


_POSITIONS = ("object_pos", "gripper_pos")
_QUATERNIONS = ("object_quat_wxyz", "gripper_quat_wxyz")


def _columns(waypoints) -> dict[str, np.ndarray] | None:
    """The waypoints' positions ``(n, 3)`` and quaternions ``(n, 4)`` by name, as written; None
    when some waypoint's field is not that many numbers."""
    n = len(waypoints)
    out = {}
    for name, width in [(p, 3) for p in _POSITIONS] + [(q, 4) for q in _QUATERNIONS]:
        try:
            if isinstance(waypoints, WaypointTable):
                arr = np.asarray(getattr(waypoints, name), dtype=float)
            else:
                arr = np.array([getattr(w, name) for w in waypoints], dtype=float)
        except (TypeError, ValueError):
            return None
        if arr.shape != (n, width):
            return None
        out[name] = arr
    return out


def _doubtful(columns: dict[str, np.ndarray], norm_tol: float) -> np.ndarray:
    """``(n,)`` bool: the waypoints that may have a fault to report (a superset: each is
    then read on its own, by :func:`_read_waypoint`)."""
    doubt = np.zeros(len(columns["object_pos"]), dtype=bool)
    for name in _POSITIONS:
        doubt |= ~np.isfinite(columns[name]).all(axis=1)
    for name in _QUATERNIONS:
        norm = np.sqrt((columns[name] ** 2).sum(axis=1))
        doubt |= ~np.isfinite(norm) | (norm < 2e-9) | (np.abs(norm - 1.0) > norm_tol * (1.0 - 1e-6) - 1e-12)
    return doubt


def _read_waypoint(k: int, w, norm_tol: float, bad) -> tuple[bool, dict]:
    """Flag what is unreadable in waypoint ``k``; whether its pose is defined, and its
    positions and quaternions as written (by name, those that are numbers enough)."""
    defined = True
    fields = {}
    for name in _POSITIONS:
        p = numbers(getattr(w, name), 3)
        if p is None:
            bad(k, "format", 0, f"{name} is {getattr(w, name)!r}, not 3 numbers")
            defined = False
            continue
        if not np.all(np.isfinite(p)):
            bad(k, "format", np.sum(~np.isfinite(p)), f"{name} {p.tolist()} is not finite (NaN or infinite)")
            defined = False
        fields[name] = p
    for name in _QUATERNIONS:
        q = numbers(getattr(w, name), 4)
        if q is None:
            bad(k, "format", 0, f"{name} is {getattr(w, name)!r}, not 4 numbers")
            defined = False
            continue
        fault = quaternion_fault(q, norm_tol)
        if fault is not None:
            bad(k, "quaternion", fault[0], f"{name} {fault[1]}")
            defined = defined and fault[2]
        fields[name] = q
    return defined, fields


def _poses(plan: Plan, norm_tol: float, bad) -> tuple[dict | None, np.ndarray | None]:
    """The waypoints' positions and quaternions (as written) and the centre of mass; flags
    what is unreadable.

    Returns the positions ``(n, 3)`` and quaternions ``(n, 4)`` by name, and the centre of
    mass, or None for both when some waypoint pose (or the centre of mass) is undefined.
    Waypoints are read as arrays; only those that may be at fault are read one by one
    (all of them when some field is not numbers of the right length).
    """
    wps = plan.waypoints
    columns = _columns(wps)
    rows = range(len(wps)) if columns is None else np.flatnonzero(_doubtful(columns, norm_tol)).tolist()
    defined, read = True, []
    for k in rows:
        ok, fields = _read_waypoint(k, wps[k], norm_tol, bad)
        defined = ok and defined
        read.append(fields)
    com = numbers((plan.object or {}).get("com"), 3)
    if com is None or not np.all(np.isfinite(com)):
        bad(None, "format", 0, f"object.com is {(plan.object or {}).get('com')!r}, not 3 finite numbers")
        defined = False
    if not defined:
        return None, None
    if columns is None:  # every waypoint was read on its own, and each is defined
        columns = {name: np.array([r[name] for r in read]) for name in (*_POSITIONS, *_QUATERNIONS)}
    return columns, com


def read_plan(
    plan: Plan, vertices_obj: np.ndarray, faces: np.ndarray, t: CheckTolerances
) -> tuple[PlanArrays | None, list[Violation]]:
    """Read a solved plan with waypoints for the rules.

    Parameters
    ----------
    plan : Plan
    vertices_obj : (v, 3) float
        The original mesh's vertices, object frame, metres.
    faces : (m, 3) int
    t : CheckTolerances

    Returns
    -------
    arrays : PlanArrays or None
        None when the settings or a pose cannot be read: the geometric rules are then
        not checked.
    violations : list of Violation
        ``format`` and ``quaternion`` violations found while reading, and ``start`` /
        ``end`` ones for a problem state that is missing or malformed.
    """
    out: list[Violation] = []

    def bad(k, rule, size, msg):
        out.append(Violation(k, rule, float(size), msg))

    read = _settings(plan, bad)
    if read is None:
        return None, out
    tilt_limit, ws_min, ws_max, mus = read
    boxes = _boxes(plan, bad)
    ends = _ends(plan, t.quat_norm, bad)
    columns, com = _poses(plan, t.quat_norm, bad)
    if columns is None or com is None:
        return None, out
    mesh = check_mesh(vertices_obj, faces)
    diag = mesh.diagonal
    tol = t.length_for(diag)
    modes, mode_index, names, held, prev_same, grasp_row = _labels(plan)
    R_o = matrix_from_quaternion(unit(columns["object_quat_wxyz"]))
    R_g = matrix_from_quaternion(unit(columns["gripper_quat_wxyz"]))
    R_grip2obj = np.transpose(R_o, (0, 2, 1)) @ R_g
    t_o, t_g = columns["object_pos"], columns["gripper_pos"]
    axis_world, mid_world = _grasps_world(plan, grasp_row, R_o, t_o)
    arrays = PlanArrays(
        plan=plan,
        mesh=mesh,
        diagonal=diag,
        tol=tol,
        tolerances=t,
        tilt_limit_deg=tilt_limit,
        workspace_min=ws_min,
        workspace_max=ws_max,
        frictions=mus,
        ends=ends,
        com_obj=com,
        modes=modes,
        mode_index=mode_index,
        grasp_names=names,
        held=held,
        prev_same=prev_same,
        grasp_row=grasp_row,
        R_obj2world=R_o,
        R_grip2world=R_g,
        t_obj_world=t_o,
        t_grip_world=t_g,
        turn_obj_deg=step_angles_deg(R_o),
        turn_grip_deg=step_angles_deg(R_g),
        turn_rel_deg=step_angles_deg(R_grip2obj),
        com_world=R_o @ com + t_o,
        grasp_axis_world=axis_world,
        grasp_mid_world=mid_world,
        contacts=table_contacts(mesh.contact_candidates, R_o, t_o, tol),
        boxes=_gripper_boxes(boxes, list(plan.grasps), grasp_row, R_o, R_g, R_grip2obj, t_o, t_g),
    )
    return arrays, out


def _labels(plan: Plan) -> tuple[tuple, np.ndarray, tuple, np.ndarray, np.ndarray, np.ndarray]:
    """What each of the ``n`` waypoints names: ``modes``, ``mode_index``, ``grasp_names``,
    ``held``, ``prev_same`` and ``grasp_row`` as in :class:`PlanArrays`."""
    wps = plan.waypoints
    if isinstance(wps, WaypointTable):
        modes, names = tuple(wps.modes), tuple(wps.grasps)
    else:
        modes, names = tuple(w.mode for w in wps), tuple(w.grasp for w in wps)
    code = {m: i for i, m in enumerate(MODES)}
    try:
        mode_index = np.array([code.get(m, -1) for m in modes], dtype=int)
    except TypeError:  # a mode that is not even hashable is no mode
        mode_index = np.array([code.get(m, -1) if isinstance(m, str) else -1 for m in modes], dtype=int)
    held = _mode_mask(mode_index, HELD_MODES)
    same_name = np.array([False] + [a == b for a, b in zip(names[1:], names[:-1], strict=True)], dtype=bool)
    prev_same = held & after_first(False, held[:-1]) & same_name  # waypoint 0's arrival is not in the plan
    row_of = {gid: i for i, gid in enumerate(plan.grasps)}
    grasp_row = np.array(
        [row_of.get(g or "", -1) if h else -1 for g, h in zip(names, held.tolist(), strict=True)], dtype=int
    )
    return modes, mode_index, names, held, prev_same, grasp_row


def _mode_mask(mode_index: np.ndarray, modes) -> np.ndarray:
    """``(n,)`` bool: the mode (by its place in :data:`MODES`, ``(n,)``) is one of ``modes``."""
    out = np.zeros(len(mode_index), dtype=bool)
    for m in modes:
        out |= mode_index == MODES.index(m)
    return out


def _grasps_world(
    plan: Plan, grasp_row: np.ndarray, R_o: np.ndarray, t_o: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The unit grasp axis and the contacts' midpoint of each waypoint's grasp, world frame,
    ``(n, 3)`` each (0 where ``grasp_row`` is -1)."""
    p1 = np.array([np.asarray(g.p1, dtype=float) for g in plan.grasps.values()]).reshape(-1, 3)
    p2 = np.array([np.asarray(g.p2, dtype=float) for g in plan.grasps.values()]).reshape(-1, 3)
    on = grasp_row >= 0
    axis_obj, mid_obj = np.zeros((len(grasp_row), 3)), np.zeros((len(grasp_row), 3))
    axis_obj[on] = unit(p2 - p1)[grasp_row[on]]
    mid_obj[on] = ((p1 + p2) / 2.0)[grasp_row[on]]
    axis = np.where(on[:, None], _apply(R_o, axis_obj), 0.0)
    return axis, np.where(on[:, None], _apply(R_o, mid_obj) + t_o, 0.0)


def _apply(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R[k] @ v[k]`` for rotations ``(n, 3, 3)`` and vectors ``(n, 3)``."""
    return np.einsum("nij,nj->ni", R, v)


def _gripper_boxes(
    boxes: dict,
    grasp_ids: list,
    grasp_row: np.ndarray,
    R_o: np.ndarray,
    R_g: np.ndarray,
    R_grip2obj: np.ndarray,
    t_o: np.ndarray,
    t_g: np.ndarray,
) -> GripperBoxes:
    """Every box of every waypoint on a grasp of the plan, world and object frames."""
    per_grasp = [boxes[gid] for gid in grasp_ids]
    count = np.array([len(c) for c, _ in per_grasp], dtype=int)
    offset = np.cumsum(count) - count
    c_grip = np.concatenate([c for c, _ in per_grasp] + [np.zeros((0, 3))])
    h_grip = np.concatenate([h for _, h in per_grasp] + [np.zeros((0, 3))])
    ks = np.flatnonzero(grasp_row >= 0)
    n_box = count[grasp_row[ks]]
    owner, index = spread(n_box)
    k = ks[owner]
    row = offset[grasp_row[k]] + index
    centers_world = (R_g[k] @ c_grip[row][:, :, None])[:, :, 0] + t_g[k]
    return GripperBoxes(
        waypoint=k,
        index=index,
        half_extents=h_grip[row],
        centers_world=centers_world,
        centers_obj=(np.transpose(R_o[k], (0, 2, 1)) @ (centers_world - t_o[k])[:, :, None])[:, :, 0],
        R_box2obj=R_grip2obj[k],
    )
