import os
import warnings

import numpy as np
import pytest
import trimesh

import pivotplan
from pivotplan.errors import ModelError, ObjectNotFoundError
from pivotplan.model.cache import ModelCache, cache_key
from pivotplan.model.gripper import Gripper

from .conftest import SUMMARY_KEYS, needs_dexnet


@pytest.fixture
def part(write_mesh):
    """A small L-shaped part in metres: a few placements and many grasps."""
    a = trimesh.creation.box(extents=[0.08, 0.03, 0.02])
    b = trimesh.creation.box(extents=[0.03, 0.03, 0.06])
    b.apply_translation([0.025, 0, 0.03])
    return write_mesh(_union(a, b))


def _union(a, b):
    import manifold3d

    def to_m(m):
        return manifold3d.Manifold(
            manifold3d.Mesh(
                vert_properties=np.asarray(m.vertices, np.float32),
                tri_verts=np.asarray(m.faces, np.uint32),
            )
        )

    u = (to_m(a) + to_m(b)).to_mesh()
    return trimesh.Trimesh(np.asarray(u.vert_properties)[:, :3], np.asarray(u.tri_verts))


def test_prepare_then_load_from_cache(part, tmp_path):
    cache = tmp_path / "cache"
    first = pivotplan.prepare_with_report(part, cache=cache)
    assert not first.cached and first.cache_path.exists()
    second = pivotplan.prepare_with_report(part, cache=cache)
    assert second.cached and second.cache_path == first.cache_path
    a, b = first.model, second.model
    assert np.array_equal(a.collision_free, b.collision_free)
    assert np.array_equal(a.grasps.p1, b.grasps.p1)
    assert np.array_equal(a.graph.pair_min_tilt, b.graph.pair_min_tilt)
    assert [p.margin for p in a.placements] == [p.margin for p in b.placements]
    # Everything but the build's timings, which the cache does not store (its files are
    # reproducible: the same key gives the same bytes).
    untimed = [{k: v for k, v in m.summary.items() if k not in ("timings", "build_seconds")} for m in (a, b)]
    assert untimed[0] == untimed[1]
    assert a.timings and b.timings == {} and "loaded from the cache" in repr(b)
    assert not b.collision_free.flags.writeable  # cached arrays are read-only values


def test_model_content(part):
    m = pivotplan.prepare(part, cache=False)
    assert m.hull.hausdorff <= m.hull.hausdorff_bound
    assert m.hull.hausdorff_bound == pytest.approx(0.01 * m.mesh.diagonal)
    assert len(m.placements) >= 4 and len(m.grasps) >= 10
    assert m.collision_free.shape == (len(m.grasps), 360) and m.collision_free.any(axis=1).all()
    assert m.graph.usable.shape == (len(m.placements), len(m.grasps), 360)
    s = m.summary
    for key in SUMMARY_KEYS:
        assert key in s


def test_same_seed_same_model_other_seed_other_grasps(part):
    a = pivotplan.prepare(part, cache=False, seed=3)
    b = pivotplan.prepare(part, cache=False, seed=3)
    c = pivotplan.prepare(part, cache=False, seed=4)
    assert np.array_equal(a.grasps.p1, b.grasps.p1)
    assert np.array_equal(a.collision_free, b.collision_free)
    assert not np.array_equal(a.grasps.p1, c.grasps.p1)


def test_cache_keys_cover_every_setting():
    from pivotplan.model.prepare import make_settings

    base = make_settings()
    keys = {
        cache_key("abc", base),
        cache_key("abd", base),
        cache_key("abc", make_settings(seed=1)),
        cache_key("abc", make_settings(hausdorff=0.001)),
        cache_key("abc", make_settings(normalize=True)),
        cache_key("abc", make_settings(gripper=Gripper.default().scaled(1.1))),
    }
    assert len(keys) == 6
    assert cache_key("abc", base) == cache_key("abc", make_settings())


@pytest.mark.parametrize("damage", ["truncate", "flip", "garbage"])
def test_corrupt_cache_entry_is_rebuilt(part, tmp_path, damage):
    cache = tmp_path / "cache"
    first = pivotplan.prepare_with_report(part, cache=cache)
    data = first.cache_path.read_bytes()
    if damage == "truncate":
        first.cache_path.write_bytes(data[: len(data) // 2])
    elif damage == "flip":
        first.cache_path.write_bytes(data[:-100] + bytes([data[-100] ^ 0xFF]) + data[-99:])
    else:
        first.cache_path.write_bytes(b"not a model at all")
    with pytest.warns(pivotplan.ModelWarning, match="invalid"):
        again = pivotplan.prepare_with_report(part, cache=cache)
    assert not again.cached and again.cache_problem
    assert np.array_equal(again.model.collision_free, first.model.collision_free)
    assert pivotplan.prepare_with_report(part, cache=cache).cached  # and it is valid again


def _model_content(model):
    """Everything a model holds (its arrays and metadata), but the build timings."""
    from pivotplan.model.serialize import to_flat

    meta, arrays = to_flat(model)
    meta.pop("timings")
    return meta, arrays


def test_no_cache_writes_nothing(part, tmp_path, monkeypatch):
    # The folder prepare() caches in by default: $PIVOTPLAN_CACHE (conftest sets it to a
    # folder of the session; here one of this test alone, so that it starts absent).
    cache = tmp_path / "env-cache"
    monkeypatch.setenv("PIVOTPLAN_CACHE", str(cache))
    assert ModelCache().root == cache
    files_before = sorted(tmp_path.rglob("*"))
    report = pivotplan.prepare_with_report(part, cache=False)
    assert not report.cached and report.cache_path is None
    assert not cache.exists()
    assert sorted(tmp_path.rglob("*")) == files_before  # nothing written anywhere else here either
    # The same call with the cache writes its one entry to that folder (so the folder
    # checked above is the right one), and builds the same model.
    cached = pivotplan.prepare_with_report(part)
    assert not cached.cached and cached.cache_path.parent == cache
    assert list(cache.iterdir()) == [cached.cache_path]
    loaded = pivotplan.prepare_with_report(part)
    assert loaded.cached
    meta, arrays = _model_content(report.model)
    for other in (cached.model, loaded.model):
        other_meta, other_arrays = _model_content(other)
        assert other_meta == meta
        assert sorted(other_arrays) == sorted(arrays)
        for key, value in arrays.items():
            assert np.array_equal(other_arrays[key], value), key
            assert other_arrays[key].dtype == value.dtype, key


def test_unwritable_cache_is_a_clear_error(part, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(pivotplan.CacheError, match="--cache"):
        pivotplan.prepare(part, cache=blocker / "sub")


def test_missing_object():
    with pytest.raises(ObjectNotFoundError, match="not found"):
        pivotplan.prepare("/no/such/mesh.stl")
    with pytest.raises(ObjectNotFoundError, match="did you mean ycb:035_power_drill"):
        pivotplan.prepare("ycb:035_power_dril")


@needs_dexnet
def test_misspelt_builtin():
    with pytest.raises(ObjectNotFoundError, match="did you mean dexnet:mug"):
        pivotplan.prepare("dexnet:mugg")


def test_gripper_too_small_is_a_clear_error(part):
    tiny = Gripper(max_opening=0.005, finger_length=0.01, tip_extension=0.002)
    with pytest.raises(ModelError, match="no antipodal grasp fits"):
        pivotplan.prepare(part, cache=False, gripper=tiny)


def test_repairs_are_warned(write_mesh):
    box = trimesh.creation.box(extents=[0.05, 0.05, 0.05])
    path = write_mesh(box.vertices, box.faces[:, ::-1], name="inverted.stl")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = pivotplan.prepare(path, cache=False)
    assert any("inverted" in str(w.message) for w in caught)
    assert m.mesh.volume > 0
    assert os.path.exists(path)


def test_a_cached_model_names_the_mesh_where_it_is_now(tmp_path):
    # The cache is keyed by the mesh's bytes: a copy of the file elsewhere loads the
    # same entry, and plans must name the copy (the first file may be gone).
    import shutil

    import trimesh

    import pivotplan

    first = tmp_path / "a" / "part.stl"
    first.parent.mkdir()
    trimesh.creation.box(extents=[0.05, 0.04, 0.03]).export(first)
    cache = tmp_path / "cache"
    m1 = pivotplan.prepare(first, cache=cache)
    second = tmp_path / "b" / "part.stl"
    second.parent.mkdir()
    shutil.copy(first, second)
    shutil.rmtree(first.parent)
    report = pivotplan.model.prepare.prepare_with_report(second, cache=cache)
    assert report.cached
    assert report.model.mesh_path == str(second) != m1.mesh_path
    assert report.model.name == str(second)
