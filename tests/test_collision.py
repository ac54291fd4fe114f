import numpy as np
import pytest
import trimesh

import pivotplan
from pivotplan.model.collision import ObjectCollider, collision_free_angles
from pivotplan.model.grasps import GraspSet
from pivotplan.model.gripper import Gripper

from .conftest import DEXNET_NAMES, needs_dexnet


def _one_grasp(p1, p2, reference):
    p1, p2 = np.atleast_2d(p1).astype(float), np.atleast_2d(p2).astype(float)
    return GraspSet(
        p1=p1,
        p2=p2,
        normal1=-np.array([[1.0, 0, 0]]),
        normal2=np.array([[1.0, 0, 0]]),
        reference=np.atleast_2d(reference).astype(float),
        cone_angle=np.zeros(1),
    )


def _rectangles_overlap(c1, axes1, h1, c2, axes2, h2):
    """2D separating-axis test of two rectangles (centres, unit axes (2,2), halves)."""
    d = c2 - c1
    for axis in (*axes1, *axes2):
        r1 = sum(h * abs(a @ axis) for h, a in zip(h1, axes1, strict=True))
        r2 = sum(h * abs(a @ axis) for h, a in zip(h2, axes2, strict=True))
        if abs(d @ axis) > r1 + r2:
            return False, abs(d @ axis) - r1 - r2
    return True, 0.0


def test_cylinder_free_angles_match_the_geometry():
    # A cylinder along z, radius r, height H, grasped across its middle along x.
    r, H = 0.03, 0.2
    cyl = trimesh.creation.cylinder(radius=r, height=H, sections=256)
    gripper = Gripper.default()
    grasp = _one_grasp([-r, 0, 0], [r, 0, 0], reference=[0, 0, 1])
    free = collision_free_angles(ObjectCollider(cyl.vertices, cyl.faces), grasp, gripper)[0]
    # Fingers stand outside |x| <= r, and the palm spans the cylinder's x range, so
    # the question is 2D: the palm's section against the 2r x H section at x = 0.
    palm = gripper.boxes(2 * r)[2]
    expected = np.zeros(360, bool)
    margin = np.zeros(360)
    for k in range(360):
        t = np.radians(k)
        z = np.array([np.cos(t), -np.sin(t)])  # gripper z in the (z, y) world plane
        y = np.array([np.sin(t), np.cos(t)])  # gripper y = z cross x, same plane
        centre = palm.center[2] * z + palm.center[1] * y
        overlap, gap = _rectangles_overlap(
            np.zeros(2),
            np.eye(2),
            (H / 2, r),
            centre,
            (z, y),
            (palm.half_extents[2], palm.half_extents[1]),
        )
        expected[k] = not overlap
        margin[k] = gap
    assert 0 < expected.sum() < 360  # the test is not trivial
    differ = free != expected
    assert np.all(margin[differ] < 1e-3)  # only at the boundary, within tessellation error
    assert differ.sum() <= 4
    # Approaching along the cylinder axis always collides (H/2 > finger length).
    assert not free[0] and not free[180]
    assert free[90] and free[270]


def test_boxes_inside_the_solid_collide():
    cube = trimesh.creation.box(extents=[1, 1, 1])
    col = ObjectCollider(cube.vertices, cube.faces)
    centres = np.array([[0, 0, 0], [2, 0, 0], [0.5, 0, 0], [0, 0, 0.3]], float)
    hit = col.boxes_collide(centres, np.tile(np.eye(3), (4, 1, 1)), np.full((4, 3), 0.1))
    assert hit.tolist() == [True, False, True, True]


def test_fingers_clear_a_thin_plate_at_every_angle_but_the_palm_does_not():
    plate = trimesh.creation.box(extents=[0.01, 0.5, 0.5])
    g = Gripper.default()
    grasp = _one_grasp([-0.005, 0, 0.24], [0.005, 0, 0.24], reference=[0, 0, -1])
    free = collision_free_angles(ObjectCollider(plate.vertices, plate.faces), grasp, g)[0]
    # Grasping 1 cm inside the top edge: only approaches from above (palm outside) are free.
    assert free[0]  # z = -world z: coming down onto the top edge
    assert not free[180]
    assert 0 < free.sum() < 180


# The compiled screen (ObjectCollider.groups_collide, screen=True) must give FCL's answers,
# box for box: the reference path (screen=False) asks FCL about every box.


def test_plate_free_angles_are_the_palm_section_clearing_the_plate_section():
    # A plate 12 x 2 x 30 cm grasped across its 12 cm by the default gripper: the fingers
    # stand outside |x| <= 6 cm at every angle and the palm spans the plate's x.
    a, b = 0.01, 0.15  # half sizes along y and z
    plate = trimesh.creation.box(extents=[0.12, 2 * a, 2 * b])
    grasp = _one_grasp([-0.06, 0, 0], [0.06, 0, 0], reference=[0, 0, 1])
    gripper = Gripper.default()
    palm = gripper.boxes(0.12)[2]
    assert palm.half_extents[0] >= 0.06  # the palm spans the plate: a 2D question
    expected = np.zeros(360, bool)
    for k in range(360):
        t = np.radians(k)
        # Gripper z and y in the object's (y, z) plane (reference z, axis x: see
        # GraspSet.grp2obj_rotations).
        z = np.array([-np.sin(t), np.cos(t)])
        y = np.array([np.cos(t), np.sin(t)])
        overlap, gap = _rectangles_overlap(
            np.zeros(2),
            np.eye(2),
            (a, b),
            palm.center[2] * z,
            (y, z),
            (palm.half_extents[1], palm.half_extents[2]),
        )
        expected[k] = not overlap
        assert overlap or gap > 1e-6  # no angle is a near miss: the answer is plain
    # Blocked facing the plate's edges (palm towards +-z), free facing its sides.
    assert not expected[0] and not expected[180] and expected[90] and expected[270]
    assert 0 < expected.sum() < 360
    collider = ObjectCollider(plate.vertices, plate.faces)
    for screen in (True, False):
        free = collision_free_angles(collider, grasp, gripper, screen=screen)[0]
        assert free.tolist() == expected.tolist()


def test_the_screen_gives_fcl_answers_for_boxes_at_the_surface():
    # Boxes tilted a little, their lowest corner from 1 mm inside the cube's top face to
    # 1 mm above it: the screen settles the clear cases and leaves the near ones to FCL.
    cube = trimesh.creation.box(extents=[1, 1, 1])
    collider = ObjectCollider(cube.vertices, cube.faces)
    tilt = np.radians(3.0)
    R = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    half = np.array([0.1, 0.1, 0.1])
    lowest = np.abs(R[2]) @ half  # the box's reach below its centre along z
    gaps = np.array([-1e-3, -1e-5, -1e-7, 0.0, 1e-7, 1e-5, 1e-3])
    centers = np.column_stack([np.zeros(len(gaps)), np.zeros(len(gaps)), 0.5 + lowest + gaps])
    rotations = np.tile(R, (len(gaps), 1, 1))
    halves = np.tile(half, (len(gaps), 1))
    exact = collider.boxes_collide(centers, rotations, halves)
    assert exact[0] and not exact[-1]
    assert collider.boxes_collide(centers, rotations, halves, screen=True).tolist() == exact.tolist()


def test_the_screen_does_not_depend_on_the_order_of_the_boxes():
    # A sweep lets the screen skip what was far at the angle before; shuffled, the same
    # boxes have no sweep to follow, and the answers must not change.
    mesh = trimesh.creation.torus(major_radius=0.05, minor_radius=0.02)
    rng = np.random.default_rng(0)
    gripper = Gripper.default()
    grasps = _one_grasp([-0.07, 0, 0], [-0.03, 0, 0], reference=[0, 0, 1])
    collider = ObjectCollider(mesh.vertices, mesh.faces)
    angles = 2 * np.pi * np.arange(360) / 360
    R = grasps.grp2obj_rotations(0, angles)  # (360, 3, 3)
    box_c, box_h = gripper.box_arrays(float(grasps.width[0]))
    centers = grasps.center[0] + np.einsum("aij,bj->abi", R, box_c)  # (360, 3 boxes, 3)
    rotations = np.repeat(R[:, None], 3, axis=1)
    halves = np.broadcast_to(box_h, (360, 3, 3))
    swept = collider.groups_collide(centers, rotations, halves)
    order = rng.permutation(360)
    shuffled = np.empty(360, bool)
    shuffled[order] = collider.groups_collide(centers[order], rotations[order], halves[order])
    exact = collider.groups_collide(centers, rotations, halves, screen=False)
    assert 0 < exact.sum() < 360
    assert swept.tolist() == exact.tolist()
    assert shuffled.tolist() == exact.tolist()


def test_the_screen_agrees_with_fcl_on_random_boxes_about_a_concave_part():
    from scipy.spatial.transform import Rotation

    mesh = trimesh.creation.annulus(r_min=0.02, r_max=0.05, height=0.03)
    collider = ObjectCollider(mesh.vertices, mesh.faces)
    rng = np.random.default_rng(3)
    n = 2000
    centers = rng.uniform(-0.07, 0.07, (n, 3))
    rotations = Rotation.random(n, random_state=3).as_matrix()
    halves = rng.uniform(0.001, 0.03, (n, 3))
    exact = collider.boxes_collide(centers, rotations, halves)
    assert 0.2 < exact.mean() < 0.8
    assert collider.boxes_collide(centers, rotations, halves, screen=True).tolist() == exact.tolist()


def _free_angles_both_ways(model, n_grasps=None):
    from pivotplan.model.pipeline import _hull_planes

    collider = ObjectCollider(model.mesh.vertices, model.mesh.faces, _hull_planes(model.hull))
    grasps = model.grasps if n_grasps is None else model.grasps.subset(np.arange(n_grasps))
    exact = collision_free_angles(collider, grasps, model.gripper, screen=False)
    return model.collision_free[: len(grasps)], exact


@needs_dexnet
def test_a_dexnet_model_table_is_what_fcl_alone_gives():
    model = pivotplan.prepare("dexnet:bar_clamp", cache=False)
    table, exact = _free_angles_both_ways(model, n_grasps=24)
    assert 0 < exact.mean() < 1
    assert np.array_equal(table, exact)


@needs_dexnet
@pytest.mark.slow
@pytest.mark.parametrize("normalize", [True, False])
@pytest.mark.parametrize("name", DEXNET_NAMES)
def test_every_dexnet_model_table_is_what_fcl_alone_gives(name, normalize):
    table, exact = _free_angles_both_ways(
        pivotplan.prepare(f"dexnet:{name}", normalize=normalize, cache=False)
    )
    assert np.array_equal(table, exact)
