"""Following a path of flange poses with one IK branch: can the arm do it, and how.

The exporter (the timed trajectory of a plan) and the arm-aware planner (is a planned
motion executable at all) ask the same question of a path of flange poses: is there a
continuous joint path through all of them? :func:`follow_poses` answers it:

1. every IK solution at the first pose is a candidate start (the 8 branches of a UR
   arm; for a 7-axis arm, solutions from the home pose, from the home pose with the
   last joint at five points of its range, and 8 seeded random starts: the last joint
   turns the hand about its axis, and where it starts decides how far a plan can turn
   the gripper before that joint meets its limit);
2. each candidate is followed, each pose's solution the one nearest the one before
   (least travel time), all at once: a UR arm's by the vectorised closed form
   (:func:`~pivotplan.robots.ur_ik.ur_follow_many`), a 7-axis arm's each by the compiled
   tracker (:func:`~pivotplan.robots.batch_ik.track_poses`); a pose between two
   far-apart ones (``fine`` steps) is followed through intermediate poses of at most
   :data:`STEP_DEG` and :data:`STEP_M`;
3. a candidate fails at the first pose the arm cannot reach (``unreachable``), reaches
   only outside its joint range (``joint-limit``), reaches with a joint jumping more than
   :data:`JUMP_RAD` (``branch-jump``: near a singularity the nearest solution is on
   another branch), or reaches with a moving link below the table (``arm-collision``);
   the reason of the furthest failure is worked out once, by :func:`~pivotplan.robots.solve_ik`;
4. of the candidates that reach the last pose, the one with the least joint motion is
   kept; when none does, the failure that got furthest is reported;
5. when no candidate follows the whole path and some poses are marked ``transit`` (the
   middle of a free motion: the hand is open and away from the object, so the arm may
   reach the next pose by a joint-space move on any branch), the path is split there
   into chains. Each chain goes on from the one before on the same branch where it can;
   else from the IK solutions at its first pose in order of travel time, the first
   whose transit ``transit_path`` allows (:mod:`pivotplan.robots.transit`) and that
   follows the chain. The result names the poses where the branch changes.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..geometry.distance import segments_to_convex_hull_distance
from ..geometry.rotations import matrix_from_quaternion, quaternion_from_matrix, quaternion_slerp
from .arms import Arm
from .batch_ik import track_poses
from .ik import ik_solutions, solve_ik
from .joints import travel_time
from .kinematics import capsule_segments, fk
from .numeric_ik import NumericIKOptions
from .ur_ik import ur_follow_many

__all__ = [
    "JUMP_RAD",
    "STEP_DEG",
    "STEP_M",
    "FollowResult",
    "follow_poses",
    "interpolate_pose",
    "interpolate_poses",
    "lowest_link",
    "object_clearance",
]

#: Largest joint change between two consecutive poses of one branch (poses at most 2
#: degrees apart: a larger change is a jump to another branch).
JUMP_RAD = 0.5
#: Steps in which a far move is followed (as fine as the contract's held motions).
STEP_DEG = 2.0
STEP_M = 0.01


@dataclass(frozen=True)
class FollowResult:
    """A joint path through flange poses, or where and why there is none.

    Attributes
    ----------
    q : (n, j) float or None
        Joint positions at the poses (None when the arm cannot follow them).
    index : int
        The first pose the best candidate fails at (-1 when ``q`` is given).
    rule : str
        ``""``, ``"unreachable"``, ``"joint-limit"``, ``"branch-jump"`` or ``"arm-collision"``.
    message : str
    branch_changes : tuple of int
        Transit poses reached by a joint-space move onto another IK branch (step 5).
    """

    q: np.ndarray | None
    index: int = -1
    rule: str = ""
    message: str = ""
    branch_changes: tuple[int, ...] = ()

    @property
    def ok(self) -> bool:
        return self.q is not None


def follow_poses(
    arm: Arm,
    T_base_flange: np.ndarray,
    T_world_base: np.ndarray,
    *,
    fine: np.ndarray | None = None,
    table_clearance: float = 0.0,
    starts: np.ndarray | None = None,
    transit: np.ndarray | None = None,
    transit_path=None,
) -> FollowResult:
    """Follow flange poses with one IK branch (or one per chain between transit poses).

    Parameters
    ----------
    arm : Arm
    T_base_flange : (n, 4, 4) float
        The flange poses, base frame.
    T_world_base : (4, 4) float
        Where the base stands (for the table test: world z = 0).
    fine : (n,) bool, optional
        Poses that may be far from the one before (followed in small steps).
    table_clearance : float
        How far every moving link stays above the table, metres.
    starts : (k, j) float, optional
        Candidate joint positions at the first pose (default: every IK solution there).
    transit : (n,) bool, optional
        Poses the arm may reach by a joint-space move from the pose before, on another
        branch (tried only when one branch cannot follow the whole path).
    transit_path : callable, optional
        ``transit_path(q_from, q_to, index)``: the samples ``(m, j)`` of the move from
        ``q_from`` to ``q_to`` into transit pose ``index`` (``q_to`` last), or a string:
        why there is none (a collision; see :func:`pivotplan.robots.transit.transit_path`).
        Only the candidates it allows are followed. None: any move is allowed.

    Returns
    -------
    FollowResult
    """
    T_bf = np.asarray(T_base_flange, dtype=float)
    fine = np.zeros(len(T_bf), dtype=bool) if fine is None else np.asarray(fine, dtype=bool)
    whole = _follow_one(arm, T_bf, T_world_base, fine, table_clearance, starts)
    cuts = (
        [] if transit is None else [int(i) for i in np.flatnonzero(np.asarray(transit, dtype=bool)) if i > 0]
    )
    if whole.ok or not cuts or whole.index < cuts[0]:
        return whole
    return _follow_chains(arm, T_bf, T_world_base, fine, table_clearance, starts, cuts, transit_path)


def _follow_chains(arm, T_bf, T_wb, fine, clearance, starts, cuts, transit_path) -> FollowResult:
    """Step 5: chains split at the transit poses ``cuts``; each chain goes on from the one
    before on the same branch where it can, else from the IK solutions at its first pose
    in order of travel time, the first that the joint-space move may reach
    (``transit_path``) and that follows the whole chain."""
    bounds = [0, *cuts, len(T_bf)]
    parts, changes = [], []
    q_end: np.ndarray | None = None
    for a, b in itertools.pairwise(bounds):
        if q_end is None:
            res = _follow_one(arm, T_bf[a:b], T_wb, fine[a:b], clearance, starts)
        else:
            cont = _follow_one(arm, T_bf[a - 1 : b], T_wb, fine[a - 1 : b], clearance, q_end[None])
            if cont.ok and cont.q is not None:  # the Cartesian move on the same branch goes
                parts.append(cont.q[1:])
                q_end = cont.q[-1]
                continue
            res = _transit_into(arm, T_bf[a:b], T_wb, fine[a:b], clearance, q_end, a, transit_path)
            changes.append(a)
        if not res.ok or res.q is None:
            return FollowResult(None, a + max(res.index, 0), res.rule, res.message)
        parts.append(res.q)
        q_end = res.q[-1]
    return FollowResult(np.vstack(parts), branch_changes=tuple(changes))


def _transit_into(arm, T_chain, T_wb, fine, clearance, q_end, a, transit_path) -> FollowResult:
    """The chain from the first IK solution at its first pose (by travel time from
    ``q_end``) that the transit may reach and that follows it all."""
    if arm.kinematics == "ur-dh":
        cands = ik_solutions(arm, T_chain[0], q_end)
    else:
        cands = _numeric_starts(arm, T_chain[0], near=q_end, random=16)
        cands = cands[np.argsort(travel_time(q_end, cands, arm.qd_max), kind="stable")]
    furthest = FollowResult(None, 0, "unreachable", "the arm cannot reach the pose after the transit")
    for c in cands:
        move = transit_path(q_end, c, a) if transit_path is not None else None
        if isinstance(move, str):
            if furthest.index <= 0:
                furthest = FollowResult(None, 0, "arm-collision", move)
            continue
        res = _follow_one(arm, T_chain, T_wb, fine, clearance, c[None])
        if res.ok:
            return res
        if res.index > furthest.index:
            furthest = res
    return furthest


def _follow_one(arm, T_bf, T_world_base, fine, table_clearance, starts) -> FollowResult:
    """Steps 1-4 for one chain of poses."""
    numeric = arm.kinematics != "ur-dh"
    if starts is None:
        starts = _numeric_starts(arm, T_bf[0]) if numeric else ik_solutions(arm, T_bf[0], arm.q_home)
    if not len(starts):
        return FollowResult(None, 0, "unreachable", "the arm cannot reach the first pose")
    return _follow_lockstep(arm, T_bf, T_world_base, np.asarray(starts, dtype=float), fine, table_clearance)


def _follow(arm, T_bf, T_wb, q0, fine, clearance) -> FollowResult:
    """One start followed pose after pose by :func:`~pivotplan.robots.solve_ik`: the
    reference that :func:`_follow_lockstep` is tested against."""
    qs = np.empty((len(T_bf), arm.n_joints))
    q = q0
    for k in range(len(T_bf)):
        if k:
            n = _steps(T_bf[k - 1], T_bf[k]) if fine[k] else 1
            for i in range(1, n + 1):
                T = T_bf[k] if i == n else interpolate_pose(T_bf[k - 1], T_bf[k], i / n)
                res = solve_ik(arm, T, q)
                if not res.ok or res.q is None:
                    return FollowResult(None, k, res.reason or "unreachable", res.message)
                jump = np.abs(res.q - q)
                if jump.max() > JUMP_RAD:
                    j = int(np.argmax(jump))
                    return FollowResult(
                        None,
                        k,
                        "branch-jump",
                        f"joint {arm.joint_names[j]} would jump {jump[j]:.2f} rad on the way from the pose "
                        "before (the arm passes a singularity: its IK branch changes)",
                    )
                q = res.q
        low = float(lowest_link(arm, q, T_wb))
        if low < clearance:
            return FollowResult(
                None, k, "arm-collision", f"a link of the arm reaches {-low * 1000:.1f} mm below the table"
            )
        qs[k] = q
    return FollowResult(qs)


def _numeric_starts(
    arm: Arm, T0: np.ndarray, *, random: int = 8, near: np.ndarray | None = None
) -> np.ndarray:
    """Distinct solutions at ``T0`` ``(k, n)`` of a numerical arm: from
    the home pose, from it with the last joint at 10-90 % of its range, and from ``random``
    seeds drawn within the limits (``default_rng(0)``: deterministic), by the compiled
    solver; with ``near``, from it (and it with the hand a quarter turn either way) first."""
    seeds = np.repeat(arm.q_home[None], 6, axis=0)
    seeds[1:, -1] = arm.q_min[-1] + np.array([0.1, 0.3, 0.5, 0.7, 0.9]) * (arm.q_max[-1] - arm.q_min[-1])
    rng = np.random.default_rng(0)
    seeds = np.vstack([seeds, rng.uniform(arm.q_min, arm.q_max, size=(random, arm.n_joints))])
    if near is not None:  # first: the configuration the arm is in, and it with the hand turned
        turned = np.repeat(np.asarray(near, dtype=float)[None], 3, axis=0)
        turned[1:, -1] += [math.pi / 2, -math.pi / 2]
        seeds = np.vstack([np.clip(turned, arm.q_min, arm.q_max), seeds])
    out: list[np.ndarray] = []
    for seed in seeds:
        q, reached, _ = track_poses(arm, T0[None], seed, jump=math.inf, max_iterations=100)
        if reached and all(np.max(np.abs(q[0] - o)) > 1e-3 for o in out):
            out.append(q[0])
    if not out:  # the batch has no restarts: the general solver decides
        return np.reshape(ik_solutions(arm, T0, arm.q_home), (-1, arm.n_joints))
    return np.array(out)


def _expand(T_bf: np.ndarray, fine: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The poses with the ``fine`` steps between them: targets ``(t, 4, 4)``, the pose each
    target leads to ``(t,)``, and the target that is each pose ``(n,)``."""
    targets, owner = [T_bf[0]], [0]
    for i in range(1, len(T_bf)):
        steps = _steps(T_bf[i - 1], T_bf[i]) if fine[i] else 1
        if steps > 1:
            targets.extend(interpolate_poses(T_bf[i - 1], T_bf[i], np.arange(1, steps) / steps))
            owner.extend([i] * (steps - 1))
        targets.append(T_bf[i])
        owner.append(i)
    idx = np.array(owner)
    return np.array(targets), idx, np.r_[np.flatnonzero(np.diff(idx)), len(idx) - 1]


def _follow_lockstep(arm, T_bf, T_wb, starts, fine, clearance) -> FollowResult:
    """:func:`_follow` of every start at once: the poses and their ``fine`` steps followed
    by the vectorised closed form (UR arms: ``ur_follow_many``) or, for a numerical arm,
    by the compiled tracker from each start; of the starts that reach the last pose with
    every link above the table, the least joint motion wins."""
    T_all, idx, last = _expand(T_bf, fine)
    starts = np.asarray(starts, dtype=float).reshape(-1, arm.n_joints)
    if arm.kinematics == "ur-dh":
        q_all, reached_all = ur_follow_many(arm, T_all, starts, max_step=JUMP_RAD)
        runs = [(q_all[k, : reached_all[k]], int(reached_all[k])) for k in range(len(starts))]
    else:
        runs = []
        for q0 in starts:
            q, reached, _ = track_poses(arm, T_all, q0, jump=JUMP_RAD)
            runs.append((q, reached))
    best: np.ndarray | None = None
    best_cost = math.inf
    furthest = FollowResult(None, -1, "unreachable", "no IK solution at the first pose")
    stop: tuple | None = None  # where the furthest start stopped: its reason is worked out once
    for q0, (q, reached) in zip(starts, runs, strict=True):
        if reached < len(T_all):
            i = int(idx[reached])
            if i > furthest.index:
                furthest = FollowResult(None, i, "unreachable", "")
                stop = (T_all[reached], q[reached - 1] if reached else q0, i)
            continue
        qs = q[last]
        low = lowest_link(arm, qs, T_wb)
        if np.any(low < clearance):
            i = int(np.argmax(low < clearance))
            if i > furthest.index:
                stop = None
                below = f"a link of the arm reaches {-float(low[i]) * 1000:.1f} mm below the table"
                furthest = FollowResult(None, i, "arm-collision", below)
            continue
        cost = float(np.abs(np.diff(qs, axis=0)).sum())
        if cost < best_cost:
            best, best_cost = qs, cost
    if best is not None:
        return FollowResult(best)
    if stop is not None and furthest.message == "":
        return _why_stopped(arm, *stop)
    return furthest


_REASON_IK = NumericIKOptions(restarts=2)


def _why_stopped(arm, T, q_prev, i) -> FollowResult:
    """The reason the last candidates stop at pose ``i``: the general solver's answer from
    the pose before (unreachable, joint-limit), or the jump of the nearest solution (two
    restarts of the numerical solver: the reason, not a new path, is asked for)."""
    res = solve_ik(arm, T, q_prev, options=_REASON_IK)
    if not res.ok or res.q is None:
        return FollowResult(None, i, res.reason or "unreachable", res.message)
    j_all = np.abs(res.q - q_prev)
    j = int(np.argmax(j_all))
    if j_all[j] <= JUMP_RAD:  # the restarts found a near solution the tracking missed
        return FollowResult(None, i, "branch-jump", "the joints cannot follow this pose continuously")
    return FollowResult(
        None,
        i,
        "branch-jump",
        f"joint {arm.joint_names[j]} would jump {j_all[j]:.2f} rad on the way from the pose "
        "before (the arm passes a singularity or a joint limit: its IK branch changes)",
    )


def _flange_side(arm: Arm) -> np.ndarray:
    """The capsules rigid with the flange (on the last DH frame), ``(m,)`` bool. Their
    round ends may pass the flange's face, where the hand is mounted: what lies beyond
    that plane is the hand's (its boxes model it), so the table and object tests clip
    these capsules to behind it."""
    return arm.capsules.frame == arm.n_joints


def _flange_planes(arm: Arm, q: np.ndarray, T_world_base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The flange's face per configuration, world frame: points ``(s, 3)`` and normals
    ``(s, 3)`` (the approach axis: beyond the face is positive)."""
    T = T_world_base @ fk(arm, q)
    return T[..., :3, 3], T[..., :3, 2]


def object_clearance(
    arm: Arm,
    q: np.ndarray,
    T_world_base: np.ndarray,
    T_world_object: np.ndarray,
    hull_points: np.ndarray,
    *,
    cutoff: float = 0.01,
) -> np.ndarray:
    """Gap between the arm's moving links and the object, per configuration, metres.

    The capsules rigid with the flange count only behind the flange's face
    (:func:`_flange_side`): the object beyond it is the hand's business.

    Parameters
    ----------
    arm : Arm
    q : (s, j) float
    T_world_base : (4, 4) float
    T_world_object : (s, 4, 4) or (4, 4) float
        The object's pose at each configuration.
    hull_points : (k, 3) float
        Points whose convex hull holds the object, object frame.
    cutoff : float
        Gaps beyond this are reported as some value at least this (cheaper), metres.

    Returns
    -------
    (s,) float
        The least gap over the capsules of the moving links (negative: they overlap).
    """
    q = np.asarray(q, dtype=float).reshape(-1, arm.n_joints)
    pts = np.asarray(hull_points, dtype=float)
    p0, p1 = capsule_segments(arm, q)  # (s, m, 3), base frame
    T_wo = np.broadcast_to(np.asarray(T_world_object, dtype=float), (len(q), 4, 4))
    T_ob = np.linalg.inv(T_wo) @ T_world_base  # (s, 4, 4): base frame into the object frame
    R, t = T_ob[:, None, :3, :3], T_ob[:, None, :3, 3]
    a = np.einsum("smij,smj->smi", np.broadcast_to(R, (*p0.shape, 3)), p0) + t
    b = np.einsum("smij,smj->smi", np.broadcast_to(R, (*p1.shape, 3)), p1) + t
    r = arm.capsules.radius
    body = (arm.capsules.frame > 0) & ~_flange_side(arm)
    d = segments_to_convex_hull_distance(
        a[:, body].reshape(-1, 3), b[:, body].reshape(-1, 3), pts, cutoff=cutoff + r.max()
    )
    gap = (d.reshape(len(q), -1) - r[body]).min(axis=1)
    last = np.flatnonzero(_flange_side(arm))
    if not len(last):
        return gap
    # The flange's face in the object frame; the object's part behind it, per configuration.
    f_w, n_w = _flange_planes(arm, q, T_world_base)
    T_ow = np.linalg.inv(T_wo)
    f_o = np.einsum("sij,sj->si", T_ow[:, :3, :3], f_w) + T_ow[:, :3, 3]
    n_o = np.einsum("sij,sj->si", T_ow[:, :3, :3], n_w)
    side = np.einsum("sj,kj->sk", n_o, pts) - np.einsum("sj,sj->s", n_o, f_o)[:, None]  # (s, k)
    cut = np.flatnonzero((side <= 0).any(axis=1))  # usually none: the object is in the fingers
    edges = _hull_edges(pts) if len(cut) else np.empty((0, 2), dtype=np.int64)
    for i in cut:
        behind = _clipped(pts, edges, side[i])
        dd = _segments_to_points(a[i, last], b[i, last], behind)
        gap[i] = min(gap[i], float((dd - r[last]).min()))
    return gap


def _hull_edges(points: np.ndarray) -> np.ndarray:
    """The edges of the convex hull of ``points``, ``(e, 2)`` int (indices into points)."""
    from scipy.spatial import ConvexHull

    tri = ConvexHull(points).simplices
    e = np.sort(np.vstack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [0, 2]]]), axis=1)
    return np.unique(e, axis=0)


def _clipped(points: np.ndarray, edges: np.ndarray, side: np.ndarray) -> np.ndarray:
    """Points spanning the hull of ``points`` cut to ``side <= 0``: the vertices there and
    where the hull's edges cross the plane, ``(c, 3)``."""
    i, j = edges[:, 0], edges[:, 1]
    cross = (side[i] <= 0) != (side[j] <= 0)
    u = side[i[cross]] / (side[i[cross]] - side[j[cross]])
    mid = points[i[cross]] + u[:, None] * (points[j[cross]] - points[i[cross]])
    return np.vstack([points[side <= 0], mid])


def _segments_to_points(p0: np.ndarray, p1: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance from each segment ``(m, 3)`` to the convex hull of ``points``: exact where
    the points span a solid, else (a flat sliver) to the nearest point, ``(m,)``."""
    from scipy.spatial import QhullError

    try:
        return segments_to_convex_hull_distance(p0, p1, points)
    except (QhullError, ValueError):
        d = p1 - p0
        t = np.clip(
            np.einsum("mkj,mj->mk", points[None] - p0[:, None], d)
            / np.maximum(np.einsum("mj,mj->m", d, d), 1e-300)[:, None],
            0.0,
            1.0,
        )
        near = p0[:, None] + t[..., None] * d[:, None]
        return np.linalg.norm(points[None] - near, axis=-1).min(axis=1)


def lowest_link(arm: Arm, q: np.ndarray, T_world_base: np.ndarray) -> np.ndarray:
    """Height over the table of the lowest point of the moving links' capsules, metres:
    ``()`` for ``q (j,)``, ``(s,)`` for ``q (s, j)`` (inf when no link moves). The capsules
    rigid with the flange count only behind the flange's face (:func:`_flange_side`)."""
    p0, p1 = capsule_segments(arm, q)  # (..., m, 3)
    up, h = T_world_base[2, :3], T_world_base[2, 3]
    z = np.minimum(p0 @ up, p1 @ up) + h - arm.capsules.radius
    moving = (arm.capsules.frame > 0) & ~_flange_side(arm)  # the base's own capsule stands on its mount
    low = z[..., moving].min(axis=-1) if moving.any() else np.full(np.shape(q)[:-1], np.inf)
    last = np.flatnonzero(_flange_side(arm))
    if len(last):
        T_wb = np.asarray(T_world_base, dtype=float)
        f, n = _flange_planes(arm, np.asarray(q, dtype=float), T_wb)
        for c in last:
            for u in np.linspace(0.0, 1.0, 9):  # spheres along the segment, each cut
                x = T_wb[:3, :3] @ ((1 - u) * p0[..., c, :] + u * p1[..., c, :])[..., None]
                low = np.minimum(
                    low, _clipped_sphere_bottom(x[..., 0] + T_wb[:3, 3], arm.capsules.radius[c], f, n)
                )
    return low


def _clipped_sphere_bottom(c: np.ndarray, r: float, f: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Lowest world z of the sphere ``(c (..., 3), r)`` cut to behind the plane through ``f``
    with normal ``n`` (``(..., 3)`` each), ``(...)``."""
    bottom = c[..., 2] - r
    d = np.einsum("...j,...j->...", f - c, n)  # depth of the centre behind the plane
    beyond = -d - r * n[..., 2] > 0  # the sphere's bottom lies beyond the plane
    rho = np.sqrt(np.maximum(r * r - d * d, 0.0))
    g = np.sqrt(np.maximum(1.0 - n[..., 2] ** 2, 0.0))  # |e_z - (e_z . n) n|
    on_circle = c[..., 2] + d * n[..., 2] - rho * g
    return np.where(beyond, np.maximum(on_circle, bottom), bottom)


def _steps(T_a: np.ndarray, T_b: np.ndarray) -> int:
    """How many steps of at most STEP_DEG and STEP_M a move from ``T_a`` to ``T_b`` takes."""
    R = T_a[:3, :3].T @ T_b[:3, :3]
    angle = math.degrees(math.acos(float(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))
    dist = float(np.linalg.norm(T_b[:3, 3] - T_a[:3, 3]))
    return max(1, math.ceil(angle / STEP_DEG), math.ceil(dist / STEP_M))


def interpolate_poses(T_a: np.ndarray, T_b: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The poses fractions ``u (m,)`` of the way from ``T_a`` to ``T_b`` (lerp and slerp), ``(m, 4, 4)``."""
    u = np.asarray(u, dtype=float)
    qa, qb = quaternion_from_matrix(T_a[:3, :3]), quaternion_from_matrix(T_b[:3, :3])
    T = np.zeros((len(u), 4, 4))
    T[:, :3, :3] = matrix_from_quaternion(quaternion_slerp(qa, qb, u))
    T[:, :3, 3] = (1 - u)[:, None] * T_a[:3, 3] + u[:, None] * T_b[:3, 3]
    T[:, 3, 3] = 1.0
    return T


def interpolate_pose(T_a: np.ndarray, T_b: np.ndarray, u: float) -> np.ndarray:
    """The pose a fraction ``u`` of the way from ``T_a`` to ``T_b`` (lerp and slerp), ``(4, 4)``."""
    T = np.eye(4)
    qa, qb = quaternion_from_matrix(T_a[:3, :3]), quaternion_from_matrix(T_b[:3, :3])
    T[:3, :3] = matrix_from_quaternion(quaternion_slerp(qa, qb, u))
    T[:3, 3] = (1 - u) * T_a[:3, 3] + u * T_b[:3, 3]
    return T
