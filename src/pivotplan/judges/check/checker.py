"""check_plan: every rule of the contract on a plan file and the original mesh."""

from __future__ import annotations

import dataclasses

import numpy as np

from ...plans.planfile import Plan, PlanStatus
from .reading import read_plan
from .report import CheckReport, Violation
from .rules import RULE_CHECKS
from .tolerances import CheckTolerances

__all__ = ["check_plan"]


def check_plan(
    plan: Plan,
    vertices_obj,
    faces: np.ndarray | None = None,
    tolerances: CheckTolerances | None = None,
    *,
    step_deg: float | None = None,
    tol: float | None = None,
) -> CheckReport:
    """Check a plan on the original mesh.

    Parameters
    ----------
    plan : Plan
    vertices_obj : (n, 3) float, or a mesh
        Original mesh vertices in the object frame, metres (the file mapped by
        ``mesh_to_object``, as :func:`~pivotplan.plans.planfile.load_plan_mesh` gives
        them). Or, with ``faces`` left out, anything that holds them: an
        :class:`~pivotplan.ObjectModel` (its cleaned mesh), an ``ObjectMesh`` or a
        ``trimesh.Trimesh`` in the object frame.
    faces : (m, 3) int, optional
        Needed with a vertex array.
    tolerances : CheckTolerances, optional
    step_deg : float, optional
        Overrides ``tolerances.step_deg``.
    tol : float, optional
        Overrides ``tolerances.length`` (metres).

    Returns
    -------
    CheckReport
        A plan that is not solved has nothing to check: its report is not ``ok`` and
        has no violations when it has no waypoints (as the contract asks). A solved plan
        needs waypoints.

    Notes
    -----
    What the checker builds from a mesh (FCL's hierarchy, the convex hull, the vertices
    that can touch the table) is kept for the last few meshes (:mod:`.mesh`), found by
    the arrays' numbers, so the first plan of an object pays for it and later ones do
    not: a few milliseconds a plan of 300 waypoints, all rules on the full mesh.
    """
    t = tolerances or CheckTolerances()
    if step_deg is not None:
        t = dataclasses.replace(t, step_deg=step_deg)
    if tol is not None:
        t = dataclasses.replace(t, length=tol)
    if plan.status is not PlanStatus.SOLVED:
        if plan.waypoints:
            v = Violation(
                None, "format", float(len(plan.waypoints)), "a plan that is not solved must have no waypoints"
            )
            return CheckReport((v,), 0, solved=False)
        return CheckReport((), 0, solved=False)
    if not plan.waypoints:
        return CheckReport((Violation(None, "format", 0.0, "a solved plan has no waypoints"),), 0)
    arrays, out = read_plan(plan, *_mesh_arrays(vertices_obj, faces), t)
    if arrays is None:  # no pose to judge the geometric rules on: report what is unreadable
        return CheckReport(tuple(sorted(out, key=_order)), 0)
    for check in RULE_CHECKS.values():
        out.extend(check(arrays))
    return CheckReport(tuple(sorted(out, key=_order)), len(plan.waypoints))


def _mesh_arrays(mesh, faces) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(n, 3)`` float and faces ``(m, 3)`` int of the mesh given to check_plan."""
    if faces is None:
        inner = getattr(mesh, "mesh", mesh)  # an ObjectModel holds an ObjectMesh
        if not (hasattr(inner, "vertices") and hasattr(inner, "faces")):
            raise TypeError(
                "check_plan(plan, mesh): give the mesh as an ObjectModel, an ObjectMesh, a "
                f"trimesh.Trimesh, or vertices and faces; got {type(mesh).__name__} and no faces"
            )
        mesh, faces = inner.vertices, inner.faces
    V = np.asarray(mesh, dtype=float)
    F = np.asarray(faces)
    if V.ndim != 2 or V.shape[1:] != (3,) or F.ndim != 2 or F.shape[1:] != (3,):
        raise ValueError(f"check_plan: vertices must be (n, 3) and faces (m, 3), got {V.shape} and {F.shape}")
    return V, F


def _order(v: Violation) -> int:
    return -1 if v.waypoint is None else v.waypoint
