"""Gripper-object collision with a real collision library (python-fcl).

A box collides with the object when it crosses the object's surface (FCL, box
against the mesh's bounding-volume hierarchy) or lies wholly inside the solid
(a box that crosses no triangle is either all inside or all outside, so testing
its centre with rays decides).

Most boxes need neither FCL nor rays: a box beyond a bounding half-space of the
object misses it, and a compiled screen (:mod:`._collision_kernel`) settles the boxes
that a triangle crosses deeply and those that every triangle misses by a clear gap.
FCL decides only the boxes within a small band of the surface, so the answers are
FCL's own, box for box, at a fraction of the cost.
"""

from __future__ import annotations

import fcl
import numpy as np
import trimesh

from ..geometry.raycast import contains_points
from .grasps import GraspSet
from .gripper import Gripper

__all__ = ["ObjectCollider", "collision_free_angles"]

# What is known of a box (the compiled screen's answers; :mod:`._collision_kernel`, which
# loads numba, is imported only when a screen is asked for). The kernels compile these
# in, and numba's cache does not see a change here: touch that file too.
SEPARATED = 0  # beyond a bounding half-space: clear
HIT = 1  # crossed by the surface: collides
NEAR = 2  # close to the surface: FCL decides
OFF_SURFACE = 3  # crossed by no triangle: wholly inside or outside, the ray test decides
SKIPPED = 4  # not examined: another box of its group collides

#: Gaps and depths under ``_BAND_M + _BAND_DIAGONAL * diagonal`` go to FCL. FCL's narrow
#: phase (libccd's MPR) answers exactly but within its 1e-6 m tolerance; the band is ten
#: times that and more, and holds a handful of boxes per grasp.
_BAND_M = 1e-5
_BAND_DIAGONAL = 1e-5
#: The compiled half-space test is redone in NumPy where it is within this fraction of
#: the magnitudes it sums (rounding is under 1e-15 of them).
_HULL_TOLERANCE = 1e-12
#: Most triangles in a leaf of the screen's hierarchy.
_LEAF_SIZE = 4


class ObjectCollider:
    """Collision queries of boxes against one object mesh (object frame).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    planes : (f, 4) float, optional
        Half-spaces ``n . x + d <= 0`` that all contain the object, used to settle
        boxes without FCL; default the facets of its convex hull. A simplified hull
        with few facets, grown by its Hausdorff distance, is much cheaper.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, planes: np.ndarray | None = None):
        self._mesh = trimesh.Trimesh(vertices, faces, process=False)
        bvh = fcl.BVHModel()
        bvh.beginModel(len(vertices), len(faces))
        bvh.addSubModel(np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int32))
        bvh.endModel()
        self._object = fcl.CollisionObject(bvh, fcl.Transform())
        self._request = fcl.CollisionRequest()
        # Facet planes of the convex hull: a box wholly beyond one of them cannot
        # touch the object. This settles most boxes without FCL.
        if planes is None:
            from scipy.spatial import ConvexHull

            planes = ConvexHull(vertices).equations
        eq = np.asarray(planes, dtype=float)
        diagonal = float(np.linalg.norm(np.ptp(vertices, axis=0)))
        self._hull_n = np.ascontiguousarray(eq[:, :3])
        self._hull_d = eq[:, 3] - 1e-9 * diagonal
        self._band = _BAND_M + _BAND_DIAGONAL * diagonal
        self._hierarchy: tuple[np.ndarray, ...] | None = None  # built at the first screen

    def separated_by_hull(
        self, centers: np.ndarray, rotations: np.ndarray, half_extents: np.ndarray
    ) -> np.ndarray:
        """Boxes wholly outside some facet plane of the object's convex hull, ``(n,)`` bool.

        Parameters are as in :meth:`boxes_collide`.
        """
        # Lowest value of n . x + d over a box: at its centre minus its support radius.
        reach = np.einsum("nfj,nj->nf", np.abs(self._hull_n[None] @ rotations), half_extents)
        lowest = centers @ self._hull_n.T + self._hull_d - reach
        return np.any(lowest > 0, axis=1)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Which points, ``(n, 3)``, are inside the solid (ray parity), ``(n,)`` bool."""
        return contains_points(self._mesh, points)

    def boxes_collide(
        self, centers: np.ndarray, rotations: np.ndarray, half_extents: np.ndarray, *, screen: bool = False
    ) -> np.ndarray:
        """Which boxes collide with the object.

        Parameters
        ----------
        centers : (n, 3) float
            Box centres, object frame.
        rotations : (n, 3, 3) float
            Box-to-object rotations.
        half_extents : (n, 3) float
            Half sizes along the box axes.
        screen : bool
            Settle most boxes with the compiled screen (the same answers; it loads numba
            and pays off from a few thousand boxes on).

        Returns
        -------
        (n,) bool
        """
        return self.groups_collide(centers[:, None], rotations[:, None], half_extents[:, None], screen=screen)

    def groups_collide(
        self, centers: np.ndarray, rotations: np.ndarray, half_extents: np.ndarray, *, screen: bool = True
    ) -> np.ndarray:
        """Which groups of boxes have a box that collides with the object.

        Parameters
        ----------
        centers : (n, k, 3) float
            Centres of the ``k`` boxes of each group, object frame. The boxes most
            likely to collide first: once one does, the others are not examined.
        rotations : (n, k, 3, 3) float
            Box-to-object rotations.
        half_extents : (n, k, 3) float
        screen : bool
            Settle boxes with the compiled screen first (False: the half-space test, then
            FCL for every box it leaves; the same answers, slower).

        Returns
        -------
        (n,) bool
        """
        n, k = centers.shape[:2]
        c, R, h = centers.reshape(-1, 3), rotations.reshape(-1, 3, 3), half_extents.reshape(-1, 3)
        if screen:
            state = self._screen(c, R, h, k).reshape(n, k)
        else:
            state = np.where(self.separated_by_hull(c, R, h), SEPARATED, NEAR).reshape(n, k)
        lost = np.any(state == HIT, axis=1)
        for j in range(k):
            near = np.flatnonzero((state[:, j] == NEAR) & ~lost)
            hit = self._fcl_hits(centers[near, j], rotations[near, j], half_extents[near, j])
            lost[near[hit]] = True
            state[near[~hit], j] = OFF_SURFACE
        # A box that crosses no triangle is wholly inside or wholly outside the solid.
        group, box = np.nonzero((state == OFF_SURFACE) & ~lost[:, None])
        if len(group):
            lost[group[self.contains(centers[group, box])]] = True
        return lost

    def _fcl_hits(self, centers: np.ndarray, rotations: np.ndarray, half_extents: np.ndarray) -> np.ndarray:
        """FCL's answer, box against the mesh's surface, ``(n,)`` bool (shapes as in
        :meth:`boxes_collide`)."""
        hit = np.zeros(len(centers), dtype=bool)
        probe = fcl.CollisionObject(fcl.Box(1.0, 1.0, 1.0), fcl.Transform())
        sizes = None
        for i in range(len(centers)):
            h = tuple(half_extents[i])
            if h != sizes:
                probe = fcl.CollisionObject(fcl.Box(*(2.0 * half_extents[i])), fcl.Transform())
                sizes = h
            probe.setTransform(fcl.Transform(rotations[i], centers[i]))
            hit[i] = fcl.collide(self._object, probe, self._request, fcl.CollisionResult()) > 0
        return hit

    def _screen(self, centers: np.ndarray, rotations: np.ndarray, half_extents: np.ndarray, group: int):
        """The compiled screen's state of each box, ``(n,)`` int8 (shapes as in
        :meth:`boxes_collide`; boxes in consecutive groups of ``group``)."""
        from . import _collision_kernel as kernel

        if self._hierarchy is None:
            triangles = np.asarray(self._mesh.vertices, dtype=float)[self._mesh.faces]  # (m, 3, 3)
            order, *nodes = kernel.build_bvh(triangles, _LEAF_SIZE)
            self._hierarchy = (np.ascontiguousarray(triangles[order]), *nodes)
        triangles, lo, hi, first, count, normal, slab = self._hierarchy
        state, doubt = kernel.screen_boxes(
            np.ascontiguousarray(centers, dtype=float),
            np.ascontiguousarray(rotations, dtype=float),
            np.ascontiguousarray(half_extents, dtype=float),
            group,
            self._hull_n,
            self._hull_d,
            _HULL_TOLERANCE,
            triangles,
            lo,
            hi,
            first,
            count,
            normal,
            slab,
            self._band,
        )
        if doubt.any():
            # Where the compiled half-space test is too close to call, NumPy's decides.
            redo = np.flatnonzero(doubt)
            state[redo[self.separated_by_hull(centers[redo], rotations[redo], half_extents[redo])]] = (
                SEPARATED
            )
        return state


def collision_free_angles(
    collider: ObjectCollider,
    grasps: GraspSet,
    gripper: Gripper,
    *,
    n_angles: int = 360,
    screen: bool = True,
) -> np.ndarray:
    """Gripper angles about each grasp axis at which the gripper clears the object.

    Parameters
    ----------
    collider : ObjectCollider
    grasps : GraspSet
    gripper : Gripper
    n_angles : int
        Angles ``2 pi k / n_angles``, k = 0..n_angles-1 (1 degree apart by default).
    screen : bool
        Settle boxes with the compiled screen (:meth:`ObjectCollider.groups_collide`):
        the same table; False asks FCL about every box the half-spaces leave.

    Returns
    -------
    (g, n_angles) bool
        True where the three gripper boxes are all clear of the object (the finger
        pads, which touch the object at the contacts, are not collision geometry).
    """
    angles = 2.0 * np.pi * np.arange(n_angles) / n_angles
    n = len(grasps)
    # One group of boxes per grasp and angle, the angles of a grasp in turn (a sweep the
    # screen follows cheaply). Palm first (it collides most often), then the fingers: an
    # angle is lost as soon as one box hits.
    boxes = (2, 0, 1)
    R_grp2obj = np.empty((n, n_angles, 3, 3))
    centers_obj = np.empty((n, n_angles, len(boxes), 3))
    half_extents = np.empty((n, n_angles, len(boxes), 3))
    for g in range(n):
        R_grp2obj[g] = grasps.grp2obj_rotations(g, angles)
        box_c, box_h = gripper.box_arrays(float(grasps.width[g]))  # (3, 3) each, gripper frame
        for j, b in enumerate(boxes):
            centers_obj[g, :, j] = grasps.center[g] + R_grp2obj[g] @ box_c[b]
            half_extents[g, :, j] = box_h[b]
    rotations = np.broadcast_to(R_grp2obj[:, :, None], (n, n_angles, len(boxes), 3, 3))
    lost = collider.groups_collide(
        centers_obj.reshape(-1, len(boxes), 3),
        rotations.reshape(-1, len(boxes), 3, 3),
        half_extents.reshape(-1, len(boxes), 3),
        screen=screen,
    )
    return ~lost.reshape(n, n_angles)
