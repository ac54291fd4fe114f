"""The pivoting planner's search in one compiled call (``_pivotproblem.pivot_problem``):
when it applies, and the plan file it gives.

It applies to the pivoting planner without an arm, both ends on model grasps (either
contact order), on a context that keeps every usable tilt (all but very large models);
``planner.plan`` takes the Python search (:class:`~.regrasp_search.RegraspSearch`)
otherwise. Both give the same plans: the same search, step for step.
"""

from __future__ import annotations

import math

import numpy as np

from ..plans.planfile import Plan, PlanStatus
from ..plans.problem import Problem
from ._pivotproblem import (  # compiled
    FINAL_COLLIDES,
    FINAL_TILT,
    INITIAL_COLLIDES,
    INITIAL_TILT,
    SOLVED,
    pivot_problem,
)
from .assemble import HeldMotion, plan_file
from .cartesian import SLIDE_MIN_RATIO, left_workspace
from .onegrasp import GraspFrame, Limits
from .pivoting import CLEAR_OF_EDGES, failure

__all__ = ["applies", "plan_compiled", "why_infeasible"]

_DEG = np.pi / 180.0


def applies(ctx, planner: str, gf_i: GraspFrame, gf_f: GraspFrame) -> bool:
    """Whether :func:`plan_compiled` can plan this problem (see the module's docstring)."""
    return (
        planner == "pivoting"
        and ctx.reach is None
        and gf_i.index is not None
        and gf_f.index is not None
        and ctx.compiled_tables is not None
    )


def plan_compiled(
    ctx, model, problem: Problem, lim: Limits, tilt_deg: float, gf_i: GraspFrame, gf_f: GraspFrame, t0: float
) -> Plan:
    """Plan a pivoting problem in one compiled call; ``gf_i``, ``gf_f``: its ends' grasps
    (``PlanningContext.match_grasp``), ``t0``: ``time.perf_counter()`` when planning began."""
    grasps, tables = ctx.compiled_tables
    ends = (
        np.array(problem.initial.R_obj2world),
        np.array(problem.initial.R_grp2world),
        gf_i.kernel_grasp,
        gf_i.index,
        gf_i.key == str(gf_i.index),
        np.array(problem.final.R_obj2world),
        np.array(problem.final.R_grp2world),
        gf_f.kernel_grasp,
        gf_f.index,
        gf_f.key == str(gf_f.index),
        gf_i.key == gf_f.key,
    )
    search = (
        lim.kernel_limits,
        lim.kernel_table,
        lim.tilt,
        int(lim.max_turn_deg),
        _DEG,
        CLEAR_OF_EDGES,
        SLIDE_MIN_RATIO,
        int(ctx.settings.max_attempts),
        float(model.gripper.finger_length),
    )
    graph = ctx.compiled_graph(tilt_deg)
    out = pivot_problem(ends, grasps, tables, graph, ctx.kernel_object, ctx.table_object, search)
    status, ints, floats = out[0], out[1], out[2]
    if status == SOLVED:
        R_all, obj_pos, grp_pos, codes, seg_grasp, seg_len, rotation, translation = out[3:]
        frames = {-1: gf_i, -2: gf_f}
        plan_grasps = {}
        runs: list[tuple[str | None, int]] = []
        for s, (g, m) in enumerate(zip(seg_grasp.tolist(), seg_len.tolist(), strict=True)):
            gf = frames[g] if g < 0 else ctx.grasp_frame(g)
            plan_grasps[gf.key] = gf.plan_grasp
            if s:
                runs.append((None, 2))
            runs.append((gf.key, m))
        held = HeldMotion(
            plan_grasps, runs, codes, obj_pos, R_all, grp_pos, rotation, translation, len(seg_len), 0
        )
        return plan_file(ctx, model, problem, "pivoting", tilt_deg, PlanStatus.SOLVED, None, t0, held)
    if status in (INITIAL_TILT, FINAL_TILT):
        which, tilt = ("initial", floats[0]) if status == INITIAL_TILT else ("final", floats[1])
        reason = (
            f"the {which} gripper orientation is tilted {math.degrees(tilt):.1f} degrees, "
            f"over the limit of {tilt_deg:g}"
        )
    elif status in (INITIAL_COLLIDES, FINAL_COLLIDES):
        reason = (
            f"the {'initial' if status == INITIAL_COLLIDES else 'final'} gripper collides with the object"
        )
    else:
        attempts, exhausted, no_chain, kind, code, reached, code2, any_stable, gravity_ok, goal_set, k = (
            ints.tolist()
        )
        last = None
        if kind == 1:
            last = failure(
                code, reached, code2, bool(any_stable), bool(gravity_ok), floats[2], goal_set or None
            )
            last = last.reason
        elif kind == 2:
            last = left_workspace(k, floats[3:6])
        reason = why_infeasible(bool(exhausted), attempts, bool(no_chain), tilt_deg, last)
    return plan_file(ctx, model, problem, "pivoting", tilt_deg, PlanStatus.INFEASIBLE, reason, t0)


def why_infeasible(
    exhausted: bool, attempts: int, no_chain: bool, tilt_deg: float, last_reason: str | None
) -> str:
    """Why the regrasp-graph search found no plan: the attempts ran out, no chain of
    shared grasps joins the two ends, or every chain failed; and the last one-grasp
    failure's reason."""
    if exhausted:
        why = f"gave up after {attempts} one-grasp plans"
    elif no_chain:
        why = (
            "regrasp graph: no chain of shared grasps joins the initial and final poses at "
            f"tilt limit {tilt_deg:g} degrees"
        )
    else:
        why = "regrasp graph: every chain of placements failed"
    if last_reason:
        why += f"; last one-grasp failure: {last_reason}"
    return why
