"""Gripper boxes against the original mesh at every held waypoint, with few collision queries.

A box collides with the object when it crosses the surface (FCL, box against the mesh's
bounding-volume hierarchy) or lies wholly inside the solid: a box that crosses no
triangle is all inside or all outside, and rays from its centre decide which
(:func:`~pivotplan.geometry.raycast.contains_points`). A box beyond one of 26 planes
that bound the object (:meth:`MeshCollider.separated`) does neither.

Most boxes are settled in windows: the same box of the same grasp at consecutive
waypoints moves little relative to the object (not at all in roll and carry; by a turn
about the grasp axis in a pivot). For a window of such poses, the box in the frame of the
middle one that bounds all their corners, ``B*``, holds every pose's box (a box is the
hull of its corners, and the corners of a box turned by ``R`` reach ``|R| h`` along the
frame's axes). When ``B*`` is clear of the object, so is every box in the window:

- ``B*`` crosses no triangle, so neither does any box inside it;
- ``B*`` is outside the solid: it has a point beyond a facet of the convex hull, or
  rays from its centre say so. On a closed surface (every edge shared by an even number
  of faces) the parity of ray crossings is the same all over one connected region off
  the surface, so the boxes inside ``B*`` are outside too. On a surface that is not
  closed it is not, and there each box's centre is tested with rays.

A window whose ``B*`` is not clear is cut in :data:`SPLIT`, down to single poses, which
are tested as they are (on a closed surface, their side too is settled by the hull
where part of the box lies beyond it). The windows start as whole runs of one grasp,
cut every :data:`WINDOW_TURN_DEG` of turn, so a roll or a carry costs one query a box,
and a pivot a few. The answers are those of testing every box on its own (rays for the
side), as :func:`boxes_hit`'s tests check; the numbers that bound many boxes at once are
widened by ``MeshCollider.slack`` against rounding.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import fcl
import numpy as np
import trimesh

from ...geometry.raycast import contains_points
from .segments import run_starts, spread

__all__ = ["SPLIT", "WINDOW_TURN_DEG", "MeshCollider", "boxes_hit"]

#: A window starts at most this many degrees of a box's turn relative to the object long.
WINDOW_TURN_DEG = 16.0
#: A window that is not clear is cut into this many.
SPLIT = 4


@dataclass(frozen=True, eq=False)
class MeshCollider:
    """Box queries against one mesh (object frame).

    Attributes
    ----------
    bvh : fcl.CollisionObject
        The mesh's triangles in FCL.
    mesh : trimesh.Trimesh
        For rays.
    bounds : (26, 4) float
        Planes ``n . x + d <= 0`` (unit normals) that hold the object: the 26 directions
        of a cube's faces, edges and corners, each pushed out by ``1e-9`` of the diagonal.
    hull : (f, 4) float
        The convex hull's facet planes ``n . x + d <= 0``; (0, 4) when the hull is
        degenerate (a flat mesh).
    closed : bool
        Every edge is shared by an even number of faces.
    slack : float
        Metres; a point is beyond a hull facet when it is this far beyond it.
    """

    bvh: fcl.CollisionObject
    mesh: trimesh.Trimesh
    bounds: np.ndarray
    hull: np.ndarray
    closed: bool
    slack: float

    @classmethod
    def build(cls, vertices: np.ndarray, faces: np.ndarray, hull: np.ndarray, slack: float) -> MeshCollider:
        """The collider of a mesh ``(v, 3)``, ``(m, 3)`` with its convex hull's facets ``(f, 4)``."""
        model = fcl.BVHModel()
        model.beginModel(len(vertices), len(faces))
        model.addSubModel(vertices, np.asarray(faces, dtype=np.int32))
        model.endModel()
        d = np.array([c for c in itertools.product((-1, 0, 1), repeat=3) if c != (0, 0, 0)], dtype=float)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        diagonal = float(np.linalg.norm(np.ptp(vertices, axis=0)))
        bounds = np.column_stack([d, -(vertices @ d.T).max(axis=0) - 1e-9 * diagonal])
        return cls(
            bvh=fcl.CollisionObject(model, fcl.Transform()),
            mesh=trimesh.Trimesh(vertices, faces, process=False),
            bounds=bounds,
            hull=hull,
            closed=_closed(faces),
            slack=slack,
        )

    def separated(self, centers: np.ndarray, R_box2obj: np.ndarray, half_extents: np.ndarray) -> np.ndarray:
        """``(b,)`` bool: the box lies wholly beyond a bounding plane (shapes as in :func:`boxes_hit`)."""
        return np.any(_plane_range(self.bounds, centers, R_box2obj, half_extents)[0] > 0, axis=1)

    def beyond_hull(self, centers: np.ndarray, R_box2obj: np.ndarray, half_extents: np.ndarray) -> np.ndarray:
        """``(b,)`` bool: part of the box lies beyond a facet of the convex hull, so outside the solid."""
        if not len(self.hull) or not len(centers):
            return np.zeros(len(centers), dtype=bool)
        return np.any(_plane_range(self.hull, centers, R_box2obj, half_extents)[1] > self.slack, axis=1)

    def crosses_surface(
        self, centers: np.ndarray, R_box2obj: np.ndarray, half_extents: np.ndarray
    ) -> np.ndarray:
        """``(b,)`` bool: the box crosses a triangle (FCL)."""
        hit = np.zeros(len(centers), dtype=bool)
        request = fcl.CollisionRequest()
        probe, size = fcl.CollisionObject(fcl.Box(1.0, 1.0, 1.0), fcl.Transform()), None
        for i in range(len(centers)):
            h = tuple(half_extents[i])
            if h != size:
                probe, size = fcl.CollisionObject(fcl.Box(*(2.0 * half_extents[i])), fcl.Transform()), h
            probe.setTransform(fcl.Transform(R_box2obj[i], centers[i]))
            hit[i] = fcl.collide(self.bvh, probe, request, fcl.CollisionResult()) > 0
        return hit

    def contains(self, points: np.ndarray) -> np.ndarray:
        """``(p,)`` bool: the points ``(p, 3)`` are inside the solid (ray parity, three directions)."""
        return contains_points(self.mesh, points)

    def collide(
        self, centers: np.ndarray, R_box2obj: np.ndarray, half_extents: np.ndarray, *, side_by_hull: bool
    ) -> np.ndarray:
        """``(b,)`` bool: the box crosses the surface or lies inside the solid. Off the
        surface, the side is the ray test's, or with ``side_by_hull`` (a closed surface
        only) outside without rays where part of the box is beyond the convex hull (or
        beyond a bounding plane, which holds the hull)."""
        lowest, highest = _plane_range(self.bounds, centers, R_box2obj, half_extents)
        near = np.flatnonzero(~np.any(lowest > 0, axis=1))
        hit = np.zeros(len(centers), dtype=bool)
        crossing = self.crosses_surface(centers[near], R_box2obj[near], half_extents[near])
        hit[near[crossing]] = True
        off = near[~crossing]
        if side_by_hull:
            off = off[~np.any(highest[off] > self.slack, axis=1)]
            off = off[~self.beyond_hull(centers[off], R_box2obj[off], half_extents[off])]
        if len(off):
            hit[off] = self.contains(centers[off])
        return hit


def boxes_hit(
    collider: MeshCollider,
    centers_obj: np.ndarray,
    R_box2obj: np.ndarray,
    half_extents: np.ndarray,
    run: np.ndarray,
) -> np.ndarray:
    """Which boxes collide with the object, ``(b,)`` bool.

    Parameters
    ----------
    collider : MeshCollider
    centers_obj : (b, 3) float
        Box centres, object frame.
    R_box2obj : (b, 3, 3) float
    half_extents : (b, 3) float
    run : (b,) int
        Boxes with the same run number are poses of one box, in waypoint order; runs are
        contiguous.
    """
    hit = np.zeros(len(centers_obj), dtype=bool)
    if not len(hit):
        return hit
    first, stop = _first_windows(R_box2obj, run)
    settled = []  # boxes of windows that are clear of the surface
    while len(first):
        single = stop - first == 1
        # Single poses are tested as they are.
        one = first[single]
        hit[one] = collider.collide(
            centers_obj[one], R_box2obj[one], half_extents[one], side_by_hull=collider.closed
        )
        first, stop = first[~single], stop[~single]
        if not len(first):
            break
        mid = (first + stop) // 2
        c, R, h = _window_boxes(centers_obj, R_box2obj, half_extents, first, stop, mid)
        if collider.closed:
            collides = collider.collide(c, R, h + collider.slack, side_by_hull=True)
        else:  # clear of the surface is all a window can show
            collides = collider.crosses_surface(c, R, h + collider.slack)
        settled += [np.arange(a, b) for a, b in zip(first[~collides], stop[~collides], strict=True)]
        first, stop = _split(first[collides], stop[collides], SPLIT)
    if not collider.closed and settled:
        # Off the surface, inside or outside by rays box by box.
        idx = np.concatenate(settled)
        idx = idx[~collider.separated(centers_obj[idx], R_box2obj[idx], half_extents[idx])]
        if len(idx):
            hit[idx] = collider.contains(centers_obj[idx])
    return hit


def _split(first: np.ndarray, stop: np.ndarray, parts: int) -> tuple[np.ndarray, np.ndarray]:
    """Windows ``[first, stop)`` cut into ``parts`` about equal ones (fewer where shorter)."""
    size = stop - first
    pieces = np.minimum(size, parts)
    owner, j = spread(pieces)
    lo = first[owner] + (size[owner] * j) // pieces[owner]
    hi = first[owner] + (size[owner] * (j + 1)) // pieces[owner]
    return lo, hi


def _first_windows(R_box2obj: np.ndarray, run: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The windows to start with, ``[first, stop)`` ``(w,)`` each: the runs, cut where the
    box has turned :data:`WINDOW_TURN_DEG` relative to the object since the window began
    (a window over a longer turn would only be halved)."""
    c = (np.einsum("nij,nij->n", R_box2obj[1:], R_box2obj[:-1]) - 1.0) / 2.0
    turn = np.concatenate(([0.0], np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))))
    new_run = run_starts(run)
    turn[new_run] = 0.0
    total = np.cumsum(turn)
    since_run = total - np.maximum.accumulate(np.where(new_run, total, 0.0))
    cut = new_run | run_starts(np.floor(since_run / WINDOW_TURN_DEG))
    edges = np.append(np.flatnonzero(cut), len(run))
    return edges[:-1], edges[1:]


def _window_boxes(
    centers_obj: np.ndarray,
    R_box2obj: np.ndarray,
    half_extents: np.ndarray,
    first: np.ndarray,
    stop: np.ndarray,
    mid: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For windows ``[first, stop)`` of ``w`` boxes: the box in the frame of box ``mid``
    that holds all their corners, as centres ``(w, 3)``, rotations ``(w, 3, 3)`` and half
    extents ``(w, 3)``, object frame."""
    size = stop - first
    owner, place = spread(size)
    member = first[owner] + place
    starts = np.cumsum(size) - size
    R_mid = R_box2obj[mid]
    mid_T = np.transpose(R_mid, (0, 2, 1))[owner]  # object to window frame, (m, 3, 3)
    # Each member box in its window's frame: centre, and the half extents of its corners' box.
    center = (mid_T @ (centers_obj[member] - centers_obj[mid][owner])[:, :, None])[:, :, 0]
    reach = (np.abs(mid_T @ R_box2obj[member]) @ half_extents[member][:, :, None])[:, :, 0]
    lo = np.minimum.reduceat(center - reach, starts)
    hi = np.maximum.reduceat(center + reach, starts)
    return centers_obj[mid] + (R_mid @ ((lo + hi) / 2.0)[:, :, None])[:, :, 0], R_mid, (hi - lo) / 2.0


def _plane_range(
    planes: np.ndarray, centers: np.ndarray, R_box2obj: np.ndarray, half_extents: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Least and greatest of ``n . x + d`` over each box, for each plane: ``(b, p)`` each."""
    reach = np.einsum("bpj,bj->bp", np.abs(planes[None, :, :3] @ R_box2obj), half_extents)
    at_center = centers @ planes[:, :3].T + planes[:, 3]
    return at_center - reach, at_center + reach


def _closed(faces: np.ndarray) -> bool:
    """Whether every edge (by vertex index) is shared by an even number of faces."""
    if not len(faces):
        return False
    F = np.asarray(faces, dtype=np.int64)
    a, b = F.ravel(), F[:, [1, 2, 0]].ravel()  # the three edges of each face
    key = np.sort(np.minimum(a, b) * (int(F.max()) + 1) + np.maximum(a, b))
    run = np.diff(np.append(np.flatnonzero(run_starts(key)), len(key)))
    return bool(np.all(run % 2 == 0))
