"""Plan-file benchmark: the time ``Plan.save`` and ``Plan.load`` take per solved plan, on one core.

The solved plans of ``check_speed.py`` (the same objects, problems and seeds, both
planners) are each written to a temporary folder and read back ``--repeat`` times; the
median of each plan's times counts. Every plan read back must give the same waypoints
(modes, grasps, and poses to the file's 1e-9), stats and status as the plan written,
and the same file when written again; the table says how many did not. Last, a fresh
Python process reads one plan file, and says how long that took (the interpreter's
start included) and whether it imported numba, fcl or trimesh (it should not).

    python benchmarks/plan_files.py [--n 10] [--tilts 40,60] [--repeat 5] [--objects ...]
"""

from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from check_speed import _solved_plans, arguments  # noqa: E402  (this folder's checker benchmark)
from pivotplan import Plan  # noqa: E402

_FRESH = """
import sys, time
t0 = time.perf_counter()
from pivotplan import Plan
p = Plan.load(sys.argv[1])
ms = (time.perf_counter() - t0) * 1e3
heavy = sorted(m for m in ("numba", "fcl", "trimesh", "scipy") if m in sys.modules)
print(f"{ms:.0f} {len(p.waypoints)} {','.join(heavy) or '-'}")
"""


def _poses(p: Plan) -> tuple[list[str], np.ndarray]:
    """Modes and grasps, and the poses ``(n, 14)`` of a plan's waypoints."""
    wps = p.waypoints
    text = [f"{w.mode}:{w.grasp}" for w in wps]
    rows = [[*w.object_pos, *w.object_quat_wxyz, *w.gripper_pos, *w.gripper_quat_wxyz] for w in wps]
    return text, np.array(rows, dtype=float).reshape(-1, 14)


def _same(a: Plan, b: Plan) -> bool:
    """Whether plan ``b`` (read back) says what ``a`` (written) says: its waypoints, and
    every other field as its JSON dict."""
    (ta, pa), (tb, pb) = _poses(a), _poses(b)
    return (
        ta == tb
        and pa.shape == pb.shape
        and bool(np.all(np.abs(pa - pb) <= 1e-9))
        and a.to_dict(waypoints=False) == b.to_dict(waypoints=False)
    )


def _time_plan(p: Plan, path: Path, repeat: int) -> tuple[float, float, int, bool]:
    """Median save and load milliseconds of plan ``p``, its file's bytes, and whether the
    plan read back matches it (and writes the same file)."""
    save, load = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        p.save(path)
        save.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        back = Plan.load(path)
        load.append(time.perf_counter() - t0)
    text = path.read_bytes()
    back.save(path)
    ok = _same(p, back) and path.read_bytes() == text
    return 1e3 * float(np.median(save)), 1e3 * float(np.median(load)), len(text), ok


def main() -> None:
    args, tilts = arguments(__doc__.splitlines()[0], "writes and reads of each plan")
    t_start = time.perf_counter()
    print(
        "| object | size | plans | waypoints (median) | save median / p95 ms | load median / p95 ms "
        "| KB (median) | differ |"
    )
    print("|---|---|---|---|---|---|---|---|")
    every: list[tuple[float, float, int, bool]] = []
    n_wp: list[int] = []
    last: Plan | None = None
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "plan.json"
        for item in args.objects.split(","):
            name, _, size = item.partition("=")
            found = _solved_plans(name, size or "unit", args.n, tilts)
            if found is None or not found[1]:
                continue
            rows = [_time_plan(p, path, args.repeat) for p in found[1]]
            wps = [len(p.waypoints) for p in found[1]]
            every += rows
            n_wp += wps
            last = found[1][0]
            print(_row(name, size or "unit", rows, wps), flush=True)
        if every and last is not None:
            print(_row("all", "", every, n_wp))
            last.save(path)
            t0 = time.perf_counter()
            out = subprocess.run(
                [sys.executable, "-c", _FRESH, str(path)], capture_output=True, text=True, check=True
            ).stdout.split()
            wall = 1e3 * (time.perf_counter() - t0)
            print(
                f"\na fresh process imports pivotplan and reads a {out[1]}-waypoint plan in {out[0]} ms "
                f"({wall:.0f} ms with Python's start and exit); heavy modules it imported: {out[2]}"
            )
    print(f"one core, {args.repeat} writes and reads a plan, wall time {time.perf_counter() - t_start:.0f} s")


def _row(name: str, size: str, rows: list, wps: list[int]) -> str:
    save, load, nbytes, ok = (np.array(c) for c in zip(*rows, strict=True))
    return (
        f"| {name} | {size} | {len(rows)} | {np.median(wps):.0f} | "
        f"{np.median(save):.2f} / {np.percentile(save, 95):.2f} | "
        f"{np.median(load):.2f} / {np.percentile(load, 95):.2f} | {np.median(nbytes) / 1024:.0f} | "
        f"{int((~ok.astype(bool)).sum())} |"
    )


if __name__ == "__main__":
    main()
