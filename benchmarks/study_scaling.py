"""Study scaling: one fixed part of the paper's study, serially, on the process pool and on
local Dask clusters of 1 and 2 workers, side by side; and what a 100-core cluster would take.

The part: ``--objects`` (4 Dex-Net objects at 1 m by default) x ``--tilts`` x ``--n``
problems, both planners, every solved plan checked, no replays (``sim_per_batch=0``). The
models are built once into a temporary cache first (not timed). Each run's rows are
compared with the serial run's (all columns but the measured ``planning_ms``).

For each way it prints the fastest of ``--repeat`` wall times of the study (a process
pool's start included, as ``bench`` pays it; a Dask cluster's start, with the kernels
loaded on every worker, is its own column), the speed-up over the serial run and whether
the rows are identical. Then the measured seconds of every batch (where it ran, on the
2-worker cluster), the scheduler's own cost per task (empty tasks through the same
cluster) and, from those, an estimate for 100 cores: the batches spread over 100
workers, longest first (at least their sum / 100 and at least the longest batch), plus
the scheduling cost of every task on one scheduler; and the same for the paper's whole
study (104 batches of 100 problems), each batch costed per problem like the measured ones.

    python benchmarks/study_scaling.py [--n 30] [--tilts 30,60] [--repeat 3]
        [--objects dexnet:mug,dexnet:bar_clamp,dexnet:part1,dexnet:endstop_holder]

The Dex-Net meshes are read from ``$PIVOTPLAN_OBJECTS/dexnet`` (default ``../shared/objects``).
The machine's other work makes these wall times noisy: run it on an idle machine.
"""

from __future__ import annotations

import os

# One thread per process everywhere (this one too): the serial run is one core, as each worker is.
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import pivotplan  # noqa: E402
from pivotplan.planning.context import warm_up  # noqa: E402
from pivotplan.study.cluster import dask_executor  # noqa: E402
from pivotplan.study.run import StudySettings, run_study  # noqa: E402


def _untimed(rows) -> list[dict]:
    return [{k: v for k, v in r.as_dict().items() if k != "planning_ms"} for r in rows]


def _makespan(seconds: list[float], workers: int) -> float:
    """Seconds that tasks of these durations take on ``workers`` workers, longest first to
    the least loaded worker (at least max(sum / workers, longest))."""
    load = [0.0] * workers
    for s in sorted(seconds, reverse=True):
        load[load.index(min(load))] += s
    return max(load)


def _noop(i: int) -> int:
    return i


def _scheduling_cost(executor, tasks: int = 200) -> tuple[float, float]:
    """(seconds per task when many are in flight, seconds of one task's round trip)."""
    list(executor.map(_noop, range(10)))  # connections up
    t0 = time.perf_counter()
    futures = [executor.submit(_noop, i) for i in range(tasks)]
    for f in futures:
        f.result()
    per_task = (time.perf_counter() - t0) / tasks
    trips = []
    for i in range(20):
        t0 = time.perf_counter()
        executor.submit(_noop, i).result()
        trips.append(time.perf_counter() - t0)
    return per_task, statistics.median(trips)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", default="dexnet:mug,dexnet:bar_clamp,dexnet:part1,dexnet:endstop_holder")
    ap.add_argument("--tilts", default="30,60")
    ap.add_argument("--n", type=int, default=30, help="problems per object and tilt limit")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3, help="runs of each; the fastest is shown")
    args = ap.parse_args()
    specs = args.objects.split(",")
    settings = StudySettings(
        n=args.n, tilts=tuple(float(t) for t in args.tilts.split(",")), seed=args.seed, sim_per_batch=0
    )
    jobs = len(specs) * len(settings.tilts)
    print(
        f"{len(specs)} objects x {len(settings.tilts)} tilt limits x {args.n} problems: {jobs} batches, ",
        end="",
    )
    print(f"{jobs * args.n * 2} plans; {os.cpu_count()} cores")
    warm_up()
    with tempfile.TemporaryDirectory() as cache:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for spec in specs:
                pivotplan.prepare(spec, normalize=True, cache=cache)
        runs = []

        def best(label, start, run):
            """The fastest of ``--repeat`` runs: (label, wall, cluster start, result)."""
            tries = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                result = run()
                tries.append((time.perf_counter() - t0, result))
            wall, result = min(tries, key=lambda x: x[0])
            runs.append((label, wall, start, result))

        best("serial (this process)", None, lambda: run_study(specs, settings, cache=cache))
        best(
            "process pool, 2 (its start included)",
            None,
            lambda: run_study(specs, settings, workers=2, cache=cache),
        )
        timing = None
        for n in (1, 2):
            t0 = time.perf_counter()
            with dask_executor(workers=n) as dask:
                start = time.perf_counter() - t0
                best(
                    f"Dask local, {n} worker{'s' if n > 1 else ''}",
                    start,
                    lambda dask=dask, n=n: run_study(
                        specs, settings, executor=dask.executor, workers=n, cache=cache
                    ),
                )
                if n == 2:
                    timing = _scheduling_cost(dask.executor)
    base, serial = runs[0][1], runs[0][3]
    print()
    print("| run | study wall s | speed-up | cluster start s | rows identical to serial |")
    print("|---|---|---|---|---|")
    for name, wall, start, result in runs:
        same = "yes" if _untimed(result.rows) == _untimed(serial.rows) and not result.failed_batches else "NO"
        print(
            f"| {name} | {wall:.2f} | {base / wall:.2f}x | "
            f"{'' if start is None else f'{start:.1f}'} | {same} |"
        )
    seconds = sorted(runs[-1][3].batch_seconds.values())
    total, longest = sum(seconds), seconds[-1]
    print()
    print(
        f"per batch ({len(seconds)}, {args.n} problems each, on the 2-worker cluster): "
        f"min {seconds[0]:.2f} s, "
        f"median {statistics.median(seconds):.2f} s, max {longest:.2f} s, sum {total:.2f} s"
    )
    assert timing is not None
    per_task, trip = timing
    print(
        f"scheduling: {per_task * 1000:.2f} ms per task in flight, {trip * 1000:.2f} ms one task's round trip"
    )
    estimate = _makespan(seconds, 100) + per_task * len(seconds)
    print(
        f"100 cores, this part: max(sum / 100 = {total / 100:.2f} s, longest = {longest:.2f} s) + "
        f"{len(seconds)} x {per_task * 1000:.2f} ms = {estimate:.2f} s (+ the cluster's start), against "
        f"{base:.2f} s serially"
    )
    # The whole study: 13 objects x 8 tilt limits, 100 problems a batch; each batch taken to
    # cost what a measured one does per problem (the measured batches, cycled).
    full = [seconds[i % len(seconds)] / args.n * 100 for i in range(13 * 8)]
    span = _makespan(full, 100) + per_task * len(full)
    print(
        f"100 cores, the paper's whole study (104 batches of 100 problems, costed like these): "
        f"{sum(full):.0f} s of batches, sum / 100 = {sum(full) / 100:.1f} s; one batch per task on 100 "
        f"workers: {span:.1f} s (the longest batches decide it); serially about {sum(full):.0f} s"
    )


if __name__ == "__main__":
    main()
