"""The replay scene with a robot arm: the links as kinematic bodies beside the free hand.

What it is: the plain replay's world (:mod:`.scene`: table, object, the mocap wrist
with its hand, the grasp constraints), unchanged, plus the arm's collision capsules
(:attr:`pivotplan.robots.Arm.capsules`, the real sizes: radius and end points in each
link's DH frame):

- ``arm_base``: a static body at the base pose, with the capsules of DH frame 0;
- ``arm_link{i}``: one mocap body per moving DH frame ``i`` that has capsules, placed
  at ``T_world_base · link_frames(q)[i]`` by the replay (so the links follow the
  trajectory's joints exactly, as a stiff position-controlled arm would: the arm has no
  dynamics of its own, and nothing pushes it back);
- the object's convex hull (``object_hull``, drawn only in the plain replay) collides
  with the capsules, and with nothing else: capsules have ``contype`` 2 and
  ``conaffinity`` 0, the hull ``contype`` 0 and ``conaffinity`` 2, so a link that sweeps
  through the object pushes it (a contact of the hull, with the table's friction and
  contact softness), while capsules never touch the table, the hand or each other. The
  table's plane would be meaningless against a body that cannot yield; how far a link
  reaches below it is measured geometrically instead (:func:`lowest_link`).

The hand is not attached to the links: the replay puts the wrist at the flange pose
``T_world_base · FK(q) · T_flange_gripper``, and the hand keeps its own z slide
(compliant rolling) under it. Only drawing differs otherwise: the table is drawn wide
enough to hold the base.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np

from ...geometry.rotations import quaternion_from_matrix
from ...plans.planfile import Plan
from ...robots import Arm, capsule_segments, link_frames
from .perturbation import Perturbation
from .scene import Scene, _floats, _g, _sub, compile_xml, scene_ids, scene_tree
from .settings import SimSettings

__all__ = ["ArmScene", "arm_link_poses", "build_arm_scene", "lowest_link", "pose_arm"]

#: Colours of the links: joint housings dark, tubes and covers light (UR's and Franka's looks).
LINK_RGBA = "0.80 0.82 0.85 1"
HOUSING_RGBA = "0.22 0.26 0.32 1"

#: Collision bits: capsules (``contype`` 2) meet only the object's hull (``conaffinity`` 2).
ARM_BIT = 2


@dataclass
class ArmScene(Scene):
    """A replay scene with an arm (see the module docstring).

    Attributes
    ----------
    arm : Arm
    T_world_base : (4, 4) float
        The base (DH frame 0) in the world.
    T_flange_gripper : (4, 4) float
        The plan's gripper frame in the flange frame.
    link_frames : (j,) int
        The moving DH frames that carry capsules, one mocap body each.
    link_mocap : (j,) int
        Their mocap indices (``data.mocap_pos`` rows), in the order of ``link_frames``.
    arm_geoms : (m,) int
        Geom id of each capsule of ``arm.capsules``, in its order.
    hull_geom : int
        The object's hull, the only geom that collides with the arm.
    """

    arm: Arm
    T_world_base: np.ndarray
    T_flange_gripper: np.ndarray
    link_frames: np.ndarray
    link_mocap: np.ndarray
    arm_geoms: np.ndarray
    hull_geom: int


def _capsule(body: ET.Element, name: str, p0: np.ndarray, p1: np.ndarray, radius: float) -> None:
    colour = (
        HOUSING_RGBA if "housing" in name or name in ("shoulder", "elbow", "base", "link0") else LINK_RGBA
    )
    common = {
        "name": f"arm_{name}",
        "size": _g(radius),
        "contype": str(ARM_BIT),
        "conaffinity": "0",
        "condim": "3",
        "rgba": colour,
    }
    if np.linalg.norm(p1 - p0) < 1e-9:  # a point: MuJoCo's fromto needs two
        _sub(body, "geom", type_="sphere", pos=_floats(p0), **common)
    else:
        _sub(body, "geom", type_="capsule", fromto=_floats(np.concatenate([p0, p1])), **common)


def _cut_at_flange(arm: Arm, p0: np.ndarray, p1: np.ndarray, r: float) -> np.ndarray | None:
    """A capsule on the flange's frame along the flange axis, as the cylinder that holds its
    part behind the flange's face (beyond it is the hand's: the planner and the checkers cut
    it there too): ``fromto (6,)`` in the frame, or None when it is not along the axis."""
    axis, face = arm.T_last_flange[:3, 2], arm.T_last_flange[:3, 3]
    d = p1 - p0
    if np.linalg.norm(np.cross(d, axis)) > 1e-9:
        return None
    z0, z1 = float(axis @ (p0 - face)), float(axis @ (p1 - face))
    low = min(z0, z1) - r
    if low >= 0.0:  # wholly beyond the face
        return None
    offset = (p0 - face) - z0 * axis
    return np.concatenate([face + offset + low * axis, face + offset + min(0.0, max(z0, z1) + r) * axis])


def _add_arm(root: ET.Element, arm: Arm, T_wb: np.ndarray, mu: float, ref: str, extent: float) -> np.ndarray:
    """Add the arm's bodies to ``root``; the moving DH frames that got a body, ``(j,)``."""
    world = root.find("worldbody")
    assert world is not None  # scene_tree always makes it
    caps = arm.capsules
    base = _sub(
        world,
        "body",
        name="arm_base",
        pos=_floats(T_wb[:3, 3]),
        quat=_floats(quaternion_from_matrix(T_wb[:3, :3])),
    )
    frames = sorted({int(f) for f in caps.frame if f > 0})
    bodies = {0: base}
    # After the wrist and the marker: their mocap indices (0 and 1) stay what the replay
    # and its videos use.
    for f in frames:
        bodies[f] = _sub(world, "body", name=f"arm_link{f}", mocap="true")
    for i, name in enumerate(caps.names):
        body, r = bodies[int(caps.frame[i])], float(caps.radius[i])
        cut = _cut_at_flange(arm, caps.p0[i], caps.p1[i], r) if caps.frame[i] == arm.n_joints else None
        if cut is not None:  # rigid with the flange: a cylinder that stops at the flange's face
            common = {"name": f"arm_{name}", "size": _g(r), "contype": str(ARM_BIT), "conaffinity": "0"}
            _sub(body, "geom", type_="cylinder", fromto=_floats(cut), condim="3", rgba=LINK_RGBA, **common)
        else:
            _capsule(body, name, caps.p0[i], caps.p1[i], r)
    # Only the object's hull meets the capsules, with the table's friction and softness.
    for geom in root.iter("geom"):
        if geom.get("name") == "object_hull":
            geom.set("contype", "0")
            geom.set("conaffinity", str(ARM_BIT))
            geom.set("condim", "3")
            geom.set("friction", f"{mu:.6g} 0 0")
            geom.set("solref", ref)
        if geom.get("name") == "table":  # drawn wide enough to hold the base (drawing only)
            half = max(3 * extent, float(np.abs(T_wb[:2, 3]).max()) + 0.4)
            geom.set("size", f"{half:.6g} {half:.6g} {0.1 * extent:.6g}")
            _shadows_over(root, 1.2 * half)
    return np.array(frames, dtype=int)


def _shadows_over(root: ET.Element, half: float) -> None:
    """None: the light's shadow box reaches ``half`` metres from the scene's centre (drawing only).

    Sized for the object alone it ended short of the wider table, which MuJoCo then
    drew speckled; a shadow map twice as fine keeps the object's shadow about as sharp.
    """
    stat, vmap, quality = root.find("statistic"), root.find("visual/map"), root.find("visual/quality")
    assert stat is not None and vmap is not None and quality is not None  # scene_tree makes them
    clip = float(vmap.get("shadowclip") or 1.0)
    need = half / float(stat.get("extent") or 1.0)
    if need > clip:
        vmap.set("shadowclip", _g(need))
        quality.set("shadowsize", "2048")


def build_arm_scene(
    plan: Plan,
    V: np.ndarray,
    F: np.ndarray,
    s: SimSettings,
    arm: Arm,
    T_world_base: np.ndarray,
    T_flange_gripper: np.ndarray,
    frame_size: tuple[int, int] = (640, 480),
    perturbation: Perturbation | None = None,
) -> ArmScene:
    """Compile the replay scene of a plan with ``arm`` standing at ``T_world_base``.

    Parameters
    ----------
    plan, V, F, s, frame_size, perturbation
        As :func:`~pivotplan.judges.replay.scene.build_scene`.
    arm : Arm
    T_world_base : (4, 4) float
        The arm's base (DH frame 0) in the world.
    T_flange_gripper : (4, 4) float
        The plan's gripper frame in the flange frame.

    Returns
    -------
    ArmScene
        The links are placed at ``arm.q_home`` until the replay moves them.
    """
    root, facts = scene_tree(plan, V, F, s, frame_size, perturbation)
    T_wb = np.asarray(T_world_base, dtype=float)
    ref = f"{s.contact_timeconst:.6g} 1"
    frames = _add_arm(root, arm, T_wb, facts["friction"], ref, facts["extent"])
    model = compile_xml(ET.tostring(root, encoding="unicode"))

    def mid(kind, name):
        return mujoco.mj_name2id(model, kind, name)

    body = mujoco.mjtObj.mjOBJ_BODY
    sc = ArmScene(
        **scene_ids(model, facts),
        arm=arm,
        T_world_base=T_wb,
        T_flange_gripper=np.asarray(T_flange_gripper, dtype=float),
        link_frames=frames,
        link_mocap=np.array([model.body_mocapid[mid(body, f"arm_link{f}")] for f in frames], dtype=int),
        arm_geoms=np.array([mid(mujoco.mjtObj.mjOBJ_GEOM, f"arm_{n}") for n in arm.capsules.names]),
        hull_geom=mid(mujoco.mjtObj.mjOBJ_GEOM, "object_hull"),
    )
    pose_arm(sc, arm.q_home)
    return sc


def arm_link_poses(sc: ArmScene, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the links and the hand's wrist go for joint positions ``q``.

    Parameters
    ----------
    sc : ArmScene
    q : (s, n) float
        Joint positions, radians.

    Returns
    -------
    link_pos : (s, j, 3) float
        World positions of the mocap links (``sc.link_frames``).
    link_quat : (s, j, 4) float
        Their orientations, wxyz.
    T_world_gripper : (s, 4, 4) float
        The plan's gripper frame, ``T_world_base · FK(q) · T_flange_gripper``.
    """
    arm, T_wb, T_fg = sc.arm, sc.T_world_base, sc.T_flange_gripper
    frames = T_wb @ link_frames(arm, np.asarray(q, dtype=float))  # (s, n + 1, 4, 4)
    links = frames[:, sc.link_frames]
    quat = quaternion_from_matrix(links[..., :3, :3].reshape(-1, 3, 3)).reshape(*links.shape[:2], 4)
    return links[..., :3, 3], quat, frames[:, -1] @ arm.T_last_flange @ T_fg


def pose_arm(sc: ArmScene, q: np.ndarray) -> None:
    """None: puts the scene's links (not the hand) at joint positions ``q`` (n,)."""
    pos, quat, _ = arm_link_poses(sc, np.asarray(q, dtype=float)[None])
    sc.data.mocap_pos[sc.link_mocap] = pos[0]
    sc.data.mocap_quat[sc.link_mocap] = quat[0]


def lowest_link(arm: Arm, T_world_base: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lowest point of the moving links over the table, for every joint vector.

    Parameters
    ----------
    arm : Arm
    T_world_base : (4, 4) float
    q : (s, n) float

    Returns
    -------
    z : (s,) float
        Height of the lowest point of the capsules of DH frames > 0 (the base stands on
        the table), metres; negative below the table.
    capsule : (s,) int
        Which capsule of ``arm.capsules`` it is.
    """
    p0, p1 = capsule_segments(arm, np.asarray(q, dtype=float))  # base frame, (s, m, 3)
    zrow = np.asarray(T_world_base, dtype=float)[2]
    z = np.minimum(p0 @ zrow[:3], p1 @ zrow[:3]) + zrow[3] - arm.capsules.radius
    z = np.where(arm.capsules.frame > 0, z, np.inf)
    k = np.argmin(z, axis=1)
    return z[np.arange(len(z)), k], k
