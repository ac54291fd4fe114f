"""A big mesh reduced to a collision mesh of bounded size, with a measured error bound.

A scanner's mesh of millions of faces holds far more detail than grasp sampling and
collision checks need, and those scale with its faces. Such a mesh is reduced by quadric
decimation (fast-simplification) to at most ``face_budget`` faces; the model keeps the
file's exact convex hull, volume and centre of mass (:mod:`.big_mesh`), and uses the
reduced surface R only where a surface is needed: grasps and collisions.

How far R may be from the file's surface O is measured, not assumed:

- ``bound`` (O to R, an upper bound over the *whole* surface): the exact distance from
  every vertex of O to R (:mod:`._big_mesh_kernel`), plus, per triangle of O, the farthest
  any of its points is from its nearest corner (the circumradius, or half the longest
  edge of an obtuse triangle): distance to a set is 1-Lipschitz, so no point of a
  triangle is farther from R than its corners' distance plus that. Where that slack
  would dominate (large triangles, slivers), the distance to a single reduced triangle,
  convex over the triangle, bounds it by its corners' alone, or a finer grid of its points
  is measured.
- ``back_distance`` (R to O, measured): the largest distance from R's vertices and two
  random points per face of R to O (each an upper bound: the nearest of the triangles
  around the nearest vertices of O).

Safety of plans: collision-free gripper angles are computed against R with every gripper
box grown by ``bound`` on each side (:mod:`.margin_collider`). A box grown by ``bound``
that is clear of R's solid keeps ``bound`` from it, so it is clear of every point within
``bound`` of R, and O's surface is (O's solid is R's up to those points when both are
closed and the error is far below the object's thickness, as here). So a box the model
finds clear is clear of the file's mesh, which the plan checker tests.

Memory stays bounded: the mesh is decimated in spatial chunks of at most
:data:`CHUNK_FACES` faces with their borders kept, then once more as a whole.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._text import count, length_text

__all__ = ["CHUNK_FACES", "MeshReduction", "measure_reduction", "reduce_surface"]

#: Most faces decimated at once (fast-simplification takes about 330 bytes a face).
CHUNK_FACES = 750_000
#: Chunks are decimated to this share more than the budget, the whole then to the budget.
_CHUNK_SLACK = 1.5
#: Nearest vertices whose faces are searched for the nearest point of a mesh, and for
#: the points farthest from it, searched again.
_NEAR = 6
_NEAR_WIDE = 32
#: Points measured at once.
_BLOCK = 500_000
#: Random points per reduced face where the distance back to the file's surface is measured.
_BACK_SAMPLES = 2
#: Triangles whose bound exceeds this many times the vertices' distance are narrowed,
#: on at most this many grid points, with grids of at most this many steps a side.
_NARROW = 1.25
_GRID_POINTS = 1_000_000
_GRID_MAX = 64


@dataclass(frozen=True, eq=False)
class MeshReduction:
    """How the reduced mesh of an :class:`~pivotplan.model.mesh.ObjectMesh` stands in for
    the file's cleaned mesh (object frame, metres).

    Attributes
    ----------
    faces_in, vertices_in : int
        Faces and vertices of the file's cleaned mesh.
    hull_vertices : (k, 3) float
        Vertices of the file's exact convex hull.
    vertex_distance : float
        Largest distance from a vertex of the file's mesh to the reduced surface (exact).
    bound : float
        Every point of the file's surface is within this of the reduced surface (see the
        module's notes); collision checks grow the gripper boxes by it.
    back_distance : float
        Largest distance from the reduced surface to the file's, measured at ``samples``
        points.
    samples : int
    """

    faces_in: int
    vertices_in: int
    hull_vertices: np.ndarray
    vertex_distance: float
    bound: float
    back_distance: float
    samples: int

    def note(self, faces_out: int, diagonal: float, *, file_solid: bool) -> str:
        """The reduction in plain words (one of the mesh's repairs); ``file_solid``: volume
        and centre of mass are the file's own (else the reduced mesh's, noted apart)."""

        def share(d: float) -> str:
            return f"{100 * d / diagonal:.2g}% of the diagonal ({length_text(d)})"

        own = "the convex hull, volume and centre of mass are" if file_solid else "the convex hull is"
        return (
            f"reduced {self.faces_in:,} faces to {faces_out:,} for grasps and collisions (quadric "
            f"decimation): the file's surface is within {share(self.bound)} of the reduced one "
            f"(bound: its vertices are within {length_text(self.vertex_distance)}, plus the size of "
            f"its triangles), and the reduced surface within {share(self.back_distance)} of the "
            f"file's (measured at {count(self.samples, 'point')}); gripper boxes keep that bound "
            f"from it; {own} the file's own"
        )


def reduce_surface(vertices: np.ndarray, faces: np.ndarray, target_faces: int, progress=None):
    """Decimate a closed surface to at most ``target_faces`` faces.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    target_faces : int
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    vertices : (n', 3) float
    faces : (m', 3) int64
        ``m' <= target_faces``, wound as the input; the pairs of coincident opposite
        triangles that decimation leaves where it pinches a thin part are removed.
    """
    import fast_simplification

    m = len(faces)
    chunks = _chunks(vertices, faces) if m > _CHUNK_SLACK * CHUNK_FACES else [np.arange(m)]
    if len(chunks) > 1:
        parts_v, parts_f, offset = [], [], 0
        for i, sel in enumerate(chunks):
            if progress:
                progress("reducing mesh", i, len(chunks) + 1)
            used, local = np.unique(faces[sel], return_inverse=True)
            target = max(int(_CHUNK_SLACK * target_faces * len(sel) / m), 4)
            v, f = fast_simplification.simplify(
                vertices[used],
                local.reshape(-1, 3).astype(np.int32),
                target_count=target,
                preserve_border=True,
            )
            parts_v.append(v)
            parts_f.append(f + offset)
            offset += len(v)
        # Kept borders keep their exact coordinates: chunks join where those coincide.
        from .mesh_file import unique_rows

        vertices, inverse = unique_rows(np.vstack(parts_v))
        faces = inverse[np.vstack(parts_f)]
        del parts_v, parts_f
    if progress:
        progress("reducing mesh", len(chunks), len(chunks) + 1)
    if len(faces) > target_faces:
        vertices, faces = fast_simplification.simplify(
            vertices, np.asarray(faces, dtype=np.int32), target_count=target_faces
        )
    return _without_fins(np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int64))


def _chunks(vertices: np.ndarray, faces: np.ndarray) -> list[np.ndarray]:
    """Faces split into spatially compact chunks of equal size (ranges of a Morton order
    of their centroids), each at most :data:`CHUNK_FACES`."""
    n = -(-len(faces) // CHUNK_FACES)
    centroid = np.zeros((len(faces), 3))
    for k in range(3):
        centroid += vertices[faces[:, k]]
    lo, hi = centroid.min(axis=0), centroid.max(axis=0)
    cell = ((centroid - lo) / np.maximum(hi - lo, 1e-300) * 1023).astype(np.uint64)
    del centroid
    code = np.zeros(len(faces), dtype=np.uint64)
    for bit in range(10):
        for k in range(3):
            code |= ((cell[:, k] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + k)
    order = np.argsort(code, kind="stable")
    return np.array_split(order, n)


def _without_fins(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop degenerate triangles and every copy of a triangle listed more than once (the
    zero-volume fins decimation can leave), then unused vertices."""
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = faces[keep]
    _, inverse, counts = np.unique(np.sort(faces, axis=1), axis=0, return_inverse=True, return_counts=True)
    faces = faces[counts[inverse.ravel()] == 1]
    used = np.zeros(len(vertices), dtype=bool)
    used[faces.ravel()] = True
    remap = np.cumsum(used) - 1
    return vertices[used], remap[faces]


def measure_reduction(
    vertices: np.ndarray,
    faces: np.ndarray,
    reduced_vertices: np.ndarray,
    reduced_faces: np.ndarray,
    hull_vertices: np.ndarray,
    progress=None,
) -> MeshReduction:
    """How far the reduced surface R is from the file's surface O, both ways.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
        O, object frame.
    reduced_vertices : (n', 3) float
    reduced_faces : (m', 3) int
        R, object frame.
    hull_vertices : (k, 3) float
        O's convex hull vertices (recorded in the result).
    progress : callable, optional

    Returns
    -------
    MeshReduction
    """
    from scipy.spatial import cKDTree

    from ._big_mesh_kernel import (
        build_bvh,
        distance_to_faces,
        incident_faces,
        nearest_distance,
        surface_bounds,
    )

    R_v = np.ascontiguousarray(reduced_vertices, dtype=float)
    R_f = np.ascontiguousarray(reduced_faces, dtype=np.int64)
    O_v = np.ascontiguousarray(vertices, dtype=float)
    O_f = np.ascontiguousarray(faces, dtype=np.int64)
    samples = _surface_samples(R_v, R_f)
    total = len(O_v) + len(samples)
    # O to R: the exact distance from every vertex of O (R is small: a hierarchy of its
    # triangles), then the Lipschitz slack of O's triangles.
    hierarchy = build_bvh(R_v, R_f)
    to_reduced = np.empty(len(O_v))
    nearest = np.empty(len(O_v), dtype=np.int64)
    for s in range(0, len(O_v), _BLOCK):
        if progress:
            progress("measuring error", s, total)
        to_reduced[s : s + _BLOCK], nearest[s : s + _BLOCK] = nearest_distance(
            O_v[s : s + _BLOCK], R_v, R_f, *hierarchy
        )
    face_bound, reach = surface_bounds(O_v, O_f, to_reduced)
    bound = _refined_bound(O_v, O_f, face_bound, reach, to_reduced, nearest, R_v, R_f, hierarchy)
    del face_bound, reach
    # R to O, at R's vertices and random points of its faces: the nearest triangle around
    # the nearest vertices of O (its triangles are small), searched wider where farthest.
    if progress:
        progress("measuring error", len(O_v), total)
    tree = cKDTree(O_v)
    ptr, incident = incident_faces(O_f, len(O_v))

    def back_distance(points: np.ndarray, k: int) -> np.ndarray:
        near = tree.query(points, k=k)[1].reshape(len(points), -1)
        return distance_to_faces(np.ascontiguousarray(points), O_v, O_f, near, ptr, incident)

    back = back_distance(samples, _NEAR)
    worst = np.flatnonzero(back > 0.5 * back.max())[:_BLOCK]
    back[worst] = np.minimum(back[worst], back_distance(samples[worst], _NEAR_WIDE))
    if progress:
        progress("measuring error", total, total)
    return MeshReduction(
        faces_in=len(O_f),
        vertices_in=len(O_v),
        hull_vertices=np.asarray(hull_vertices, dtype=float),
        vertex_distance=float(to_reduced.max()),
        bound=bound,
        back_distance=float(back.max()),
        samples=len(samples),
    )


def _refined_bound(vertices, faces, face_bound, reach, to_reduced, nearest, R_v, R_f, hierarchy) -> float:
    """The largest of the triangles' bounds, after those that dominate it are narrowed.

    A triangle whose bound exceeds :data:`_NARROW` times the vertices' largest distance
    gets, first, the
    convex bound (:func:`~._big_mesh_kernel.convex_bounds`: its corners' distance to one
    reduced triangle), then, if still over, is measured at the points of a barycentric grid
    of step ``1 / n`` (exact distances): its ``n^2`` cells are similar to it, so its bound
    becomes the grid's largest distance plus ``reach / n``. At most :data:`_GRID_POINTS`
    points are measured (the largest bounds first); other triangles keep their bound,
    which is valid too.
    """
    from ._big_mesh_kernel import convex_bounds, nearest_distance

    vertex_distance = float(to_reduced.max())
    target = _NARROW * vertex_distance
    over = np.flatnonzero(face_bound > target)
    if not len(over):
        return float(face_bound.max())
    face_bound = face_bound.copy()
    face_bound[over] = np.minimum(face_bound[over], convex_bounds(vertices, faces, over, nearest, R_v, R_f))
    over = over[face_bound[over] > target]
    over = over[np.argsort(-face_bound[over], kind="stable")]
    goal = max((_NARROW - 1.0) * vertex_distance, 1e-9 * float(np.linalg.norm(np.ptp(vertices, axis=0))))
    steps = np.clip(2 ** np.ceil(np.log2(np.maximum(reach[over] / goal, 1.0))), 2, _GRID_MAX).astype(int)
    cost = np.cumsum((steps + 1) * (steps + 2) // 2)
    over, steps = over[cost <= _GRID_POINTS], steps[cost <= _GRID_POINTS]
    for n in np.unique(steps):
        sel = over[steps == n]
        i, j = np.nonzero(np.add.outer(np.arange(n + 1), np.arange(n + 1)) <= n)
        weights = np.column_stack([n - i - j, i, j]) / n  # (g, 3) barycentric
        points = np.einsum("gk,tkd->tgd", weights, vertices[faces[sel]]).reshape(-1, 3)
        d = nearest_distance(points, R_v, R_f, *hierarchy)[0].reshape(len(sel), -1)
        face_bound[sel] = np.minimum(face_bound[sel], d.max(axis=1) + reach[sel] / n)
    return float(face_bound.max())


def _surface_samples(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The vertices and :data:`_BACK_SAMPLES` uniform random points (seeded) per face, ``(p, 3)``."""
    rng = np.random.default_rng(0)
    uv = rng.random((len(faces) * _BACK_SAMPLES, 2))
    flip = uv.sum(axis=1) > 1.0
    uv[flip] = 1.0 - uv[flip]
    tri = vertices[np.repeat(faces, _BACK_SAMPLES, axis=0)]
    points = tri[:, 0] + uv[:, :1] * (tri[:, 1] - tri[:, 0]) + uv[:, 1:] * (tri[:, 2] - tri[:, 0])
    return np.vstack([vertices, points])
