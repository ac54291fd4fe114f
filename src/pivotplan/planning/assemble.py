"""The plan file of a search: waypoints, grasps, stats and the settings the plan was made with."""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from ..plans.modes import MODES
from ..plans.planfile import Plan, PlanStatus, WaypointTable
from ._positions import plan_arrays, quaternions_from_matrices  # compiled

__all__ = ["HeldMotion", "build_plan", "plan_file"]

_MODE_NAMES = np.array(MODES, dtype=object)  # a mode's name by its code
_FREE_PAIR = np.full(2, MODES.index("free"), dtype=np.uint8)  # the two free waypoints of a regrasp


def build_plan(ctx, model, problem, planner, tilt_deg, status, reason, segments, t0) -> Plan:
    """The plan file of a search's held segments (``regrasp_search.Segment``; none when
    it failed)."""
    grasps = {}
    codes: list[np.ndarray] = []  # the modes' codes (MODES), by piece
    runs: list[tuple[str | None, int]] = []  # the waypoints' grasps, as (name, count) runs
    # Pieces of (n, 3, 3) and (n, 3); each segment's held waypoints lo .. hi - 1.
    R_obj: list[np.ndarray] = []
    obj_pos: list[np.ndarray] = []
    R_grp: list[np.ndarray] = []
    grp_pos: list[np.ndarray] = []
    held_lo: list[int] = []
    held_hi: list[int] = []
    n = 0
    for k, seg in enumerate(segments):
        grasps[seg.gf.key] = seg.gf.plan_grasp
        if k > 0:
            # Two free waypoints: the gripper backs off the grasp it leaves, along its
            # approach axis, and comes in to the next one (the kernel moves them back
            # from the held positions given here); the object rests.
            prev = segments[k - 1]
            R_obj += (prev.R_obj[-1:], prev.R_obj[-1:])
            obj_pos += (prev.obj_pos[-1:], prev.obj_pos[-1:])
            R_grp += (prev.R_grp[-1:], seg.R_grp[:1])
            grp_pos += (prev.grp_pos[-1:], seg.grp_pos[:1])
            codes.append(_FREE_PAIR)
            runs.append((None, 2))
            n += 2
        held_lo.append(n)
        R_obj.append(seg.R_obj)
        obj_pos.append(seg.obj_pos)
        R_grp.append(seg.R_grp)
        grp_pos.append(seg.grp_pos)
        m = len(seg.mode_codes)
        codes.append(seg.mode_codes)
        runs.append((seg.gf.key, m))
        n += m
        held_hi.append(n)
    if not segments:
        return plan_file(ctx, model, problem, planner, tilt_deg, status, reason, t0)
    gripper_pos = np.concatenate(grp_pos)
    rotations = np.concatenate(R_obj + R_grp)  # object, then gripper
    rotation, translation = plan_arrays(
        rotations,
        gripper_pos,
        np.array(held_lo, dtype=np.int64),
        np.array(held_hi, dtype=np.int64),
        np.array([bool(sg.lifts) for sg in segments]),
        float(model.gripper.finger_length),
    )
    held = HeldMotion(
        grasps,
        runs,
        np.concatenate(codes),
        np.concatenate(obj_pos),
        rotations,
        gripper_pos,
        rotation,
        translation,
        len(segments),
        sum(sg.lifts for sg in segments),
    )
    return plan_file(ctx, model, problem, planner, tilt_deg, status, reason, t0, held)


class HeldMotion(NamedTuple):
    """A plan's waypoints as arrays (``n`` waypoints), and what its stats count.

    Attributes
    ----------
    grasps : dict
        Grasp name -> ``PlanGrasp``, in the order the plan first holds them.
    runs : list of (str or None, int)
        The waypoints' grasps as runs (None: free).
    codes : (n,) uint8
        The waypoints' modes (``MODES``).
    object_pos, gripper_pos : (n, 3) float
    rotations : (2n, 3, 3) float
        Object-to-world rotations, then gripper-to-world ones.
    rotation, translation : float
        The held motion's gripper rotation (degrees) and translation (metres).
    segments, lifts : int
        Held segments, and times the object leaves the table.
    """

    grasps: dict
    runs: list
    codes: np.ndarray
    object_pos: np.ndarray
    rotations: np.ndarray
    gripper_pos: np.ndarray
    rotation: float
    translation: float
    segments: int
    lifts: int


def plan_file(
    ctx, model, problem, planner, tilt_deg, status, reason, t0, held: HeldMotion | None = None
) -> Plan:
    """The :class:`Plan` of a problem: its waypoints (``held``; None: no motion), stats and
    header; ``t0``: ``time.perf_counter()`` when planning began."""
    waypoints: WaypointTable | tuple = ()
    n_seg = held.segments if held is not None else 0
    if held is not None and status is PlanStatus.SOLVED:  # names and quaternions made when first read
        waypoints = WaypointTable.from_rotations(
            held.codes,
            _MODE_NAMES,
            held.runs,
            held.object_pos,
            held.rotations,
            held.gripper_pos,
            quaternions_from_matrices,
        )
    stats = {
        "planning_ms": round((time.perf_counter() - t0) * 1000.0, 3),
        "grasp_changes": max(0, n_seg - 1),
        "breaking_contacts": max(0, n_seg - 1) + (held.lifts if held is not None else 0),
        "gripper_rotation_deg": round(held.rotation, 3) if held is not None else 0.0,
        "gripper_translation": round(held.translation, 6) if held is not None else 0.0,
    }
    object_info, settings = _header(ctx, model, tilt_deg)
    return Plan(
        planner=planner,
        status=status,
        reason=reason,
        problem=problem.to_dict(),
        object=dict(object_info),
        settings=dict(settings),
        grasps=held.grasps if held is not None else {},
        waypoints=waypoints,
        stats=stats,
    )


def _header(ctx, model, tilt_deg: float) -> tuple[dict, dict]:
    """The plan file's ``object`` and ``settings`` (the same for every plan of a model and
    tilt limit: made once per context and tilt limit, copied into each plan)."""
    key = (id(model), float(tilt_deg))
    header = ctx.plan_headers.get(key)
    if header is not None and header[0] is model:
        return header[1], header[2]
    s = ctx.settings
    object_info = {
        "mesh": model.mesh_path,
        "name": model.name,
        "mesh_sha256": model.mesh_sha256,
        "mesh_to_object": np.asarray(model.mesh.mesh_to_object).tolist(),
        "com": np.asarray(model.mesh.com).tolist(),
        "hull_hausdorff": float(model.hull.hausdorff),
    }
    settings = {
        "tilt_limit_deg": float(tilt_deg),
        "friction_table": s.friction_table,
        "workspace_min": ctx.workspace_min.tolist(),
        "workspace_max": ctx.workspace_max.tolist(),
        "robust": s.robust,
        "friction_table_range": list(ctx.friction_range),
        "com_margin": float(ctx.com_margin),
        "grasp_margin": float(s.grasp_margin),
        "lever_margin": float(ctx.lever_margin),
        "height_error": float(s.height_error),
        "pivot_error_deg": float(s.pivot_error_deg),
        "pivot_swing_deg": float(s.pivot_swing_deg),
        **(ctx.reach.plan_settings() if ctx.reach is not None else {}),
        # JSON has no infinity: no bound is null.
        "max_normal_force": float(s.max_normal_force) if np.isfinite(s.max_normal_force) else None,
    }
    if len(ctx.plan_headers) >= 1024:
        ctx.plan_headers.clear()
    ctx.plan_headers[key] = (model, object_info, settings)
    return object_info, settings
