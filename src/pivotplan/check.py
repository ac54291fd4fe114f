"""An independent checker of plan files against PLAN_FORMAT.md and the paper.

It reads only the plan and the ORIGINAL object mesh, and re-derives every rule
from the contract: it shares no code with the planner beyond file I/O and basic
geometry (rotations, FCL collision, 2D polygons), so it can catch the planner's
own mistakes. Each violation names the waypoint, the rule and its size.

Conventions the checker relies on (from the contract): the mode of a waypoint is
the mode of the motion arriving at it, so pivot waypoints must be stable, and a
roll or carry waypoint keeps the relative pose of the held waypoint before it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .collision import ObjectCollider
from .geometry import convex_polygon_2d, polygon_signed_distance
from .planfile import HELD_MODES, Plan, PlanStatus
from .rotations import matrix_from_quaternion, unit

__all__ = ["CheckReport", "Violation", "check_plan"]

RULES = (
    "start",
    "end",
    "step",
    "on-grasp",
    "tilt",
    "workspace",
    "table",
    "object-collision",
    "contact",
    "pivot-axis",
    "relative-pose",
    "free-still",
    "free-stable",
    "grasp-change",
    "pivot-stable",
    "no-slip",
    "stats",
    "format",
)


@dataclass(frozen=True)
class Violation:
    """One broken rule."""

    waypoint: int | None
    rule: str
    size: float
    message: str

    def to_dict(self) -> dict:
        return {
            "waypoint": self.waypoint,
            "rule": self.rule,
            "size": self.size,
            "message": self.message,
        }


@dataclass(frozen=True)
class CheckReport:
    """Result of :func:`check_plan`."""

    violations: tuple[Violation, ...] = field(default=())
    checked_waypoints: int = 0

    @property
    def ok(self) -> bool:
        return not self.violations

    def by_rule(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for v in self.violations:
            out[v.rule] = out.get(v.rule, 0) + 1
        return out


def _angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    c = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _theorem1(Q_x: float, C_x: float, O_x: np.ndarray) -> float:
    """Smallest value of (Q_x - C_x)(Q_x - O_x) over the contacts (must be > 0)."""
    return float(np.min((Q_x - C_x) * (Q_x - O_x)))


def check_plan(
    plan: Plan,
    vertices_obj: np.ndarray,
    faces: np.ndarray,
    *,
    step_deg: float = 2.0,
    tol: float | None = None,
) -> CheckReport:
    """Check a solved plan on the original mesh.

    Parameters
    ----------
    plan : Plan
    vertices_obj : (n, 3) float
        Original mesh vertices in the object frame (the file mapped by mesh_to_object).
    faces : (m, 3) int
    step_deg : float
        Largest rotation between consecutive waypoints (the contract says 2).
    tol : float, optional
        Length tolerance, metres; default 1e-6 of the mesh diagonal.

    Returns
    -------
    CheckReport
    """
    V = np.asarray(vertices_obj, dtype=float)
    diag = float(np.linalg.norm(np.ptp(V, axis=0)))
    tol = 1e-6 * diag if tol is None else tol
    out: list[Violation] = []

    def bad(k, rule, size, msg):
        out.append(Violation(k, rule, float(size), msg))

    if plan.status is not PlanStatus.SOLVED:
        if plan.waypoints:
            bad(
                None,
                "format",
                len(plan.waypoints),
                "a plan that is not solved must have no waypoints",
            )
        return CheckReport(tuple(out), 0)
    wps = plan.waypoints
    if not wps:
        bad(None, "format", 0, "a solved plan has no waypoints")
        return CheckReport(tuple(out), 0)
    settings = plan.settings
    tilt_limit = float(settings.get("tilt_limit_deg", 90.0))
    ws_min = np.asarray(settings.get("workspace_min", [-np.inf] * 3), dtype=float)
    ws_max = np.asarray(settings.get("workspace_max", [np.inf] * 3), dtype=float)
    mu = float(settings.get("friction_table", 0.5))
    com = np.asarray(plan.object.get("com"), dtype=float)
    collider = ObjectCollider(V, faces)
    boxes = {}
    for gid, g in plan.grasps.items():
        try:
            c = np.array([b["center"] for b in g.gripper_boxes], dtype=float).reshape(-1, 3)
            h = np.array([b["half_extents"] for b in g.gripper_boxes], dtype=float).reshape(-1, 3)
        except (KeyError, TypeError, ValueError):
            bad(None, "format", 0, f"grasp {gid}: gripper_boxes are malformed")
            c, h = np.zeros((0, 3)), np.zeros((0, 3))
        boxes[gid] = (c, h)

    R_o = [matrix_from_quaternion(unit(w.object_quat_wxyz)) for w in wps]
    R_g = [matrix_from_quaternion(unit(w.gripper_quat_wxyz)) for w in wps]
    t_o = [w.object_pos for w in wps]
    z_min = [float(np.min(V @ R[2] + t[2])) for R, t in zip(R_o, t_o, strict=True)]

    # -- start and end match the problem
    prob = plan.problem or {}
    for which, k in (("initial", 0), ("final", len(wps) - 1)):
        rule = "start" if which == "initial" else "end"
        st = prob.get(which)
        if not isinstance(st, dict):
            bad(k, rule, 0, f"the plan's problem has no {which} state")
            continue
        try:
            q_o = matrix_from_quaternion(unit(np.asarray(st["object_quat_wxyz"], float)))
            q_g = matrix_from_quaternion(unit(np.asarray(st["gripper_quat_wxyz"], float)))
            p1 = np.asarray(st["grasp"]["p1"], float)
            p2 = np.asarray(st["grasp"]["p2"], float)
        except (KeyError, TypeError, ValueError):
            bad(k, rule, 0, f"the problem's {which} state is malformed")
            continue
        a = _angle(q_o, R_o[k])
        if a > 0.05:
            bad(
                k,
                rule,
                a,
                f"object orientation differs from the problem's {which} one by {a:.3f} deg",
            )
        a = _angle(q_g, R_g[k])
        if a > 1.0 + 1e-6:
            bad(
                k,
                rule,
                a,
                f"gripper orientation differs from the problem's {which} one by {a:.3f} deg",
            )
        g = plan.grasps.get(wps[k].grasp or "")
        if g is None or max(np.linalg.norm(g.p1 - p1), np.linalg.norm(g.p2 - p2)) > tol * 10:
            bad(
                k,
                rule,
                0,
                f"the {which} waypoint does not hold the problem's {which} grasp (p1, p2)",
            )

    for k, w in enumerate(wps):
        held = w.mode in HELD_MODES
        # -- steps
        if k > 0:
            a = _angle(R_o[k - 1], R_o[k])
            if a > step_deg + 1e-6:
                bad(
                    k,
                    "step",
                    a,
                    f"object turns {a:.3f} deg from the previous waypoint (max {step_deg})",
                )
            if held and wps[k - 1].mode in HELD_MODES:
                a = _angle(R_g[k - 1], R_g[k])
                if a > step_deg + 1e-6:
                    bad(k, "step", a, f"gripper turns {a:.3f} deg from the previous waypoint")
                if w.grasp != wps[k - 1].grasp:
                    bad(k, "grasp-change", 0, "the grasp changes without a free waypoint between")
        # -- contact with the table
        if w.mode in ("pivot", "roll", "free"):
            if abs(z_min[k]) > tol:
                bad(
                    k,
                    "contact",
                    abs(z_min[k]),
                    f"{w.mode}: lowest point at z = {z_min[k]:.3g}, not on the table",
                )
        elif z_min[k] < -tol:
            bad(k, "contact", -z_min[k], f"carry: the object goes {-z_min[k]:.3g} m into the table")
        if not held:
            if k > 0:
                d = np.linalg.norm(t_o[k] - t_o[k - 1]) + _angle(R_o[k], R_o[k - 1]) * diag / 57.3
                if d > tol * 10:
                    bad(k, "free-still", d, "the released object moves")
            # statically stable on the real mesh: COM over the support polygon
            zw = V @ R_o[k][2] + t_o[k][2]
            low = V[zw <= z_min[k] + tol] @ R_o[k].T + t_o[k]
            poly = convex_polygon_2d(low[:, :2])
            c = R_o[k] @ com + t_o[k]
            m = polygon_signed_distance(c[:2], poly) if len(poly) else -np.inf
            if not m > 0:
                bad(
                    k,
                    "free-stable",
                    -m if np.isfinite(m) else 0.0,
                    "the released object is not statically stable (centre of mass outside its support)",
                )
            continue
        g = plan.grasps.get(w.grasp or "")
        if g is None:
            bad(k, "format", 0, f"waypoint names grasp {w.grasp!r}, not in the plan's grasps")
            continue
        # -- the gripper sits on the grasp
        mid = R_o[k] @ ((g.p1 + g.p2) / 2.0) + t_o[k]
        e = float(np.linalg.norm(mid - w.gripper_pos))
        if e > tol * 10:
            bad(k, "on-grasp", e, f"gripper origin is {e:.3g} m off the contacts' midpoint")
        axis = R_o[k] @ unit(g.p2 - g.p1)
        a = float(np.degrees(np.arccos(np.clip(axis @ R_g[k][:, 0], -1, 1))))
        if a > 1e-3:
            bad(k, "on-grasp", a, f"gripper x axis is {a:.3g} deg off the grasp axis")
        # -- tilt and workspace
        tilt = float(np.degrees(np.arccos(np.clip(-R_g[k][2, 2], -1, 1))))
        if tilt > tilt_limit + 1e-6:
            bad(k, "tilt", tilt - tilt_limit, f"tilt {tilt:.2f} deg over the limit {tilt_limit:g}")
        p = w.gripper_pos
        over = float(np.max(np.r_[ws_min - p, p - ws_max]))
        if over > 1e-9:
            bad(
                k,
                "workspace",
                over,
                f"gripper origin {np.round(p, 4).tolist()} outside the workspace box",
            )
        # -- gripper boxes: clear of the table and of the object
        c, h = boxes[w.grasp]
        if len(c):
            centers_w = c @ R_g[k].T + p
            lowest = centers_w[:, 2] - np.abs(R_g[k][2]) @ h.T
            if lowest.min() < -tol:
                bad(
                    k,
                    "table",
                    -lowest.min(),
                    f"a gripper box goes {-lowest.min():.3g} m into the table",
                )
            R_go = R_o[k].T @ R_g[k]
            centers_o = (centers_w - t_o[k]) @ R_o[k]
            hit = collider.boxes_collide(centers_o, np.tile(R_go, (len(c), 1, 1)), h)
            if hit.any():
                bad(
                    k,
                    "object-collision",
                    int(hit.sum()),
                    f"{int(hit.sum())} gripper box(es) collide with the object",
                )
        # -- mode rules between consecutive held waypoints of one grasp
        prev_same = k > 0 and wps[k - 1].mode in HELD_MODES and wps[k - 1].grasp == w.grasp
        if w.mode in ("roll", "carry") and prev_same:
            rel0 = R_o[k - 1].T @ R_g[k - 1]
            rel1 = R_o[k].T @ R_g[k]
            a = _angle(rel0, rel1)
            if a > 1e-3:
                bad(
                    k,
                    "relative-pose",
                    a,
                    f"{w.mode}: the object turns {a:.3g} deg relative to the gripper",
                )
        if w.mode == "pivot" and prev_same and wps[k - 1].mode == "pivot":
            a0 = R_o[k - 1] @ unit(g.p2 - g.p1)
            a = float(np.degrees(np.arccos(np.clip(a0 @ axis, -1, 1))))
            if a > 1e-3:
                bad(k, "pivot-axis", a, f"the grasp axis turns {a:.3g} deg during a pivot run")
        if w.mode == "pivot":
            # Theorem 1 on the real contact(s), in the plane perpendicular to the axis.
            xp = np.cross(axis, [0.0, 0.0, 1.0])
            s = float(np.linalg.norm(xp))
            if s < 1e-9:
                bad(k, "pivot-stable", 0, "pivoting about a vertical axis")
                continue
            xp /= s
            zw = V @ R_o[k][2] + t_o[k][2]
            contact_w = V[zw <= z_min[k] + tol] @ R_o[k].T + t_o[k]
            com_w = R_o[k] @ com + t_o[k]
            val = _theorem1(float(mid @ xp), float(com_w @ xp), contact_w @ xp)
            if not val > 0:
                bad(
                    k,
                    "pivot-stable",
                    -val,
                    "condition (3) fails: the grasp is between the contact and the centre of mass",
                )
            if prev_same and wps[k - 1].mode == "pivot":
                # Theorem 2: if the grasp point is inside the friction cone, the contact sticks.
                yp = np.array([0.0, 0.0, 1.0]) - axis[2] * axis
                yp /= np.linalg.norm(yp)
                t2 = mu**2 * s**2 - (1 - s**2)
                zw0 = V @ R_o[k - 1][2] + t_o[k - 1][2]
                O0 = V[zw0 <= z_min[k - 1] + tol] @ R_o[k - 1].T + t_o[k - 1]
                if t2 > 0 and len(O0):
                    # Judged where the motion starts: Q inside the cone of a contact.
                    mid0 = R_o[k - 1] @ ((g.p1 + g.p2) / 2.0) + t_o[k - 1]
                    dx = np.abs((mid0 - O0) @ xp)
                    dy = np.maximum((mid0 - O0) @ yp, 0.0)
                    if np.any(dx <= np.sqrt(t2) * dy):
                        # Sticking: the contact may lift off or roll over an edge, but some
                        # point of the old contact must stay where it was on the table.
                        moved = np.linalg.norm(
                            (((O0 - t_o[k - 1]) @ R_o[k - 1]) @ R_o[k].T + t_o[k] - O0)[:, :2],
                            axis=1,
                        )
                        slide = float(moved.min())
                        if slide > tol * 10:
                            bad(
                                k,
                                "no-slip",
                                slide,
                                f"the contact slides {slide:.3g} m where Theorem 2 says it sticks",
                            )

    # -- stats
    stats = plan.stats or {}
    releases = sum(1 for k in range(1, len(wps)) if wps[k].mode == "free" and wps[k - 1].mode in HELD_MODES)
    lifts = sum(
        1
        for k in range(1, len(wps))
        if wps[k].mode == "carry" and wps[k - 1].mode in HELD_MODES and z_min[k - 1] <= tol < z_min[k]
    )
    if stats.get("grasp_changes") != releases:
        bad(
            None,
            "stats",
            releases,
            f"grasp_changes is {stats.get('grasp_changes')}, the waypoints release {releases} times",
        )
    if stats.get("breaking_contacts") != releases + lifts:
        bad(
            None,
            "stats",
            releases + lifts,
            f"breaking_contacts is {stats.get('breaking_contacts')}, the waypoints show "
            f"{releases} releases and {lifts} lifts",
        )
    return CheckReport(tuple(out), len(wps))
