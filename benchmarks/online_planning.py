"""Online planning benchmark: the current code against an earlier commit, same problems, one core.

For each Dex-Net object (normalised to a 1 m cube, as in the paper's study; ``--size
file`` keeps the size of the file) and tilt limit, problems are sampled as in Sec. V-A
(seeded) by the current code and written to problem files. Object by object, each code
tree then plans its problems with both planners in its own process, pinned to the same
core, a warm ``PlanningContext`` (one untimed problem first); the trees take turns going
first (a drift of the machine's speed falls on both alike). Prints, side by side, the
median, p95 and maximum planning time per problem (solved and infeasible alike), the
problems solved, and how many solved plans differ between the two trees.

    python benchmarks/online_planning.py [--n 20] [--tilts 10,20,40,60,80] [--names a,b]
        [--baseline REV | --no-baseline] [--size unit|file] [--planners pivoting,pick_and_place]

The baseline tree is ``git archive REV src`` of this repository, kept in
``~/.cache/pivotplan-bench/REV`` (its numba kernels compile once, there). The default
``REV`` is the last commit before the work of issue 15 (sub-millisecond planning).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

import numpy as np

BASELINE = "f863431"  # the commit before issue 15's work
REPO = Path(__file__).resolve().parents[1]


def _tree(rev: str) -> Path:
    """The ``src`` folder of commit ``rev``, extracted once into the user's cache."""
    full = subprocess.run(
        ["git", "-C", str(REPO), "rev-parse", "--verify", f"{rev}^{{commit}}"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    root = Path.home() / ".cache" / "pivotplan-bench" / full[:12]
    if not (root / "src" / "pivotplan" / "__init__.py").exists():
        blob = subprocess.run(
            ["git", "-C", str(REPO), "archive", full, "src"], check=True, capture_output=True
        )
        root.mkdir(parents=True, exist_ok=True)
        with tarfile.open(fileobj=BytesIO(blob.stdout)) as tar:
            tar.extractall(root, filter="data")
    return root / "src"


def _sample(args, out_dir: Path) -> list[dict]:
    """Problem files per object, sampled by the current code; the job's object list."""
    import warnings

    import pivotplan
    from pivotplan.objects.catalogue import objects_root
    from pivotplan.planning.sampling import sample_problems

    tilts = [float(t) for t in args.tilts.split(",")]
    names = sorted(p.stem for p in (objects_root() / "dexnet").glob("*.stl"))
    if args.names:
        names = [n for n in names if n in set(args.names.split(","))]
    if not names:
        raise SystemExit("no Dex-Net meshes found; set PIVOTPLAN_OBJECTS")
    items = []
    for name in names:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = pivotplan.prepare(f"dexnet:{name}", normalize=args.size == "unit")
        problems = []
        for t in tilts:
            rng = np.random.default_rng([args.seed, int(t)])
            try:
                problems += sample_problems(model, args.n, tilt_limit_deg=t, rng=rng, prefix=f"{name}-{t:g}-")
            except ValueError:
                pass  # no orientation admits a grasp at this tilt limit: nothing to plan
        if not problems:
            continue
        path = out_dir / f"{name}.jsonl"
        path.write_text("".join(json.dumps(p.to_dict()) + "\n" for p in problems))
        items.append({"object": f"dexnet:{name}", "normalize": args.size == "unit", "problems": str(path)})
    return items


def _run(src: Path, job: Path, out: Path, core: int) -> tuple[list[dict], dict]:
    env = {**os.environ, "PYTHONPATH": str(src)}
    worker = Path(__file__).with_name("_online_worker.py")
    cmd = [sys.executable, str(worker), str(job), str(out)]
    if hasattr(os, "sched_setaffinity"):
        cmd = ["taskset", "-c", str(core), *cmd]
    subprocess.run(cmd, check=True, env=env)
    with np.load(str(out) + ".npz") as poses:
        motions = {k: poses[k] for k in poses.files}
    return [json.loads(line) for line in out.read_text().splitlines()], motions


def _stats(rows: list[dict], key: str = "ms") -> str:
    ms = np.array([r[key] for r in rows])
    return f"{np.median(ms):.3f} | {np.percentile(ms, 95):.2f} | {ms.max():.1f}"


def _coverage(planners: list[str], rows: list[dict]) -> None:
    """Problems solved by tilt limit (the current code)."""
    tilts = sorted({r["tilt"] for r in rows})
    print("\n| tilt limit | problems | " + " | ".join(planners) + " |")
    print("|---|---|" + "---|" * len(planners))
    for t in tilts:
        cells = []
        for planner in planners:
            mine = [r for r in rows if r["planner"] == planner and r["tilt"] == t]
            ok = sum(r["status"] == "solved" for r in mine)
            cells.append(f"{ok} ({100.0 * ok / max(len(mine), 1):.0f}%)")
        n = sum(1 for r in rows if r["planner"] == planners[0] and r["tilt"] == t)
        print(f"| {t:g} | {n} | " + " | ".join(cells) + " |")


def _compare(planners: list[str], rows: dict, poses: dict) -> None:
    """How many statuses and solved plans differ between the two trees: a plan differs when
    its modes or grasps do, or a pose number by more than 1e-9 (metres, quaternion units)."""
    ra, rb = rows.values()
    pa, pb = poses.values()
    print(
        "\n| planner | status or reason changed | solved plans changed | of which more gripper rotation | "
        "largest pose difference of the others |"
    )
    print("|---|---|---|---|---|")
    for planner in planners:
        pairs = [(x, y) for x, y in zip(ra, rb, strict=True) if x["planner"] == planner]
        status = sum(x["status"] != y["status"] or x.get("reason") != y.get("reason") for x, y in pairs)
        both = [(x, y) for x, y in pairs if x["status"] == y["status"] == "solved"]
        changed, worse, largest = 0, 0, 0.0
        for x, y in both:
            key = f"{planner}|{x['object']}|{x['id']}"
            a, b = pa[key], pb[key]
            diff = float(np.abs(a - b).max()) if a.shape == b.shape else np.inf
            if x["motion"] != y["motion"] or diff > 1e-9:
                changed += 1
                worse += y["rotation"] > x["rotation"] + 1e-6
            else:
                largest = max(largest, diff)
        print(f"| {planner} | {status} | {changed} of {len(both)} | {worse} | {largest:.1e} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20, help="problems per object and tilt limit")
    parser.add_argument("--tilts", default="10,20,40,60,80")
    parser.add_argument("--names", default=None, help="comma-separated subset of objects")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--size", choices=("unit", "file"), default="unit")
    parser.add_argument("--planners", default="pivoting,pick_and_place")
    parser.add_argument("--baseline", default=BASELINE, help="commit to compare with (default %(default)s)")
    parser.add_argument("--no-baseline", action="store_true", help="time the current code only")
    args = parser.parse_args()
    core = sorted(os.sched_getaffinity(0))[0] if hasattr(os, "sched_getaffinity") else 0
    trees = {"current": REPO / "src"}
    if not args.no_baseline:
        trees = {f"baseline {args.baseline}": _tree(args.baseline), **trees}
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        items = _sample(args, Path(tmp))
        # One object at a time, the trees taking turns (ABBA: the first object baseline
        # first, the next current first, ...): this machine's speed drifts by tens of
        # percent within a minute, and a drift then falls on both trees alike.
        rows = {label: [] for label in trees}
        poses: dict = {label: {} for label in trees}
        for k, item in enumerate(items):
            job = Path(tmp) / f"job{k}.json"
            job.write_text(json.dumps({"objects": [item], "planners": args.planners.split(",")}))
            order = list(trees.items()) if k % 2 == 0 else list(trees.items())[::-1]
            for label, src in order:
                print(f"{item['object']}: the {label} code ({src})", file=sys.stderr, flush=True)
                r, m = _run(src, job, Path(tmp) / f"{k}-{len(poses[label])}-{label[:4]}.jsonl", core)
                rows[label] += r
                poses[label].update(m)
    n = len(next(iter(rows.values())))
    print(
        f"\n{n // len(args.planners.split(','))} problems per planner, {len(items)} objects "
        f"({'1 m cube' if args.size == 'unit' else 'file size'}), one core (cpu {core})\n"
    )
    print("| planner | code | solved | median ms | p95 ms | max ms | CPU median / p95 ms |")
    print("|---|---|---|---|---|---|---|")
    for planner in args.planners.split(","):
        for label, rs in rows.items():
            mine = [r for r in rs if r["planner"] == planner]
            ok = sum(r["status"] == "solved" for r in mine)
            cpu = np.array([r["cpu_ms"] for r in mine])
            print(
                f"| {planner} | {label} | {ok}/{len(mine)} | {_stats(mine)} | "
                f"{np.median(cpu):.3f} / {np.percentile(cpu, 95):.2f} |"
            )
    _coverage(args.planners.split(","), rows["current"])
    if len(rows) == 2:
        _compare(args.planners.split(","), rows, poses)
    print(f"\nwall time {time.perf_counter() - t_start:.0f} s")


if __name__ == "__main__":
    main()
