"""Shared fixtures: seeded rng, a private model cache, mesh files, the Dex-Net folder."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import trimesh

REPO = Path(__file__).resolve().parents[1]
OBJECTS = Path(os.environ.get("PIVOTPLAN_OBJECTS", REPO.parent / "shared" / "objects"))
DEXNET = OBJECTS / "dexnet"
DEXNET_NAMES = sorted(p.stem for p in DEXNET.glob("*.stl")) if DEXNET.is_dir() else []

# The keys that `pivotplan prepare --json` and ObjectModel.summary() promise (issue 2).
SUMMARY_KEYS = (
    "object",
    "faces",
    "watertight",
    "hull_vertices",
    "simplified_hull_vertices",
    "hausdorff",
    "hausdorff_bound",
    "placements",
    "grasps",
    "com",
)

needs_dexnet = pytest.mark.skipif(
    not DEXNET_NAMES, reason=f"Dex-Net meshes not found in {DEXNET}; set PIVOTPLAN_OBJECTS"
)


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    # Never read or write the user's model cache from tests.
    monkeypatch.setenv("PIVOTPLAN_CACHE", str(tmp_path_factory.getbasetemp() / "model-cache"))
    monkeypatch.setenv("PIVOTPLAN_OBJECTS", str(OBJECTS))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def random_rotation(rng) -> np.ndarray:
    """A uniformly random rotation matrix, (3, 3)."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@pytest.fixture
def write_mesh(tmp_path):
    """Write a trimesh (or raw arrays) to an STL/OBJ file and return its path."""

    def write(mesh_or_vertices, faces=None, name="object.stl"):
        path = tmp_path / name
        if faces is None:
            mesh_or_vertices.export(path)
        else:
            trimesh.Trimesh(mesh_or_vertices, faces, process=False).export(path)
        return path

    return write
