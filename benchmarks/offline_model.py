"""Offline model benchmark: the paper's Algorithm 2 on the Dex-Net meshes, one core.

For each mesh: faces, convex hull vertices before and after simplification, the
exact Hausdorff distance (and its bound), stable placements, grasps, the time to
load and clean the mesh, to compute the collision-free angle table and to build the
whole model (the table included), the model's size on disk and the time to load it
back from the cache. Prints a Markdown table.

    python benchmarks/offline_model.py [--objects DIR] [--no-normalize] [--names a,b] [--repeat N]

The meshes are read from $PIVOTPLAN_OBJECTS/dexnet (default ../shared/objects). With
``--repeat N`` each model is built N times (no cache) and the times are medians; the
machine's other work makes single timings noisy. A first, untimed build of a small box
pays the one-time costs (imports, loading the compiled kernels) before the table.
"""

from __future__ import annotations

import os

# One core: pin the process and keep BLAS from spawning threads (before numpy loads).
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import pivotplan  # noqa: E402
from pivotplan.objects.catalogue import objects_root  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=Path, default=None, help="folder of meshes")
    parser.add_argument("--names", default=None, help="comma-separated subset")
    parser.add_argument("--no-normalize", action="store_true", help="keep millimetres")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=1, help="builds per object (medians)")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

    folder = args.objects or objects_root() / "dexnet"
    paths = sorted(folder.glob("*.stl"))
    if args.names:
        wanted = set(args.names.split(","))
        paths = [p for p in paths if p.stem in wanted]
    if not paths:
        raise SystemExit(f"no meshes in {folder}; set PIVOTPLAN_OBJECTS or pass --objects")

    _warm_up()
    header = (
        "| object | faces | watertight | hull verts | simplified | Hausdorff (% diag) | bound | "
        "placements | grasps | free angles | load+clean s | table s | build s | total s | cache MB | "
        "cache load ms |"
    )
    print(header)
    print("|" + "|".join("---" for _ in range(16)) + "|")
    totals, tables, builds = [], [], []
    with tempfile.TemporaryDirectory() as cache:
        for path in paths:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                # (total, table, build) seconds of each build; the last one fills the cache.
                runs = []
                for _ in range(args.repeat - 1):
                    t0 = time.perf_counter()
                    m = pivotplan.prepare(
                        path, units="mm", normalize=not args.no_normalize, seed=args.seed, cache=False
                    )
                    runs.append((time.perf_counter() - t0, m.timings["gripper angles"], m.build_seconds))
                t0 = time.perf_counter()
                report = pivotplan.prepare_with_report(
                    path,
                    units="mm",
                    normalize=not args.no_normalize,
                    seed=args.seed,
                    cache=cache,
                )
                m = report.model
                runs.append((time.perf_counter() - t0, m.timings["gripper angles"], m.build_seconds))
                total, table, build = (statistics.median(r[i] for r in runs) for i in range(3))
                t1 = time.perf_counter()
                again = pivotplan.prepare_with_report(
                    path, units="mm", normalize=not args.no_normalize, seed=args.seed, cache=cache
                )
                load_ms = (time.perf_counter() - t1) * 1000
            assert again.cached
            totals.append(total)
            tables.append(table)
            builds.append(build)
            d = m.mesh.diagonal
            print(
                f"| {path.stem} | {m.mesh.raw_faces} | "
                f"{'yes' if m.mesh.raw_watertight else 'no'} | "
                f"{len(m.hull.vertices)} | {len(m.hull.simplified_vertices)} | "
                f"{100 * m.hull.hausdorff / d:.3f} | {100 * m.hull.hausdorff_bound / d:.2f} | "
                f"{len(m.placements)} | {len(m.grasps)} | {m.collision_free.mean():.0%} | "
                f"{total - build:.2f} | {table:.2f} | {build:.2f} | {total:.2f} | "
                f"{report.cache_path.stat().st_size / 1e6:.2f} | {load_ms:.1f} |",
                flush=True,
            )
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    repeat = f", medians of {args.repeat} builds" if args.repeat > 1 else ""
    print(
        f"\n{len(totals)} objects, one core{repeat}: total {sum(totals):.1f} s, "
        f"mean {sum(totals) / len(totals):.2f} s, max {max(totals):.2f} s per object; "
        f"table mean {statistics.mean(tables):.2f} s, max {max(tables):.2f} s; "
        f"build mean {statistics.mean(builds):.2f} s, max {max(builds):.2f} s; peak memory {peak:.0f} MB"
    )


def _warm_up() -> None:
    """Build the model of a small box once: imports and compiled kernels load here, not
    in the first object's times."""
    import trimesh

    with tempfile.TemporaryDirectory() as folder, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        path = Path(folder) / "warm-up.stl"
        trimesh.creation.box(extents=(0.06, 0.04, 0.03)).export(path)
        pivotplan.prepare(path, cache=False)


if __name__ == "__main__":
    main()
