"""An independent checker of plan files against PLAN_FORMAT.md and the paper.

It reads only the plan and the ORIGINAL object mesh, and re-derives every rule from the
contract: it shares no code with the planner beyond file I/O and basic geometry
(rotations, FCL collision, 2D polygons), so it can catch the planner's own mistakes.
Each violation names the waypoint, the rule and its size.

Rules (the ``rule`` of a :class:`Violation`, listed in :data:`RULES`, each a function of
:mod:`.rules` in :data:`RULE_CHECKS`): ``start``, ``end`` (the first and last
waypoints are the problem's states), ``step`` (at most ``step_deg`` between
waypoints), ``on-grasp``, ``tilt``, ``workspace``, ``table`` and ``object-collision``
(the gripper), ``contact`` (the object on the table), ``pivot-axis``,
``relative-pose``, ``free-still``, ``free-stable``, ``grasp-change``, ``pivot-stable``
(Theorem 1), ``no-slip`` (Theorem 2), ``stats``, ``format`` (missing or malformed
fields, non-finite numbers) and ``quaternion`` (see :mod:`.reading`). How closely each
must hold is a :class:`CheckTolerances`.

The rules are computed for all waypoints at once: :mod:`.reading` turns a plan into
arrays, :mod:`.contacts` finds the vertices on the table at every waypoint,
:mod:`.clearance` tests the gripper boxes against the mesh in windows of waypoints, and
:mod:`.mesh` keeps what they build from a mesh for the next plan of the same object.
"""

from .checker import check_plan
from .report import CheckReport, Violation
from .rules import RULE_CHECKS, RULES
from .tolerances import CheckTolerances

#: Largest accepted deviation of a quaternion's norm from 1 (the default tolerance).
QUAT_NORM_TOL = CheckTolerances().quat_norm

__all__ = [
    "QUAT_NORM_TOL",
    "RULES",
    "RULE_CHECKS",
    "CheckReport",
    "CheckTolerances",
    "Violation",
    "check_plan",
]
