"""The object model: everything computed once per object (Algorithm 2 of the paper).

:func:`build_model` is the pure pipeline, mesh in, :class:`ObjectModel` out:

1. convex hull P and simplified hull P^ with an exact Hausdorff distance,
2. stable placements,
3. antipodal grasps on the original mesh (on its reduction, for a mesh of millions of
   faces: :mod:`.reduce`),
4. collision-free gripper angles per grasp (FCL; against a reduction, with every box grown
   by its error bound),
5. feasible grasps per placement and the regrasp graph's connectivity, for any tilt limit.

It does no file or cache I/O; :func:`pivotplan.model.prepare.prepare` adds those.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import ConvexHull

from .._text import count
from ..errors import ModelError, SettingsError
from . import sanity
from .collision import ObjectCollider, collision_free_angles
from .grasps import GraspSet, GraspSettings, sample_antipodal_candidates, trim_grasps
from .gripper import Gripper
from .hull import HullModel, build_hulls
from .margin_collider import object_collider
from .mesh import MeshSettings, ObjectMesh
from .placements import Placement, compute_placements
from .regrasp import RegraspGraph, build_regrasp_graph
from .sanity import gripper_size_warning, require_usable_grasps

__all__ = [
    "MODEL_VERSION",
    "ModelSettings",
    "ObjectModel",
    "Progress",
    "build_model",
    "gripper_size_warning",  # re-exported from .sanity
    "require_usable_grasps",
]

#: Bumped whenever the pipeline's results change; part of every cache key.
# 4: multi-body meshes joined; 5: placement support within 1 deg of rocking; 6: grasps at
# least a fingertip pad wide
MODEL_VERSION = 7

#: ``progress(stage, done, total)`` is called as the pipeline advances.
Progress = Callable[[str, int, int], None]

#: Mesh settings added after models were first cached (left out of the cache key at their
#: defaults: see :meth:`ModelSettings.to_dict`).
_ADDED_MESH_SETTINGS = ("face_budget", "max_faces", "max_hull_vertices")


@dataclass(frozen=True, kw_only=True)
class ModelSettings:
    """Every parameter of the offline pipeline (all are part of the cache key).

    Attributes
    ----------
    mesh : MeshSettings
        Units, normalisation and centre-of-mass override.
    hausdorff : float or None
        Hausdorff bound of P^ in metres; None means ``hausdorff_fraction`` of the
        object's bounding-box diagonal.
    hausdorff_fraction : float
        Default bound as a fraction of the diagonal (1%).
    grasps : GraspSettings
    gripper : Gripper or None
        None picks :meth:`Gripper.unit` for normalised objects, else :meth:`Gripper.default`.
    placement_margin : float
        Extra margin, metres, beyond the Hausdorff distance, that the centre of mass
        must keep from the edges of a support polygon.
    min_tipping_deg : float
        Smallest tilt, degrees (5), that a placement must come back from when the
        object is released (:attr:`Placement.release_tolerance`: its tipping angle,
        except where a neighbouring facet catches it first). A placement that a
        tilt of a few degrees upsets (a vase on its side, resting on one narrow
        facet of a round hull) holds in statics but not after a real release: in
        physics the object rolls away. Releases end pivots, which may leave the
        object ``pivot_error_deg`` (4) off.
    table_clearance : float
        Gap, metres, that gripper boxes keep above the table in placements.
    n_angles : int
        Gripper angles per grasp (360: one degree apart).
    seed : int
        Seed of every random choice (grasp sampling).
    """

    mesh: MeshSettings = field(default_factory=MeshSettings)
    hausdorff: float | None = None
    hausdorff_fraction: float = 0.01
    grasps: GraspSettings = field(default_factory=GraspSettings)
    gripper: Gripper | None = None
    placement_margin: float = 0.0
    min_tipping_deg: float = 5.0
    table_clearance: float = 0.0
    n_angles: int = 360
    seed: int = 0

    def __post_init__(self):
        if self.hausdorff is not None and not (np.isfinite(self.hausdorff) and self.hausdorff >= 0):
            raise SettingsError(f"the Hausdorff bound must be a number >= 0, got {self.hausdorff}")
        if not 0 <= self.hausdorff_fraction < 1:
            raise SettingsError("hausdorff_fraction must be in [0, 1)")
        if self.n_angles < 4:
            raise SettingsError("n_angles must be at least 4")
        if not 0 <= self.min_tipping_deg < 90:
            raise SettingsError(f"min_tipping_deg must be within 0 to 90, got {self.min_tipping_deg}")
        if self.placement_margin < 0 or self.table_clearance < 0:
            raise SettingsError("placement_margin and table_clearance must be >= 0")

    def resolved_gripper(self) -> Gripper:
        """The gripper actually used."""
        if self.gripper is not None:
            return self.gripper
        return Gripper.unit() if self.mesh.normalize else Gripper.default()

    def to_dict(self) -> dict:
        """Plain JSON-ready dict, with the gripper resolved.

        The limits of big meshes (``face_budget``, ``max_faces``, ``max_hull_vertices``)
        appear only when they differ from their defaults, so that settings that do not
        change them have the dict (and the model cache key) they had before the limits
        existed; bump :data:`MODEL_VERSION` if a default changes.
        """
        d = dataclasses.asdict(self)
        d["gripper"] = self.resolved_gripper().to_dict()
        for f in dataclasses.fields(MeshSettings):
            if f.name in _ADDED_MESH_SETTINGS and d["mesh"][f.name] == f.default:
                del d["mesh"][f.name]
        return d


@dataclass(frozen=True, eq=False)
class ObjectModel:
    """The offline object model of one object.

    Attributes
    ----------
    name : str
        What the user called the object (``ycb:035_power_drill`` or a path).
    mesh_path : str
        The mesh file read.
    mesh_sha256 : str
        Hex digest of the mesh file's bytes.
    settings : ModelSettings
    mesh : ObjectMesh
        The cleaned original mesh, object frame.
    hull : HullModel
        P and P^.
    placements : tuple of Placement
    grasps : GraspSet
    gripper : Gripper
    collision_free : (g, a) bool
        Gripper angles clear of the object, per grasp (angle k is ``2 pi k / a``).
    graph : RegraspGraph
    timings : dict of str to float
        Seconds spent in each stage when the model was built; empty for a model loaded
        from the cache (the cache stores no timings, so that its files are reproducible).
    """

    name: str
    mesh_path: str
    mesh_sha256: str
    settings: ModelSettings
    mesh: ObjectMesh
    hull: HullModel
    placements: tuple[Placement, ...]
    grasps: GraspSet
    gripper: Gripper
    collision_free: np.ndarray
    graph: RegraspGraph
    timings: dict = field(default_factory=dict)

    @property
    def build_seconds(self) -> float:
        """Total offline time, seconds."""
        return float(sum(self.timings.values()))

    def feasible_grasps(self, placement: int, tilt_limit_deg: float) -> np.ndarray:
        """G_v: grasps usable at a placement within a tilt limit (degrees), ``(k,)`` int."""
        return self.graph.feasible_grasps(placement, np.radians(tilt_limit_deg))

    def connectivity(self, tilt_limit_deg: float, *, same_angle: bool = False) -> np.ndarray:
        """Connectivity matrix M of the placements for a tilt limit (degrees), ``(v, v)`` bool."""
        return self.graph.connectivity(np.radians(tilt_limit_deg), same_angle=same_angle)

    def __repr__(self) -> str:
        return (
            f"ObjectModel({self.name!r}, {count(len(self.mesh.faces), 'face')}, "
            f"{count(len(self.placements), 'placement')}, {count(len(self.grasps), 'grasp')}, "
            + (f"built in {self.build_seconds:.2f} s)" if self.timings else "loaded from the cache)")
        )

    @property
    def summary(self) -> dict:
        """A JSON-ready summary (the keys of ``pivotplan info --json``)."""
        free = self.collision_free
        return {
            "object": self.name,
            "mesh": self.mesh_path,
            "mesh_sha256": self.mesh_sha256,
            "units": self.settings.mesh.units,
            "normalize": self.settings.mesh.normalize,
            "mesh_to_object": self.mesh.mesh_to_object.tolist(),
            "faces": len(self.mesh.faces),
            "raw_faces": int(self.mesh.raw_faces),
            "watertight": bool(self.mesh.watertight),
            "raw_watertight": bool(self.mesh.raw_watertight),
            "repairs": list(self.mesh.repairs),
            "reduction": _reduction_summary(self.mesh),
            "volume": self.mesh.volume,
            "com": self.mesh.com.tolist(),
            "diagonal": self.mesh.diagonal,
            "hull_vertices": len(self.hull.vertices),
            "simplified_hull_vertices": len(self.hull.simplified_vertices),
            "hausdorff": self.hull.hausdorff,
            "hausdorff_bound": self.hull.hausdorff_bound,
            "placements": len(self.placements),
            "placement_tipping_deg": [round(float(np.degrees(p.tipping_angle)), 2) for p in self.placements],
            "grasps": len(self.grasps),
            "collision_free_fraction": float(free.mean()) if free.size else 0.0,
            "connected_pairs": {
                str(t): int(np.triu(self.connectivity(t)).sum()) for t in (10, 20, 40, 60, 80)
            },
            "gripper": self.gripper.to_dict(),
            "seed": self.settings.seed,
            "build_seconds": round(self.build_seconds, 3),
            "timings": {k: round(v, 3) for k, v in self.timings.items()},
        }


def _reduction_summary(mesh: ObjectMesh) -> dict | None:
    """How the reduced mesh differs from the file's (None when the mesh is the file's)."""
    r = mesh.reduction
    if r is None:
        return None
    return {
        "faces_in": r.faces_in,
        "faces": len(mesh.faces),
        "bound": r.bound,
        "bound_fraction": r.bound / mesh.diagonal,
        "vertex_distance": r.vertex_distance,
        "back_distance": r.back_distance,
        "back_fraction": r.back_distance / mesh.diagonal,
        "samples": r.samples,
    }


def _stable_placements(mesh: ObjectMesh, hull: HullModel, settings: ModelSettings) -> tuple[Placement, ...]:
    """GetStable on the real hull, kept only where a release comes back (ModelError if none)."""
    placements = compute_placements(
        hull.vertices,
        hull.faces,
        mesh.com,
        margin=hull.hausdorff + settings.placement_margin,
        merge_tol=0.1 * hull.hausdorff_bound,
    )
    if not placements:
        raise ModelError(
            "the object has no stable placement with the required margin "
            f"({(hull.hausdorff + settings.placement_margin) * 1000:.3g} mm); lower --hausdorff "
            "or the placement margin, or check the centre of mass"
        )
    robust = tuple(p for p in placements if np.degrees(p.release_tolerance) >= settings.min_tipping_deg)
    if not robust:
        best = max(np.degrees(p.release_tolerance) for p in placements)
        raise ModelError(
            "the object has no placement it rests in firmly: the largest tilt it comes back from is "
            f"{best:.1f} deg, "
            f"under the minimum of {settings.min_tipping_deg:g} deg (a round object rolls away when "
            "released); lower the minimum (ModelSettings.min_tipping_deg) if the table holds it"
        )
    return robust


def _antipodal_grasps(mesh: ObjectMesh, gripper: Gripper, settings: ModelSettings, rng: np.random.Generator):
    """GraspSample on the original mesh: the candidates and the order trimming keeps (ModelError if none)."""
    gs = settings.grasps
    candidates = sample_antipodal_candidates(
        mesh.trimesh(),
        n_samples=gs.n_samples,
        finger_friction=gs.finger_friction,
        # Two contacts closer than a fingertip pad are the two sides of a sharp edge,
        # not two faces: such a grasp is no hinge (in the replay a wedge held across
        # 0.24 mm of its 22 degree edge swung 40 degrees about the other axes).
        min_width=max(gripper.min_opening, gripper.pad_height),
        max_width=gripper.max_opening,
        rng=rng,
    )
    order = trim_grasps(candidates, min_distance=gs.trim_distance * mesh.diagonal)
    if len(order) == 0:
        ext = np.ptp(mesh.vertices, axis=0)
        hint = sanity.units_hint(float(np.max(ext)), gripper, settings)
        small = float(np.max(ext)) < sanity.size_limits(gripper)[0]
        raise ModelError(
            ("the object is too small for the gripper: " if small else "")
            + "no antipodal grasp fits the gripper (grasp widths "
            + f"{max(gripper.min_opening, gripper.pad_height):.3g} to {gripper.max_opening:.3g} m: "
            "at least a fingertip pad, at most the opening; object extents "
            + f"{np.round(ext, 4).tolist()} m); use a gripper that fits (--gripper), --normalize, "
            + f"or check --units{hint}"
        )
    return candidates, order


def _hull_planes(hull: HullModel) -> np.ndarray:
    # Every point of P is within d_H of P^, so P^'s facet planes pushed out by
    # d_H contain P: a cheap, valid separating test for collision checks.
    eq = ConvexHull(hull.simplified_vertices).equations.copy()
    eq[:, 3] -= hull.hausdorff
    return eq


def _select_grasps(
    mesh: ObjectMesh,
    candidates: GraspSet,
    order: np.ndarray,
    collider: ObjectCollider,
    gripper: Gripper,
    settings: ModelSettings,
    progress: Progress | None,
) -> tuple[GraspSet, np.ndarray]:
    """Collision-check grasps in trimmed order; keep those with a free angle."""
    wanted = settings.grasps.max_grasps
    kept: list[int] = []
    tables: list[np.ndarray] = []
    batch = 16
    for s in range(0, len(order), batch):
        idx = order[s : s + batch]
        free = collision_free_angles(collider, candidates.subset(idx), gripper, n_angles=settings.n_angles)
        for i, row in zip(idx, free, strict=True):
            if row.any() and len(kept) < wanted:
                kept.append(i)
                tables.append(row)
        if progress:
            progress("gripper angles", min(len(kept), wanted), wanted)
        if len(kept) >= wanted:
            break
    if not kept:
        return candidates.subset(np.zeros(0, dtype=int)), np.zeros((0, settings.n_angles), bool)
    return candidates.subset(np.asarray(kept)), np.asarray(tables)


def build_model(
    mesh: ObjectMesh,
    settings: ModelSettings,
    *,
    name: str = "object",
    mesh_path: str = "",
    mesh_sha256: str = "",
    progress: Progress | None = None,
) -> ObjectModel:
    """Run the offline pipeline on a cleaned mesh.

    Parameters
    ----------
    mesh : ObjectMesh
    settings : ModelSettings
    name, mesh_path, mesh_sha256 : str
        Identity of the object, recorded in the model.
    progress : callable, optional
        ``progress(stage, done, total)``.

    Raises
    ------
    ModelError
        When no placement is stable, no grasp fits the gripper, or no placement has a
        usable grasp at any tilt limit (the gripper hits the table in every grasp: a
        probable unit mix-up or a gripper too large for the object), with what to change.
    """
    timings: dict[str, float] = {}
    rng = np.random.default_rng(settings.seed)
    gripper = settings.resolved_gripper()

    def timed(stage: str, fn, *args):
        if progress:
            progress(stage, 0, 1)
        t = time.perf_counter()
        out = fn(*args)
        timings[stage] = time.perf_counter() - t
        return out

    bound = (
        settings.hausdorff if settings.hausdorff is not None else settings.hausdorff_fraction * mesh.diagonal
    )
    # The file's exact hull, also for a reduced mesh.
    hull = timed("hulls", build_hulls, mesh.hull_points, bound)
    placements = timed("placements", _stable_placements, mesh, hull, settings)
    candidates, order = timed("grasps", _antipodal_grasps, mesh, gripper, settings, rng)
    t = time.perf_counter()
    if progress:
        progress("gripper angles", 0, 1)
    # A reduced mesh's boxes are grown by its error bound, so that they clear the file's mesh.
    collider = object_collider(mesh, _hull_planes(hull))
    grasps, free = _select_grasps(mesh, candidates, order, collider, gripper, settings, progress)
    timings["gripper angles"] = time.perf_counter() - t
    if len(grasps) == 0:
        raise ModelError(
            f"all {len(order)} antipodal grasps collide with the object at every gripper angle; "
            "use a gripper with shorter or thinner fingers (--gripper)"
        )
    graph = timed(
        "regrasp graph",
        lambda: build_regrasp_graph(
            placements, grasps, free, gripper, table_clearance=settings.table_clearance
        ),
    )
    sanity.refuse_unusable(mesh, settings, gripper, graph, len(placements), len(grasps))
    return ObjectModel(
        name=name,
        mesh_path=mesh_path,
        mesh_sha256=mesh_sha256,
        settings=settings,
        mesh=mesh,
        hull=hull,
        placements=placements,
        grasps=grasps,
        gripper=gripper,
        collision_free=free,
        graph=graph,
        timings=timings,
    )
