"""`bench`: the paper's simulation study on a process pool, with tables and plots."""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import SettingsError
from .options import EXIT_INPUT, EXIT_OK, dask_options, open_dask, planner_settings, planning_options
from .progress import warm_planner

QUICK_OBJECTS = ("dexnet:mug", "dexnet:bar_clamp", "dexnet:part1")


def _bench_objects(args) -> list[str]:
    from ..objects.catalogue import MESH_SUFFIXES, objects_root

    specs: list[str] = []
    for item in args.objects:
        path = Path(item)
        if path.is_dir():
            found = sorted(str(p) for p in path.iterdir() if p.suffix.lower() in MESH_SUFFIXES)
            if not found:
                raise SettingsError(f"no mesh files ({', '.join(MESH_SUFFIXES)}) in the folder {path}")
            specs += found
        else:
            specs.append(item)
    if not specs:
        if args.quick:
            return list(QUICK_OBJECTS)
        names = sorted(p.stem for p in (objects_root() / "dexnet").glob("*.stl"))
        if not names:
            raise SettingsError(
                f"no Dex-Net meshes in {objects_root() / 'dexnet'}; set PIVOTPLAN_OBJECTS or name objects"
            )
        specs = [f"dexnet:{n}" for n in names]
    return specs[:3] if args.quick else specs


def cmd_bench(args) -> int:
    import contextlib

    from tqdm import tqdm

    from ..model.cache import default_cache_dir
    from ..objects.catalogue import resolve_object
    from ..study.journal import JOURNAL_NAME, StudyJournal, study_fingerprint
    from ..study.run import object_label, run_study, summarize

    if args.workers is not None and args.workers < 1:
        raise SettingsError(f"--workers {args.workers}: give at least 1 process (default: all cores)")
    # Absolute paths: the workers (other processes, other machines) read the same files.
    specs = [s if s.startswith(("dexnet:", "ycb:")) else str(Path(s).resolve()) for s in _bench_objects(args)]
    settings = _study_settings(args)
    labels = [object_label(s) for s in specs]
    if len(set(labels)) != len(labels):
        raise SettingsError("two objects have the same file name; rename one so their rows can be told apart")
    cache = Path(args.cache).expanduser().resolve() if args.cache else default_cache_dir().resolve()
    out_dir = Path(args.out_dir)
    t0 = time.perf_counter()
    cluster = open_dask(args, workers=args.workers) if args.dask else None  # said now if Dask is missing
    # The kernels first, here: the workers then load them from numba's cache instead of each
    # compiling them; then the models (on Dask, built on the workers), into the cache they read.
    warm_planner()
    with contextlib.ExitStack() as stack:
        dask = stack.enter_context(cluster) if cluster is not None else None
        _prepare_models(args, specs, settings, cache, dask)
        # Opened once the objects are known good: a mistyped object does not replace a journal.
        meshes = {s: resolve_object(s).sha256 for s in specs}  # a mesh edited in place: another study
        fingerprint = study_fingerprint(specs, settings, meshes)
        journal = stack.enter_context(StudyJournal(out_dir / JOURNAL_NAME, fingerprint, resume=args.resume))
        if args.resume:
            total = len(specs) * len(settings.tilts)
            print(
                f"resuming: {len(journal.finished)} of {total} batches are in {journal.path}; "
                f"running the other {total - len(journal.finished)}",
                file=sys.stderr,
            )
        if dask is not None:
            print(f"running on {dask.where}", file=sys.stderr)
        bar = tqdm(
            total=len(specs) * len(settings.tilts), desc="batches", unit="batch", disable=args.no_progress
        )

        def progress(done: int, total: int) -> None:
            bar.n = done
            bar.refresh()

        workers = dask.workers if dask else args.workers or max(1, os.cpu_count() or 1)
        result = run_study(
            specs,
            settings,
            workers=workers,
            executor=dask.executor if dask else None,
            progress=progress,
            cache=cache,
            finished=journal.finished,
            on_batch=journal.record,
        )
        bar.close()
    wall = time.perf_counter() - t0
    summaries = summarize(result.rows)
    plots = _write_reports(args, settings, labels, result, summaries, out_dir, wall)
    _print_table(result, summaries, settings.tilts, wall, out_dir, plots)
    return _exit_status(result, summaries, out_dir)


def _prepare_models(args, specs: list[str], settings, cache: Path, dask) -> None:
    """Every object's model into the cache (on the cluster with ``--dask``); a refused one
    stops the study (SettingsError) before any batch runs."""
    from tqdm import tqdm

    from ..model.batch import prepare_many

    bar = tqdm(total=len(specs), desc="object models", unit="object", disable=args.no_progress)
    prepared = prepare_many(
        specs,
        executor=dask.executor if dask else None,
        on_result=lambda p, done, total: bar.update(),
        normalize=settings.normalize,
        units=settings.units,
        cache=cache,
    )
    bar.close()
    for p in prepared:
        for w in p.warnings:
            print(f"warning: {w}", file=sys.stderr)
    bad = [p for p in prepared if not p.ok]
    if bad:
        raise SettingsError(f"{bad[0].spec}: {bad[0].reason}")


def _study_settings(args):
    """The study's settings from the command line."""
    from ..study.run import StudySettings

    text = args.tilts or ("20,40,60" if args.quick else "10,20,30,40,50,60,70,80")
    try:
        tilts = tuple(float(t) for t in text.split(","))
    except ValueError:
        raise SettingsError(
            f"--tilts {text!r}: give tilt limits in degrees separated by commas, e.g. 20,40,60"
        ) from None
    return StudySettings(
        n=args.n if args.n is not None else (5 if args.quick else 100),
        tilts=tilts,
        seed=args.seed,
        sim_per_batch=args.sim_per_batch,
        normalize=not args.no_normalize,
        units=args.units,
        planner=planner_settings(args),
    )


def _write_reports(args, settings, labels, result, summaries, out_dir: Path, wall: float) -> list:
    """problems.csv, summary.md, summary.json, the plots and the failed plans; the plots written."""
    from ..study.report import (
        FAILED_DIR,
        write_csv,
        write_failures,
        write_json_summary,
        write_plots,
        write_summary,
    )

    assert settings.planner is not None  # planner_settings(args)
    meta = {
        "objects": labels,
        "problems_per_batch": settings.n,
        "tilts": list(settings.tilts),
        "seed": args.seed,
        "workers": result.workers,
        "wall_s": round(wall, 1),
        "sim_per_batch": args.sim_per_batch,
        # JSON has no infinity: an unbounded setting is null.
        "planner": {
            k: (None if isinstance(v, float) and not np.isfinite(v) else v)
            for k, v in dataclasses.asdict(settings.planner).items()
        },
        "failed_plans": len(result.failures),
    }
    header = (
        f"# pivotplan bench\n\n{len(labels)} objects ({', '.join(labels)}), {settings.n} problems per object "
        f"and tilt limit, seed {args.seed}; {wall:.0f} s on {result.workers} workers."
    )
    write_csv(result.rows, out_dir / "problems.csv")
    write_summary(summaries, out_dir / "summary.md", header=header, failed_dir=f"{FAILED_DIR}/")
    write_json_summary(summaries, out_dir / "summary.json", meta)
    # The paper's curves belong beside the paper's objects only: all 13 Dex-Net meshes at 1 m.
    plots = write_plots(
        summaries, out_dir, paper_reference=settings.normalize and not args.objects and not args.quick
    )
    write_failures(result.failures, out_dir / FAILED_DIR)  # also clears the plans an earlier run left there
    return plots


def _print_table(result, summaries, tilts, wall: float, out_dir: Path, plots) -> None:
    from ..study.report import FAILED_DIR

    print(f"{len(result.rows) // 2} problems x 2 planners in {wall:.0f} s on {result.workers} workers")
    print("tilt  pivoting  pick-and-place  (solved / problems; check passes; simulated ok)")
    for t in tilts:
        cells = []
        for planner in ("pivoting", "pick_and_place"):
            s = next((x for x in summaries if x.planner == planner and x.tilt_limit_deg == t), None)
            cells.append(
                f"{s.solved}/{s.problems} check {s.checked_ok}/{s.solved} sim {s.sim_ok}/{s.simulated}"
                if s
                else "-"
            )
        print(f"{t:4g}  {cells[0]:34s}  {cells[1]}")
    failures = result.failures
    print(
        f"results in {out_dir}/: problems.csv, summary.md, summary.json"
        + (", fig6a-d PNG" if plots else "")
        + (f", {FAILED_DIR}/ ({len(failures)} failed plans with their problems)" if failures else "")
    )
    if not plots:
        print("(no plots: matplotlib is not installed; pip install 'pivotplan[viz]')")


def _exit_status(result, summaries, out_dir: Path) -> int:
    """0, or 1 when a batch failed, a solved plan failed the checker or a replay failed (each said)."""
    from ..study.report import FAILED_DIR

    status = EXIT_OK
    for msg in result.failed_batches:
        print(f"error: batch {msg}", file=sys.stderr)
        status = 1
    if not result.rows:
        print("error: no problem could be posed for these objects and tilt limits", file=sys.stderr)
        return EXIT_INPUT

    def counted(key: str) -> str:
        total: dict[str, int] = {}
        for s in summaries:
            for k, v in getattr(s, key).items():
                total[k] = total.get(k, 0) + v
        return ", ".join(f"{v} x {k}" for k, v in sorted(total.items(), key=lambda kv: (-kv[1], kv[0])))

    bad = sum(s.solved - s.checked_ok for s in summaries)
    if bad:
        print(
            f"warning: {bad} solved plans failed the checker ({counted('check_rules')}); "
            "see check_rules in problems.csv",
            file=sys.stderr,
        )
        status = 1
    sim_bad = sum(s.simulated - s.sim_ok for s in summaries)
    if sim_bad:
        print(
            f"warning: {sim_bad} of {sum(s.simulated for s in summaries)} replayed plans failed in "
            f"simulation ({counted('sim_failures')}); see sim_reason in problems.csv",
            file=sys.stderr,
        )
        status = 1
    if result.failures:
        failed_dir = out_dir / FAILED_DIR
        print(
            f"warning: the {len(result.failures)} failed plans and their problems are in {failed_dir}/ "
            f"({failed_dir}/index.csv says what failed and why); rerun them with "
            f"`pivotplan check {failed_dir}` or `pivotplan simulate {failed_dir}`",
            file=sys.stderr,
        )
    return status


def add_bench(sub) -> None:
    """The ``bench`` command's options."""
    p = sub.add_parser("bench", help="the paper's simulation study (Fig. 6): both planners, tables and plots")
    p.add_argument("objects", nargs="*", help="objects or folders of meshes (default: the Dex-Net objects)")
    p.add_argument("--n", type=int, default=None, help="problems per object and tilt limit (default 100)")
    p.add_argument("--tilts", default=None, help="tilt limits, degrees (default 10,20,...,80)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="processes, at least 1 (default: all cores); with a bare --dask, the local cluster's workers",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the study's problems")
    p.add_argument("--sim-per-batch", type=int, default=1, help="plans per object, tilt and planner replayed")
    p.add_argument(
        "--quick", action="store_true", help="3 objects, 5 problems, tilts 20,40,60 (a smoke test)"
    )
    p.add_argument("--out-dir", default="results/bench", help="folder of the tables, plots and failed plans")
    p.add_argument("--units", choices=["mm", "cm", "m"], default=None, help="units of user mesh files")
    p.add_argument(
        "--no-normalize", action="store_true", help="keep the objects' own size (default 1 m cube)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the study whose journal is in --out-dir (journal.jsonl: every finished batch, "
        "written as it arrives): only the batches not in it run; refused if it is of other settings",
    )
    p.add_argument(
        "--cache",
        default=None,
        help="model cache folder the workers read and write (default $PIVOTPLAN_CACHE or the user cache)",
    )
    dask_options(
        p,
        models="the models are built on the workers into --cache (a shared folder on a cluster; a worker "
        "that cannot see it builds its own), and each worker loads the compiled kernels once",
    )
    planning_options(p, tilt=False)
    p.set_defaults(func=cmd_bench)
