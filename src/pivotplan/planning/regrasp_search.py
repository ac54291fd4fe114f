"""The regrasp-graph search (Sec. IV-D, Algorithm 3): one-grasp plans chained through placements.

Nodes are the stable placements plus the problem's initial and final poses; two nodes
are joined when they share a usable grasp (for pick-and-place: a grasp with one
gripper angle usable at both). A breadth-first search finds the path with the fewest
grasp changes; each edge is planned with the one-grasp planner over its shared grasps,
a failing edge is removed and the search repeated. Between edges the object rests in a
stable placement, the gripper releases it and grasps it again.
"""

from __future__ import annotations

import itertools
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..plans.modes import MODES
from ._gridsearch import yaw_towards  # compiled
from ._pivotedge import pivot_edge  # compiled
from .cartesian import SLIDE_MIN_RATIO, left_workspace, place_carry
from .onegrasp import GraspFrame, Limits, OneGraspResult
from .pick_and_place import plan_pick_and_place
from .pivoting import failure, search_args

__all__ = ["EndPose", "RegraspSearch", "Segment", "neighbours", "shortest_path"]

_DEG = np.pi / 180.0
_NO_XY = np.zeros(0)  # pivot_edge: the gripper starts over the workspace centre
assert MODES[:2] == ("pivot", "roll")  # pivot_edge's rolls as bytes are their codes


@dataclass(frozen=True)
class EndPose:
    """The problem's initial or final state as the search uses it.

    Attributes
    ----------
    R_obj2world, R_grip2world : (3, 3) float
        The gripper snapped exactly onto the grasp axis.
    grasp : GraspFrame
    theta_deg : float
        The gripper's angle about the grasp axis relative to the object, degrees
        (``degrees(grasp.angle(R_obj2world.T @ R_grip2world))``).
    """

    R_obj2world: np.ndarray
    R_grip2world: np.ndarray
    grasp: GraspFrame
    theta_deg: float


@dataclass
class Segment:
    """One grasp's motion, placed in the world (``n`` waypoints).

    Attributes
    ----------
    gf : GraspFrame
    R_obj : (n, 3, 3) float
        Object-to-world rotations.
    R_grp : (n, 3, 3) float
        Gripper-to-world rotations.
    obj_pos, grp_pos : (n, 3) float
        Object origin and gripper origin, world frame, metres.
    mode_codes : (n,) uint8
        Each waypoint's mode, as its place in :data:`~pivotplan.plans.modes.MODES`.
    lifts : int
        Times the object leaves the table (pick-and-place).
    """

    gf: GraspFrame
    R_obj: np.ndarray
    R_grp: np.ndarray
    obj_pos: np.ndarray
    grp_pos: np.ndarray
    mode_codes: np.ndarray
    lifts: int = 0


@dataclass
class _EdgeStart:
    """Where an edge starts: the object's rotation and position, and (at the start) the held grasp."""

    R_obj2world: np.ndarray
    t_xy: np.ndarray | None  # object position xy; None = choose (gripper at the workspace centre)
    R_grip2world: np.ndarray | None = None  # the held gripper's rotation, at the problem's start only


def neighbours(adjacency: dict, n: int) -> list[list[int]]:
    """Each node's neighbours ``0..n-1`` in increasing order: the order in which a search
    over the edges in sorted order meets them (edges ``(a, b)`` with ``a < b``)."""
    nbr: list[list[int]] = [[] for _ in range(n)]
    for a, b in adjacency:
        nbr[a].append(b)
        nbr[b].append(a)
    for lst in nbr:
        lst.sort()
    return nbr


def shortest_path(
    adjacency: dict, removed: set, start: int, goal: int, n: int, nbr: list | None = None
) -> list[int] | None:
    """Fewest-edge path (breadth-first, deterministic order: neighbours in increasing
    order) between nodes ``0..n-1`` without the ``removed`` edges ``(a, b)``, ``a < b``;
    ``nbr``: :func:`neighbours` of ``adjacency``, when the caller keeps it across searches."""
    if nbr is None:
        nbr = neighbours(adjacency, n)
    prev: dict[int, int | None] = {start: None}
    queue = deque([start])
    while queue:
        u = queue.popleft()
        if u == goal:
            path = [u]
            while (p := prev[path[-1]]) is not None:
                path.append(p)
            return path[::-1]
        for w in nbr[u]:
            if w not in prev and ((u, w) if u < w else (w, u)) not in removed:
                prev[w] = u
                queue.append(w)
    return None


class RegraspSearch:
    """One problem's search over the regrasp graph.

    Parameters
    ----------
    ctx : PlanningContext
    planner : {"pivoting", "pick_and_place"}
    lim : Limits
    initial, final : EndPose
    """

    def __init__(self, ctx, planner: str, lim: Limits, initial: EndPose, final: EndPose):
        self.ctx, self.model, self.planner, self.lim = ctx, ctx.model, planner, lim
        self.initial, self.final = initial, final
        self.INIT = len(self.model.placements)
        self.FINAL = self.INIT + 1
        self.attempts = 0
        self.last_reason: str | None = None

    @property
    def exhausted(self) -> bool:
        return self.attempts >= self.ctx.settings.max_attempts

    def plan_path(
        self, path: list[int], adjacency: dict
    ) -> tuple[list[Segment] | None, tuple[int, int] | None]:
        """Plan every edge of a path; returns (segments, None) or (None, the failed edge)."""
        segments = []
        start = _EdgeStart(self.initial.R_obj2world, None, self.initial.R_grip2world)
        for a, b in itertools.pairwise(path):
            edge = (min(a, b), max(a, b))
            seg = None
            for gf in adjacency[edge]:
                seg = self._plan_edge(a, b, gf, start)
                if seg is not None or self.exhausted:
                    break
            if seg is None:
                return None, edge
            segments.append(seg)
            start = _EdgeStart(seg.R_obj[-1], seg.obj_pos[-1][:2])
        return segments, None

    def _frame(self, R: np.ndarray, gf: GraspFrame, k: float) -> np.ndarray:
        """Gripper-to-world rotation at relative angle ``k`` degrees."""
        return R @ gf.rotation_at(k * _DEG)

    def _pick_and_place_pairs(self, a, b, gf, st, R_b, tilt_b) -> list:
        """One firm grasp: one gripper angle, usable at both ends."""
        ctx, lim, goal = self.ctx, self.lim, self.final
        R_s = st.R_obj2world
        if a == self.INIT:
            thetas = [np.degrees(gf.angle(R_s.T @ st.R_grip2world))]
        elif b == self.FINAL:
            theta = np.degrees(gf.angle(goal.R_obj2world.T @ goal.R_grip2world))
            k = int(np.rint(theta)) % 360
            thetas = [theta] if ctx.usable_tilt(gf, a)[k] <= lim.tilt else []
        else:
            both = np.maximum(ctx.usable_tilt(gf, a), tilt_b)
            order = np.argsort(both, kind="stable")
            thetas = [float(k) for k in order[both[order] <= lim.tilt][: ctx.settings.angle_candidates]]
        pairs = []
        for theta in thetas:
            G_s = st.R_grip2world if a == self.INIT else self._frame(R_s, gf, theta)
            if b == self.FINAL:
                pairs.append((G_s, goal.R_obj2world, goal.R_grip2world, None, None, None))
            else:
                k = int(np.rint(theta)) % 360
                if abs(theta - np.rint(theta)) < 1e-6 and tilt_b[k] <= lim.tilt:
                    pairs.append((G_s, R_b, self._frame(R_b, gf, k), None, None, None))
        return pairs

    def _edge_pairs(self, a: int, b: int, gf: GraspFrame, st: _EdgeStart) -> list:
        """Candidate (start gripper, goal object, goal gripper, start cells, goal cells, the
        grid's columns made beforehand) for one edge."""
        ctx, lim = self.ctx, self.lim
        R_s = st.R_obj2world
        R_b: np.ndarray | None = None
        if b != self.FINAL:
            R_b = yaw_towards(ctx.placement_rotation(b), np.ascontiguousarray(R_s))
        if self.planner == "pick_and_place":
            tilt_b = ctx.usable_tilt(gf, b) if b != self.FINAL else None
            return self._pick_and_place_pairs(a, b, gf, st, R_b, tilt_b)
        # Pivoting: the grid search takes every usable angle at a placement at once.
        start_table = columns = None
        if a == self.INIT:
            G_s = st.R_grip2world
        else:
            usable_a = ctx.usable_angles(gf, a, lim.tilt)
            if usable_a is None:
                return []
            start_table, k_best = usable_a
            columns = ctx.start_columns(gf, a, R_s)
            G_s = R_s @ gf.rotation_deg(k_best)
        if b == self.FINAL:
            return [(G_s, self.final.R_obj2world, self.final.R_grip2world, start_table, None, columns)]
        usable_b = ctx.usable_angles(gf, b, lim.tilt)
        if usable_b is None:
            return []
        return [(G_s, R_b, None, start_table, usable_b[0], columns)]

    def _plan_edge(self, a: int, b: int, gf: GraspFrame, st: _EdgeStart) -> Segment | None:
        for G_s, R_g, G_g, start_table, goal_table, columns in self._edge_pairs(a, b, gf, st):
            if self.exhausted:
                return None
            self.attempts += 1
            seg: Segment | str
            if self.planner == "pivoting":
                seg = self._pivot(gf, st, G_s, R_g, G_g, start_table, goal_table, columns)
            else:
                res = plan_pick_and_place(self.ctx, gf, st.R_obj2world, G_s, R_g, G_g, self.lim)
                seg = self._carry(gf, res, st) if res.motion is not None else str(res.reason)
            if isinstance(seg, str):
                self.last_reason = seg
                continue
            return seg
        return None

    def _pivot(self, gf, st, G_s, R_g, G_g, start_table, goal_table, columns) -> Segment | str:
        """The pivoting one-grasp plan of an edge (``pivoting.plan_pivoting``) put in the
        world (``cartesian.place_on_table``), both in one compiled call; a reason when
        there is none."""
        ctx, lim = self.ctx, self.lim
        args = search_args(ctx, gf, st.R_obj2world, G_s, R_g, G_g, lim, start_table, goal_table, columns)
        t_xy = _NO_XY if st.t_xy is None else st.t_xy
        placing: tuple = (ctx.table_object, lim.kernel_table, SLIDE_MIN_RATIO, t_xy)
        found = pivot_edge(*args, *placing)
        code, R_obj, R_grp, rolls, _, reached, code2, any_stable, gravity_ok, theta_s, theta_f = found[:11]
        t, grp, out = found[11:]
        if code != 0:
            res = failure(code, reached, code2, any_stable, gravity_ok, theta_f - theta_s, goal_table)
            assert res.reason is not None  # no motion: a reason
            return res.reason
        if out >= 0:
            return left_workspace(out, grp[out])
        if ctx.reach is not None:
            why = ctx.reach.why_not(R_grp, grp, R_obj, t)
            if why:
                return why
        return Segment(gf, R_obj, R_grp, t, grp, rolls.view(np.uint8))  # rolls as bytes: the modes' codes

    def _carry(self, gf: GraspFrame, res: OneGraspResult, st: _EdgeStart) -> Segment | str:
        """A pick-and-place motion put in the world (the top level); a reason when it cannot."""
        ctx, m = self.ctx, res.motion
        assert m is not None  # _plan_edge skips the results without a motion
        if st.t_xy is None:
            start_xy = ctx.workspace_centre_xy
        else:
            start_xy = (m.R_obj[0] @ gf.center)[:2] + st.t_xy
        placed, idx = place_carry(
            ctx,
            gf,
            m.R_obj,
            m.R_grp,
            start_xy,
            workspace_min=ctx.workspace_min,
            workspace_max=ctx.workspace_max,
            lift_clearance=ctx.lift_clearance,
            table_clearance=ctx.settings.table_clearance,
        )
        if placed.reason:
            return placed.reason
        assert placed.object_pos is not None and placed.gripper_pos is not None  # no reason: placed
        if ctx.reach is not None:
            why = ctx.reach.why_not(m.R_grp[idx], placed.gripper_pos, m.R_obj[idx], placed.object_pos)
            if why:
                return why
        obj_pos, grp_pos = placed.object_pos, placed.gripper_pos
        return Segment(gf, m.R_obj[idx], m.R_grp[idx], obj_pos, grp_pos, m.mode_codes[idx], lifts=1)
