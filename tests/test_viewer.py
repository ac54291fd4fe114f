"""The offline HTML viewer: its data, no network, and what headless Chromium draws."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from pivotplan.show.viewer import viewer_data, write_viewer_html

from .conftest import needs_dexnet, solved_dexnet_plans

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def mug_plan():
    m, plans = solved_dexnet_plans("mug", 6, 40, 5)
    for p in plans:
        if any(w.mode == "free" for w in p.waypoints):
            return m, p
    pytest.skip("no solved plan with a regrasp among the sampled problems")


@needs_dexnet
def test_viewer_data_has_every_waypoint_and_layer(mug_plan):
    m, p = mug_plan
    d = viewer_data(p, m.mesh.vertices, m.mesh.faces)
    assert len(d["waypoints"]) == len(p.waypoints)
    assert {w["mode"] for w in d["waypoints"]} <= {"pivot", "roll", "carry", "free"}
    assert len(d["mesh"]["f"]) == 3 * len(m.mesh.faces)
    assert len(d["hull"]["v"]) >= 4 and d["placements"]
    assert set(d["grasps"]) == set(p.grasps)
    json.dumps(d)  # plain JSON


@needs_dexnet
def test_page_is_self_contained(mug_plan, tmp_path):
    m, p = mug_plan
    html = write_viewer_html(p, m.mesh.vertices, m.mesh.faces, tmp_path / "v.html").read_text()
    # Nothing is fetched at view time: no remote scripts, styles or images.
    for needle in ("http://", "https://", "<script src", "<link", "import("):
        assert needle not in html
    assert "__DATA__" not in html


def _shot(page, step, out):
    subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-unsafe-swiftshader",
            "--use-angle=swiftshader",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            f"--user-data-dir={out.parent / 'profile'}",
            "--window-size=800,600",
            "--virtual-time-budget=3000",
            f"--screenshot={out}",
            f"file://{page}#step={step}",
        ],
        check=True,
        capture_output=True,
        timeout=120,
    )
    from PIL import Image

    return np.asarray(Image.open(out).convert("RGB")).astype(float)


def _share_like(img, rgb):
    """Share of pixels whose colour points the way of ``rgb`` (any shading)."""
    c = np.asarray(rgb, float) / np.linalg.norm(rgb)
    n = np.linalg.norm(img, axis=2)
    cos = (img @ c) / np.maximum(n, 1e-9)
    return float(np.mean((cos > 0.995) & (n > 60)))


@needs_dexnet
@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (.ci/run installs it)")
def test_chromium_draws_the_object_and_the_gripper(mug_plan, tmp_path):
    pytest.importorskip("PIL")
    m, p = mug_plan
    page = write_viewer_html(p, m.mesh.vertices, m.mesh.faces, tmp_path / "v.html")
    held = [k for k, w in enumerate(p.waypoints) if w.mode in ("pivot", "roll")]
    a, b = held[0], held[-1]
    img_a = _shot(page, a, tmp_path / "a.png")
    img_b = _shot(page, b, tmp_path / "b.png")
    for k, img in ((a, img_a), (b, img_b)):
        assert _share_like(img, [0.85, 0.75, 0.45]) > 0.005, "object not drawn"
        colour = {"pivot": [0.95, 0.55, 0.10], "roll": [0.20, 0.45, 0.90]}[p.waypoints[k].mode]
        assert _share_like(img, colour) > 0.002, "gripper not drawn in its mode colour"
    # Stepping the timeline moves the scene.
    assert np.abs(img_a - img_b).mean() > 1.0


@needs_dexnet
def test_diagrams_of_a_dexnet_plan(mug_plan, tmp_path):
    pytest.importorskip("matplotlib")
    from pivotplan.geometry.rotations import matrix_from_quaternion
    from pivotplan.model.collision import ObjectCollider
    from pivotplan.show.diagram import grasp_grid, write_grid_diagram, write_pivot_diagram

    m, p = mug_plan
    V, F = m.mesh.vertices, m.mesh.faces
    pivots = [k for k, w in enumerate(p.waypoints) if w.mode == "pivot"]
    if pivots:
        assert write_pivot_diagram(p, V, pivots[0], tmp_path / "plane.png").stat().st_size > 1000
    # The stage-1 segments of the plan: held runs with one grasp whose axis stays fixed in
    # the world (as grasp_grid follows them), of a few waypoints at least.
    runs, k = [], 0
    while k < len(p.waypoints):
        w0 = p.waypoints[k]
        if w0.mode == "free":
            k += 1
            continue
        g = p.grasps[w0.grasp]
        x_obj = np.subtract(g.p2, g.p1) / np.linalg.norm(np.subtract(g.p2, g.p1))
        a0 = matrix_from_quaternion(w0.object_quat_wxyz) @ x_obj
        cos_half = np.cos(np.radians(0.5))
        e = k + 1
        while (
            e < len(p.waypoints)
            and p.waypoints[e].grasp == w0.grasp
            and p.waypoints[e].mode != "free"
            and (matrix_from_quaternion(p.waypoints[e].object_quat_wxyz) @ x_obj) @ a0 >= cos_half
        ):
            e += 1
        if e - k >= 3:
            runs.append(k)
        k = e
    collider = ObjectCollider(V, F)
    pivots = 0
    for k0 in runs:
        gr = grasp_grid(p, V, F, k0)
        path = gr["path"]
        pivots += gr["modes"].count("pivot")
        # 1. The path is collision-free, checked exactly at each waypoint's own pose with
        #    the diagram's collider (the real mesh and the plan's gripper boxes).
        g = p.grasps[p.waypoints[k0].grasp]
        centres = np.array([b["center"] for b in g.gripper_boxes], dtype=float).reshape(-1, 3)
        halves = np.array([b["half_extents"] for b in g.gripper_boxes], dtype=float).reshape(-1, 3)
        mid = (np.asarray(g.p1) + np.asarray(g.p2)) / 2.0
        F_rel = np.array(
            [
                matrix_from_quaternion(w.object_quat_wxyz).T @ matrix_from_quaternion(w.gripper_quat_wxyz)
                for w in p.waypoints[k0 : gr["k_end"] + 1]
            ]
        )
        hit = collider.boxes_collide(
            (np.einsum("nij,bj->nbi", F_rel, centres) + mid).reshape(-1, 3),
            np.repeat(F_rel, len(centres), axis=0),
            np.tile(halves, (len(F_rel), 1)),
        )
        assert not hit.any(), f"segment {k0}: the gripper hits the object at waypoints {np.flatnonzero(hit)}"
        #    And its tilt is within the limit (the grid's tilt_ok band), exactly too.
        G = [matrix_from_quaternion(w.gripper_quat_wxyz) for w in p.waypoints[k0 : gr["k_end"] + 1]]
        tilt = np.degrees(np.arccos(np.clip([-R[2, 2] for R in G], -1.0, 1.0)))
        assert tilt.max() <= gr["tilt_limit_deg"] + 1e-6
        # 2. The diagram agrees, up to its grid. Its collision mask is a function of the
        #    relative angle (gripper minus object angle), sampled every 2 degrees and
        #    rounded to that step, and a least-rotation path runs right along the edge of
        #    the free angles. So a path point may fall in a cell marked in collision only
        #    where a collision boundary is within one grid step: one of the two grid angles
        #    around its relative angle is free (for a point on a grid angle, that one).
        #    (The old check mapped points to cells with searchsorted, up to a step off in
        #    each angle, and allowed 10% of them in collision cells.)
        step = 2.0
        hit_at: dict = {}
        cell_rel = np.round((gr["gripper_deg"][:, None] - gr["object_deg"][None]) / step).astype(int)
        for e, c in zip(cell_rel.ravel(), gr["collision"].ravel(), strict=True):
            assert hit_at.setdefault(int(e), bool(c)) == bool(c)  # one value per relative angle
        for r in path[:, 1] - path[:, 0]:
            lo, hi = int(np.floor(r / step + 1e-9)), int(np.ceil(r / step - 1e-9))
            assert not (hit_at[lo] and hit_at[hi]), f"segment {k0}: relative angle {r:.2f} deep in collision"
    assert pivots >= 20, "the plan must pivot across the grid (not stay in one cell)"
    assert write_grid_diagram(p, V, F, 0, tmp_path / "grid.png").stat().st_size > 1000


def test_core_never_imports_plotting_or_mujoco():
    code = (
        "import sys, pivotplan, pivotplan.cli.main, pivotplan.judges.check, pivotplan.planning.planner;"
        "import pivotplan.show.viewer;"
        "bad = [m for m in ('matplotlib', 'mujoco') if m in sys.modules];"
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_the_command_line_and_plan_files_load_no_heavy_module():
    # `pivotplan --version`, building the parser and reading a plan file need neither the
    # geometry stack (trimesh, scipy) nor the compiled planner (numba) nor collision (fcl).
    code = (
        "import sys, importlib, pivotplan.plans.planfile;"
        "importlib.import_module('pivotplan.cli.main').build_parser();"
        "bad = [x for x in ('trimesh', 'scipy', 'numba', 'fcl', 'mujoco', 'matplotlib') if x in sys.modules];"
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
