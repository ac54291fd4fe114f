"""`check` and `simulate`: the checker and the physics replay on plan files."""

from __future__ import annotations

import json
import sys
import zlib
from pathlib import Path

import numpy as np

from .options import EXIT_FAILED, EXIT_INPUT, EXIT_OK, arm_options, positive
from .progress import Bar, ItemBar, say
from .robot_commands import check_trajectory_file, is_trajectory_file, plan_trajectory


def _plan_files(target: Path) -> list[Path]:
    return sorted(target.glob("*.json")) if target.is_dir() else [target]


def cmd_check(args) -> int:
    from ..judges.check import check_plan
    from ..plans.planfile import Plan, PlanError, load_plan_mesh

    target = Path(args.plan)
    files = _plan_files(target)
    if not files:
        print(f"error: no plan files in {target}", file=sys.stderr)
        return EXIT_INPUT
    meshes: dict = {}
    worst = EXIT_OK
    summary = {"plans": 0, "valid": 0, "invalid": 0, "unreadable": 0, "not_solved": 0}
    bar = ItemBar(len(files), "checking", "plan", enabled=not args.json)
    for k, f in enumerate(files):
        bar.update(k)
        if f.suffix.lower() == ".csv":
            summary["unreadable"] += 1
            worst = EXIT_INPUT
            why = (
                "a .csv trajectory is the flat table for a driver, without the arm, base and plan it "
                "was made for: check the .json trajectory (pivotplan export PLAN --out traj.json)"
            )
            say(
                json.dumps({"plan": str(f), "status": "unreadable", "reason": why})
                if args.json
                else f"{f}: {why}"
            )
            continue
        if is_trajectory_file(f):
            outcome, code = check_trajectory_file(args, f)
            summary[outcome] += 1
            worst = max(worst, code)
            continue
        try:
            plan = Plan.load(f)
            V, F = load_plan_mesh(plan, meshes) if plan.solved else (None, None)
        except PlanError as exc:
            summary["unreadable"] += 1
            worst = EXIT_INPUT
            out: dict[str, object] = {"plan": str(f), "status": "unreadable", "reason": str(exc)}
            say(json.dumps(out) if args.json else f"{f}: cannot check: {exc}")
            continue
        summary["plans"] += 1
        if not plan.solved:
            summary["not_solved"] += 1
            out = {"plan": str(f), "valid": None, "status": plan.status.value}
            say(json.dumps(out) if args.json else f"{f}: {plan.status.value} (nothing to check)")
            continue
        assert V is not None and F is not None  # loaded for every solved plan
        report = check_plan(plan, V, F)
        summary["valid" if report.ok else "invalid"] += 1
        if not report.ok:
            worst = max(worst, EXIT_FAILED)
        if args.json:
            say(
                json.dumps(
                    {
                        "plan": str(f),
                        "valid": report.ok,
                        "waypoints": report.checked_waypoints,
                        "violations": [v.to_dict() for v in report.violations],
                    }
                )
            )
        else:
            say(f"{f}: {'valid' if report.ok else 'INVALID'} ({report.checked_waypoints} waypoints)")
            for v in report.violations[: args.max_violations]:
                where = "plan" if v.waypoint is None else f"waypoint {v.waypoint}"
                say(f"  {where}: {v.rule}: {v.message}")
            extra = len(report.violations) - args.max_violations
            if extra > 0:
                say(f"  ... and {extra} more")
    bar.close()
    if len(files) > 1:
        say(
            json.dumps({"summary": summary})
            if args.json
            else f"{summary['valid']} valid, {summary['invalid']} invalid, {summary['not_solved']} not "
            f"solved, {summary['unreadable']} unreadable, of {len(files)} files"
        )
    return worst


def cmd_simulate(args) -> int:
    from ..execute.timing import MotionSpeeds
    from ..plans.planfile import Plan, PlanError, load_plan_mesh

    try:
        from ..judges.replay import SimSettings
    except ImportError as exc:
        print(
            f"error: the physics replay needs MuJoCo ({exc}); "
            "install the extra: pip install 'pivotplan[sim]'",
            file=sys.stderr,
        )
        return EXIT_INPUT
    settings = SimSettings(
        rotation_speed_deg=args.rotation_speed_deg,
        translation_speed_sizes=args.translation_speed,
        timestep=args.timestep,
        contact_timeconst=max(0.004, 4 * args.timestep),
    )
    files = _plan_files(Path(args.plan))
    refused = _simulate_refusal(args, files)
    if refused:
        print(f"error: {refused}", file=sys.stderr)
        return EXIT_INPUT
    meshes: dict = {}
    worst = EXIT_OK
    summary = {"plans": 0, "succeeded": 0, "failed": 0, "unreadable": 0, "not_solved": 0}
    bar = ItemBar(len(files), "replaying", "plan", enabled=not args.json)
    for k, f in enumerate(files):
        bar.update(k)
        try:
            plan = Plan.load(f)
            if not plan.solved or not plan.waypoints:
                summary["not_solved"] += 1
                out = {"plan": str(f), "status": plan.status.value}
                say(json.dumps(out) if args.json else f"{f}: {plan.status.value} (nothing to simulate)")
                continue
            V, F = load_plan_mesh(plan, meshes)
            traj = None
            if args.robot:
                speeds = MotionSpeeds(args.rotation_speed_deg, args.translation_speed)
                traj = plan_trajectory(
                    f, plan, V, F, robot=args.robot, base=args.robot_base, gripper=args.gripper, speeds=speeds
                )
            if isinstance(traj, str):  # the arm cannot follow the plan: a failed replay
                summary["plans"] += 1
                summary["failed"] += 1
                worst = max(worst, EXIT_FAILED)
                failed = {"plan": str(f), "success": False, "reasons": [traj], "robot": args.robot}
                say(json.dumps(failed) if args.json else f"{f}: FAILED: {traj}")
                continue
            report, world = _replay(args, f, plan, V, F, settings, traj)
        except PlanError as exc:
            summary["unreadable"] += 1
            worst = EXIT_INPUT
            out = {"plan": str(f), "status": "unreadable", "reason": str(exc)}
            say(json.dumps(out) if args.json else f"{f}: cannot simulate: {exc}")
            continue
        summary["plans"] += 1
        summary["succeeded" if report.success else "failed"] += 1
        if not report.success:
            worst = max(worst, EXIT_FAILED)
        if args.json:
            say(json.dumps({"plan": str(f), **report.to_dict(per_waypoint=not args.summary_only)}))
        else:
            _print_replay(f, report, world, settings, args.video)
    bar.close()
    if len(files) > 1:
        say(
            json.dumps({"summary": summary})
            if args.json
            else f"{summary['succeeded']} succeeded, {summary['failed']} failed, {summary['not_solved']} not "
            f"solved, {summary['unreadable']} unreadable, of {len(files)} files"
        )
    return worst


def _simulate_refusal(args, files: list[Path]) -> str | None:
    """What is wrong with the command's files and --video, or None."""
    if not files:
        return f"no plan files in {args.plan}"
    if args.video and len(files) > 1:
        return "--video takes one plan file, not a folder"
    if args.video and Path(args.video).suffix.lower() not in (".mp4", ".gif"):
        return f"--video {args.video}: the file must end in .mp4 or .gif"
    if not args.robot and (args.robot_base is not None or args.gripper):
        return "--robot-base and --gripper say where the arm stands and what it holds: give --robot too"
    return None


def _replay(args, f: Path, plan, V, F, settings, traj=None):
    """The replay's report and the perturbed world it ran in (None: the plan's own).

    With a trajectory (``--robot``) the plan is replayed as the arm executes it.
    """
    from ..judges.replay import Perturbation, simulate_plan, simulate_trajectory

    world = None
    if args.perturb:
        rng = np.random.default_rng([args.seed, zlib.crc32(f.name.encode())])
        world = Perturbation.sample(plan, rng)
    if args.video:
        from ..show.replay_video import simulate_plan_video, simulate_trajectory_video

        bar = Bar(sys.stderr.isatty())
        try:
            if traj is not None:
                report = simulate_trajectory_video(
                    plan,
                    traj,
                    V,
                    F,
                    args.video,
                    settings,
                    perturbation=world,
                    progress=bar,
                    max_frames=args.max_frames,
                )
            else:
                report = simulate_plan_video(
                    plan,
                    V,
                    F,
                    args.video,
                    settings,
                    perturbation=world,
                    progress=bar,
                    max_frames=args.max_frames,
                )
        finally:
            bar.close()
        return report, world
    if traj is not None:
        return simulate_trajectory(plan, traj, V, F, settings, perturbation=world), world
    return simulate_plan(plan, V, F, settings, perturbation=world), world


def _print_replay(f: Path, report, world, settings, video: str | None) -> None:
    """The replay's verdict in words."""
    verdict = "SUCCEEDED" if report.success else "FAILED"
    say(
        f"{f}: {verdict} in simulation: final orientation error "
        f"{report.final_orientation_error_deg:.2f} deg, "
        f"largest {report.max_orientation_error_deg:.2f} deg, final position error "
        f"{report.final_position_error / report.size:.2%} of the object size"
    )
    for reason in report.reasons:
        say(f"  {reason}")
    if world is not None:
        c = np.round(np.asarray(world.com_offset) * 1000, 2).tolist()
        mu = "the plan's" if world.friction is None else f"{world.friction:.3f}"
        say(
            f"  perturbed world: friction {mu}, centre of mass off by {c} mm, hand "
            f"{world.height_offset * 1000:+.2f} mm, grasps {world.grasp_offset * 1000:.2f} mm off"
        )
    say(
        f"  {len(report.waypoints)} waypoints, {report.sim_time_s:.1f} s simulated "
        f"in {report.wall_time_s:.1f} s; "
        f"mass {report.mass:.3g} kg from the {report.mass_source}"
    )
    say(
        f"  thresholds: final error <= {settings.final_error_deg} deg and <= "
        f"{settings.final_position_error_sizes:.0%} of the size; topple > {settings.topple_deg} deg; "
        f"lift > {settings.lift_tol_sizes:.0%}, slide > {settings.slide_tol_sizes:.0%} of the size"
    )
    if report.arm is not None:
        a = report.arm
        touch = (
            f"touched the object for {a.contact_steps * settings.timestep:.2f} s (the {a.contact_link}, "
            f"{a.contact_depth * 1000:.1f} mm deep)"
            if a.contact_steps
            else "never touched the object"
        )
        say(
            f"  arm: the {a.robot} followed {a.samples:,} trajectory samples; lowest link {a.lowest_link} "
            f"{a.lowest_z * 1000:.1f} mm above the table; {touch}; the hand's compliance "
            f"{a.max_compliance * 1000:.2f} mm"
        )
    if video:
        say(f"  video: {video}")


def add_check(sub) -> None:
    """The ``check`` command's options."""
    p = sub.add_parser(
        "check",
        help="check plan files against the contract on the original mesh (and robot trajectories)",
    )
    p.add_argument("plan", help="a plan or trajectory file, or a folder of them")
    p.add_argument(
        "--plan",
        dest="trajectory_plan",
        default=None,
        help="for a trajectory: its plan file (default: the one it names, beside it)",
    )
    p.add_argument("--json", action="store_true", help="one JSON line per plan")
    p.add_argument("--max-violations", type=int, default=10, help="violations listed per plan")
    p.set_defaults(func=cmd_check)


def add_simulate(sub) -> None:
    """The ``simulate`` command's options."""
    p = sub.add_parser("simulate", help="replay plan files in MuJoCo physics (needs the sim extra)")
    p.add_argument("plan", help="a plan file, or a folder of them")
    p.add_argument(
        "--video",
        help="write an offscreen animation of one plan: .mp4 (recommended) or .gif (capped at 400x300)",
    )
    p.add_argument(
        "--max-frames",
        type=int,
        default=450,
        help="at most this many video frames, evenly spaced in simulated time (default 450)",
    )
    p.add_argument("--json", action="store_true", help="one JSON line per plan")
    p.add_argument("--summary-only", action="store_true", help="with --json: leave out the per-waypoint list")
    p.add_argument(
        "--rotation-speed-deg", type=positive, default=20.0, help="gripper/object rotation speed (20 deg/s)"
    )
    p.add_argument(
        "--translation-speed", type=positive, default=0.1, help="translation speed, object sizes/s (0.1)"
    )
    p.add_argument("--timestep", type=positive, default=0.001, help="integration step, seconds (0.001)")
    p.add_argument(
        "--perturb",
        action="store_true",
        help="replay in a world drawn within the plan's stated uncertainties (friction in its range, "
        "centre of mass within com_margin, hand height within height_error, grasps off by "
        "grasp_margin), seeded by --seed",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of --perturb (default 0)")
    arm_options(
        p,
        robot_help="replay the plan as this arm executes it (ur5e or panda): the trajectory `pivotplan "
        "export` makes, the arm's links in the physics (above the table, off the object)",
    )
    p.set_defaults(func=cmd_simulate)
