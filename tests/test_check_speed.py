"""The checker's shortcuts give the answers of the plain computation they stand for.

The checker is batched over waypoints and skips work it can prove needless: heights only
of the vertices that can touch the table (:mod:`~pivotplan.judges.check.contacts`),
gripper boxes settled in windows of waypoints (:mod:`~pivotplan.judges.check.clearance`),
one set-up per mesh (:mod:`~pivotplan.judges.check.mesh`). Each is compared here with
the computation done in full, on primitive shapes (flat faces and tied corners, where
shortcuts go wrong first) and on a surface with a hole. How fast it is is measured by
``benchmarks/check_speed.py``, not here.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from pivotplan.geometry.rotations import matrix_from_axis_angle
from pivotplan.judges.check import check_plan
from pivotplan.judges.check.clearance import boxes_hit
from pivotplan.judges.check.contacts import table_contacts
from pivotplan.judges.check.mesh import CACHE_SIZE, check_mesh
from pivotplan.objects.primitives import primitive
from pivotplan.plans.planfile import Plan, PlanGrasp

from .conftest import random_rotation

SHAPES = [("box", 0.05), ("hex-nut", 0.05), ("l-bracket", 0.08), ("torus", 0.1), ("cube", 1.0)]


def _dented_box() -> trimesh.Trimesh:
    """A 5 cm box with vertices inside its faces (not hull vertices), some pushed in by a
    fraction of the default length tolerance (1e-6 of the diagonal), some by several."""
    box = trimesh.creation.box(extents=[0.05, 0.04, 0.03])
    for _ in range(3):
        box = box.subdivide()
    V = np.array(box.vertices)
    inner = np.flatnonzero(np.sum(np.isclose(np.abs(V), [0.025, 0.02, 0.015]), axis=1) == 1)
    depth = np.linalg.norm([0.05, 0.04, 0.03]) * 1e-6 * np.resize([0.3, 0.9, 3.0, 0.0], len(inner))
    V[inner] -= np.sign(V[inner]) * np.isclose(np.abs(V[inner]), [0.025, 0.02, 0.015]) * depth[:, None]
    return trimesh.Trimesh(V, box.faces, process=False)


def _shape(name: str, size: float) -> trimesh.Trimesh:
    return _dented_box() if name == "dented-box" else primitive(name, size)


def _poses(rng, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` rotations ``(n, 3, 3)``: random ones, a face down (ties), and slow turns from it."""
    R = np.array([random_rotation(rng) for _ in range(n // 2)] + [np.eye(3)])
    turn = [
        matrix_from_axis_angle(np.array([1.0, 0.3, 0.0]) / np.hypot(1, 0.3), a)
        for a in np.radians(np.linspace(0, 40, n - len(R)))
    ]
    return np.concatenate([R, np.array(turn)]), rng.normal(size=(n, 3))


@pytest.mark.parametrize(("name", "size"), [*SHAPES, ("dented-box", 0.05)])
@pytest.mark.parametrize("tol_fraction", [1e-6, 1e-3, 0.05])
def test_the_table_contacts_are_those_of_every_vertex(rng, name, size, tol_fraction):
    mesh = _shape(name, size)
    m = check_mesh(mesh.vertices, mesh.faces)
    R, t = _poses(rng, 60)
    R[-1] = np.eye(3)  # a face down: many vertices tie, some a little above the others
    tol = tol_fraction * m.diagonal  # 0.05: more than the depths known, so every vertex is measured
    c = table_contacts(m.contact_candidates, R, t, tol)
    z = m.vertices @ R[:, 2, :].T + t[:, 2]  # (v, n): every vertex at every waypoint
    z_min = z.min(axis=0)
    np.testing.assert_allclose(c.z_min, z_min, rtol=0, atol=1e-12 * m.diagonal)
    vertex, k = np.nonzero(z <= z_min + tol)
    order = np.lexsort((vertex, k))
    assert np.array_equal(c.waypoint, k[order]) and np.array_equal(c.vertex, vertex[order])
    for j in (0, len(R) // 2, len(R) - 1):
        np.testing.assert_allclose(c.at(j), m.vertices[vertex[k == j]] @ R[j].T + t[j], atol=1e-12)


def _orbiting_boxes(mesh: trimesh.Trimesh, rng, n_runs: int = 12, length: int = 40):
    """Runs of one box turning about an axis through the object's centre, passing close
    to its surface, through it, and (a small box) inside it; ``(centres, rotations, half
    extents, run)`` in the object frame."""
    center = mesh.bounds.mean(axis=0)
    size = float(np.ptp(mesh.bounds, axis=0).max())
    c, R, h, run = [], [], [], []
    for r in range(n_runs):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        # Radius about the axis: from inside the object to well clear of it.
        offset = np.cross(axis, rng.normal(size=3))
        offset *= size * rng.uniform(0.0, 0.9) / np.linalg.norm(offset)
        half = size * (rng.uniform(0.01, 0.05, 3) if r % 4 else np.full(3, 0.01))
        step = np.radians(rng.uniform(0.0, 3.0))
        for i in range(length):
            Q = matrix_from_axis_angle(axis, step * i)
            c.append(center + Q @ offset)
            R.append(Q @ random_rotation(np.random.default_rng(r)))
            h.append(half)
            run.append(r)
    return np.array(c), np.array(R), np.array(h), np.array(run)


@pytest.mark.parametrize(("name", "size"), SHAPES)
@pytest.mark.parametrize("closed", [True, False])
def test_windows_give_each_box_its_own_answer(rng, name, size, closed):
    mesh = primitive(name, size)
    faces = mesh.faces if closed else mesh.faces[5:]  # a hole: ray parity is then no guide
    m = check_mesh(mesh.vertices, faces)
    assert m.collider.closed == closed
    c, R, h, run = _orbiting_boxes(mesh, rng)
    each = m.collider.collide(c, R, h, side_by_hull=False)  # box by box, rays for the side
    assert 0 < each.sum() < len(each)  # some boxes hit, some do not
    assert np.array_equal(boxes_hit(m.collider, c, R, h, run), each)


def test_the_mesh_set_up_is_found_by_content_not_by_address():
    mesh = primitive("box", 0.05)
    V, F = np.array(mesh.vertices), np.array(mesh.faces)
    first = check_mesh(V, F)
    assert check_mesh(V.copy(), F.astype(np.int32)) is first  # equal numbers: the same set-up
    V[0, 0] += 1e-9  # changed in place: another mesh
    changed = check_mesh(V, F)
    assert changed is not first and changed.vertices[0, 0] == V[0, 0]
    assert not changed.vertices.flags.writeable  # the cache keeps its own copy
    for size in np.linspace(0.06, 0.1, CACHE_SIZE):
        check_mesh(primitive("box", float(size)).vertices, F)
    assert check_mesh(V, F) is not changed  # the least recently used was dropped


def test_every_form_of_the_waypoints_gives_one_report(primitive_plans):
    m, plans = primitive_plans("l-bracket", 0.08)
    p = plans[0]

    def bar(g):  # through the object: every held waypoint collides
        return {"center": [0, 0, 0], "half_extents": [float(np.linalg.norm(g.p2 - g.p1)), 0.002, 0.002]}

    broken = dataclasses.replace(
        p, grasps={k: PlanGrasp(g.p1, g.p2, (*g.gripper_boxes, bar(g))) for k, g in p.grasps.items()}
    )
    for q in (p, broken):
        forms = [q, dataclasses.replace(q, waypoints=tuple(q.waypoints)), Plan.from_dict(q.to_dict())]
        reports = [check_plan(f, m) for f in forms]
        assert all(r.violations == reports[0].violations for r in reports)
    assert reports[0].by_rule()["object-collision"] == sum(w.mode != "free" for w in p.waypoints)


def test_the_checker_loads_no_compiler():
    code = "import sys, pivotplan.judges.check; assert 'numba' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_depths_in_blocks_are_the_depths_at_once(monkeypatch):
    # The hull-depth search runs in blocks of sphere-facet pairs to bound its memory on
    # meshes of millions of vertices: the blocks must not change a depth.
    from scipy.spatial import ConvexHull

    from pivotplan.judges.check import contacts

    rng = np.random.default_rng(4)
    V = rng.normal(size=(3000, 3)) * [0.05, 0.03, 0.02]
    hull = ConvexHull(V)
    whole = contacts._depths(V, hull.equations, hull.simplices, 0.01, 1e-9)
    monkeypatch.setattr(contacts, "_BLOCK", 7)  # a few spheres per block
    blocks = contacts._depths(V, hull.equations, hull.simplices, 0.01, 1e-9)
    assert np.isfinite(whole).sum() > 100
    np.testing.assert_array_equal(blocks, whole)
