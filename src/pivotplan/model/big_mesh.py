"""Cleaning a mesh of more faces than the model needs, in bounded memory and time.

The ordinary cleaning (:func:`~pivotplan.model.mesh.clean_mesh`) builds trimesh's
adjacency structures, runs manifold3d and qhull several times: hundreds of bytes and
microseconds a face, gigabytes and minutes for a scan of millions. Here a mesh of more
than ``face_budget`` faces is instead

1. checked with flat arrays (a few bytes a face): coincident vertices merged, degenerate
   and duplicate faces dropped, closedness and winding read from sorted edge keys;
2. given its exact convex hull (:mod:`.big_hull`), which refuses hulls too big to model;
3. measured: volume and centre of mass are the exact integrals over the file's closed,
   consistently wound surface (turned outward if it was inside out);
4. reduced to at most ``face_budget`` faces (:mod:`.reduce`), and the reduced mesh cleaned
   the ordinary way (it is small); a surface that was open or wound inconsistently is
   repaired there, and its volume and centre of mass are then the reduced mesh's;
5. compared with the reduced mesh both ways, which gives the error bound that the
   collision checks keep as a margin.

The resulting :class:`~pivotplan.model.mesh.ObjectMesh` holds the reduced mesh, and the
file's hull, volume and centre of mass; its ``reduction`` says how the two meshes differ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import MeshError
from .big_hull import exact_hull
from .mesh import (
    MeshSettings,
    ObjectMesh,
    _check_size,
    _checked_arrays,
    _mesh_to_object,
    _nonmanifold_edge_count,
    _open_edge_count,
    _repaired_surface,
    solid_checks,
)
from .mesh_file import unique_rows
from .reduce import measure_reduction, reduce_surface
from .solid import join_bodies, mass_properties, orient_outward

__all__ = ["clean_big_mesh"]


def clean_big_mesh(
    vertices: np.ndarray,
    faces: np.ndarray,
    settings: MeshSettings,
    *,
    merged: int = 0,
    progress=None,
) -> ObjectMesh:
    """Clean a raw mesh of more than ``settings.face_budget`` faces and reduce it.

    Parameters
    ----------
    vertices : (n, 3) float
        Raw file coordinates.
    faces : (m, 3) int
    settings : MeshSettings
    merged : int
        Duplicate vertices the reader has already merged (a binary STL's corners).
    progress : callable, optional
        ``progress(stage, done, total)``.

    Raises
    ------
    MeshError
        As :func:`~pivotplan.model.mesh.clean_mesh`, and for a convex hull too big to model.
    """
    if progress:
        progress("checking mesh", 0, 3)
    vertices, faces = _checked_arrays(vertices, faces)
    raw_faces = len(faces)
    repairs: list[str] = []
    vertices, faces, merged = _merged(vertices, faces, merged)
    if merged:
        repairs.append(f"merged {merged} duplicate vertices")
    mesh_to_object = _mesh_to_object(vertices, settings)
    v_obj = vertices @ mesh_to_object[:3, :3].T + mesh_to_object[:3, 3]
    del vertices
    _check_size(v_obj, settings)
    edges = _edges(faces, len(v_obj))
    raw_closed = edges.closed
    if progress:
        progress("checking mesh", 1, 3)
    n_before = len(faces)
    faces = _without_bad_faces(v_obj, faces, repairs)
    if len(faces) < n_before:
        edges = _edges(faces, len(v_obj))
    if progress:
        progress("checking mesh", 2, 3)
    if edges.open + edges.nonmanifold > 0.2 * edges.count:
        raise MeshError(
            f"the mesh is a triangle soup ({edges.open} of {edges.count} edges are open); it does "
            "not bound a solid, so its centre of mass is undefined. Export a closed surface"
        )
    sound = edges.closed and edges.consistent
    volume, com = _exact_solid(v_obj, faces) if sound else (0.0, np.zeros(3))
    if sound and volume < 0:
        faces = faces[:, ::-1].copy()
        volume = -volume
        repairs.append("inverted the winding of the surface (it was inside out)")
    hull = exact_hull(v_obj, settings.max_hull_vertices, progress)
    reduced_v, reduced_f = reduce_surface(v_obj, faces, settings.face_budget, progress)
    reduced, watertight, joined, r_volume, r_com = _cleaned_reduction(reduced_v, reduced_f, sound, repairs)
    if not sound or joined:  # the file's own integrals count overlapping bodies twice
        sound = False
        volume, com = r_volume, r_com
    volume, com = _checked_solid(volume, com, hull, settings, repairs)
    reduction = measure_reduction(v_obj, faces, reduced.vertices, reduced.faces, hull.vertices, progress)
    diagonal = float(np.linalg.norm(np.ptp(hull.vertices, axis=0)))
    repairs.append(reduction.note(len(reduced.faces), diagonal, file_solid=sound))
    return ObjectMesh(
        vertices=np.ascontiguousarray(reduced.vertices, dtype=float),
        faces=np.ascontiguousarray(reduced.faces, dtype=np.int64),
        mesh_to_object=mesh_to_object,
        com=np.asarray(com, dtype=float),
        volume=float(volume),
        watertight=bool(sound and watertight),
        raw_faces=raw_faces,
        raw_watertight=raw_closed,
        repairs=tuple(repairs),
        reduction=reduction,
    )


def _merged(vertices: np.ndarray, faces: np.ndarray, merged: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Unused vertices dropped and, unless the reader did (``merged`` > 0), coincident ones
    merged; returns the vertices, faces and how many duplicates were merged in all."""
    used = np.zeros(len(vertices), dtype=bool)
    used[faces.ravel()] = True
    if not used.all():
        remap = np.cumsum(used) - 1
        vertices, faces = vertices[used], remap[faces]
    if merged:
        return vertices, faces, merged
    unique, inverse = unique_rows(vertices)
    return unique, inverse[faces], len(vertices) - len(unique)


def _without_bad_faces(vertices: np.ndarray, faces: np.ndarray, repairs: list[str]) -> np.ndarray:
    """Faces with a repeated corner or no area, and all but one copy of a repeated face, dropped."""
    from ._big_mesh_kernel import first_copies, nondegenerate

    scale = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    keep = nondegenerate(vertices, faces, 2e-12 * scale * scale)
    if not keep.all():
        repairs.append(f"removed {int((~keep).sum())} degenerate faces")
        faces = faces[keep]
    # The same three corners twice: a double-sided surface (or a wall between touching
    # bodies, which the ordinary cleaning tells apart; here one copy is kept).
    unique = first_copies(faces)
    if not unique.all():
        repairs.append(f"removed {int((~unique).sum())} duplicate faces (double-sided surface)")
        faces = faces[unique]
    return faces


@dataclass(frozen=True)
class _Edges:
    """Edges of a mesh: how many, open (one face), shared by more than two faces, and
    whether the winding is consistent (no directed edge used twice)."""

    count: int
    open: int
    nonmanifold: int
    consistent: bool

    @property
    def closed(self) -> bool:
        return self.open == 0 and self.nonmanifold == 0


def _edges(faces: np.ndarray, n_vertices: int) -> _Edges:
    from ._big_mesh_kernel import edge_census

    count, open_, nonmanifold, consistent = edge_census(
        np.ascontiguousarray(faces, dtype=np.int64), n_vertices
    )
    return _Edges(int(count), int(open_), int(nonmanifold), bool(consistent))


def _exact_solid(vertices: np.ndarray, faces: np.ndarray) -> tuple[float, np.ndarray]:
    """Signed volume (m^3) and centre of mass of a closed surface, by the divergence
    theorem (as :func:`~pivotplan.model.solid.mass_properties`)."""
    from ._big_mesh_kernel import surface_integrals

    six_volume, moment = surface_integrals(vertices, faces)
    volume = six_volume / 6.0
    if abs(volume) < 1e-300:
        return 0.0, vertices.mean(axis=0)
    return volume, moment / (24.0 * volume)


def _cleaned_reduction(vertices: np.ndarray, faces: np.ndarray, sound: bool, repairs: list[str]):
    """The reduced mesh cleaned the ordinary way: ``(mesh, watertight, joined, volume, com)``.

    Its repairs are noted, prefixed; for a file that was not a closed, consistently wound
    surface they are the file's repairs, and its volume and centre of mass stand for the
    file's (with a note), as they do when bodies that overlap were joined (``joined``)."""
    notes: list[str] = []
    mesh, _, watertight, _ = _repaired_surface(vertices, faces, notes)
    bodies = orient_outward(mesh, watertight, notes)
    joined = False
    if len(bodies) > 1:
        separate = mesh
        mesh = join_bodies(mesh, bodies, notes)
        joined = mesh is not separate
    volume, com, unresolved, spread = mass_properties(mesh, watertight)
    if not watertight:
        if unresolved > 0.2:
            raise MeshError(
                f"the mesh is too open to tell inside from outside ({unresolved:.0%} of test "
                "rays pass through holes); export a closed surface of the object"
            )
        notes.append(
            f"mesh is not watertight ({_open_edge_count(mesh)} open and "
            f"{_nonmanifold_edge_count(mesh)} non-manifold edges remain): volume and centre of "
            f"mass are measured with rays ({unresolved:.1%} of rays lost in holes; the centre "
            f"of mass differs by up to {spread * 1000:.2g} mm between ray directions); pass "
            "--com if you know the centre of mass"
        )
    repairs.extend(f"reduced mesh: {note}" for note in notes)
    if not sound:
        repairs.append(
            "the file's mesh is not a closed, consistently wound surface: its volume and centre "
            "of mass are the reduced mesh's"
        )
    elif joined:
        repairs.append(
            "the file's bodies overlap: volume and centre of mass are the reduced mesh's joined solid's"
        )
    return mesh, watertight, joined, volume, com


def _checked_solid(volume: float, com: np.ndarray, hull, settings: MeshSettings, repairs: list[str]):
    """The checks of the ordinary cleaning (:func:`~.mesh.solid_checks`), against the
    file's exact hull."""
    scale = float(np.linalg.norm(np.ptp(hull.vertices, axis=0)))

    def inside(c: np.ndarray) -> bool:
        return bool(np.all(hull.equations[:, :3] @ c + hull.equations[:, 3] <= 1e-9 * scale))

    return solid_checks(volume, com, hull.volume, settings, repairs, inside)
