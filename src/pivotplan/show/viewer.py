"""A self-contained interactive 3D viewer of a plan, as one HTML file.

The page needs no network at view time: the data (the real mesh, the simplified hull,
the grasps and placements, every waypoint) is embedded as JSON and drawn with a small
hand-written WebGL renderer. Orbit with the left mouse button, zoom with the wheel,
step with the slider or the arrow keys, play and pause with the button or the space
bar. ``#step=K`` in the address opens the page at waypoint K (used by the tests).

Only numpy and the project's geometry are used to build the file: no plotting library.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import numpy as np

from .._files import write_atomic
from ..geometry.rotations import transform_from_pose
from ..model.hull import build_hulls
from ..model.placements import compute_placements
from ..plans.modes import MODES, mode_hex
from ..plans.planfile import Plan, PlanError
from ..plans.trajectory import Trajectory
from ..robots import arm as arm_named
from ..robots import capsule_segments

__all__ = ["viewer_data", "write_viewer_html"]

MODE_COLOURS = {mode: mode_hex(mode) for mode in MODES}
_CAPTION = {
    "pivot": "pivot: loose grasp, the object turns about the grasp axis on the table",
    "roll": "roll: firm grasp, the object rolls on the table, pressed down compliantly",
    "carry": "carry: firm grasp, the object is lifted",
    "free": "free: released in a stable placement; the open gripper moves to the next grasp",
}


def _r(a, nd=6) -> list:
    return np.round(np.asarray(a, dtype=float), nd).tolist()


def _arm_data(trajectory: Trajectory, n_waypoints: int) -> dict:
    """The arm's capsules at each waypoint, world frame: ``{"name", "radius": (m,),
    "segments": (n, m, 2, 3)}``, from the samples that reach the waypoints."""
    reached = np.flatnonzero(trajectory.waypoint >= 0)
    if len(reached) != n_waypoints:
        raise PlanError(
            "the trajectory does not reach every waypoint of the plan: it was made for another plan"
        )
    q = trajectory.q[reached][np.argsort(trajectory.waypoint[reached])]
    a = arm_named(trajectory.robot.name)
    T_wb = transform_from_pose(trajectory.robot.base_pos, trajectory.robot.base_quat_wxyz)
    p0, p1 = capsule_segments(a, q)  # (n, m, 3) base frame
    R, t = T_wb[:3, :3], T_wb[:3, 3]
    seg = np.stack([p0 @ R.T + t, p1 @ R.T + t], axis=2)  # (n, m, 2, 3)
    return {"name": a.name, "radius": _r(a.capsules.radius), "segments": _r(seg, 5)}


def viewer_data(
    plan: Plan,
    vertices_obj: np.ndarray,
    faces: np.ndarray,
    *,
    max_faces: int = 60000,
    trajectory: Trajectory | None = None,
) -> dict:
    """Everything the page draws, as plain JSON-ready data (object frame, metres).

    With a robot ``trajectory`` of the plan (``export``), the arm's link capsules at every
    waypoint too (world frame).

    Raises
    ------
    PlanError
        If the plan is not solved.
    """
    if not plan.solved or not plan.waypoints:
        raise PlanError("only a solved plan with waypoints can be viewed")
    V = np.asarray(vertices_obj, dtype=float)
    F = np.asarray(faces, dtype=np.int64)
    if len(F) > max_faces:  # keep the file small: a seeded subset of faces
        F = F[np.sort(np.random.default_rng(0).choice(len(F), max_faces, replace=False))]
    size = float(np.linalg.norm(np.ptp(V, axis=0)))
    bound = float(plan.object.get("hull_hausdorff") or 0.01 * size) or 0.01 * size
    hulls = build_hulls(V, bound)
    com = np.asarray(plan.object.get("com", V.mean(axis=0)), dtype=float)
    try:
        places = compute_placements(hulls.vertices, hulls.faces, com, margin=hulls.hausdorff)
    except Exception:  # a picture aid only: never fail the page for it
        places = ()
    wps = []
    for w, held in zip(plan.waypoints, plan.arrives_held(), strict=True):
        mode = w.mode if held else "free"
        wps.append(
            {
                "mode": mode,
                "grasp": w.grasp,
                "op": _r(w.object_pos),
                "oq": _r(w.object_quat_wxyz, 8),
                "gp": _r(w.gripper_pos),
                "gq": _r(w.gripper_quat_wxyz, 8),
                "caption": _CAPTION[mode],
            }
        )
    return {
        "planner": plan.planner,
        "problem": (plan.problem or {}).get("id", ""),
        "tilt_limit_deg": float(plan.settings.get("tilt_limit_deg", 90.0)),
        "size": size,
        "mesh": {"v": _r(V), "f": F.ravel().tolist()},
        "hull": {
            "v": _r(hulls.simplified_vertices),
            "f": np.asarray(hulls.simplified_faces).ravel().tolist(),
        },
        "grasps": {
            gid: {"p1": _r(g.p1), "p2": _r(g.p2), "boxes": list(g.gripper_boxes)}
            for gid, g in plan.grasps.items()
        },
        "placements": [_r(p.support_obj) for p in places],
        "waypoints": wps,
        "colours": MODE_COLOURS,
        "arm": None if trajectory is None else _arm_data(trajectory, len(wps)),
    }


def write_viewer_html(
    plan: Plan,
    vertices_obj: np.ndarray,
    faces: np.ndarray,
    out: str | Path,
    *,
    trajectory: Trajectory | None = None,
) -> Path:
    """Write the viewer page (atomically) and return its path (the arm too, given its
    ``trajectory``)."""
    data = viewer_data(plan, vertices_obj, faces, trajectory=trajectory)
    page = (resources.files("pivotplan.show") / "viewer_page.html").read_text(encoding="utf-8")
    html = page.replace("__DATA__", json.dumps(data, separators=(",", ":")).replace("</", "<\\/"))
    return write_atomic(out, html)
