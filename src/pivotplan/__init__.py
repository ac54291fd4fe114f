"""pivotplan: any-pose reorientation planning with pivoting (Hou, Jia, Mason, ICRA 2018).

The offline half, ``prepare``, turns a mesh into an :class:`ObjectModel`: convex and
simplified hulls, stable placements, antipodal grasps, collision-free gripper angles
and the regrasp graph.
"""

from .api import ModelWarning, PrepareReport, prepare, prepare_with_report
from .errors import (
    CacheError,
    MeshError,
    ModelError,
    ObjectNotFoundError,
    PivotplanError,
    SettingsError,
    UnitsError,
)
from .grasps import GraspSet, GraspSettings
from .gripper import Box, Gripper
from .mesh import MeshSettings, ObjectMesh
from .model import ModelSettings, ObjectModel, build_model
from .placements import Placement

__version__ = "0.1.0"

__all__ = [
    "Box",
    "CacheError",
    "GraspSet",
    "GraspSettings",
    "Gripper",
    "MeshError",
    "MeshSettings",
    "ModelError",
    "ModelSettings",
    "ModelWarning",
    "ObjectMesh",
    "ObjectModel",
    "ObjectNotFoundError",
    "PivotplanError",
    "Placement",
    "PrepareReport",
    "SettingsError",
    "UnitsError",
    "build_model",
    "prepare",
    "prepare_with_report",
]
