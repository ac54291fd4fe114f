"""`export`: a plan file made executable by a robot arm (TRAJECTORY_FORMAT.md)."""

from __future__ import annotations

import dataclasses
import hashlib
import os
import sys
from pathlib import Path

import numpy as np

from ..errors import SettingsError
from .options import EXIT_FAILED, EXIT_INPUT, EXIT_OK, arm_options, gripper_from_arg, positive
from .progress import warm_arm

#: The replay's pressing force while rolling, in object weights, and the density it assumes.
PRESS_WEIGHTS = 0.5
DENSITY = 1000.0


def plan_gripper(plan, name: str | None):
    """The gripper the plan was made with: ``--gripper``, checked against the plan's boxes."""
    from ..model.gripper import Gripper

    gripper = gripper_from_arg(name) if name else Gripper.default()
    for gid, g in plan.grasps.items():
        width = float(np.linalg.norm(np.subtract(g.p2, g.p1)))
        want = [b.to_json() for b in gripper.boxes(width)]
        have = list(g.gripper_boxes)
        same = len(want) == len(have) and all(
            np.allclose(w["center"], h["center"], atol=1e-6)
            and np.allclose(w["half_extents"], h["half_extents"], atol=1e-6)
            for w, h in zip(want, have, strict=True)
        )
        if not same:
            raise SettingsError(
                f"the plan's grasp {gid} was planned with another gripper than {name or 'default'}: give the "
                "gripper it was made with (--gripper robotiq-2f85, franka-hand, ... or its JSON file)"
            )
        break
    return gripper


def plan_trajectory(
    plan_path: Path,
    plan,
    V: np.ndarray,
    F: np.ndarray,
    *,
    robot: str | None,
    base: tuple[float, ...] | None = None,
    gripper: str | None = None,
    speeds=None,
    rate_hz: float | None = None,
    press_force: float | None = None,
    plan_file: str | None = None,
):
    """The trajectory of the arm executing a plan, as ``export`` and ``simulate --robot`` make it.

    The arm is ``robot`` (``--robot``), else the plan's (an arm-aware plan names it); the
    base ``base`` (``--robot-base``), else the plan's when it was planned for this arm,
    else the arm's own; the hand ``gripper`` (``--gripper``, checked against the plan's
    boxes). ``plan_file`` is how the trajectory names the plan (default its file name).
    ``V, F`` are the plan's mesh (its size scales the speeds, its weight the
    pressing force: half of it by default, as in the replay). Returns the
    :class:`~pivotplan.plans.trajectory.Trajectory`, or why the arm cannot follow the plan
    (a string); a missing or wrong arm or gripper raises SettingsError.
    """
    from ..execute.export import ExportError, ExportSettings, export_trajectory
    from ..planning.reach import base_pose
    from ..robots import arm as arm_named

    name = robot or plan.settings.get("robot")
    if not name:
        raise SettingsError(f"{plan_path} was planned without an arm: give --robot ur5e or --robot panda")
    arm = arm_named(name)
    warm_arm(arm.name)
    if base is None and plan.settings.get("robot") == arm.name and plan.settings.get("robot_base"):
        base = tuple(float(v) for v in plan.settings["robot_base"])
    hand = plan_gripper(plan, gripper)
    settings = ExportSettings(
        press_force=press_force if press_force is not None else PRESS_WEIGHTS * _mass(V, F) * 9.81
    )
    if speeds is not None:
        settings = dataclasses.replace(settings, speeds=speeds)
    if rate_hz is not None:
        settings = dataclasses.replace(settings, rate_hz=rate_hz)
    try:
        return export_trajectory(
            plan,
            arm,
            hand.flange_to_gripper(),
            object_size=float(np.linalg.norm(np.ptp(V, axis=0))),
            world_base=base_pose(base, arm.T_world_base),
            settings=settings,
            plan_file=plan_file or plan_path.name,
            plan_sha256=hashlib.sha256(plan_path.read_bytes()).hexdigest(),
            object_points=V,
        )
    except ExportError as exc:
        return f"the {arm.name} cannot follow the plan: {exc}"


def cmd_export(args) -> int:
    from ..execute.timing import MotionSpeeds
    from ..plans.planfile import Plan, load_plan_mesh

    out = Path(args.out)
    if out.suffix.lower() not in (".json", ".csv"):
        print(f"error: --out {args.out}: a trajectory is a .json file (or a .csv table)", file=sys.stderr)
        return EXIT_INPUT
    plan_path = Path(args.plan)
    plan = Plan.load(plan_path)
    if not plan.solved:
        print(f"error: {plan_path} is {plan.status.value}: there is no motion to export", file=sys.stderr)
        return EXIT_INPUT
    V, F = load_plan_mesh(plan)
    traj = plan_trajectory(
        plan_path,
        plan,
        V,
        F,
        robot=args.robot,
        base=args.robot_base,
        gripper=args.gripper,
        speeds=MotionSpeeds(args.rotation_speed_deg, args.translation_speed),
        rate_hz=args.rate,
        press_force=args.press_force,
        # The trajectory names its plan relative to itself, so that `check` finds it.
        plan_file=os.path.relpath(plan_path.resolve(), out.resolve().parent),
    )
    if isinstance(traj, str):
        print(f"{plan_path}: {traj}", file=sys.stderr)
        return EXIT_FAILED
    path = traj.save(out)
    reached = int(np.count_nonzero(traj.waypoint >= 0))
    what = f"{len(traj):,} samples at {traj.rate_hz:g} Hz ({traj.duration:.1f} s) for the {traj.robot.name}"
    hint = f"; check it with `pivotplan check {path}`" if out.suffix.lower() == ".json" else ""
    print(f"{path}: {what}, {reached} waypoints{hint}")
    return EXIT_OK


def _mass(V: np.ndarray, F: np.ndarray) -> float:
    """kg of the object as a uniform solid of water's density (its convex hull if it is open)."""
    import trimesh

    mesh = trimesh.Trimesh(V, F, process=True)
    volume = float(mesh.volume) if mesh.is_volume and mesh.volume > 0 else float(mesh.convex_hull.volume)
    return DENSITY * volume


def add_export(sub) -> None:
    """The ``export`` command's options."""
    p = sub.add_parser("export", help="a robot arm's timed joint trajectory of a plan (TRAJECTORY_FORMAT.md)")
    p.add_argument("plan", help="a solved plan file")
    arm_options(p, robot_help="the arm: ur5e or panda (default: the plan's, if it names one)")
    p.add_argument("--rate", type=positive, default=125.0, help="samples per second (default 125)")
    p.add_argument(
        "--press-force",
        type=positive,
        default=None,
        help="newtons pressed down while rolling (default half the object's weight, as the replay)",
    )
    p.add_argument(
        "--rotation-speed-deg", type=positive, default=20.0, help="rotation speed (default 20 deg/s)"
    )
    p.add_argument(
        "--translation-speed",
        type=positive,
        default=0.1,
        help="translation speed, object sizes/s (default 0.1)",
    )
    p.add_argument(
        "--out", required=True, help="the trajectory: .json (the contract) or .csv (the same samples)"
    )
    p.set_defaults(func=cmd_export)


def is_trajectory_file(path: Path) -> bool:
    """Whether a JSON file is a trajectory (its ``schema``), without reading it all twice."""
    try:
        with open(path, "rb") as f:
            head = f.read(200)
    except OSError:
        return False
    return b'"pivotplan.trajectory/' in head


def check_trajectory_file(args, path: Path) -> tuple[str, int]:
    """Check one trajectory file against its plan: the outcome and the exit code it asks for."""
    import json as _json

    from ..judges.trajectory import check_trajectory
    from ..plans.planfile import Plan, PlanError
    from ..plans.trajectory import Trajectory, TrajectoryError
    from .progress import say

    try:
        traj = Trajectory.load(path)
        plan_path = Path(traj.plan_file)
        if not plan_path.is_absolute():
            plan_path = path.parent / plan_path
        if getattr(args, "trajectory_plan", None):
            plan_path = Path(args.trajectory_plan)
        plan = Plan.load(plan_path)
        digest = hashlib.sha256(plan_path.read_bytes()).hexdigest()
    except (TrajectoryError, PlanError, OSError) as exc:
        say(
            _json.dumps({"trajectory": str(path), "status": "unreadable", "reason": str(exc)})
            if args.json
            else f"{path}: cannot check: {exc}"
        )
        return "unreadable", EXIT_INPUT
    report = check_trajectory(traj, plan, plan_sha256=digest)
    if args.json:
        say(
            _json.dumps(
                {
                    "trajectory": str(path),
                    "valid": report.ok,
                    "samples": report.checked_samples,
                    "violations": [v.to_dict() for v in report.violations],
                }
            )
        )
    else:
        verdict = "valid" if report.ok else "INVALID"
        say(f"{path}: {verdict} trajectory ({report.checked_samples:,} samples, {traj.robot.name})")
        for v in report.violations[: args.max_violations]:
            where = (
                "file"
                if v.sample is None
                else f"sample {v.sample}" + (f" (waypoint {v.waypoint})" if v.waypoint is not None else "")
            )
            more = f" (and {v.count - 1} more samples)" if v.count > 1 else ""
            say(f"  {where}: {v.rule}: {v.message}{more}")
    return ("valid" if report.ok else "invalid"), (EXIT_OK if report.ok else EXIT_FAILED)
