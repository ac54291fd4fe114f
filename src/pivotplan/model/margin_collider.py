"""Collisions against a reduced mesh that stands in for the file's: every box grown by a margin."""

from __future__ import annotations

import numpy as np

from .collision import ObjectCollider

__all__ = ["MarginCollider", "object_collider"]


class MarginCollider(ObjectCollider):
    """An :class:`~pivotplan.model.collision.ObjectCollider` that grows every box by
    ``margin`` (metres) on each side before testing it.

    A grown box that is clear of the mesh's solid keeps ``margin`` from it, so the box
    itself is clear of every point within ``margin`` of that solid: of the file's surface,
    when the mesh is a reduction of it with :attr:`~pivotplan.model.reduce.MeshReduction.bound`
    at most ``margin``.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, planes: np.ndarray | None, margin: float):
        super().__init__(vertices, faces, planes)
        self.margin = float(margin)

    def groups_collide(
        self, centers: np.ndarray, rotations: np.ndarray, half_extents: np.ndarray, *, screen: bool = True
    ) -> np.ndarray:
        return super().groups_collide(
            centers, rotations, np.asarray(half_extents) + self.margin, screen=screen
        )


def object_collider(mesh, planes: np.ndarray | None = None) -> ObjectCollider:
    """The collider of an :class:`~pivotplan.model.mesh.ObjectMesh`: its own mesh, or, for a
    reduced one, the reduced mesh with boxes grown by the reduction's bound (so that boxes
    found clear are clear of the file's mesh)."""
    if mesh.reduction is None:
        return ObjectCollider(mesh.vertices, mesh.faces, planes)
    return MarginCollider(mesh.vertices, mesh.faces, planes, mesh.reduction.bound)
