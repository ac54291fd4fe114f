"""`problems` and `plan`: sample problems and answer them with plan files."""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._files import write_atomic
from .._text import count
from ..errors import SettingsError
from .model_commands import load_model
from .options import (
    EXIT_FAILED,
    EXIT_INPUT,
    EXIT_OK,
    object_options,
    planner_settings,
    planning_options,
    robot_options,
    tilt_deg,
)
from .progress import ItemBar, say, warm_arm, warm_planner

if TYPE_CHECKING:
    from ..plans.planfile import Plan
    from ..plans.problem import Problem, ProblemError


def cmd_problems(args) -> int:
    from ..planning.sampling import sample_problems
    from ..plans.problem import ProblemError

    if args.n < 1:
        raise SettingsError("--n must be at least 1")
    report = load_model(args, progress=True)
    arm = None
    if args.robot is not None:
        from ..planning.planner import PlannerSettings, PlanningContext

        warm_arm(args.robot)

        arm = PlanningContext(
            report.model, PlannerSettings(robot=args.robot, robot_base=args.robot_base)
        ).reach
    try:
        problems = sample_problems(
            report.model,
            args.n,
            tilt_limit_deg=args.tilt_limit_deg,
            rng=np.random.default_rng(args.seed),
            arm=arm,
        )
    except ValueError as exc:
        raise ProblemError(str(exc)) from None
    text = "".join(json.dumps(p.to_dict()) + "\n" for p in problems)
    if args.out == "-":
        sys.stdout.write(text)
        return EXIT_OK
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, text)
    print(f"wrote {len(problems)} problems to {out}", file=sys.stderr)
    return EXIT_OK


def cmd_plan(args) -> int:
    from ..planning.planner import PlanningContext, plan
    from ..plans.planfile import PlanStatus
    from ..plans.problem import ProblemError

    sources = [args.problems is not None, args.problem is not None, args.random]
    if sum(sources) != 1:
        raise SettingsError("give exactly one of --problems FILE, --problem JSON or --random")
    report = load_model(args, progress=not args.json)
    model = report.model
    settings = planner_settings(args)
    warm_planner()
    warm_arm(settings.robot)
    ctx = PlanningContext(model, settings)
    problems = _given_problems(args, model, ctx)
    out_dir = Path(args.out_dir) if args.out_dir else None
    errors = unsolved = 0
    single = len(problems) == 1
    bar = ItemBar(len(problems), "planning", "problem", enabled=not args.json and not single)
    for k, prob in enumerate(problems):
        bar.update(k)
        if isinstance(prob, ProblemError):
            errors += 1
            _report_bad_problem(args, model, settings, out_dir, k, prob)
            continue
        result = plan(model, prob, args.planner, context=ctx)
        path = result.save(out_dir / f"{_safe(prob.id)}.json") if out_dir else None
        if result.status is PlanStatus.ERROR:
            errors += 1
        elif result.status is not PlanStatus.SOLVED:
            unsolved += 1
        _report_result(args, prob, result, path, single)
    bar.close()
    # 0: every problem solved; 1: some answered infeasible (with the reason); 2: bad input.
    return EXIT_INPUT if errors else EXIT_FAILED if unsolved else EXIT_OK


def _given_problems(args, model, ctx) -> Sequence[Problem | ProblemError]:
    """The problems of ``--problems``, ``--problem`` or ``--random`` (a ProblemError for each
    bad one); ``--random`` draws ends that the context's arm reaches, if it has one."""
    from ..planning.sampling import sample_problems
    from ..plans.problem import ProblemError, load_problems, problem_from_dict

    problems: Sequence[Problem | ProblemError]
    if args.problems is not None:
        problems = load_problems(args.problems)
    elif args.problem is not None:
        try:
            data = json.loads(args.problem)
        except json.JSONDecodeError as exc:
            raise ProblemError(f"--problem is not valid JSON ({exc.msg})") from None
        try:
            problems = [problem_from_dict(data, default_id="inline")]
        except ProblemError as exc:
            problems = [exc]
    else:
        try:
            problems = sample_problems(
                model,
                1,
                tilt_limit_deg=args.tilt_limit_deg,
                rng=np.random.default_rng(args.seed),
                prefix=f"random-{args.seed}-",
                arm=ctx.reach,
            )
        except ValueError as exc:
            raise ProblemError(str(exc)) from None
    return problems


def _report_bad_problem(args, model, settings, out_dir: Path | None, k: int, prob: ProblemError) -> None:
    """None: prints the error line of unreadable problem ``k`` (and writes its error plan with --out-dir)."""
    pid = f"problem-{k + 1}"
    line = {
        "id": pid,
        "status": "error",
        "reason": str(prob),
        "planning_ms": 0.0,
        "grasp_changes": 0,
        "breaking_contacts": 0,
    }
    if out_dir:
        _error_plan(model, args.planner, settings, str(prob)).save(out_dir / f"{pid}.json")
    say(json.dumps(line) if args.json else f"{pid}: error: {prob}")


def _report_result(args, prob: Problem, result: Plan, path: Path | None, single: bool) -> None:
    """None: prints a plan's outcome: a JSON line, the narration of a single plan, or a summary line."""
    from ..plans.narrate import describe_plan

    s = result.stats
    if args.json:
        line = {
            "id": prob.id,
            "status": result.status.value,
            "planning_ms": s["planning_ms"],
            "grasp_changes": s["grasp_changes"],
            "breaking_contacts": s["breaking_contacts"],
        }
        if result.reason:
            line["reason"] = result.reason
        if path:
            line["plan"] = str(path)
        say(json.dumps(line))
    elif single:
        say(
            f"problem {prob.id}: {result.status.value} ({args.planner}, tilt limit "
            f"{result.settings['tilt_limit_deg']:g} deg)"
        )
        say("\n".join(describe_plan(result)))
        if path:
            say(f"plan written to {path}")
    else:
        extra = f" - {result.reason}" if result.reason else ""
        say(
            f"{prob.id}: {result.status.value} in {s['planning_ms']:.1f} ms, "
            f"{count(s['grasp_changes'], 'grasp change')}{extra}"
        )


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name) or "problem"


def _error_plan(model, planner, settings, reason):
    from ..plans.planfile import Plan, PlanStatus

    return Plan(
        planner=planner,
        status=PlanStatus.ERROR,
        reason=reason,
        problem={},
        object={
            "mesh": model.mesh_path,
            "mesh_sha256": model.mesh_sha256,
            "mesh_to_object": model.mesh.mesh_to_object.tolist(),
            "com": model.mesh.com.tolist(),
            "hull_hausdorff": model.hull.hausdorff,
        },
        settings={
            "tilt_limit_deg": settings.tilt_limit_deg,
            "friction_table": settings.friction_table,
        },
        stats={
            "planning_ms": 0.0,
            "grasp_changes": 0,
            "breaking_contacts": 0,
            "gripper_rotation_deg": 0.0,
            "gripper_translation": 0.0,
        },
    )


def add_problems(sub) -> None:
    """The ``problems`` command's options."""
    p = sub.add_parser("problems", help="sample reorientation problems as the paper's study does")
    object_options(p)
    p.add_argument("--n", type=int, default=100, help="number of problems (default 100)")
    p.add_argument("--tilt-limit-deg", type=tilt_deg, default=40.0, help="tilt limit (default 40)")
    p.add_argument("--seed", type=int, default=0, help="seed of the problem sampler (default 0)")
    p.add_argument("--out", default="-", help="output JSON Lines file ('-', the default: standard output)")
    robot_options(
        p, robot_help="draw only ends this arm reaches from its base: ur5e or panda (default: none)"
    )
    p.set_defaults(func=cmd_problems)


def add_plan(sub) -> None:
    """The ``plan`` command's options."""
    p = sub.add_parser("plan", help="plan reorientations and write plan files")
    object_options(p)
    src = p.add_argument_group("problems (one of)")
    src.add_argument("--problems", help="problem file (JSON or JSON Lines)")
    src.add_argument("--problem", help="one problem as inline JSON")
    src.add_argument("--random", action="store_true", help="sample one problem, seeded by --seed")
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of --random's problem (default 0); its plan is random-SEED-0000.json",
    )
    p.add_argument(
        "--planner",
        choices=["pivoting", "pick_and_place"],
        default="pivoting",
        help="pivoting (the paper's) or the pick-and-place baseline",
    )
    p.add_argument("--out-dir", help="folder for the plan files (one per problem)")
    p.add_argument("--json", action="store_true", help="one JSON line per problem")
    planning_options(p)
    p.set_defaults(func=cmd_plan)


def add_warm(sub) -> None:
    """The ``warm`` command: compile the kernels now, not at the first plan."""
    p = sub.add_parser(
        "warm",
        help="compile the planner's kernels now (once per install: set-up scripts, images, cluster workers)",
    )
    p.add_argument(
        "--robot",
        default=None,
        help="also the path tracker of this arm (the Panda's is compiled; the UR's is closed form)",
    )
    p.set_defaults(func=cmd_warm)


def cmd_warm(args) -> int:
    """Load or compile every planning kernel (and an arm's tracker), and say how long it took."""
    import time

    t0 = time.perf_counter()
    warm_planner()
    warm_arm(args.robot)
    seconds = time.perf_counter() - t0
    say(f"kernels ready in {seconds:.1f} s (compiled once into numba's cache; later runs load them)")
    return 0
