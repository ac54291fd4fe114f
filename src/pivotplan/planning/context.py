"""What the planner derives from one object model, built once and reused across problems."""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..geometry.rotations import matrix_from_quaternion
from ..model.cache import default_cache_dir
from ..model.grasps import GraspSet
from ..model.regrasp import gripper_table_clearance, gripper_tilt
from ._gridrecords import warm_up
from .cartesian import table_object
from .mechanics import CONTACT_TIE_FRACTION, hull_edges, pivot_plane
from .onegrasp import GraspFrame, Limits
from .reach import ArmReach
from .settings import PlannerSettings

if TYPE_CHECKING:
    from ..model.collision import ObjectCollider

__all__ = ["PlanningContext"]

_DEG = np.pi / 180.0
#: usable_tilt arrays kept (360 floats each) before the store is emptied.
_USABLE_TILTS_KEPT = 4096
#: Entries of (placements, grasps, 360) up to which every usable_tilt is made at once (16 MB).
_ALL_USABLE_TILTS_MAX = 2_000_000
#: Limits kept (one per tilt limit) before the store is emptied.
_LIMITS_KEPT = 1024


class PlanningContext:
    """What the planner derives from one object model, built once and reused.

    Parameters
    ----------
    model : ObjectModel
    settings : PlannerSettings
    reach_cache : path or None
        Where the arm's reach map is kept between runs (with ``settings.robot``):
        ``"default"`` the model cache folder, None nowhere (built every time).

    Attributes
    ----------
    graph : RegraspGraph
        The model's regrasp graph; with a robot, restricted to the configurations its
        reach map keeps (:mod:`pivotplan.model.arm_reach`).
    reach_map : ReachMap or None
    """

    def __init__(
        self, model, settings: PlannerSettings | None = None, *, reach_cache: Path | str | None = "default"
    ):
        self.model = model
        self.settings = settings or PlannerSettings()
        s = self.settings
        # Writable contiguous copies: the compiled kernels are typed on them.
        self.hull_vertices = np.array(model.hull.vertices, dtype=float)
        self.hull_adjacency = _adjacency(
            len(self.hull_vertices), hull_edges(np.asarray(model.hull.faces)).astype(np.int64)
        )
        self.simplified_vertices = np.array(model.hull.simplified_vertices, dtype=float)
        self.simplified_edges = hull_edges(np.asarray(model.hull.simplified_faces)).astype(np.int64)
        # P^'s adjacency, and the edge of each entry (the Cartesian level's contact sets).
        *self.simplified_adjacency, self.simplified_adjacency_edges = _adjacency_with_edges(
            len(self.simplified_vertices), self.simplified_edges
        )
        self.com = np.array(model.mesh.com, dtype=float)
        # The object as _gridsearch.one_grasp_search takes it.
        self.kernel_object = (
            self.simplified_vertices,
            self.simplified_edges,
            self.com,
            *self.simplified_adjacency,
            self.hull_vertices,
        )
        self.diagonal = model.mesh.diagonal
        D = self.diagonal
        ws_min = s.workspace_min if s.workspace_min is not None else (-D, -D, 0.0)
        ws_max = s.workspace_max if s.workspace_max is not None else (D, D, 2 * D)
        self.workspace_min = np.array(ws_min, dtype=float)  # float: the kernels are typed on it
        self.workspace_max = np.array(ws_max, dtype=float)
        self.workspace_centre_xy = (self.workspace_min[:2] + self.workspace_max[:2]) / 2.0
        self.lift_clearance = s.lift_clearance if s.lift_clearance is not None else 0.02 * D
        self.com_margin = s.com_margin if s.com_margin is not None else 0.01 * D
        self.lever_margin = float(s.lever_margin)
        mu = s.friction_table
        self.friction_range: tuple[float, float] = (
            (float(s.friction_range[0]), float(s.friction_range[1]))  # two numbers (settings check)
            if s.friction_range is not None
            else (0.6 * mu, 1.4 * mu)
        )
        self.slide_step = s.slide_step if s.slide_step is not None else 0.01 * D
        # A released object must stay in its placement for any centre of mass within the
        # uncertainty: a placement whose support holds it by less than com_margin is not
        # used (in the replay a soup can released on its side rolled away with its centre
        # of mass 1.2 mm off).
        self.placement_ok = np.array([p.margin > self.com_margin for p in model.placements], dtype=bool)
        self.table_object = table_object(self)  # what the Cartesian level's kernel reads
        self._frames: dict = {}
        self._usable_tilts: dict = {}  # (placement, grasp) -> usable_tilt
        self._usable_angles: dict = {}  # (placement, grasp, tilt) -> usable_angles
        self._adhoc: list[GraspFrame] = []
        self._collider: ObjectCollider | None = None
        self._edges: dict = {}
        self._neighbours: dict = {}
        self._components: dict = {}
        self._compiled_graphs: dict = {}
        self._grasp_index: dict | None = None
        self._placement_R: list[np.ndarray] | None = None
        self._limits: dict[float, Limits] = {}
        #: Values derived once per tilt limit by the plan's assembly (its file header).
        self.plan_headers: dict = {}
        self.reach = (
            ArmReach(s.robot, s.robot_base, model.gripper.flange_to_gripper())
            if s.robot is not None
            else None
        )
        self.graph = model.graph
        self.reach_map = None
        if self.reach is not None:
            cache = default_cache_dir() if reach_cache == "default" else reach_cache
            xy = self.workspace_centre_xy
            z = (float(self.workspace_min[2]), float(self.workspace_max[2]))
            self.reach_map, allowed = self.reach.configurations(
                model, xy, z, None if cache is None else Path(cache)
            )
            self.graph = model.graph.restricted(allowed)
            self.reach.set_object(self.simplified_vertices, float(model.hull.hausdorff))
        # Every (placement, grasp)'s usable_tilt at once when that is small (a few MB).
        self._all_usable_tilts: np.ndarray | None = None
        if self.graph.usable.size <= _ALL_USABLE_TILTS_MAX:
            self._all_usable_tilts = np.where(self.graph.usable, self.graph.tilt.astype(float), np.inf)
            self._all_usable_tilts.flags.writeable = False  # shared by the callers
        # Per (placement, grasp): the least tilt over the usable gripper angles and the first
        # angle with it (usable_angles, end_placements; most problems start or end in a grasp
        # planned for the first time). From the float32 tilts that usable_tilt reads: the
        # cast is exact and keeps the order, so the minimum and its first angle are usable_tilt's.
        self._least_tilt, self._least_angle = _least_tilts(self.graph)
        # The same per grasp over the placements that may hold a released object (inf elsewhere).
        # As Python floats, grasp by grasp (end_placements: a comprehension over a few tens
        # of placements is quicker than three NumPy calls on them).
        self._rest_tilt: list[list[float]] = np.where(
            self.placement_ok[:, None], self._least_tilt, np.inf
        ).T.tolist()
        # Every model grasp's frame, made now rather than on a problem's first use of it
        # (about 80 us each: the gripper boxes, the kernel's copies).
        for g in range(len(model.grasps)):
            _ = self.grasp_frame(g).kernel_grasp
        warm_up()
        self._start_columns = self._make_start_columns()
        _ = self.compiled_tables  # packed now, not at the first problem (a few ms)

    # -- grasps ---------------------------------------------------------------
    def _corners(self, width: float) -> tuple[np.ndarray, tuple]:
        boxes = self.model.gripper.boxes(width)
        return np.vstack([b.corners() for b in boxes]), tuple(b.to_json() for b in boxes)

    def grasp_frame(self, g: int, flipped: bool = False) -> GraspFrame:
        """The model grasp ``g``, with p1 and p2 swapped when ``flipped``."""
        key = (g, flipped)
        if key not in self._frames:
            gs = self.model.grasps
            p1, p2 = np.asarray(gs.p1[g]), np.asarray(gs.p2[g])
            if flipped:
                p1, p2 = p2, p1
            corners, boxes = self._corners(float(np.linalg.norm(p2 - p1)))
            axis = np.asarray(gs.axis[g])
            ref = np.asarray(gs.reference[g])
            self._frames[key] = GraspFrame(
                key=f"{g}r" if flipped else str(g),
                index=g,
                p1=p1,
                p2=p2,
                reference=ref,
                side=np.cross(axis, ref),
                free=np.asarray(self.model.collision_free[g]),
                corners=corners,
                boxes=boxes,
            )
        return self._frames[key]

    def match_grasp(self, p1: np.ndarray, p2: np.ndarray) -> GraspFrame:
        """The model grasp with these contacts (either order), or a new one computed now."""
        gs = self.model.grasps
        if self._grasp_index is None:  # the first grasp with exactly these contacts
            keys = np.ascontiguousarray(np.hstack([gs.p1, gs.p2]), dtype=float)
            self._grasp_index = {}
            for g in range(len(gs)):
                self._grasp_index.setdefault(keys[g].tobytes(), g)
        # The key as made above: the six contact coordinates' float64 bytes.
        if p1.dtype == np.float64 and p2.dtype == np.float64 and p1.shape == p2.shape == (3,):
            key = p1.tobytes() + p2.tobytes()
        else:
            key = np.concatenate([p1, p2]).astype(float).tobytes()
        exact = self._grasp_index.get(key)
        if exact is not None:  # distance 0: what the search below would find, at once
            return self.grasp_frame(exact, False)
        tol = 1e-5 * self.diagonal
        same = np.maximum(np.linalg.norm(gs.p1 - p1, axis=1), np.linalg.norm(gs.p2 - p2, axis=1))
        swap = np.maximum(np.linalg.norm(gs.p1 - p2, axis=1), np.linalg.norm(gs.p2 - p1, axis=1))
        if len(gs) and same.min() <= tol:
            return self.grasp_frame(int(np.argmin(same)), False)
        if len(gs) and swap.min() <= tol:
            return self.grasp_frame(int(np.argmin(swap)), True)
        for gf in self._adhoc:
            if np.allclose(gf.p1, p1, atol=tol) and np.allclose(gf.p2, p2, atol=tol):
                return gf
        return self._new_grasp(p1, p2)

    def _new_grasp(self, p1: np.ndarray, p2: np.ndarray) -> GraspFrame:
        from ..geometry.distance import point_triangle_distance
        from ..model.collision import collision_free_angles
        from ..model.grasps import _reference_vectors
        from ..model.margin_collider import object_collider

        tri = self.model.mesh.vertices[self.model.mesh.faces]
        off = point_triangle_distance(np.vstack([p1, p2]), tri).min(axis=1)
        if off.max() > 1e-3 * self.diagonal:
            raise ValueError(
                f"a grasp contact is {off.max():.3g} m from the object's surface; contacts "
                "p1 and p2 must lie on the object (object frame, metres)"
            )
        if self._collider is None:  # a reduced mesh's boxes grown by its bound, as in the model
            self._collider = object_collider(self.model.mesh)
        axis = (p2 - p1) / np.linalg.norm(p2 - p1)
        ref = _reference_vectors(axis[None])[0]
        one = GraspSet(
            p1=p1[None],
            p2=p2[None],
            normal1=-axis[None],
            normal2=axis[None],
            reference=ref[None],
            cone_angle=np.zeros(1),
        )
        free = collision_free_angles(self._collider, one, self.model.gripper)[0]
        corners, boxes = self._corners(float(np.linalg.norm(p2 - p1)))
        # A key from the contacts themselves, so plans do not depend on what the
        # context planned before.
        digest = hashlib.sha256(np.round(np.concatenate([p1, p2]), 9).tobytes()).hexdigest()[:8]
        gf = GraspFrame(
            key=f"c{digest}",
            index=None,
            p1=p1,
            p2=p2,
            reference=ref,
            side=np.cross(axis, ref),
            free=free,
            corners=corners,
            boxes=boxes,
        )
        self._adhoc.append(gf)
        return gf

    def _make_start_columns(self) -> dict:
        """:meth:`start_columns` of every model grasp usable at a usable placement (one
        compiled call each, about 0.1 ms)."""
        from ._gridsearch import start_columns  # compiled

        usable = self.graph.usable.any(axis=2)  # (placements, grasps)
        lim = self.limits(self.settings.tilt_limit_deg).kernel_limits
        out = {}
        for v in np.flatnonzero(self.placement_ok):
            R = self.placement_rotation(int(v))
            for g in np.flatnonzero(usable[v]):
                gf = self.grasp_frame(int(g))
                n = R @ gf.x_obj
                plane = pivot_plane(n)
                out[int(v), gf.key] = start_columns(
                    gf.kernel_grasp, self.kernel_object, n, plane.x, plane.y, float(plane.s), R, lim
                )
        return out

    def start_columns(self, gf: GraspFrame, v: int, R_obj2world: np.ndarray) -> tuple | None:
        """The grid's columns made beforehand (``_gridsearch.start_columns``) for grasp
        ``gf`` starting at placement ``v``, when the start ``R_obj2world`` (3, 3) is that
        placement at some yaw (its up vector within 1e-9); else None (computed then)."""
        cols = self._start_columns.get((v, gf.key))  # keyed by the model grasp's own key
        if cols is None:
            return None
        u0, u1, u2 = self._placement_up[v]
        z0, z1, z2 = R_obj2world[2].tolist()
        if abs(z0 - u0) + abs(z1 - u1) + abs(z2 - u2) > 1e-9:
            return None
        return cols

    def placement_rotation(self, v: int) -> np.ndarray:
        """Placement ``v``'s object-to-world rotation ``(3, 3)``, made once and shared: do
        not write to it (writable all the same, as the compiled kernels are typed on
        writable arrays)."""
        if self._placement_R is None:
            self._placement_R = [matrix_from_quaternion(p.quat_wxyz) for p in self.model.placements]
        return self._placement_R[v]

    @functools.cached_property
    def _placement_up(self) -> list[tuple[float, float, float]]:
        """Each placement's up vector (the third row of its rotation), as floats."""
        return [tuple(self.placement_rotation(v)[2].tolist()) for v in range(len(self.model.placements))]

    def usable_angles(self, gf: GraspFrame, v: int, tilt: float) -> tuple[np.ndarray, int] | None:
        """The gripper angles (360,) bool where grasp ``gf`` is usable at placement ``v``
        within the tilt limit ``tilt`` (radians), and the one of least tilt (its first);
        None when there is none. Kept per model grasp, placement and limit (the table is
        shared by the callers, who only read it)."""
        g = gf.index
        if g is None:
            tilts = self.usable_tilt(gf, v)
            table = tilts <= tilt
            return (table, int(tilts.argmin())) if table.any() else None
        key = (v, g, float(tilt))
        hit = self._usable_angles.get(key)
        if hit is None:
            if self._least_tilt[v, g] <= tilt:  # some angle is usable: table.any()
                hit = (self.usable_tilt(gf, v) <= tilt, int(self._least_angle[v, g]))
            else:
                hit = ()
            if len(self._usable_angles) >= _USABLE_TILTS_KEPT:
                self._usable_angles.clear()
            self._usable_angles[key] = hit
        return hit or None

    def usable_tilt(self, gf: GraspFrame, v: int) -> np.ndarray:
        """Tilt (radians) of grasp ``gf`` at placement ``v`` per gripper angle, inf where unusable."""
        graph = self.graph
        if gf.index is not None and self._all_usable_tilts is not None:
            return self._all_usable_tilts[v, gf.index]
        if gf.index is not None:
            key = (v, gf.index)
            tilt = self._usable_tilts.get(key)
            if tilt is None:
                if len(self._usable_tilts) >= _USABLE_TILTS_KEPT:
                    self._usable_tilts.clear()
                tilt = np.where(graph.usable[v, gf.index], graph.tilt[v, gf.index].astype(float), np.inf)
                tilt.flags.writeable = False  # shared by the callers
                self._usable_tilts[key] = tilt
            return tilt
        p = self.model.placements[v]
        R = self.placement_rotation(v)
        one = GraspSet(
            p1=gf.p1[None],
            p2=gf.p2[None],
            normal1=np.zeros((1, 3)),
            normal2=np.zeros((1, 3)),
            reference=gf.reference[None],
            cone_angle=np.zeros(1),
        )
        angles = np.arange(360) * _DEG
        clear = gripper_table_clearance(R, float(p.position[2]), one, self.model.gripper, angles)[0]
        tilt = gripper_tilt(R, one, angles)[0]
        ok = gf.free & (clear >= self.settings.table_clearance)
        return np.where(ok, tilt, np.inf)

    def end_placements(self, gf: GraspFrame, tilt: float, theta_deg: float | None) -> list[int]:
        """The placements, in increasing order, where grasp ``gf`` may rest the object within
        the tilt limit ``tilt`` (radians): at some gripper angle, or with ``theta_deg`` at
        that one angle only (whole degrees only; pick-and-place keeps the angle)."""
        if gf.index is None:
            ok = np.flatnonzero(self.placement_ok).tolist()
            return [v for v in ok if _rests(self.usable_tilt(gf, v), tilt, theta_deg)]
        if theta_deg is None:
            return [v for v, t in enumerate(self._rest_tilt[gf.index]) if t <= tilt]
        if abs(theta_deg - np.rint(theta_deg)) >= 1e-6:
            return []
        k = int(np.rint(theta_deg)) % 360
        graph = self.graph
        at_k = np.where(graph.usable[:, gf.index, k], graph.tilt[:, gf.index, k].astype(float), np.inf)
        return np.flatnonzero(self.placement_ok & (at_k <= tilt)).tolist()

    def placement_components(self, tilt_limit_deg: float, same_angle: bool) -> np.ndarray:
        """Connected components of the placement graph, ``(v,)`` int labels (cached)."""
        key = (float(tilt_limit_deg), bool(same_angle))
        if key not in self._components:
            label = np.arange(len(self.model.placements))
            for a, b in sorted(self.placement_edges(tilt_limit_deg, same_angle)):
                la, lb = label[a], label[b]
                if la != lb:
                    label[label == max(la, lb)] = min(la, lb)
            self._components[key] = label
        return self._components[key]

    def placement_neighbours(self, tilt_limit_deg: float, same_angle: bool) -> list:
        """Each placement's neighbours in :meth:`placement_edges`, in increasing order
        (lists shared by the callers: copy one to change it), cached alike."""
        key = (float(tilt_limit_deg), bool(same_angle))
        nbr = self._neighbours.get(key)
        if nbr is None:
            from .regrasp_search import neighbours

            edges = self.placement_edges(tilt_limit_deg, same_angle)
            nbr = self._neighbours[key] = neighbours(edges, len(self.model.placements))
        return nbr

    def placement_edges(self, tilt_limit_deg: float, same_angle: bool) -> dict:
        """Edges between placements and their grasps, cached per tilt limit and planner."""
        key = (float(tilt_limit_deg), bool(same_angle))
        if key not in self._edges:
            graph = self.graph
            tilt = np.radians(tilt_limit_deg)
            edges = {}
            ok = np.flatnonzero(self.placement_ok)
            # The pairs that share a grasp at all (graph.connectivity's test), in order:
            # the others need no look at their grasps.
            if same_angle:
                rows = [np.any(graph.pair_min_tilt[a, ok] <= tilt, axis=1) for a in ok]  # (k, g) at a time
                joined = np.array(rows, dtype=bool).reshape(len(ok), len(ok))
            else:
                at = (graph.min_tilt[ok] <= tilt).astype(np.int32)  # (k, g)
                joined = (at @ at.T) > 0
            for ia, ib in zip(*np.nonzero(np.triu(joined, 1)), strict=True):
                a, b = int(ok[ia]), int(ok[ib])
                shared = graph.shared_grasps(a, b, tilt, same_angle=same_angle)
                # Grasps that are easy at both ends (smallest worst tilt) first.
                order = np.argsort(graph.pair_min_tilt[a, b, shared], kind="stable")
                edges[(a, b)] = [self.grasp_frame(g) for g in shared[order].tolist()]
            self._edges[key] = edges
        return self._edges[key]

    @functools.cached_property
    def compiled_tables(self) -> tuple | None:
        """What ``_pivotproblem.pivot_problem`` reads of the model, made once: the model
        grasps' ``kernel_grasp`` fields stacked ``(G, ...)``, and ``(usable tilt (V, G,
        360), least tilt (V, G), its first angle (V, G), least rest tilt (G, V), each
        (placement, grasp)'s row in the start columns (V, G) (-1: none), the start
        columns' three arrays (K, 360), placement rotations (V, 3, 3))``; None when the
        usable tilts are not all kept (a very large model: the planner then searches in
        Python)."""
        n_v, n_g = self._least_tilt.shape
        if self._all_usable_tilts is None or n_g == 0:
            return None
        frames = [self.grasp_frame(g).kernel_grasp for g in range(n_g)]
        grasps = tuple(np.stack([f[i] for f in frames]) for i in range(6))
        col_row = np.full((n_v, n_g), -1, dtype=np.int64)
        cols: list[list[np.ndarray]] = [[], [], []]
        for (v, key), c in self._start_columns.items():
            col_row[v, int(key)] = len(cols[0])
            for i in range(3):
                cols[i].append(c[i])
        packed = [np.array(cols[i], dtype=bool if i == 1 else float).reshape(-1, 360) for i in range(3)]
        R_place = np.array([self.placement_rotation(v) for v in range(n_v)], dtype=float).reshape(n_v, 3, 3)
        rest = np.array(self._rest_tilt, dtype=float).reshape(n_g, n_v)
        tables = (
            self._all_usable_tilts,
            self._least_tilt,
            self._least_angle,
            rest,
            col_row,
            *packed,
            R_place,
        )
        return grasps, tables

    def compiled_graph(self, tilt_limit_deg: float) -> tuple:
        """The placement graph of :meth:`placement_edges` (pivoting) as
        ``_pivotproblem.pivot_problem`` takes it, cached alike: each placement's
        neighbours in increasing order as CSR ``(ptr (V+1,), neighbour, edge id)``, and
        each edge's grasps in order, ``(ptr (E+1,), model grasp index)``."""
        key = float(tilt_limit_deg)
        hit = self._compiled_graphs.get(key)
        if hit is None:
            edges = self.placement_edges(key, False)
            nbr = self.placement_neighbours(key, False)
            ids = {e: i for i, e in enumerate(edges)}
            ptr = np.cumsum([0] + [len(lst) for lst in nbr]).astype(np.int64)
            idx = np.array([w for lst in nbr for w in lst], dtype=np.int64)
            eid = np.array(
                [ids[(min(v, w), max(v, w))] for v, lst in enumerate(nbr) for w in lst], dtype=np.int64
            )
            e_ptr = np.cumsum([0] + [len(g) for g in edges.values()]).astype(np.int64)
            e_grasp = np.array([gf.index for g in edges.values() for gf in g], dtype=np.int64)
            hit = self._compiled_graphs[key] = (ptr, idx, eid, e_ptr, e_grasp)
        return hit

    def limits(self, tilt_limit_deg: float) -> Limits:
        """The one-grasp planners' limits at this tilt limit (degrees), made once per value."""
        key = float(tilt_limit_deg)
        lim = self._limits.get(key)
        if lim is None:
            if len(self._limits) >= _LIMITS_KEPT:
                self._limits.clear()
            lim = self._limits[key] = self._make_limits(key)
        return lim

    def _make_limits(self, tilt_limit_deg: float) -> Limits:
        s = self.settings
        return Limits(
            tilt=float(np.radians(tilt_limit_deg)),
            z_min=float(self.workspace_min[2]),
            z_max=float(self.workspace_max[2]),
            table_clearance=s.table_clearance,
            friction_range=self.friction_range,
            hausdorff=float(self.model.hull.hausdorff),
            robust=s.robust,
            com_margin=self.com_margin,
            grasp_margin=s.grasp_margin,
            lever_margin=self.lever_margin,
            height_error=float(s.height_error),
            pivot_error_deg=float(s.pivot_error_deg),
            pivot_swing_deg=float(s.pivot_swing_deg),
            max_normal_force=float(s.max_normal_force),
            min_gravity_share=s.min_gravity_share,
            max_turn_deg=int(s.max_turn_deg),
            contact_tie=CONTACT_TIE_FRACTION * float(self.diagonal),
        )


def _adjacency(n: int, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The neighbours of each of ``n`` vertices along ``edges (e, 2)``, as CSR arrays
    ``(indptr (n + 1,), indices (2 e,))`` int64; both empty when a vertex has no edge
    (then the kernels look at every vertex instead of descending along the edges)."""
    indptr, indices, _ = _adjacency_with_edges(n, edges)
    return indptr, indices


def _adjacency_with_edges(n: int, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_adjacency`, and the row of ``edges`` each entry comes from ``(2 e,)``
    int64 (all three empty when a vertex has no edge)."""
    both = np.concatenate([edges, edges[:, ::-1]])
    rows = np.concatenate([np.arange(len(edges)), np.arange(len(edges))])
    order = np.lexsort((both[:, 1], both[:, 0]))
    both, rows = both[order], rows[order]
    counts = np.bincount(both[:, 0], minlength=n)
    if n == 0 or counts.min() == 0:
        none = np.zeros(0, dtype=np.int64)
        return none, none.copy(), none.copy()
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    indices = np.ascontiguousarray(both[:, 1], dtype=np.int64)
    return indptr, indices, np.ascontiguousarray(rows, dtype=np.int64)


def _least_tilts(graph) -> tuple[np.ndarray, np.ndarray]:
    """Per (placement, grasp), ``(v, g)``: the least tilt (radians, float) over the usable
    gripper angles (inf: none) and the first angle with it (int; 0 when none)."""
    n_v, n_g, n_a = graph.usable.shape
    least = np.full((n_v, n_g), np.inf)
    first = np.zeros((n_v, n_g), dtype=np.int64)
    if n_a == 0 or n_g == 0:
        return least, first
    inf32 = np.float32(np.inf)
    for v in range(n_v):  # one placement at a time: (g, a) float32 at most
        t = np.where(graph.usable[v], graph.tilt[v], inf32)
        least[v] = t.min(axis=1)
        first[v] = t.argmin(axis=1)
    return least, first


def _rests(tilt_per_angle: np.ndarray, tilt: float, theta_deg: float | None) -> bool:
    """Whether a grasp's tilts per gripper angle ``(360,)`` allow resting within ``tilt``."""
    if theta_deg is None:
        return bool(np.min(tilt_per_angle) <= tilt)
    k = int(np.rint(theta_deg)) % 360
    return abs(theta_deg - np.rint(theta_deg)) < 1e-6 and tilt_per_angle[k] <= tilt
