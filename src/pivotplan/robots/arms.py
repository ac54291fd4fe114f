"""Robot arm models: DH tables, joint limits, base poses and collision capsules.

An :class:`Arm` is a value: the published kinematics of one robot (the DH table that
``TRAJECTORY_FORMAT.md`` names by ``robot.kinematics``), its joint limits, a home
configuration, a default base pose for planning on the table, and capsules that
bound its links. :func:`arm` returns the built-in ones by name.

Frames: DH frame 0 is the robot's base frame (the one its controller reports poses
in); the flange is DH frame ``n`` followed by :attr:`Arm.T_last_flange`. World frame
as in the plan format: the table top is z = 0 and the planner's workspace is around
the origin. ``T_a_b`` is the pose of frame ``b`` in frame ``a``.
"""

from __future__ import annotations

import difflib
import types
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..errors import SettingsError

__all__ = ["ARMS", "PANDA", "UR5E", "Arm", "Capsules", "arm"]

#: ``robot.kinematics`` names of TRAJECTORY_FORMAT.md and the DH convention of each.
KINEMATICS: dict[str, Literal["standard", "modified"]] = {"ur-dh": "standard", "panda-dh": "modified"}


def _frozen(x, shape: tuple[int, ...] | None = None, dtype=float) -> np.ndarray:
    a = np.array(x, dtype=dtype)
    if shape is not None and a.shape != shape:
        raise SettingsError(f"expected shape {shape}, got {a.shape}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Capsules:
    """Collision capsules of an arm's links, each fixed in one DH frame.

    A capsule is the set of points within ``radius`` of the segment ``p0``-``p1``.

    Attributes
    ----------
    frame : (m,) int
        DH frame (0 .. n, an index into :func:`~pivotplan.robots.kinematics.link_frames`)
        that each capsule moves with.
    p0, p1 : (m, 3) float
        End points of each capsule's axis segment in its frame, metres.
    radius : (m,) float
        Radii, metres.
    names : tuple of str
        One name per capsule (``"upper_arm"``, ...), for messages and drawing.

    Capsules in frame 0 belong to the base, which stands on the table: they reach below
    z = 0, so a check that no link is under the table takes those with ``frame > 0``.
    """

    frame: np.ndarray
    p0: np.ndarray
    p1: np.ndarray
    radius: np.ndarray
    names: tuple[str, ...]

    def __post_init__(self) -> None:
        m = len(self.names)
        object.__setattr__(self, "frame", _frozen(self.frame, (m,), int))
        object.__setattr__(self, "p0", _frozen(self.p0, (m, 3)))
        object.__setattr__(self, "p1", _frozen(self.p1, (m, 3)))
        object.__setattr__(self, "radius", _frozen(self.radius, (m,)))
        if np.any(self.radius <= 0):
            raise SettingsError("capsule radii must be positive")

    def __len__(self) -> int:
        return len(self.names)

    @classmethod
    def from_rows(cls, rows) -> Capsules:
        """Capsules from ``(name, frame, p0, p1, radius)`` rows."""
        rows = list(rows)
        if not rows:
            return cls(np.zeros(0, int), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), ())
        names, frames, p0, p1, radius = zip(*rows, strict=True)
        return cls(np.array(frames), np.array(p0), np.array(p1), np.array(radius), tuple(names))


@dataclass(frozen=True, eq=False)
class Arm:
    """One robot arm's kinematic and collision model (metres, radians, seconds).

    Attributes
    ----------
    name : str
        ``robot.name`` of the trajectory file (``"ur5e"``, ``"panda"``).
    kinematics : str
        ``robot.kinematics`` of the trajectory file: ``"ur-dh"`` (standard DH, flange =
        DH frame 6) or ``"panda-dh"`` (modified DH, flange = frame 8).
    dh_a, dh_d, dh_alpha, dh_theta_offset : (n,) float
        The DH table, one row per joint; ``theta_i = q_i + dh_theta_offset_i``. For the
        modified convention row ``i`` holds ``a_{i-1}``, ``alpha_{i-1}`` and ``d_i``.
    T_last_flange : (4, 4) float
        Pose of the flange in DH frame ``n``.
    joint_names : tuple of str
        ``robot.joint_names``, in the order of ``q``.
    q_min, q_max : (n,) float
        Joint position limits, radians.
    qd_max : (n,) float
        Joint speed limits, rad/s.
    q_home : (n,) float
        A rest configuration inside the limits, away from singularities.
    T_world_base : (4, 4) float
        Default pose of the base in the world (table top at z = 0, workspace around the
        origin), for planners that are not told where the robot stands.
    capsules : Capsules
        Collision capsules bounding the links (not the gripper).
    """

    name: str
    kinematics: str
    dh_a: np.ndarray
    dh_d: np.ndarray
    dh_alpha: np.ndarray
    dh_theta_offset: np.ndarray
    T_last_flange: np.ndarray
    joint_names: tuple[str, ...]
    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    q_home: np.ndarray
    T_world_base: np.ndarray
    capsules: Capsules

    def __post_init__(self) -> None:
        if self.kinematics not in KINEMATICS:
            raise SettingsError(
                f"unknown kinematics {self.kinematics!r} for arm {self.name!r}; "
                f"known: {', '.join(KINEMATICS)}"
            )
        n = len(self.joint_names)
        for field in ("dh_a", "dh_d", "dh_alpha", "dh_theta_offset", "q_min", "q_max", "qd_max", "q_home"):
            try:
                object.__setattr__(self, field, _frozen(getattr(self, field), (n,)))
            except SettingsError as exc:
                raise SettingsError(f"arm {self.name!r}: {field}: {exc}") from None
        for field in ("T_last_flange", "T_world_base"):
            object.__setattr__(self, field, _frozen(getattr(self, field), (4, 4)))
        if not np.all(self.q_min < self.q_max):
            raise SettingsError(f"arm {self.name!r}: q_min must be below q_max for every joint")
        if not np.all(self.qd_max > 0):
            raise SettingsError(f"arm {self.name!r}: qd_max must be positive")
        if not np.all((self.q_home >= self.q_min) & (self.q_home <= self.q_max)):
            raise SettingsError(f"arm {self.name!r}: q_home is outside the joint limits")
        if len(self.capsules) and (self.capsules.frame.min() < 0 or self.capsules.frame.max() > n):
            raise SettingsError(f"arm {self.name!r}: capsule frames must be in 0..{n}")

    @property
    def n_joints(self) -> int:
        """Number of joints ``n``."""
        return len(self.joint_names)

    @property
    def dh_convention(self) -> Literal["standard", "modified"]:
        """``"standard"`` (Rz Tz Tx Rx) or ``"modified"`` (Rx Tx Rz Tz, Craig's)."""
        return KINEMATICS[self.kinematics]

    def within_limits(self, q: np.ndarray, *, tol: float = 0.0) -> np.ndarray:
        """Whether joint vectors are within ``[q_min - tol, q_max + tol]``.

        Parameters
        ----------
        q : (..., n) float

        Returns
        -------
        (...) bool
        """
        q = np.asarray(q, dtype=float)
        return np.all((q >= self.q_min - tol) & (q <= self.q_max + tol), axis=-1)

    def __repr__(self) -> str:
        caps = len(self.capsules)
        return f"Arm({self.name!r}, {self.kinematics!r}, {self.n_joints} joints, {caps} capsules)"


def _pose(pos, yaw: float = 0.0) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = pos
    return T


def _tz(d: float) -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = d
    return T


_PI = np.pi

# --- UR5e ---------------------------------------------------------------------------
# DH table: Universal Robots, "DH parameters for calculations of kinematics and
# dynamics" (UR support article, UR5e row): d1 = 0.1625, a2 = -0.425, a3 = -0.3922,
# d4 = 0.1333, d5 = 0.0997, d6 = 0.0996, alpha = [pi/2, 0, 0, pi/2, -pi/2, 0]. The
# same numbers are in ros-industrial's ur_description (config/ur5e/default_kinematics).
# Limits: the UR5e data sheet (every joint +-360 deg, 180 deg/s), except the elbow,
# whose +-180 deg is the usual software limit (ur_description's joint_limits.yaml),
# since the real elbow cannot turn past its own upper arm; as TRAJECTORY_FORMAT's
# example.
#
# Capsules (name, DH frame, p0, p1, radius), measured once offline on the visual
# meshes of robosuite 1.5.2 (models/assets/robots/ur5e/obj_meshes, Universal Robots'
# meshes as in ur_description): the meshes were posed by that model's own chain at
# q = 0 (its base is DH frame 0 turned by pi about z; its link frames stay within
# 1 mm of the DH frames for any q) and sampled densely on their surfaces. Each segment
# was laid by hand along one part (a joint housing on its joint axis, a tube on its
# centre line); every sampled point went to its nearest segment, and each radius is
# the largest such distance rounded up to 5 mm, so the capsules enclose the meshes.
# Measured radii (m): base 0.0755, shoulder 0.0859, shoulder housing 0.0640, upper arm
# 0.0642, elbow housing 0.0642, elbow 0.0684, forearm 0.0669, wrist-1 housing 0.0518,
# wrist 1 0.0538, wrist-2 housing 0.0533, wrist 2 0.0526, wrist-3 housing 0.0542,
# flange 0.0434. The base capsule is fixed to the base, which stands on the table, so
# it reaches below z = 0.
_UR5E_CAPSULES = Capsules.from_rows(
    [
        ("base", 0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.099), 0.080),
        ("shoulder", 1, (0.0, 0.0, 0.0), (0.0, 0.0, 0.015), 0.090),
        ("shoulder_housing", 2, (0.425, 0.0, 0.100), (0.425, 0.0, 0.185), 0.065),
        ("upper_arm", 2, (0.425, 0.0, 0.138), (0.0, 0.0, 0.138), 0.065),
        ("elbow_housing", 2, (0.0, 0.0, 0.085), (0.0, 0.0, 0.180), 0.065),
        ("elbow", 3, (0.3922, 0.0, -0.005), (0.3922, 0.0, 0.025), 0.070),
        ("forearm", 3, (0.3922, 0.0, 0.007), (0.0, 0.0, 0.007), 0.070),
        ("wrist_1_housing", 3, (0.0, 0.0, -0.015), (0.0, 0.0, 0.025), 0.055),
        ("wrist_1", 4, (0.0, -0.035, 0.0), (0.0, 0.0, 0.0), 0.055),
        ("wrist_2_housing", 4, (0.0, 0.0, -0.020), (0.0, 0.0, 0.015), 0.055),
        ("wrist_2", 5, (0.0, 0.0, 0.0), (0.0, 0.010, 0.0), 0.055),
        ("wrist_3_housing", 5, (0.0, 0.0, -0.020), (0.0, 0.0, 0.015), 0.055),
        ("flange", 6, (0.0, 0.0, -0.030), (0.0, 0.0, -0.010), 0.045),
    ]
)

UR5E = Arm(
    name="ur5e",
    kinematics="ur-dh",
    dh_a=np.array([0.0, -0.425, -0.3922, 0.0, 0.0, 0.0]),
    dh_d=np.array([0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996]),
    dh_alpha=np.array([_PI / 2, 0.0, 0.0, _PI / 2, -_PI / 2, 0.0]),
    dh_theta_offset=np.zeros(6),
    T_last_flange=np.eye(4),
    joint_names=("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"),
    q_min=np.array([-2 * _PI, -2 * _PI, -_PI, -2 * _PI, -2 * _PI, -2 * _PI]),
    q_max=np.array([2 * _PI, 2 * _PI, _PI, 2 * _PI, 2 * _PI, 2 * _PI]),
    qd_max=np.full(6, _PI),
    # Shoulder turned to the table (the zero pose points along -x of the base), upper arm
    # up, forearm level, flange 0.49 m up pointing down.
    q_home=np.array([_PI, -_PI / 2, _PI / 2, -_PI / 2, -_PI / 2, 0.0]),
    # TRAJECTORY_FORMAT's example: 0.45 m behind the workspace origin, yaw 0.
    T_world_base=_pose([-0.45, 0.0, 0.0]),
    capsules=_UR5E_CAPSULES,
)

# --- Franka Emika Panda ----------------------------------------------------------------
# DH table: the modified-DH table Franka publishes in the Franka Control Interface
# documentation (robot and interface specifications), flange frame 8 at d = 0.107 on
# frame 7; it agrees exactly with franka_description's URDF chain (tested). Limits:
# the joint position and velocity limits of the same documentation (also in
# franka_description, panda_arm.xacro).
#
# Capsules, measured as the UR5e's on the visual meshes of robosuite 1.5.2
# (models/assets/robots/panda/obj_meshes, Franka's meshes from franka_description),
# whose link frames are exactly the modified DH frames 0..7 (checked for random q).
# Measured radii (m): link0 0.1177, link1 0.0766, joint-2 housing 0.0766, link2 0.0771,
# joint-3 housing 0.0767, link3 0.0750, joint-4 housing 0.0724, link4 0.0724, joint-5
# housing 0.0771, link5 0.0622, forearm strut 0.0615, joint-6 housing 0.0572, link6
# 0.0682, joint-7 housing 0.0683, link7 0.0772 (link3 is rounded to 0.080, not 0.075,
# to keep a margin). Franka's own coarse self-collision capsules (franka_description,
# panda_arm.xacro, radii 0.04-0.06 m) are smaller: they serve the robot's internal
# self-collision check, and 47-85 % of each link's surface points lie outside its own
# capsules. The link0 capsule is fixed to the base, which stands on the table, so it
# reaches below z = 0.
_PANDA_CAPSULES = Capsules.from_rows(
    [
        ("link0", 0, (-0.090, 0.0, 0.070), (0.0, 0.0, 0.070), 0.120),
        ("link1", 1, (0.0, 0.0, -0.140), (0.0, 0.0, -0.020), 0.080),
        ("joint2_housing", 1, (0.0, -0.070, 0.0), (0.0, 0.0, 0.0), 0.080),
        ("link2", 2, (0.0, -0.140, 0.0), (0.0, -0.020, 0.0), 0.080),
        ("joint3_housing", 2, (0.0, 0.0, 0.0), (0.0, 0.0, 0.070), 0.080),
        ("link3", 3, (0.0, 0.0, -0.070), (0.0, 0.0, -0.020), 0.080),
        ("joint4_housing", 3, (0.0825, 0.0, 0.0), (0.0825, 0.056, 0.0), 0.075),
        ("link4", 4, (0.0, 0.0, 0.0), (0.0, 0.0, 0.056), 0.075),
        ("joint5_housing", 4, (-0.0825, 0.0, 0.0), (-0.0825, 0.070, 0.0), 0.080),
        ("link5", 5, (0.0, 0.0, -0.230), (0.0, 0.0, -0.160), 0.065),
        ("forearm_strut", 5, (0.0, 0.080, -0.180), (0.0, 0.080, -0.060), 0.065),
        ("joint6_housing", 5, (0.0, 0.030, 0.0), (0.0, 0.080, 0.0), 0.060),
        ("link6", 6, (0.0, 0.0, 0.0), (0.0, 0.0, 0.010), 0.070),
        ("joint7_housing", 6, (0.088, 0.0, 0.0), (0.088, 0.030, 0.0), 0.070),
        ("link7", 7, (0.010, 0.010, 0.070), (0.010, 0.010, 0.090), 0.080),
    ]
)

PANDA = Arm(
    name="panda",
    kinematics="panda-dh",
    dh_a=np.array([0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088]),
    dh_d=np.array([0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0]),
    dh_alpha=np.array([0.0, -_PI / 2, _PI / 2, _PI / 2, -_PI / 2, _PI / 2, _PI / 2]),
    dh_theta_offset=np.zeros(7),
    T_last_flange=_tz(0.107),
    joint_names=tuple(f"panda_joint{i}" for i in range(1, 8)),
    q_min=np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]),
    q_max=np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]),
    qd_max=np.array([2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100]),
    # franka_ros's "ready" pose (move_to_start): flange 0.59 m up, pointing down.
    q_home=np.array([0.0, -_PI / 4, 0.0, -3 * _PI / 4, 0.0, _PI / 2, _PI / 4]),
    # 0.5 m behind the workspace origin, facing it: gripper-down poses at z = 0-0.3 m
    # over +-0.2 m around the origin put the flange 0.3-0.7 m in front of the base and
    # 0.16-0.46 m up, the middle of the Panda's workspace (tested).
    T_world_base=_pose([-0.5, 0.0, 0.0]),
    capsules=_PANDA_CAPSULES,
)

#: The built-in arms by name.
ARMS: types.MappingProxyType[str, Arm] = types.MappingProxyType({a.name: a for a in (UR5E, PANDA)})


def arm(name: str) -> Arm:
    """The built-in arm called ``name`` (``"ur5e"``, ``"panda"``; case-insensitive).

    Raises
    ------
    SettingsError
        For an unknown name; the message lists the known names and the closest one.
    """
    key = str(name).strip().lower()
    if key in ARMS:
        return ARMS[key]
    close = difflib.get_close_matches(key, list(ARMS), n=1, cutoff=0.4)
    hint = f"; did you mean {close[0]!r}?" if close else "."
    raise SettingsError(f"unknown arm {name!r}{hint} Known arms: {', '.join(ARMS)}")
