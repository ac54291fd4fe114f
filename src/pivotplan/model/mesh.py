"""Load and clean an object mesh: the solid the rest of pivotplan reasons about.

The mesh file's coordinates are mapped into the *object frame* by a similarity
``mesh_to_object`` (units to metres, and optionally the paper's normalisation to a
1 m cube). Real-world meshes are cleaned on the way in: duplicate vertices merged,
degenerate and duplicate faces removed (double-sided meshes are common), winding
made consistent and outward, small cracks closed, and closed bodies that touch
or overlap (unjoined CAD parts) joined into one solid. A mesh that cannot give a
sound centre of mass or hull is refused with a :class:`~pivotplan.errors.MeshError`;
one that was repaired or approximated is accepted and every change is recorded
in :attr:`ObjectMesh.repairs`, so that callers can warn.

A mesh of more than ``face_budget`` faces (a scan) is cleaned with flat arrays instead and
reduced to that many faces for grasps and collisions, keeping the file's exact hull,
volume and centre of mass (:mod:`.big_mesh`); one of more than ``max_faces`` is refused
before it is read.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import trimesh

from .._text import count, length_text
from ..errors import MeshError, SettingsError, UnitsError
from .reduce import MeshReduction
from .solid import MAX_BODIES, inside_hull, join_bodies, mass_properties, orient_outward

__all__ = ["UNIT_SCALE", "MeshSettings", "ObjectMesh", "clean_mesh", "load_mesh"]

UNIT_SCALE = {"m": 1.0, "cm": 0.01, "mm": 0.001}


@dataclass(frozen=True, kw_only=True)
class MeshSettings:
    """How to read a mesh file.

    Attributes
    ----------
    units : str
        Units of the file's coordinates: ``"m"``, ``"cm"`` or ``"mm"``.
    normalize : bool
        Scale (and centre) the object to fit a 1 m cube, as in the paper's study.
    com_obj : tuple of 3 float or None
        A user's centre of mass in the object frame (metres); None means the centroid
        of the solid with uniform density.
    max_size : float
        Largest plausible bounding-box diagonal in metres; a larger object is refused
        as a probable unit mix-up (a millimetre file read as metres).
    min_size : float
        Smallest plausible diagonal in metres (a metre file read as millimetres).
    face_budget : int
        A mesh of more faces is reduced to at most this many for grasps and collisions
        (:mod:`.big_mesh`). On 200,000 faces grasp sampling and the collision table take
        about two seconds, the decimation error of a 5-million-face scan is about 0.1% of
        its diagonal (its noise), and the built-in objects (at most about 20,000 faces)
        are never reduced.
    max_faces : int
        A mesh of more faces is refused before it is read, so that memory stays under
        2 GB: reducing takes about 125 bytes a face at the peak (1.1 GB for 5.2 million
        faces, 1.6 GB for 10.5 million) and about 5 s a million faces.
    max_hull_vertices : int
        A mesh to reduce whose exact convex hull has more vertices is refused: placements
        on a round hull of 20,000 vertices take about 20 s, and grow as its square (a scan's
        noise leaves few vertices on its hull: 9,300 of 2.6 million for the test scan).
    """

    units: str = "m"
    normalize: bool = False
    com_obj: tuple[float, float, float] | None = None
    max_size: float = 5.0
    min_size: float = 0.002
    face_budget: int = 200_000
    max_faces: int = 12_000_000
    max_hull_vertices: int = 20_000

    def __post_init__(self):
        if self.units not in UNIT_SCALE:
            raise SettingsError(f"units must be one of {sorted(UNIT_SCALE)}, got {self.units!r}")
        for name, least in (("face_budget", 1000), ("max_faces", 1000), ("max_hull_vertices", 100)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
                raise SettingsError(f"{name} must be an integer of at least {least}, got {value!r}")
        if self.max_faces < self.face_budget:
            raise SettingsError(
                f"max_faces ({self.max_faces}) must be at least face_budget ({self.face_budget})"
            )
        if self.com_obj is not None:
            c = np.asarray(self.com_obj, dtype=float)
            if c.shape != (3,) or not np.all(np.isfinite(c)):
                raise SettingsError(f"centre of mass must be 3 finite numbers, got {self.com_obj}")


@dataclass(frozen=True, eq=False)
class ObjectMesh:
    """The cleaned object mesh in the object frame.

    Attributes
    ----------
    vertices : (n, 3) float
        Vertex positions in the object frame, metres.
    faces : (m, 3) int
        Triangles, counter-clockwise seen from outside (outward normals). Closed
        bodies that touched or overlapped in the file are replaced by the surface
        of their union, so no face lies inside the solid.
    mesh_to_object : (4, 4) float
        Maps homogeneous raw file coordinates to the object frame.
    com : (3,) float
        Centre of mass in the object frame.
    volume : float
        Volume of the solid, cubic metres (approximate when not watertight).
    watertight : bool
        Whether the cleaned mesh is closed and manifold, so volume and centre of
        mass are exact for a uniform solid.
    raw_faces : int
        Number of faces in the file.
    raw_watertight : bool
        Whether the file's mesh, once coincident vertices are merged, was closed
        (each edge shared by exactly two faces), whatever its orientation.
    repairs : tuple of str
        Every change made to the mesh or approximation used, in plain words.
    reduction : MeshReduction or None
        For a mesh of more than ``face_budget`` faces: ``vertices`` and ``faces`` are then
        a reduction of the file's mesh for grasps and collisions, within the measured
        error this says; volume, centre of mass and :attr:`hull_points` are the file's.
        None for every other mesh.
    """

    vertices: np.ndarray
    faces: np.ndarray
    mesh_to_object: np.ndarray
    com: np.ndarray
    volume: float
    watertight: bool
    raw_faces: int
    raw_watertight: bool
    repairs: tuple[str, ...] = field(default=())
    reduction: MeshReduction | None = None

    def __repr__(self) -> str:
        closed = "watertight" if self.watertight else "not watertight"
        return (
            f"ObjectMesh({count(len(self.faces), 'face')}, {closed}, {length_text(self.diagonal)} "
            f"diagonal, {count(len(self.repairs), 'repair')})"
        )

    @property
    def hull_points(self) -> np.ndarray:
        """Points whose convex hull is the object's, ``(k, 3)``: the vertices, or for a
        reduced mesh the file's exact hull vertices."""
        return self.vertices if self.reduction is None else self.reduction.hull_vertices

    @property
    def diagonal(self) -> float:
        """Bounding-box diagonal, metres (of the file's mesh, also when reduced)."""
        return float(np.linalg.norm(np.ptp(self.hull_points, axis=0)))

    def trimesh(self) -> trimesh.Trimesh:
        """A :class:`trimesh.Trimesh` view of the cleaned mesh (no processing)."""
        return trimesh.Trimesh(self.vertices, self.faces, process=False)


def load_mesh(path, settings: MeshSettings | None = None, *, progress=None) -> ObjectMesh:
    """Read a mesh file and clean it (see :func:`clean_mesh`); a mesh of more than
    ``settings.face_budget`` faces is also reduced (:func:`~.big_mesh.clean_big_mesh`).

    Parameters
    ----------
    path : path
    settings : MeshSettings, optional
    progress : callable, optional
        ``progress(stage, done, total)``, for the long steps of big meshes.

    Raises
    ------
    MeshError
        If the file cannot be read as a triangle mesh, the mesh is unsound, or it has
        more than ``settings.max_faces`` faces (said before the file is read, where its
        header or a count of its lines tells).
    """
    from .mesh_file import count_faces, is_binary_stl, read_binary_stl

    settings = settings or MeshSettings()
    n_faces = count_faces(path)
    if n_faces is not None:
        _check_face_count(path, n_faces, settings)
    if n_faces is not None and n_faces > settings.face_budget and is_binary_stl(path):
        from .big_mesh import clean_big_mesh

        if progress:
            progress("reading mesh", 0, 1)
        vertices, faces, corners = read_binary_stl(path)
        return clean_big_mesh(vertices, faces, settings, merged=corners - len(vertices), progress=progress)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise MeshError(
            f"cannot read {path} as a mesh ({type(exc).__name__}: {exc}); "
            "give an STL, OBJ, PLY, OFF or GLB file"
        ) from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshError(f"{path} contains no triangles; give a mesh of the object's surface")
    _check_face_count(path, len(loaded.faces), settings)
    return clean_mesh(np.asarray(loaded.vertices), np.asarray(loaded.faces), settings, progress=progress)


def _check_face_count(path, n_faces: int, settings: MeshSettings) -> None:
    if n_faces > settings.max_faces:
        raise MeshError(
            f"{path} has {n_faces:,} faces, more than the {settings.max_faces:,} that pivotplan reduces "
            f"in bounded memory (meshes of over {settings.face_budget:,} faces are reduced to that "
            "many); decimate it first, e.g. to 1,000,000 faces"
        )


def _mesh_to_object(vertices: np.ndarray, settings: MeshSettings) -> np.ndarray:
    s = UNIT_SCALE[settings.units]
    T = np.diag([s, s, s, 1.0])
    if settings.normalize:
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        extent = float(np.max(hi - lo))
        if extent <= 0:
            raise MeshError("the mesh has zero extent: all vertices coincide")
        k = 1.0 / extent  # fit the 1 m cube; the file's units do not matter
        T = np.diag([k, k, k, 1.0])
        T[:3, 3] = -k * (lo + hi) / 2.0
    return T


def _check_size(vertices: np.ndarray, settings: MeshSettings) -> None:
    diag = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    if settings.normalize:
        return
    if diag > settings.max_size:
        raise UnitsError(
            f"the object is {diag:.3g} m across with --units {settings.units}, too large for a "
            "gripper; if the file is in millimetres pass --units mm (or cm), or use --normalize "
            "to scale it to a 1 m cube"
        )
    if diag < settings.min_size:
        raise UnitsError(
            f"the object is only {diag * 1000:.3g} mm across with --units {settings.units}; if "
            "the file is in metres pass --units m, or use --normalize"
        )


def clean_mesh(
    vertices: np.ndarray, faces: np.ndarray, settings: MeshSettings, *, progress=None
) -> ObjectMesh:
    """Clean a raw triangle mesh and compute its mass properties (a mesh of more than
    ``settings.face_budget`` faces is also reduced: :func:`~.big_mesh.clean_big_mesh`).

    Parameters
    ----------
    vertices : (n, 3) float
        Raw file coordinates.
    faces : (m, 3) int
        Triangles indexing ``vertices``.
    settings : MeshSettings
    progress : callable, optional
        ``progress(stage, done, total)``, for the long steps of big meshes.

    Returns
    -------
    ObjectMesh

    Raises
    ------
    MeshError
        Empty, non-finite, flat or zero-volume meshes, a centre of mass outside the
        hull, and triangle soups that cannot be closed.
    """
    if len(faces) > settings.face_budget:
        from .big_mesh import clean_big_mesh

        return clean_big_mesh(vertices, faces, settings, progress=progress)
    vertices, faces = _checked_arrays(vertices, faces)
    raw_faces = len(faces)
    vertices, faces = _drop_unused_vertices(vertices, faces)
    mesh_to_object = _mesh_to_object(vertices, settings)
    v_obj = vertices @ mesh_to_object[:3, :3].T + mesh_to_object[:3, 3]
    _check_size(v_obj, settings)
    repairs: list[str] = []
    mesh, raw_watertight, watertight, hull_volume = _repaired_surface(v_obj, faces, repairs)
    bodies = orient_outward(mesh, watertight, repairs)
    if len(bodies) > 1:
        mesh = join_bodies(mesh, bodies, repairs)
    volume, com = _measured_solid(mesh, watertight, hull_volume, settings, repairs)
    return ObjectMesh(
        vertices=np.ascontiguousarray(mesh.vertices, dtype=float),
        faces=np.ascontiguousarray(mesh.faces, dtype=np.int64),
        mesh_to_object=mesh_to_object,
        com=np.asarray(com, dtype=float),
        volume=float(volume),
        watertight=watertight,
        raw_faces=raw_faces,
        raw_watertight=raw_watertight,
        repairs=tuple(repairs),
    )


def _checked_arrays(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    """``(n, 3)`` finite vertices and ``(m, 3)`` faces that index them, or a MeshError."""
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
        raise MeshError("the mesh has no vertices")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise MeshError("the mesh has no triangles")
    bad = ~np.all(np.isfinite(vertices), axis=1)
    if bad.any():
        raise MeshError(
            f"the mesh has {int(bad.sum())} vertices with NaN or infinite coordinates; "
            "fix or re-export the file"
        )
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise MeshError("the mesh has faces that index missing vertices; re-export the file")
    return vertices, faces


def _drop_unused_vertices(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices no face uses (OFF and PLY files may carry them) must not count towards the
    object's size or its normalisation."""
    used = np.unique(faces)
    if len(used) < len(vertices):
        remap = np.full(len(vertices), -1)
        remap[used] = np.arange(len(used))
        vertices, faces = vertices[used], remap[faces]
    return vertices, faces


def _repaired_surface(v_obj: np.ndarray, faces: np.ndarray, repairs: list[str]):
    """The surface with duplicates merged, bad faces dropped and cracks closed.

    Returns the mesh, whether the file's own mesh was watertight, whether the repaired
    one is, and the volume of the convex hull (m^3). Refuses triangle soups.
    """
    mesh = _merge_vertices(v_obj, faces)
    if len(mesh.vertices) < len(v_obj):
        repairs.append(f"merged {len(v_obj) - len(mesh.vertices)} duplicate vertices")
    # STL stores every triangle with its own corners: judge the file's mesh after
    # its coincident vertices are merged, before any repair.
    raw_watertight = bool(mesh.is_watertight)
    _remove_bad_faces(mesh, repairs)
    if len(mesh.faces) < 4:
        raise MeshError("the mesh has fewer than 4 non-degenerate triangles; it encloses no volume")
    hull_volume = _hull_volume(mesh.vertices)
    watertight = bool(mesh.is_watertight)
    if not watertight:
        watertight = _close_cracks(mesh, repairs)
    if not watertight:
        n_open = _open_edge_count(mesh)
        n_edges = len(mesh.edges_unique)
        if n_open + _nonmanifold_edge_count(mesh) > 0.2 * n_edges:
            raise MeshError(
                f"the mesh is a triangle soup ({n_open} of {n_edges} edges are open); it does "
                "not bound a solid, so its centre of mass is undefined. Export a closed surface"
            )
    return mesh, raw_watertight, watertight, hull_volume


def _measured_solid(mesh, watertight: bool, hull_volume: float, settings: MeshSettings, repairs: list[str]):
    """Volume (m^3) and centre of mass (object frame) of the solid, or a MeshError."""
    volume, com, unresolved, spread = mass_properties(mesh, watertight)
    if not watertight:
        if unresolved > 0.2:
            raise MeshError(
                f"the mesh is too open to tell inside from outside ({unresolved:.0%} of test "
                "rays pass through holes); export a closed surface of the object"
            )
        repairs.append(
            f"mesh is not watertight ({_open_edge_count(mesh)} open and "
            f"{_nonmanifold_edge_count(mesh)} non-manifold edges remain): volume and centre of "
            f"mass are measured with rays ({unresolved:.1%} of rays lost in holes; the centre "
            f"of mass differs by up to {spread * 1000:.2g} mm between ray directions); pass "
            "--com if you know the centre of mass"
        )
    return solid_checks(volume, com, hull_volume, settings, repairs, lambda c: inside_hull(c, mesh.vertices))


def solid_checks(
    volume: float, com: np.ndarray, hull_volume: float, settings: MeshSettings, repairs: list[str], inside
):
    """The solid's volume and centre of mass ``(3,)`` once checked (or a MeshError): some
    volume, the user's centre of mass if given (said in ``repairs``), and a centre of mass
    for which ``inside(com)`` (within the convex hull) holds."""
    if not (volume > 1e-6 * hull_volume):
        raise MeshError(
            f"the mesh encloses no volume ({volume:.3g} m^3 against a hull of "
            f"{hull_volume:.3g} m^3); a closed surface of a solid object is needed"
        )
    if settings.com_obj is not None:
        com = np.asarray(settings.com_obj, dtype=float)
        repairs.append("centre of mass given by the user")
    if not inside(com):
        raise MeshError(
            f"the centre of mass {np.round(com, 6).tolist()} lies outside the object's convex "
            "hull, which no rigid object allows; check --com or the mesh"
        )
    return volume, com


def _merge_vertices(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    """The mesh with coincident vertices merged.

    Merging everywhere closes the cracks of meshes stored as loose triangles
    (STL). But bodies exported side by side (OBJ, PLY, GLB keep each body's own
    vertices) can share corner positions: merged there, their common walls get
    edges with four faces and the mesh is no longer closed. Then, if merging
    within each body the file indexes separately gives closed bodies, that is kept.
    """
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.merge_vertices()
    if mesh.is_watertight or _nonmanifold_edge_count(mesh) == 0:
        return mesh
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(vertices)
    rows = np.repeat(faces[:, 0], 2)
    cols = faces[:, 1:].ravel()
    n_parts, label = connected_components(coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)))
    if n_parts < 2 or n_parts > MAX_BODIES:
        return mesh
    face_label = label[faces[:, 0]]
    parts_v, parts_f, offset = [], [], 0
    for part in range(n_parts):
        sub = trimesh.Trimesh(vertices, faces[face_label == part], process=False)
        sub.remove_unreferenced_vertices()
        sub.merge_vertices()
        parts_v.append(sub.vertices)
        parts_f.append(sub.faces + offset)
        offset += len(sub.vertices)
    split = trimesh.Trimesh(np.vstack(parts_v), np.vstack(parts_f), process=False)
    return split if split.is_watertight else mesh


def _remove_bad_faces(mesh: trimesh.Trimesh, repairs: list[str]) -> None:
    scale = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    area_ok = mesh.area_faces > (1e-12 * scale * scale)
    distinct = (
        (mesh.faces[:, 0] != mesh.faces[:, 1])
        & (mesh.faces[:, 1] != mesh.faces[:, 2])
        & (mesh.faces[:, 0] != mesh.faces[:, 2])
    )
    keep = area_ok & distinct
    if not keep.all():
        repairs.append(f"removed {int((~keep).sum())} degenerate faces")
        mesh.update_faces(keep)
    # Double-sided meshes list every triangle twice with opposite winding; a
    # duplicate triangle cancels its twin in every volume integral.
    first, inverse = trimesh.grouping.unique_rows(np.sort(mesh.faces, axis=1))
    unique = np.zeros(len(mesh.faces), dtype=bool)
    unique[first] = True
    if not unique.all():
        walls = _shared_walls(mesh, inverse)
        if walls is not None:
            repairs.append(
                f"removed {int(walls.sum())} faces inside the solid, where touching bodies share a face"
            )
            mesh.update_faces(~walls)
        else:
            repairs.append(f"removed {int((~unique).sum())} duplicate faces (double-sided surface)")
            mesh.update_faces(unique)
    mesh.remove_unreferenced_vertices()


def _shared_walls(mesh: trimesh.Trimesh, inverse: np.ndarray) -> np.ndarray | None:
    """Faces to drop when duplicates are walls between touching bodies, else None.

    Two closed bodies exported side by side with a common face (stacked equal
    boxes) give, once their vertices are merged, each wall triangle twice with
    opposite winding, like a double-sided surface. Keeping one copy there leaves
    a wall inside the solid whose edges have three faces, so the mesh is no
    longer closed and the ray measure counts the wall as a surface; dropping both
    copies leaves the closed surface of the joined solid. Which reading is right
    is decided by which one gives a closed surface, with walls a minority.
    """
    counts = np.bincount(inverse)
    keep_one = np.zeros(len(mesh.faces), dtype=bool)
    keep_one[np.unique(inverse, return_index=True)[1]] = True
    if trimesh.Trimesh(mesh.vertices, mesh.faces[keep_one], process=False).is_watertight:
        return None
    f = mesh.faces
    # A triangle's winding is the parity of the permutation that sorts its corners.
    parity = ((f[:, 0] > f[:, 1]).astype(int) + (f[:, 0] > f[:, 2]) + (f[:, 1] > f[:, 2])) % 2
    pair = counts[inverse] == 2
    # The two copies of a wall have opposite parity: their parity sum per group is 1.
    opposite = np.bincount(inverse, weights=parity * pair, minlength=len(counts)) == 1
    walls = pair & opposite[inverse]
    # Walls are a small part of the bodies' surface; in a double-sided surface
    # nearly every triangle has its twin, and dropping both leaves nothing.
    if not walls.any() or walls.sum() >= 0.5 * len(f):
        return None
    rest = keep_one & ~walls  # other duplicates keep one copy, as for a double-sided surface
    if not trimesh.Trimesh(mesh.vertices, mesh.faces[rest], process=False).is_watertight:
        return None
    return ~rest


def _hull_volume(vertices: np.ndarray) -> float:
    from scipy.spatial import ConvexHull, QhullError

    try:
        return float(ConvexHull(vertices).volume)
    except (QhullError, ValueError):
        raise MeshError(
            "the mesh is flat (all vertices lie on a plane or a line): it has no volume and "
            "no convex hull; give the surface of a solid object"
        ) from None


def _open_edge_count(mesh: trimesh.Trimesh) -> int:
    return len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))


def _nonmanifold_edge_count(mesh: trimesh.Trimesh) -> int:
    _, counts = np.unique(mesh.edges_sorted, axis=0, return_counts=True)
    return int(np.sum(counts > 2))


def _close_cracks(mesh: trimesh.Trimesh, repairs: list[str]) -> bool:
    """Try to close a non-watertight mesh; returns whether it is now watertight.

    First manifold3d merges vertices along open edges that lie within its
    tolerance (cracks left by exporters); then trimesh fills holes of one or two
    missing triangles. Larger holes and non-manifold edges are left alone: filling
    them needs guesses about the surface that we will not make silently.
    """
    import manifold3d

    try:
        m = manifold3d.Mesh(
            vert_properties=np.asarray(mesh.vertices, dtype=np.float32),
            tri_verts=np.asarray(mesh.faces, dtype=np.uint32),
        )
        if m.merge():
            solid = manifold3d.Manifold(m)
            if solid.status() == manifold3d.Error.NoError and solid.volume() != 0:
                out = solid.to_mesh()
                # manifold3d works in float32: keep the merged topology, not its
                # rounded coordinates, by snapping back to the nearest original vertex.
                from scipy.spatial import cKDTree

                _, idx = cKDTree(mesh.vertices).query(np.asarray(out.vert_properties)[:, :3])
                faces = idx[np.asarray(out.tri_verts)]
                candidate = trimesh.Trimesh(mesh.vertices, faces, process=False)
                if candidate.is_watertight:
                    mesh.faces = candidate.faces
                    mesh.remove_unreferenced_vertices()
                    repairs.append("closed cracks by merging open edges (manifold3d)")
                    return True
    except Exception:  # manifold3d refuses non-manifold input; fall through
        pass
    n_before = len(mesh.faces)
    trimesh.repair.fill_holes(mesh)
    if len(mesh.faces) > n_before:
        repairs.append(f"filled small holes with {len(mesh.faces) - n_before} triangles")
    return bool(mesh.is_watertight)
