"""`render`, `diagram` and `view`: pictures of a plan."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from .options import EXIT_FAILED, EXIT_INPUT, EXIT_OK, arm_options, positive
from .progress import Bar


def cmd_render(args) -> int:
    from ..plans.planfile import Plan, load_plan_mesh

    if Path(args.out).suffix.lower() not in (".mp4", ".gif"):
        print(f"error: --out {args.out}: the file must end in .mp4 or .gif", file=sys.stderr)
        return EXIT_INPUT
    try:
        from ..show.render import render_plan
    except ImportError as exc:
        print(
            f"error: rendering needs MuJoCo ({exc}); install the extra: pip install 'pivotplan[sim]'",
            file=sys.stderr,
        )
        return EXIT_INPUT
    plan = Plan.load(args.plan)
    V, F = load_plan_mesh(plan)
    w, _, h = args.size.partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        print(f"error: --size {args.size}: give WIDTHxHEIGHT in pixels, e.g. 640x480", file=sys.stderr)
        return EXIT_INPUT
    t0 = time.perf_counter()
    traj = _arm_trajectory(args, plan, V, F)
    if isinstance(traj, int):
        return traj
    bar = Bar(sys.stderr.isatty())
    try:
        path = render_plan(
            plan,
            V,
            F,
            args.out,
            fps=args.fps,
            size=size,
            max_frames=args.max_frames,
            progress=bar,
            trajectory=traj,
        )
    finally:
        bar.close()
    print(f"{path}: {len(plan.waypoints)} waypoints rendered in {time.perf_counter() - t0:.1f} s")
    return EXIT_OK


def cmd_diagram(args) -> int:
    from ..plans.planfile import Plan, load_plan_mesh

    if Path(args.out).suffix.lower() != ".png":
        print(f"error: --out {args.out}: the diagram is a .png file", file=sys.stderr)
        return EXIT_INPUT
    try:
        import matplotlib  # noqa: F401

        from ..show.diagram import write_pivot_diagram
    except ImportError as exc:
        print(f"error: diagrams need matplotlib ({exc}); pip install 'pivotplan[viz]'", file=sys.stderr)
        return EXIT_INPUT
    plan = Plan.load(args.plan)
    if not plan.solved:
        print(f"error: {args.plan} is {plan.status.value}: nothing to draw", file=sys.stderr)
        return EXIT_INPUT
    k = args.waypoint
    if k is None:
        k = next((i for i, w in enumerate(plan.waypoints) if w.mode == "pivot"), 0)
    V, F = load_plan_mesh(plan)
    out = write_pivot_diagram(plan, V, k, args.out)
    print(f"{out}: the pivoting plane at waypoint {k} ({plan.waypoints[k].mode}), as in Fig. 3")
    from ..show.diagram import write_grid_diagram

    for i, _, _ in plan.held_segments():
        path = write_grid_diagram(
            plan, V, F, i, Path(args.out).with_name(f"{Path(args.out).stem}-grasp-{i}.png")
        )
        print(f"{path}: object and gripper angles of the grasp from waypoint {i}, as in Fig. 4")
    return EXIT_OK


def _arm_trajectory(args, plan, V, F):
    """The trajectory of ``--robot`` executing the plan (the arm drawn at each waypoint's
    joints, as `export` moves it), None without ``--robot``, or an exit code after saying
    why there is none."""
    if not args.robot:
        if args.robot_base is not None or args.gripper:
            print(
                "error: --robot-base and --gripper place and equip the arm: give --robot too", file=sys.stderr
            )
            return EXIT_INPUT
        return None
    from .robot_commands import plan_trajectory

    traj = plan_trajectory(
        Path(args.plan), plan, V, F, robot=args.robot, base=args.robot_base, gripper=args.gripper
    )
    if isinstance(traj, str):
        print(f"{args.plan}: {traj}", file=sys.stderr)
        return EXIT_FAILED
    return traj


def cmd_view(args) -> int:
    from ..plans.planfile import Plan, load_plan_mesh
    from ..show.viewer import write_viewer_html

    plan = Plan.load(args.plan)
    if not plan.solved:
        print(f"error: {args.plan} is {plan.status.value}: nothing to show", file=sys.stderr)
        return EXIT_INPUT
    out = Path(args.out) if args.out else Path(args.plan).with_suffix(".html")
    if out.suffix.lower() not in (".html", ".htm"):
        print(f"error: --out {out}: the viewer is an .html file", file=sys.stderr)
        return EXIT_INPUT
    V, F = load_plan_mesh(plan)
    traj = _arm_trajectory(args, plan, V, F)
    if isinstance(traj, int):
        return traj
    path = write_viewer_html(plan, V, F, out, trajectory=traj)
    print(f"{path}: open it in a browser (works offline; {path.stat().st_size / 1e6:.1f} MB)")
    if args.serve:
        import functools
        import http.server

        handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(path.parent))
        with http.server.ThreadingHTTPServer(("127.0.0.1", args.port), handler) as httpd:
            print(f"serving http://127.0.0.1:{httpd.server_address[1]}/{path.name} (Ctrl-C stops)")
            httpd.serve_forever()
    return EXIT_OK


def add_render(sub) -> None:
    """The ``render`` command's options."""
    p = sub.add_parser("render", help="an offscreen animation (.mp4 or .gif) of a plan as written")
    p.add_argument("plan", help="a plan file")
    p.add_argument(
        "--out", required=True, help="output .mp4 (recommended) or .gif (capped at 400x300 pixels)"
    )
    p.add_argument(
        "--max-frames",
        type=int,
        default=450,
        help="at most this many frames, evenly spaced in time (default 450: 22 s at 20 fps)",
    )
    p.add_argument("--fps", type=positive, default=20.0, help="frames per second of the video")
    p.add_argument("--size", default="640x480", help="WIDTHxHEIGHT in pixels")
    arm_options(p, robot_help="draw this arm (ur5e or panda) at each waypoint, as `export` moves it")
    p.set_defaults(func=cmd_render)


def add_diagram(sub) -> None:
    """The ``diagram`` command's options."""
    p = sub.add_parser(
        "diagram", help="the pivoting plane (Fig. 3) and each grasp's angle grid (Fig. 4) as PNGs"
    )
    p.add_argument("plan", help="a plan file")
    p.add_argument("--out", required=True, help="output .png")
    p.add_argument("--waypoint", type=int, default=None, help="waypoint index (default: the first pivot)")
    p.set_defaults(func=cmd_diagram)


def add_view(sub) -> None:
    """The ``view`` command's options."""
    p = sub.add_parser("view", help="an interactive 3D viewer of a plan: one offline HTML file")
    p.add_argument("plan", help="a plan file")
    p.add_argument("--out", help="output .html (default: next to the plan)")
    p.add_argument("--serve", action="store_true", help="also serve it on localhost")
    p.add_argument("--port", type=int, default=8000, help="port of the local web server with --serve")
    arm_options(p, robot_help="draw this arm (ur5e or panda) at each waypoint, as `export` moves it")
    p.set_defaults(func=cmd_view)
