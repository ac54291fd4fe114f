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


def box_pivot_plan(grasp_x_obj: float, grasp_z_obj: float, n: int = 40):
    """A 0.4 x 0.1 x 0.2 m box tilted 30 deg about y, resting on an edge, held still
    by a pivot grasp along y through the object point (x, 0, z)."""
    import trimesh

    from pivotplan.planfile import PlanGrasp, PlanStatus, Waypoint
    from pivotplan.rotations import matrix_from_axis_angle, quaternion_from_matrix

    box = trimesh.creation.box(extents=[0.4, 0.1, 0.2])
    R = matrix_from_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(30.0))
    pos = np.array([0.0, 0.0, -(box.vertices @ R.T)[:, 2].min()])
    q_obj = quaternion_from_matrix(R)
    p1, p2 = np.array([grasp_x_obj, -0.05, grasp_z_obj]), np.array([grasp_x_obj, 0.05, grasp_z_obj])
    R_g = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # x = world y, palm down
    w = Waypoint("pivot", "0", pos, q_obj, R @ ((p1 + p2) / 2) + pos, quaternion_from_matrix(R_g))
    settings = {
        "tilt_limit_deg": 40.0,
        "friction_table": 0.5,
        "workspace_min": [-1, -1, 0],
        "workspace_max": [1, 1, 1],
    }
    from pivotplan.planfile import Plan

    p = Plan(
        "pivoting",
        PlanStatus.SOLVED,
        None,
        {},
        {"mesh": "box", "com": [0.0, 0.0, 0.0], "mesh_to_object": np.eye(4).tolist(), "hull_hausdorff": 0.0},
        settings,
        {"0": PlanGrasp(p1, p2, ())},
        (w,) * n,
    )
    return p, box, R, pos


def solved_dexnet_plans(name: str, n: int, tilt_limit_deg: float, seed: int):
    """Prepare ``dexnet:<name>`` (no cache) and plan ``n`` sampled problems; the solved ones.

    Skips the test when the Dex-Net meshes are not there.
    """
    import pivotplan
    from pivotplan.planner import PlanningContext, plan
    from pivotplan.sampling import sample_problems

    try:
        m = pivotplan.prepare(f"dexnet:{name}", normalize=True, cache=False)
    except pivotplan.PivotplanError as exc:
        pytest.skip(str(exc))
    ctx = PlanningContext(m)
    probs = sample_problems(m, n, tilt_limit_deg=tilt_limit_deg, rng=np.random.default_rng(seed))
    return m, [p for p in (plan(m, prob, context=ctx) for prob in probs) if p.solved]
