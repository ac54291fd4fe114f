"""The rules of the plan file contract (PLAN_FORMAT.md) and the paper, one function each.

Each rule reads a :class:`~.reading.PlanArrays` and yields the :class:`~.report.Violation`
of its name. :data:`RULE_CHECKS` holds them by name, in the order the checker runs them
(which is also the order of violations at one waypoint). ``format`` and ``quaternion``
are found while reading the plan (:mod:`.reading`); ``format`` here covers the
waypoints' grasp names.

Conventions the rules rely on (from the contract): the mode of a waypoint is the mode of
the motion arriving at it, so pivot waypoints must be stable, and a roll or carry
waypoint keeps the relative pose of the held waypoint before it.

Every rule computes its quantity at all waypoints at once (NumPy over ``(n, ...)``
arrays) and then words a violation for each waypoint where it is broken, in waypoint
order; a Python loop runs only over those waypoints (and over the few free ones, for
``free-stable``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from ...geometry.polygon import convex_polygon_2d, polygon_signed_distance
from ...geometry.rotations import unit
from .clearance import boxes_hit
from .reading import PlanArrays, after_first
from .report import Violation

__all__ = ["RULES", "RULE_CHECKS", "rule"]

Rule = Callable[[PlanArrays], Iterator[Violation]]

#: Rule name -> its check, in the order they run.
RULE_CHECKS: dict[str, Rule] = {}


def rule(name: str):
    """Register a rule's check under its name."""

    def register(fn: Rule) -> Rule:
        RULE_CHECKS[name] = fn
        return fn

    return register


def _angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    c = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _acos_deg(c: np.ndarray) -> np.ndarray:
    """Angles, degrees, of cosines ``(...)`` (clipped to [-1, 1])."""
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products of ``(n, 3)`` arrays, ``(n,)``."""
    return np.einsum("ij,ij->i", a, b)


def _norm(v: np.ndarray) -> np.ndarray:
    """Row-wise lengths of ``(n, d)``, ``(n,)``."""
    return np.sqrt(_dot(v, v))


def _after_held(a: PlanArrays) -> np.ndarray:
    """``(n,)`` bool: held, and so is the previous waypoint (any grasps)."""
    return a.held & after_first(False, a.held[:-1])


def _v(k, name, size, message) -> Violation:
    return Violation(None if k is None else int(k), name, float(size), message)


def _ends(a: PlanArrays, rule_name: str) -> Iterator[Violation]:
    t = a.tolerances
    for e in a.ends:
        if e.rule != rule_name:
            continue
        k = e.waypoint
        ang = _angle_deg(e.R_obj2world, a.R_obj2world[k])
        if ang > t.end_object_deg:
            yield _v(
                k,
                e.rule,
                ang,
                f"object orientation differs from the problem's {e.which} one by {ang:.3f} deg",
            )
        # The problem may put the gripper up to a degree off its grasp axis; the plan
        # must start (end) with that gripper turned exactly onto the axis.
        x = e.R_obj2world @ unit(e.p2_obj - e.p1_obj)
        z = e.R_grip2world[:, 2] - (e.R_grip2world[:, 2] @ x) * x
        z = z / np.linalg.norm(z)
        snapped = np.column_stack([x, np.cross(z, x), z])
        ang = _angle_deg(snapped, a.R_grip2world[k])
        if ang > t.angle_deg:
            yield _v(
                k,
                e.rule,
                ang,
                f"gripper orientation differs from the problem's {e.which} one by {ang:.3f} deg",
            )
        g = a.plan.grasps.get(a.grasp_names[k] or "")
        off = a.tol * t.position_factor
        if g is None or max(np.linalg.norm(g.p1 - e.p1_obj), np.linalg.norm(g.p2 - e.p2_obj)) > off:
            yield _v(
                k, e.rule, 0, f"the {e.which} waypoint does not hold the problem's {e.which} grasp (p1, p2)"
            )


@rule("start")
def check_start(a: PlanArrays) -> Iterator[Violation]:
    """The first waypoint is the problem's initial state (object, gripper, grasp)."""
    yield from _ends(a, "start")


@rule("end")
def check_end(a: PlanArrays) -> Iterator[Violation]:
    """The last waypoint is the problem's final state."""
    yield from _ends(a, "end")


@rule("step")
def check_step(a: PlanArrays) -> Iterator[Violation]:
    """At most ``step_deg`` of object rotation, and of held gripper rotation, per step."""
    limit = a.tolerances.step_deg + a.tolerances.angle_slack_deg
    obj = a.turn_obj_deg > limit
    obj[0] = False
    grip = _after_held(a) & (a.turn_grip_deg > limit)
    for k in np.flatnonzero(obj | grip):
        if obj[k]:
            ang = a.turn_obj_deg[k]
            yield _v(
                k,
                "step",
                ang,
                f"object turns {ang:.3f} deg from the previous waypoint (max {a.tolerances.step_deg})",
            )
        if grip[k]:
            ang = a.turn_grip_deg[k]
            yield _v(k, "step", ang, f"gripper turns {ang:.3f} deg from the previous waypoint")


@rule("grasp-change")
def check_grasp_change(a: PlanArrays) -> Iterator[Violation]:
    """A grasp changes only through a free waypoint."""
    for k in np.flatnonzero(_after_held(a) & ~a.prev_same):
        yield _v(k, "grasp-change", 0, "the grasp changes without a free waypoint between")


@rule("contact")
def check_contact(a: PlanArrays) -> Iterator[Violation]:
    """The object touches the table except when carried, and never goes into it."""
    z = a.contacts.z_min
    touching = a.mode_is("pivot", "roll", "free")
    for k in np.flatnonzero(np.where(touching, np.abs(z) > a.tol, z < -a.tol)):
        if touching[k]:
            yield _v(
                k, "contact", abs(z[k]), f"{a.modes[k]}: lowest point at z = {z[k]:.3g}, not on the table"
            )
        else:
            yield _v(k, "contact", -z[k], f"carry: the object goes {-z[k]:.3g} m into the table")


@rule("format")
def check_grasp_names(a: PlanArrays) -> Iterator[Violation]:
    """A free waypoint names no grasp; a held one names a grasp of the plan."""
    named = np.array([g is not None for g in a.grasp_names], dtype=bool)
    for k in np.flatnonzero(np.where(a.held, a.grasp_row < 0, named)):
        if not a.held[k]:
            yield _v(k, "format", 0, "a free waypoint must have grasp null")
        else:
            yield _v(k, "format", 0, f"waypoint names grasp {a.grasp_names[k]!r}, not in the plan's grasps")


@rule("free-still")
def check_free_still(a: PlanArrays) -> Iterator[Violation]:
    """A released object does not move."""
    d = after_first(0.0, _norm(np.diff(a.t_obj_world, axis=0))) + a.turn_obj_deg * a.diagonal / 57.3
    moves = ~a.held & (d > a.tol * a.tolerances.position_factor)
    moves[0] = False
    for k in np.flatnonzero(moves):
        yield _v(k, "free-still", d[k], "the released object moves")


@rule("free-stable")
def check_free_stable(a: PlanArrays) -> Iterator[Violation]:
    """A released object is statically stable on the real mesh: the centre of mass over its support."""
    margin: dict[bytes, float] = {}  # a released object rests at the same pose for several waypoints
    for k in np.flatnonzero(~a.held).tolist():
        support, com = a.contacts.at(k)[:, :2], a.com_world[k, :2]
        key = support.tobytes() + com.tobytes()
        if key not in margin:
            poly = convex_polygon_2d(support)
            margin[key] = polygon_signed_distance(com, poly) if len(poly) else -np.inf
        m = margin[key]
        if not m > 0:
            yield _v(
                k,
                "free-stable",
                -m if np.isfinite(m) else 0.0,
                "the released object is not statically stable (centre of mass outside its support)",
            )


@rule("on-grasp")
def check_on_grasp(a: PlanArrays) -> Iterator[Violation]:
    """The gripper's origin is at the contacts' midpoint and its x axis on the grasp axis."""
    e = _norm(a.grasp_mid_world - a.t_grip_world)
    ang = _acos_deg(_dot(a.grasp_axis_world, a.R_grip2world[:, :, 0]))
    off = a.on_grasp & (e > a.tol * a.tolerances.position_factor)
    turned = a.on_grasp & (ang > a.tolerances.angle_deg)
    for k in np.flatnonzero(off | turned):
        if off[k]:
            yield _v(k, "on-grasp", e[k], f"gripper origin is {e[k]:.3g} m off the contacts' midpoint")
        if turned[k]:
            yield _v(k, "on-grasp", ang[k], f"gripper x axis is {ang[k]:.3g} deg off the grasp axis")


@rule("tilt")
def check_tilt(a: PlanArrays) -> Iterator[Violation]:
    """The held gripper's approach axis is within the tilt limit of straight down."""
    limit = a.tilt_limit_deg
    tilt = _acos_deg(-a.R_grip2world[:, 2, 2])
    for k in np.flatnonzero(a.on_grasp & (tilt > limit + a.tolerances.angle_slack_deg)):
        yield _v(k, "tilt", tilt[k] - limit, f"tilt {tilt[k]:.2f} deg over the limit {limit:g}")


@rule("workspace")
def check_workspace(a: PlanArrays) -> Iterator[Violation]:
    """The held gripper's origin is inside the workspace box."""
    p = a.t_grip_world
    over = np.maximum((a.workspace_min - p).max(axis=1), (p - a.workspace_max).max(axis=1))
    for k in np.flatnonzero(a.on_grasp & (over > a.tolerances.workspace_slack)):
        yield _v(
            k, "workspace", over[k], f"gripper origin {np.round(p[k], 4).tolist()} outside the workspace box"
        )


@rule("table")
def check_table(a: PlanArrays) -> Iterator[Violation]:
    """No gripper box goes into the table."""
    b = a.boxes
    if not len(b.waypoint):
        return
    reach = _dot(np.abs(a.R_grip2world[b.waypoint, 2]), b.half_extents)
    ks, first = np.unique(b.waypoint, return_index=True)
    lowest = np.minimum.reduceat(b.centers_world[:, 2] - reach, first)
    for k, low in zip(ks[lowest < -a.tol], lowest[lowest < -a.tol], strict=True):
        yield _v(k, "table", -low, f"a gripper box goes {-low:.3g} m into the table")


@rule("relative-pose")
def check_relative_pose(a: PlanArrays) -> Iterator[Violation]:
    """In roll and carry the object keeps its pose relative to the gripper."""
    turned = a.on_grasp & a.mode_is("roll", "carry") & a.prev_same & (a.turn_rel_deg > a.tolerances.angle_deg)
    for k in np.flatnonzero(turned):
        ang = a.turn_rel_deg[k]
        yield _v(
            k, "relative-pose", ang, f"{a.modes[k]}: the object turns {ang:.3g} deg relative to the gripper"
        )


@rule("pivot-axis")
def check_pivot_axis(a: PlanArrays) -> Iterator[Violation]:
    """During a run of pivoting the grasp axis stays fixed in the world.

    The motion arriving at a pivot waypoint pivots: the axis is that of the state before
    it, and of the state the whole run of pivoting started from (the waypoint where the
    run starts, or the one before it when that one is held and not a pivot).
    """
    pivot = a.mode_is("pivot")
    ks = np.flatnonzero(a.on_grasp & pivot)
    if not len(ks):
        return
    arrives = a.prev_same[ks]
    # Where the reference axis is set anew; -1: it carries on from the last such place.
    start = np.where(arrives & ~pivot[ks - 1], ks - 1, np.where(arrives, -1, ks))
    if start[0] < 0:
        start[0] = ks[0]  # the first pivot waypoint starts a run
    start = np.maximum.accumulate(start)
    axis = a.grasp_axis_world
    to_before = _acos_deg(_dot(axis[ks - 1], axis[ks]))
    to_start = _acos_deg(_dot(axis[start], axis[ks]))
    limit = a.tolerances.angle_deg
    for i in np.flatnonzero(arrives & ((to_before > limit) | (to_start > limit))):
        ang = to_before[i] if to_before[i] > limit else to_start[i]
        yield _v(ks[i], "pivot-axis", ang, f"the grasp axis turns {ang:.3g} deg during a pivot run")


def _pivot_plane_x(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit horizontal directions ``axis x Z`` of the pivoting planes ``(p, 3)`` of axes
    ``(p, 3)``, and ``(p,)`` bool: the axis is vertical (no plane; its row is 0)."""
    s = np.hypot(axis[:, 0], axis[:, 1])
    vertical = s < 1e-9
    xp = np.column_stack([axis[:, 1], -axis[:, 0], np.zeros(len(axis))])
    return np.where(vertical[:, None], 0.0, xp / np.where(vertical, 1.0, s)[:, None]), vertical


@rule("pivot-stable")
def check_pivot_stable(a: PlanArrays) -> Iterator[Violation]:
    """Theorem 1 on the real contact(s): ``(Q_x - C_x)(Q_x - O_x) > 0`` in the pivoting plane."""
    ks = np.flatnonzero(a.on_grasp & a.mode_is("pivot"))
    if not len(ks):
        return
    xp, vertical = _pivot_plane_x(a.grasp_axis_world[ks])
    q_x = _dot(a.grasp_mid_world[ks], xp)
    c_x = _dot(a.com_world[ks], xp)
    rows, owner, starts = a.contacts.rows_of(ks)
    o_x = _dot(a.contacts.points_world[rows], xp[owner])
    val = np.minimum.reduceat((q_x - c_x)[owner] * (q_x[owner] - o_x), starts)
    for i in np.flatnonzero(vertical | ~(val > 0)):
        if vertical[i]:
            yield _v(ks[i], "pivot-stable", 0, "pivoting about a vertical axis")
        else:
            yield _v(
                ks[i],
                "pivot-stable",
                -val[i],
                "condition (3) fails: the grasp is between the contact and the centre of mass",
            )


@rule("no-slip")
def check_no_slip(a: PlanArrays) -> Iterator[Violation]:
    """Theorem 2 for any axis: a pivoting contact slides only where friction lets it.

    Moments about the axis through Q (a frictionless hinge): the table force f at O must
    give ``f . n = const`` with ``n = a x (O - Q)``, and a normal force N z alone does it
    with N > 0 (condition 3). Sliding along the horizontal v adds friction ``-mu N v``, so
    ``N (n_z - mu v.n)`` must keep that sign: ``(n_z - mu v.n) / n_z > 0`` for every
    friction of the plan's interval, or the contact jams and sticks.

    The contact is the vertices on the table at the waypoint before; the one that moves
    least over the table stays on it, and its motion is the slide.
    """
    ks = np.flatnonzero(a.on_grasp & a.mode_is("pivot") & a.prev_same)
    ks = ks[~_pivot_plane_x(a.grasp_axis_world[ks])[1]]
    if not len(ks):
        return
    rows, owner, starts = a.contacts.rows_of(ks - 1)
    O0 = a.contacts.points_world[rows]
    k0, k1 = (ks - 1)[owner], ks[owner]
    body = np.einsum("cji,cj->ci", a.R_obj2world[k0], O0 - a.t_obj_world[k0])
    moved = (np.einsum("cij,cj->ci", a.R_obj2world[k1], body) + a.t_obj_world[k1] - O0)[:, :2]
    dist = _norm(moved)
    slide = np.minimum.reduceat(dist, starts)
    # The first vertex of each waypoint that moves least.
    least = np.flatnonzero(dist == slide[owner])
    least = least[np.unique(owner[least], return_index=True)[1]]
    n = np.cross(a.grasp_axis_world[k1], O0 - a.grasp_mid_world[k0])
    with np.errstate(divide="ignore", invalid="ignore"):
        v = moved[least] / slide[:, None]  # where the contact does not slide, it is not used
        along = _dot(n[:, :2], v[owner])
        jams = np.zeros(len(O0), dtype=bool)
        for mu in a.frictions:
            jams |= ~((n[:, 2] - mu * along) / n[:, 2] > 0)
    jammed = np.add.reduceat(jams, starts) > 0
    for i in np.flatnonzero(jammed & ~(slide <= a.tol * a.tolerances.position_factor)):
        yield _v(
            ks[i],
            "no-slip",
            slide[i],
            f"the contact slides {slide[i]:.3g} m in a direction where friction jams "
            "it (Theorem 2): the object would stick and turn about it",
        )


@rule("stats")
def check_stats(a: PlanArrays) -> Iterator[Violation]:
    """The plan's stats are those of its waypoints (held motion only, as the paper's Fig. 6)."""
    t = a.tolerances
    stats = a.plan.stats or {}
    moving = a.on_grasp & a.prev_same
    # The paper leaves out the straight lifts and descents of pick-and-place.
    straight_lift = a.mode_is("carry") & (a.turn_grip_deg < 1e-4)  # degrees
    step = after_first(0.0, _norm(np.diff(a.t_grip_world, axis=0)))
    # Summed in waypoint order, as the plan's own stats are.
    rot_sum = _running_sum(a.turn_grip_deg[moving])
    trans_sum = _running_sum(step[moving & ~straight_lift])
    after_held = after_first(False, a.held[:-1])
    releases = int(np.sum(a.mode_is("free") & after_held))
    z = a.contacts.z_min
    lifted = after_first(False, (z[:-1] <= a.tol) & (a.tol < z[1:]))
    lifts = int(np.sum(a.mode_is("carry") & after_held & lifted))
    if stats.get("grasp_changes") != releases:
        yield _v(
            None,
            "stats",
            releases,
            f"grasp_changes is {stats.get('grasp_changes')}, the waypoints release {releases} times",
        )
    if stats.get("breaking_contacts") != releases + lifts:
        yield _v(
            None,
            "stats",
            releases + lifts,
            f"breaking_contacts is {stats.get('breaking_contacts')}, the waypoints show "
            f"{releases} releases and {lifts} lifts",
        )
    for key, value, tol_abs in (
        ("gripper_rotation_deg", rot_sum, t.stats_rotation_deg),
        ("gripper_translation", trans_sum, t.stats_translation_fraction * max(a.diagonal, 1e-9) + 1e-6),
    ):
        given = stats.get(key)
        if not isinstance(given, int | float) or abs(given - value) > tol_abs + t.stats_relative * abs(value):
            yield _v(None, "stats", value, f"{key} is {given}, the held waypoints give {value:.6g}")


def _running_sum(values: np.ndarray) -> float:
    """The sum of ``values`` added one after the other from 0 (not pairwise)."""
    return float(np.cumsum(values)[-1]) if len(values) else 0.0


@rule("object-collision")
def check_object_collision(a: PlanArrays) -> Iterator[Violation]:
    """No gripper box overlaps the original mesh (FCL, in windows of waypoints: :mod:`.clearance`)."""
    b = a.boxes
    if not len(b.waypoint):
        return
    # A run: one box of one grasp over consecutive waypoints on that grasp.
    run_of_waypoint = np.cumsum(a.on_grasp & ~a.prev_same)
    run = run_of_waypoint[b.waypoint] * (int(b.index.max()) + 1) + b.index
    order = np.lexsort((b.waypoint, run))
    hit = np.zeros(len(run), dtype=bool)
    hit[order] = boxes_hit(
        a.mesh.collider, b.centers_obj[order], b.R_box2obj[order], b.half_extents[order], run[order]
    )
    count = np.bincount(b.waypoint[hit], minlength=a.n)
    for k in np.flatnonzero(count):
        yield _v(k, "object-collision", count[k], f"{count[k]} gripper box(es) collide with the object")


#: Every rule name a violation can carry: the checks above and those of reading.
RULES = (*RULE_CHECKS, "quaternion")
