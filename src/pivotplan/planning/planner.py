"""Plan a reorientation: ``plan(model, problem, planner)`` returns a plan file (:class:`Plan`).

The problem's ends are checked (grasp width, tilt, collisions), the regrasp graph is
built (placement edges cached in the :class:`PlanningContext`, plus the problem's two
ends), and :class:`~.regrasp_search.RegraspSearch` plans paths through it until one
succeeds or the attempts run out; the result becomes a plan file (:mod:`.assemble`).
A pivoting problem without an arm, both ends on model grasps, takes the same search in
one compiled call (:mod:`.compiled_search`).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from ..errors import SettingsError
from ..plans.planfile import Plan, PlanStatus
from ..plans.problem import Problem
from . import compiled_search
from ._gridsearch import end_poses  # compiled
from .assemble import build_plan
from .context import PlanningContext
from .onegrasp import Limits
from .regrasp_search import EndPose, RegraspSearch, shortest_path
from .settings import PLANNERS, PlannerSettings

__all__ = ["PLANNERS", "PlannerSettings", "PlanningContext", "plan"]


def plan(
    model,
    problem: Problem,
    planner: str = "pivoting",
    settings: PlannerSettings | None = None,
    *,
    context: PlanningContext | None = None,
) -> Plan:
    """Solve a reorientation problem with the pivoting or the pick-and-place planner.

    Parameters
    ----------
    model : ObjectModel
    problem : Problem
    planner : {"pivoting", "pick_and_place"}
    settings : PlannerSettings, optional
    context : PlanningContext, optional
        Reuse the per-model precomputation across problems (faster).

    Returns
    -------
    Plan
        ``status`` is solved, infeasible (``reason`` names the failing level) or
        error (``reason`` says what is wrong with the problem).
    """
    t0 = time.perf_counter()
    if planner not in PLANNERS:
        raise SettingsError(f"planner must be one of {PLANNERS}, got {planner!r}")
    if context is not None and settings is not None and settings != context.settings:
        raise SettingsError("give the settings to the PlanningContext, not to plan(), when passing a context")
    ctx = context or PlanningContext(model, settings)
    s = ctx.settings
    tilt_deg = problem.tilt_limit_deg if problem.tilt_limit_deg is not None else s.tilt_limit_deg
    lim = ctx.limits(tilt_deg)

    def finish(status, reason, segments=()):
        return build_plan(ctx, model, problem, planner, tilt_deg, status, reason, segments, t0)

    grasps = _end_grasps(ctx, problem)
    if isinstance(grasps[0], PlanStatus):
        return finish(*grasps)
    gf_i, gf_f = grasps
    if compiled_search.applies(ctx, planner, gf_i, gf_f):  # the same search, in one compiled call
        return compiled_search.plan_compiled(ctx, model, problem, lim, tilt_deg, gf_i, gf_f, t0)
    ends = _problem_ends(ctx, problem, lim, tilt_deg, gf_i, gf_f)
    if isinstance(ends[0], PlanStatus):
        return finish(*ends)
    initial, final = ends
    search = RegraspSearch(ctx, planner, lim, initial, final)
    adjacency, nbr = _regrasp_graph(ctx, search, tilt_deg)
    if not _joined(ctx, search, adjacency, nbr, tilt_deg):  # no path at all: say so now
        return finish(PlanStatus.INFEASIBLE, _why_infeasible(search, {}, tilt_deg))
    removed: set[tuple[int, int]] = set()
    n_nodes = search.FINAL + 1
    while not search.exhausted:
        path = shortest_path(adjacency, removed, search.INIT, search.FINAL, n_nodes, nbr)
        if path is None:
            break
        segments, failed_edge = search.plan_path(path, adjacency)
        if segments is not None:
            solved = finish(PlanStatus.SOLVED, None, segments)
            failed_edge = _arm_refusal(ctx, search, solved, path)
            if failed_edge is None:
                if ctx.reach is None:
                    return solved
                # planning_ms includes the arm's check of the whole plan
                ms = round((time.perf_counter() - t0) * 1000.0, 3)
                return dataclasses.replace(solved, stats={**solved.stats, "planning_ms": ms})
        assert failed_edge is not None  # no segments: the edge that failed
        removed.add(failed_edge)
    return finish(PlanStatus.INFEASIBLE, _why_infeasible(search, adjacency, tilt_deg))


def _arm_refusal(ctx: PlanningContext, search: RegraspSearch, plan: Plan, path: list[int]):
    """With an arm: the regrasp-graph edge to drop when the arm cannot execute the whole
    ``plan`` (its segment, or the one after the free motion where it fails), else None."""
    if ctx.reach is None:
        return None
    why = ctx.reach.plan_why_not(plan)
    if why is None:
        return None
    k, search.last_reason = why
    runs = plan.held_segments()  # one run of held waypoints per segment, in order
    j = next((i for i, (_, last, _) in enumerate(runs) if last >= k), len(runs) - 1)
    a, b = path[j], path[j + 1]
    return (min(a, b), max(a, b))


def _end_grasps(ctx: PlanningContext, problem: Problem):
    """The grasps of the problem's two ends (:meth:`PlanningContext.match_grasp`), or
    ``(status, reason)`` when one cannot be used."""
    width_max = ctx.model.gripper.max_opening
    for st, which in ((problem.initial, "initial"), (problem.final, "final")):
        w = math.dist(st.p1.tolist(), st.p2.tolist())
        if w > width_max + 1e-9:
            return (
                PlanStatus.ERROR,
                f"the {which} grasp is {w:.4g} m wide, more than the gripper opens ({width_max:.4g} m)",
            )
    try:
        return ctx.match_grasp(problem.initial.p1, problem.initial.p2), ctx.match_grasp(
            problem.final.p1, problem.final.p2
        )
    except (ValueError, FloatingPointError) as exc:  # pragma: no cover - defensive
        return PlanStatus.ERROR, f"cannot use the problem's grasps: {exc}"


def _problem_ends(ctx: PlanningContext, problem: Problem, lim: Limits, tilt_deg: float, gf_i, gf_f):
    """The problem's two ends as :class:`EndPose` on their grasps ``gf_i``, ``gf_f``, or
    ``(status, reason)`` when they cannot be used."""
    # Snap the gripper exactly onto the grasp axis (the file allows a 1 degree slack), its
    # relative angle, its tilt and whether that angle is free (GraspFrame.angle, tilt_of and
    # GraspFrame.free_at), both ends in one call; the rotations copied (writable: the
    # compiled kernels are typed on it).
    R_i, R_f = np.array(problem.initial.R_obj2world), np.array(problem.final.R_obj2world)
    G_i, theta_i, tilt_i, free_i, G_f, theta_f, tilt_f, free_f = end_poses(
        R_i,
        np.array(problem.initial.R_grp2world),
        gf_i.kernel_grasp,
        R_f,
        np.array(problem.final.R_grp2world),
        gf_f.kernel_grasp,
    )
    ends = [EndPose(R_i, G_i, gf_i, theta_i), EndPose(R_f, G_f, gf_f, theta_f)]
    checks = [(tilt_i, free_i), (tilt_f, free_f)]
    for (tilt, free), which in zip(checks, ("initial", "final"), strict=True):
        if tilt > lim.tilt + 1e-6:
            return (
                PlanStatus.INFEASIBLE,
                f"the {which} gripper orientation is tilted {math.degrees(tilt):.1f} degrees, "
                f"over the limit of {tilt_deg:g}",
            )
        if not free:
            return PlanStatus.INFEASIBLE, f"the {which} gripper collides with the object"
    if ctx.reach is not None:
        why = _initial_out_of_reach(ctx, ends[0])
        if why:
            return PlanStatus.INFEASIBLE, why
    return ends[0], ends[1]


def _initial_out_of_reach(ctx: PlanningContext, e: EndPose) -> str | None:
    """Why the arm cannot hold the initial grasp where the first motion starts (the
    gripper over the workspace centre, the object resting on the table), or None."""
    assert ctx.reach is not None
    R = e.R_obj2world
    z = float(R[2] @ e.grasp.center - np.min(ctx.hull_vertices @ R[2]))
    pos = np.array([[*ctx.reach.spot, z]])
    why = ctx.reach.why_not(e.R_grip2world[None], pos)
    if why is None:
        return None
    return (
        f"the {ctx.reach.arm.name} cannot reach the initial grasp from its base at "
        f"{np.round(ctx.reach.T_world_base[:3, 3], 3).tolist()} ({why.split(': ', 1)[-1]}); "
        "move the base (--robot-base)"
    )


def _regrasp_graph(ctx: PlanningContext, search: RegraspSearch, tilt_deg: float) -> tuple[dict, list]:
    """The regrasp graph: edges (a, b) -> grasps (placement edges plus the problem's ends),
    and each node's neighbours in increasing order (:func:`.regrasp_search.neighbours`,
    from the placements' made once per tilt limit)."""
    same_angle = search.planner == "pick_and_place"
    lim, INIT, FINAL = search.lim, search.INIT, search.FINAL
    theta_i, theta_f = search.initial.theta_deg, search.final.theta_deg

    adjacency = dict(ctx.placement_edges(tilt_deg, same_angle))
    nbr: list[list[int]] = [*ctx.placement_neighbours(tilt_deg, same_angle), [], []]  # shared: copied to grow
    for v in ctx.end_placements(search.initial.grasp, lim.tilt, theta_i if same_angle else None):
        adjacency[(v, INIT)] = [search.initial.grasp]
        nbr[v] = [*nbr[v], INIT]
        nbr[INIT].append(v)
    for v in ctx.end_placements(search.final.grasp, lim.tilt, theta_f if same_angle else None):
        adjacency[(v, FINAL)] = [search.final.grasp]
        nbr[v] = [*nbr[v], FINAL]
        nbr[FINAL].append(v)
    # One grasp from start to end: the same grasp, with the contacts in the same order
    # (swapped contacts mean a different gripper frame, reached through a regrasp).
    gi, gf = search.initial.grasp, search.final.grasp
    turn = abs(((theta_i - theta_f) + 180) % 360 - 180)
    if gi.key == gf.key and (not same_angle or turn <= 0.5):
        adjacency[(INIT, FINAL)] = [gi]
        nbr[INIT].append(FINAL)
        nbr[FINAL].append(INIT)
    return adjacency, nbr


def _joined(ctx: PlanningContext, search: RegraspSearch, adjacency: dict, nbr: list, tilt_deg: float) -> bool:
    """Whether the regrasp graph joins the initial and final poses at all: directly, or
    through placements of one connected component (the components are cached per tilt
    limit, so a problem with no path is refused without a search). ``nbr``: the graph's
    neighbour lists (the ends' are their placements, and each other)."""
    if (search.INIT, search.FINAL) in adjacency:
        return True
    label = ctx.placement_components(tilt_deg, search.planner == "pick_and_place")
    starts = {label[v] for v in nbr[search.INIT]}
    return any(label[v] in starts for v in nbr[search.FINAL])


def _why_infeasible(search: RegraspSearch, adjacency: dict, tilt_deg: float) -> str:
    no_chain = not search.exhausted and (
        not adjacency or shortest_path(adjacency, set(), search.INIT, search.FINAL, search.FINAL + 1) is None
    )
    why = compiled_search.why_infeasible
    return why(search.exhausted, search.attempts, no_chain, tilt_deg, search.last_reason)
