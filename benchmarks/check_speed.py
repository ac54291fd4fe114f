"""Checker benchmark: the time ``check_plan`` takes per solved plan, warm, on one core.

For each object (Dex-Net meshes normalised to a 1 m cube and at the size of the file,
and YCB objects from the catalogue), problems are sampled (seeded by the object and the
tilt limit) and planned by both planners. Every solved plan is then checked
``--repeat`` times by the current checker, after one untimed check per object: that
first check pays the per-mesh set-up (FCL's hierarchy, the convex hull, the ray
tracer), which later checks of the same mesh reuse. Prints per object the solved plans,
their median number of waypoints, the first check's time, and the median and p95 over
the plans of each plan's median wall time and CPU time.

    python benchmarks/check_speed.py [--n 10] [--tilts 40,60] [--repeat 5]
        [--objects dexnet:mug=unit,dexnet:mug=file,ycb:025_mug=file]
"""

from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
import zlib  # noqa: E402

import numpy as np  # noqa: E402

import pivotplan  # noqa: E402
from pivotplan.judges.check import check_plan  # noqa: E402
from pivotplan.planning.planner import PlanningContext, plan  # noqa: E402
from pivotplan.planning.sampling import sample_problems  # noqa: E402

OBJECTS = (
    "dexnet:mug=unit,dexnet:mug=file,dexnet:bar_clamp=unit,dexnet:part3=unit,dexnet:vase_simplified=unit,"
    "dexnet:pipe_connector_simplified=file,ycb:025_mug=file,ycb:035_power_drill=file,ycb:003_cracker_box=file"
)


def _solved_plans(name: str, size: str, n: int, tilts: list[float]) -> tuple[object, list] | None:
    """The model and the solved plans of both planners, or None when the object is not there."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            model = pivotplan.prepare(name, normalize=size == "unit")
        except pivotplan.PivotplanError as exc:
            print(f"skipping {name} ({size}): {exc}", flush=True)
            return None
    context = PlanningContext(model)
    plans = []
    for tilt in tilts:
        rng = np.random.default_rng([zlib.crc32(name.encode()), int(tilt)])
        try:
            problems = sample_problems(model, n, tilt_limit_deg=tilt, rng=rng)
        except ValueError:
            continue  # no orientation admits a grasp at this tilt limit
        for problem in problems:
            for planner in ("pivoting", "pick_and_place"):
                p = plan(model, problem, planner, context=context)
                if p.solved:
                    plans.append(p)
    return model, plans


def _time(model, p, repeat: int) -> tuple[float, float]:
    """Median wall and CPU milliseconds of ``repeat`` checks of plan ``p``."""
    wall, cpu = [], []
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        report = check_plan(p, model)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    if not report.ok:
        print(f"note: a solved plan fails the check: {report}", flush=True)
    return 1e3 * float(np.median(wall)), 1e3 * float(np.median(cpu))


def arguments(description: str, repeat_help: str) -> tuple[argparse.Namespace, list[float]]:
    """The options of the benchmarks over these solved plans (this one and
    ``plan_files.py``), and the tilt limits; the process pinned to one core."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--n", type=int, default=10, help="problems per object and tilt limit")
    parser.add_argument("--tilts", default="40,60")
    parser.add_argument("--repeat", type=int, default=5, help=repeat_help)
    parser.add_argument(
        "--objects", default=OBJECTS, help="comma-separated NAME=unit|file (normalised to 1 m, or file size)"
    )
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    return args, [float(t) for t in args.tilts.split(",")]


def main() -> None:
    args, tilts = arguments(__doc__.splitlines()[0], "checks of each plan (their median counts)")
    t_start = time.perf_counter()
    print(
        "| object | size | plans | waypoints (median) | first check ms | median ms | p95 ms "
        "| CPU median / p95 ms |"
    )
    print("|---|---|---|---|---|---|---|---|")
    every_wall, every_cpu, every_n = [], [], []
    for item in args.objects.split(","):
        name, _, size = item.partition("=")
        found = _solved_plans(name, size or "unit", args.n, tilts)
        if found is None or not found[1]:
            continue
        model, plans = found
        t0 = time.perf_counter()
        check_plan(plans[0], model)
        first = 1e3 * (time.perf_counter() - t0)
        wall, cpu = np.array([_time(model, p, args.repeat) for p in plans]).T
        n_wp = [len(p.waypoints) for p in plans]
        every_wall += list(wall)
        every_cpu += list(cpu)
        every_n += n_wp
        print(
            f"| {name} | {size or 'unit'} | {len(plans)} | {np.median(n_wp):.0f} | {first:.0f} | "
            f"{np.median(wall):.2f} | {np.percentile(wall, 95):.2f} | "
            f"{np.median(cpu):.2f} / {np.percentile(cpu, 95):.2f} |",
            flush=True,
        )
    if every_wall:
        print(
            f"| all | | {len(every_wall)} | {np.median(every_n):.0f} | | {np.median(every_wall):.2f} | "
            f"{np.percentile(every_wall, 95):.2f} | "
            f"{np.median(every_cpu):.2f} / {np.percentile(every_cpu, 95):.2f} |"
        )
    print(f"\none core, {args.repeat} checks a plan, wall time {time.perf_counter() - t_start:.0f} s")


if __name__ == "__main__":
    main()
