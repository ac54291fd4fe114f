"""Big meshes (scans of millions of faces): reduced within a measured bound, or refused up front.

The default suite uses an 82k-face scan-like block with the face budget lowered to 20,000,
so that the reduction path runs in seconds; the 5-million-face meshes of the issue are in
the slow tests at the end.
"""

import dataclasses
import json

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull

from pivotplan.cli.main import main
from pivotplan.errors import MeshError, SettingsError
from pivotplan.model.cache import cache_key
from pivotplan.model.collision import ObjectCollider, collision_free_angles
from pivotplan.model.margin_collider import MarginCollider
from pivotplan.model.mesh import MeshSettings, ObjectMesh, clean_mesh, load_mesh
from pivotplan.model.mesh_file import count_faces, read_binary_stl, unique_rows
from pivotplan.model.pipeline import ModelSettings
from pivotplan.model.prepare import prepare_with_report
from pivotplan.model.serialize import from_flat, to_flat

BUDGET = 20_000


def scan_like(subdivisions: int) -> trimesh.Trimesh:
    """A rounded 8 x 6 x 4 cm block with low bumps and 20 um of scanner noise, closed,
    ``20 * 4**subdivisions`` faces (6: 81,920; 9: 5,242,880)."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    block = v / ((np.abs(v) ** 6).sum(axis=1) ** (1 / 6))[:, None] * np.array([0.04, 0.03, 0.02])
    bumps = 0.0008 * np.sin(9 * v[:, 0]) * np.cos(7 * v[:, 1]) * np.sin(5 * v[:, 2] + 1)
    noise = np.random.default_rng(0).normal(0.0, 2e-5, len(v))
    return trimesh.Trimesh(block + (bumps + noise)[:, None] * v, f, process=False)


def ball(subdivisions: int, radius: float = 0.04) -> trimesh.Trimesh:
    """A finely subdivided ball: every vertex is on its convex hull."""
    return trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)


@pytest.fixture(scope="module")
def scan_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("big") / "scan.stl"
    scan_like(6).export(path)
    return path


@pytest.fixture(scope="module")
def reduced(scan_file):
    return load_mesh(scan_file, MeshSettings(face_budget=BUDGET))


@pytest.fixture(scope="module")
def model(scan_file, tmp_path_factory):
    return prepare_with_report(scan_file, cache=tmp_path_factory.mktemp("cache"), face_budget=BUDGET).model


def _original(path) -> trimesh.Trimesh:
    m = trimesh.load(path, process=False)
    m.merge_vertices()
    return m


def _distances(points: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    """Distances ``(n,)`` from points to a mesh by trimesh (an independent measure; each is
    the distance to some point of the mesh, so never below the true one)."""
    return trimesh.proximity.closest_point(mesh, points)[1]


def test_a_big_mesh_is_reduced_within_its_stated_bound(scan_file, reduced):
    original = _original(scan_file)
    r = reduced.reduction
    assert r is not None and r.faces_in == len(original.faces) == 81_920
    assert len(reduced.faces) <= BUDGET
    assert reduced.trimesh().is_watertight and reduced.trimesh().is_winding_consistent
    # Every point of the file's surface is within the bound of the reduced surface: at its
    # vertices (where the bound is nearly reached) and at random points of its triangles.
    rng = np.random.default_rng(1)
    points = np.vstack(
        [
            original.vertices[rng.choice(len(original.vertices), 3000, replace=False)],
            trimesh.sample.sample_surface(original, 3000, seed=2)[0],
        ]
    )
    to_reduced = _distances(points, reduced.trimesh())
    assert to_reduced.max() <= r.bound
    assert r.vertex_distance <= r.bound
    # ... and back: the reduced surface is about as close to the file's.
    back = _distances(trimesh.sample.sample_surface(reduced.trimesh(), 3000, seed=3)[0], original)
    assert back.max() <= max(r.bound, 1.5 * r.back_distance)
    # The bound is relative to the object, and small: under 1% of the diagonal here.
    assert r.bound < 0.01 * reduced.diagonal


def test_the_hull_volume_and_centre_of_mass_are_the_files_own(scan_file, reduced):
    original = _original(scan_file)
    hull = ConvexHull(original.vertices)
    assert sorted(map(tuple, reduced.hull_points)) == sorted(map(tuple, original.vertices[hull.vertices]))
    assert reduced.diagonal == pytest.approx(np.linalg.norm(np.ptp(original.vertices, axis=0)), rel=1e-12)
    assert reduced.volume == pytest.approx(original.volume, rel=1e-9)
    assert np.allclose(reduced.com, original.center_mass, atol=1e-12)
    assert reduced.watertight and reduced.raw_watertight and reduced.raw_faces == 81_920


def test_the_reduction_is_told_in_the_repairs_and_the_summary(reduced, model):
    note = reduced.repairs[-1]
    assert note.startswith("reduced 81,920 faces to ") and "% of the diagonal" in note
    assert "gripper boxes keep that bound" in note
    s = model.summary
    assert s["raw_faces"] == 81_920 and s["faces"] <= BUDGET
    assert s["reduction"]["faces_in"] == 81_920
    assert s["reduction"]["bound_fraction"] == pytest.approx(s["reduction"]["bound"] / s["diagonal"])
    json.dumps(s)


def test_collision_free_angles_are_free_against_the_original_mesh(scan_file, model):
    """The model's table comes from the reduced mesh with grown boxes: every angle it calls
    free is free against the file's mesh, which the plan checker tests."""
    original = _original(scan_file)
    assert model.mesh.reduction is not None
    exact = ObjectCollider(original.vertices, original.faces)
    on_original = collision_free_angles(exact, model.grasps, model.gripper, n_angles=model.settings.n_angles)
    assert model.collision_free.any()
    assert not (model.collision_free & ~on_original).any()
    # The margin (0.4 mm on this coarse test mesh) costs some angles, not most.
    assert model.collision_free.sum() >= 0.8 * on_original.sum()


def test_a_problems_own_grasp_on_a_reduced_model_is_free_against_the_original(scan_file, model):
    """A grasp that is not in the model (a problem's own contacts) gets its angle table as
    the model's did: from the reduced mesh with the boxes grown by the bound."""
    from pivotplan.planning.context import PlanningContext

    ctx = PlanningContext(model)
    g = model.grasps
    shift = 1e-3 * model.mesh.diagonal * np.array([0.3, -0.2, 0.1])  # off every model grasp
    gf = ctx.match_grasp(g.p1[0] + shift, g.p2[0] + shift)
    assert gf.index is None and isinstance(ctx._collider, MarginCollider)
    original = _original(scan_file)
    exact = ObjectCollider(original.vertices, original.faces)
    from pivotplan.model.grasps import GraspSet

    axis = gf.x_obj
    one = GraspSet(
        p1=gf.p1[None],
        p2=gf.p2[None],
        normal1=-axis[None],
        normal2=axis[None],
        reference=gf.reference[None],
        cone_angle=np.zeros(1),
    )
    on_original = collision_free_angles(exact, one, model.gripper, n_angles=model.settings.n_angles)[0]
    assert not (gf.free & ~on_original).any()


def test_the_model_keeps_the_files_identity_for_plans(scan_file, model):
    from pivotplan.objects.catalogue import resolve_object

    source = resolve_object(scan_file)
    assert model.mesh_path == str(source.path) and model.mesh_sha256 == source.sha256
    # The hull the planner puts on the table is the file's exact hull.
    hull = ConvexHull(_original(scan_file).vertices)
    assert len(model.hull.vertices) == len(hull.vertices)


def test_the_margin_collider_grows_every_box():
    box = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    plain = ObjectCollider(box.vertices, box.faces)
    gap = 0.002  # a 2 cm cube 2 mm above the box's top face
    centre = np.array([[0.0, 0.0, 0.05 + gap + 0.01]])
    R, h = np.eye(3)[None], np.full((1, 3), 0.01)
    assert not plain.boxes_collide(centre, R, h)[0]
    assert not MarginCollider(box.vertices, box.faces, None, 0.5 * gap).boxes_collide(centre, R, h)[0]
    assert MarginCollider(box.vertices, box.faces, None, 1.5 * gap).boxes_collide(centre, R, h)[0]


def test_a_small_mesh_is_not_reduced_and_its_model_does_not_change(write_mesh):
    path = write_mesh(trimesh.creation.box(extents=[0.08, 0.05, 0.03]), name="box.stl")
    default = prepare_with_report(path, cache=False).model
    other = prepare_with_report(path, cache=False, face_budget=50_000).model
    assert default.mesh.reduction is None and default.summary["reduction"] is None
    assert np.array_equal(default.mesh.hull_points, default.mesh.vertices)
    meta_a, arrays_a = to_flat(default)
    meta_b, arrays_b = to_flat(other)
    assert arrays_a.keys() == arrays_b.keys()
    assert all(np.array_equal(arrays_a[k], arrays_b[k]) for k in arrays_a)
    for meta in (meta_a, meta_b):
        meta.pop("timings")
        meta["settings"]["mesh"].pop("face_budget")
    assert meta_a == meta_b


def test_the_limits_take_part_in_the_cache_key_only_when_changed():
    plain = ModelSettings()
    assert not {"face_budget", "max_faces", "max_hull_vertices"} & set(plain.to_dict()["mesh"])
    changed = ModelSettings(mesh=MeshSettings(face_budget=50_000))
    assert changed.to_dict()["mesh"]["face_budget"] == 50_000
    assert cache_key("0" * 64, plain) != cache_key("0" * 64, changed)
    with pytest.raises(SettingsError, match="face_budget"):
        MeshSettings(face_budget=10)
    with pytest.raises(SettingsError, match="max_faces"):
        MeshSettings(face_budget=100_000, max_faces=50_000)


def test_a_cache_entry_from_before_the_reduction_still_loads(reduced):
    """Entries written before ``ObjectMesh.reduction`` existed lack it: it reads as None."""
    small = dataclasses.replace(reduced, reduction=None)
    meta, arrays = to_flat(small)
    del meta["reduction"]
    again = from_flat(ObjectMesh, meta, arrays)
    assert again.reduction is None and np.array_equal(again.vertices, small.vertices)


def test_too_many_faces_are_refused_before_the_file_is_read(scan_file, monkeypatch):
    def unread(*args, **kwargs):
        raise AssertionError("the file was read")

    monkeypatch.setattr(trimesh, "load", unread)
    monkeypatch.setattr("pivotplan.model.mesh_file.read_binary_stl", unread)
    with pytest.raises(MeshError, match=r"has 81,920 faces, more than the 50,000"):
        load_mesh(scan_file, MeshSettings(face_budget=BUDGET, max_faces=50_000))


def test_a_round_mesh_whose_hull_is_too_fine_is_refused_quickly(tmp_path):
    path = tmp_path / "ball.stl"
    ball(6).export(path)  # 81,920 faces, every one of its 40,962 vertices on its hull
    with pytest.raises(MeshError, match=r"40,962 of its 40,962 vertices \(100%\) may be hull vertices"):
        load_mesh(path, MeshSettings(face_budget=BUDGET, max_hull_vertices=5000))


def test_the_cli_refuses_a_round_scan_in_one_line(tmp_path, capsys):
    path = tmp_path / "ball.stl"
    ball(7).export(path)  # 327,680 faces: over the default budget, and all on its hull
    assert main(["prepare", str(path), "--no-cache"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("error: the mesh is too finely tessellated on its convex hull")
    assert "Traceback" not in err and "internal error" not in err


def test_an_open_big_mesh_is_repaired_on_its_reduction(tmp_path):
    scan = scan_like(6)
    path = tmp_path / "open.stl"
    trimesh.Trimesh(scan.vertices, scan.faces[2:], process=False).export(path)  # a small hole
    m = load_mesh(path, MeshSettings(face_budget=BUDGET))
    assert not m.raw_watertight
    assert any("not a closed, consistently wound surface" in r for r in m.repairs)
    assert m.volume == pytest.approx(scan.volume, rel=1e-2)


def test_overlapping_bodies_are_joined_and_measured_once(tmp_path):
    scan = scan_like(6)
    twin = scan.vertices + np.array([0.02, 0.0, 0.0])  # overlaps the first by half its length
    both = trimesh.Trimesh(np.vstack([scan.vertices, twin]), np.vstack([scan.faces, scan.faces + len(twin)]))
    path = tmp_path / "twins.stl"
    both.export(path)
    m = load_mesh(path, MeshSettings(face_budget=BUDGET))
    assert any("bodies overlap" in r for r in m.repairs)
    assert scan.volume < m.volume < 1.9 * scan.volume  # the overlap counted once


def test_a_big_mesh_in_another_format_takes_the_same_path(tmp_path, scan_file, reduced):
    path = tmp_path / "scan.ply"
    _original(scan_file).export(path)
    assert count_faces(path) == 81_920
    m = load_mesh(path, MeshSettings(face_budget=BUDGET))
    assert m.reduction is not None and len(m.faces) <= BUDGET
    assert m.volume == pytest.approx(reduced.volume, rel=1e-9)


def test_progress_is_reported_for_the_long_steps(scan_file):
    stages = []
    load_mesh(scan_file, MeshSettings(face_budget=BUDGET), progress=lambda s, d, t: stages.append(s))
    for stage in ("reading mesh", "checking mesh", "convex hull", "reducing mesh", "measuring error"):
        assert stage in stages


def test_face_counts_are_read_from_headers_and_lines(tmp_path):
    box = trimesh.creation.box()
    for suffix in ("stl", "ply", "off", "obj"):
        path = tmp_path / f"box.{suffix}"
        box.export(path)
        assert count_faces(path) == 12, suffix
    ascii_stl = tmp_path / "ascii.stl"
    ascii_stl.write_text(trimesh.exchange.stl.export_stl_ascii(box))
    assert count_faces(ascii_stl) == 12
    assert count_faces(tmp_path / "box.glb") is None


def test_welding_merges_exactly_the_identical_corners(tmp_path):
    box = trimesh.creation.box()
    path = tmp_path / "box.stl"
    box.export(path)
    vertices, faces, corners = read_binary_stl(path)
    assert corners == 36 and len(vertices) == 8
    assert np.allclose(vertices[faces], box.vertices[box.faces], atol=1e-7)
    points = np.array([[0.0, 0.0, 1.0], [-0.0, 0.0, 1.0], [0.0, 0.0, 1.0 + 1e-16], [1e-300, 0.0, 1.0]])
    unique, inverse = unique_rows(points)
    assert len(unique) == 3 and inverse.tolist() == [0, 1, 0, 2]  # -0.0 is told apart here


def test_clean_mesh_with_arrays_reduces_too(scan_file, reduced):
    original = _original(scan_file)
    m = clean_mesh(original.vertices, original.faces, MeshSettings(face_budget=BUDGET))
    assert m.reduction is not None and m.volume == pytest.approx(reduced.volume, rel=1e-12)
    assert MeshSettings().face_budget == 200_000


# -- the meshes of the issue: 5,242,880 faces ----------------------------------------------


@pytest.mark.slow
def test_a_five_million_face_scan_prepares(tmp_path):
    path = tmp_path / "scan9.stl"
    scan_like(9).export(path)
    report = prepare_with_report(path, cache=False)
    m = report.model
    assert m.mesh.raw_faces == 5_242_880 and len(m.mesh.faces) <= 200_000
    assert m.mesh.reduction.bound < 0.005 * m.mesh.diagonal
    assert len(m.placements) > 0 and len(m.grasps) > 0


@pytest.mark.slow
def test_a_five_million_face_ball_is_refused_in_one_line(tmp_path, capsys):
    path = tmp_path / "ball9.stl"
    ball(9).export(path)
    assert main(["prepare", str(path), "--no-cache"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "convex hull" in err
