"""The paper's simulation study (Sec. V-A, Fig. 6), on any set of objects.

For each object (normalised to a 1 m cube by default, as in the paper) and tilt limit,
``n`` problems are sampled as in Sec. V-A and solved by both planners on the same
problems. Every solved plan is checked (:func:`pivotplan.judges.check.check_plan`) and a seeded
sample of them is replayed in MuJoCo when the ``sim`` extra is installed.

The work is split into batches, one per object and tilt limit. A batch depends only on
its object, tilt limit and the study's seed (its random generator is seeded from all
three), so the results are the same whatever the number of worker processes and the
order in which batches run. This module does no file output; :mod:`pivotplan.study.report`
writes the CSV, the table, the plots and the failed plans (:func:`study_batch` returns
every solved plan that failed the checker or its replay, with its problem).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import time
import warnings
import zlib
from collections.abc import Callable, Mapping
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field

import numpy as np

from ..errors import PivotplanError
from .records import PAPER, PLANNERS, BatchResult, FailedPlan, StudyRow, StudySettings, Summary, summarize

__all__ = [
    "PAPER",
    "BatchResult",
    "FailedPlan",
    "StudyResult",
    "StudyRow",
    "StudySettings",
    "Summary",
    "run_batch",
    "run_study",
    "sim_failure_kind",
    "study_batch",
    "summarize",
]


def _batch_rng(seed: int, name: str, tilt: float) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(name.encode()), round(tilt * 1000)])


def object_label(spec: str) -> str:
    """Short name of an object argument: ``dexnet:mug`` -> ``mug``, a path -> its stem."""
    from pathlib import Path

    text = str(spec)
    if text.startswith(("dexnet:", "ycb:")):
        return text.split(":", 1)[1]
    return Path(text).stem


def _level(reason: str | None) -> str:
    """The planner level named in an infeasibility reason, for the CSV."""
    if not reason:
        return ""
    head = reason.split(":", 1)[0].strip().lower()
    return head[:60]


#: Kinds of replay failure, by how :mod:`pivotplan.judges.replay` words its verdict's reasons.
_SIM_KINDS = (
    ("the physics diverged", "diverged"),
    ("the object was lost", "lost"),
    ("final orientation error", "final orientation error"),
    ("final position error", "final position error"),
    ("toppled", "toppled"),
    ("lost the table", "lost the table"),
    ("slid", "slid"),
)
#: The kind of a replay that could not run at all (it raised).
REPLAY_ERROR = "replay error"


def sim_failure_kind(reason: str) -> str:
    """The kind of one replay failure reason (``toppled``, ``slid``, ...), for counting.

    A reason the replay words in a new way is kept, cut before its first number.
    """
    text = reason.strip()
    for prefix, kind in _SIM_KINDS:
        if text.lower().startswith(prefix):
            return kind
    head = text.split(":", 1)[0]
    for i, ch in enumerate(head):
        if ch.isdigit():
            head = head[:i]
            break
    return head.strip()[:60] or "unknown"


def _standalone(plan):
    """The plan with its mesh path made absolute (it is read from another folder)."""
    from pathlib import Path

    mesh = (plan.object or {}).get("mesh")
    if not mesh:
        return plan
    return dataclasses.replace(plan, object={**plan.object, "mesh": str(Path(mesh).resolve())})


@dataclass(frozen=True)
class StudyResult:
    """A whole study: every batch's rows and failed plans, in job order.

    Attributes
    ----------
    rows : list of StudyRow
        Sorted by (object, tilt limit) as given, pivoting first, then by problem.
    failures : list of FailedPlan
        Solved plans that failed the checker or their replay, in the same order.
    failed_batches : list of str
        Batches that raised, as ``"<object> at <tilt> deg: <why>"``.
    workers : int
        Processes the batches ran on (1: this process).
    wall_s : float
        Seconds the batches took.
    batch_seconds : dict of (str, float) to float
        Seconds each batch run here took where it ran, by object as given and tilt limit.
    resumed : int
        Batches taken from ``finished`` instead of being run.
    """

    rows: list
    failures: list
    failed_batches: list
    workers: int
    wall_s: float
    batch_seconds: dict = field(default_factory=dict)
    resumed: int = 0


#: ``batch(spec, tilt, settings, *, cache=None) -> BatchResult``: runs one batch.
BatchFunction = Callable[..., BatchResult]
#: ``on_batch(spec, tilt, result, seconds)``: a batch finished (for the journal).
BatchCallback = Callable[[str, float, BatchResult, float], None]


@dataclass(frozen=True)
class _Outcome:
    """What a batch's task sends back: its result, or why it has none, and its seconds."""

    result: BatchResult | None
    error: str | None
    seconds: float


def _run_one(batch: BatchFunction, spec: str, tilt: float, settings: StudySettings, cache) -> _Outcome:
    """One batch, where it runs. A PivotplanError (a bad object) is an answer, not a fault:
    returned, so that an executor's retries are left for faults (a worker that died)."""
    t0 = time.perf_counter()
    try:
        result = batch(spec, tilt, settings, cache=cache)
    except PivotplanError as exc:
        return _Outcome(None, str(exc), time.perf_counter() - t0)
    return _Outcome(result, None, time.perf_counter() - t0)


def run_study(
    specs: list[str],
    settings: StudySettings,
    *,
    workers: int = 1,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
    cache: str | os.PathLike | None = None,
    finished: Mapping[tuple[str, float], BatchResult] | None = None,
    on_batch: BatchCallback | None = None,
    batch: BatchFunction | None = None,
) -> StudyResult:
    """Run every batch (object x tilt limit) of a study and gather the rows in job order.

    Parameters
    ----------
    specs : list of str
        Objects (paths, ``dexnet:<name>``, ``ycb:<name>``); their models should be in the
        cache already (``prepare`` them first), or every batch builds its own.
    settings : StudySettings
    workers : int
        Without ``executor``: 1 runs the batches in this process, more on a process
        pool of that size (spawned, one thread each). With one: the workers it has (for
        the record).
    executor : concurrent.futures.Executor, optional
        Runs the batches instead (anything with ``submit`` returning
        ``concurrent.futures`` futures, e.g. a Dask client's ``get_executor()``).
    progress : callable, optional
        ``progress(done, total)`` after each batch (first with the ``finished`` ones).
    cache : path, optional
        The model cache folder the batches read (default: each worker's default); give an
        absolute path that the workers see.
    finished : mapping of (str, float) to BatchResult, optional
        Batches already done (a journal's), by object as given and tilt limit: not run
        again, their rows taken as they are.
    on_batch : callable, optional
        ``on_batch(spec, tilt, result, seconds)`` in this process as each batch arrives
        (not for ``finished`` ones nor for failed ones), e.g. to journal it.
    batch : callable, optional
        What runs one batch (default :func:`study_batch`); any picklable function of its
        signature (tests use one that kills its worker once).

    Returns
    -------
    StudyResult
        The same rows for any executor and number of workers: each batch is seeded
        from its object, tilt limit and the study's seed.
    """
    batch = batch or study_batch
    jobs = [(spec, float(t)) for spec in specs for t in settings.tilts]
    finished = finished or {}
    todo = [(spec, t) for spec, t in jobs if (str(spec), t) not in finished]
    rows: list[StudyRow] = []
    failures: list[FailedPlan] = []
    failed: list[str] = []
    seconds: dict[tuple[str, float], float] = {}
    t0 = time.perf_counter()
    for spec, t in jobs:
        old = finished.get((str(spec), t))
        if old is not None:
            rows += old.rows
            failures += old.failures
    count = len(jobs) - len(todo)
    if progress is not None and count:
        progress(count, len(jobs))

    def arrived(spec: str, t: float, outcome: _Outcome) -> None:
        nonlocal count
        if outcome.result is None:
            failed.append(f"{spec} at {t:g} deg: {outcome.error}")
        else:
            rows.extend(outcome.result.rows)
            failures.extend(outcome.result.failures)
            seconds[(str(spec), t)] = outcome.seconds
            if on_batch is not None:
                on_batch(str(spec), t, outcome.result, outcome.seconds)
        count += 1
        if progress is not None:
            progress(count, len(jobs))

    if executor is None and workers <= 1:
        for spec, t in todo:
            arrived(spec, t, _run_one(batch, spec, t, settings, cache))
    elif todo:
        with contextlib.ExitStack() as stack:
            if executor is None:
                executor = stack.enter_context(_process_pool(workers))
            futures = {
                executor.submit(_run_one, batch, spec, t, settings, cache): (spec, t) for spec, t in todo
            }
            for fut in as_completed(futures):
                spec, t = futures[fut]
                try:
                    outcome = fut.result()
                except Exception as exc:  # one bad batch must not lose the others
                    outcome = _Outcome(None, f"{type(exc).__name__}: {exc}", 0.0)
                arrived(spec, t, outcome)
    order = {(object_label(s), float(t)): i for i, (s, t) in enumerate(jobs)}
    rows.sort(key=lambda r: (order[(r.object, r.tilt_limit_deg)], r.planner != "pivoting", r.problem))
    failures.sort(key=lambda f: (order[(f.object, f.tilt_limit_deg)], f.planner != "pivoting", f.problem_id))
    wall = time.perf_counter() - t0
    return StudyResult(rows, failures, failed, max(1, workers), wall, seconds, len(jobs) - len(todo))


def _process_pool(workers: int) -> ProcessPoolExecutor:
    """A spawned process pool, one thread per process (the work is split by processes already)."""
    import multiprocessing

    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


def run_batch(spec: str, tilt: float, settings: StudySettings) -> list[StudyRow]:
    """The rows of :func:`study_batch` (the failed plans dropped)."""
    return study_batch(spec, tilt, settings).rows


def study_batch(
    spec: str, tilt: float, settings: StudySettings, *, cache: str | os.PathLike | None = None
) -> BatchResult:
    """Sample, plan, check (and replay) one object's problems at one tilt limit.

    Parameters
    ----------
    spec : str
        Object: a path, ``dexnet:<name>`` or ``ycb:<name>``.
    tilt : float
        Tilt limit, degrees.
    settings : StudySettings
    cache : path, optional
        Model cache folder (default :func:`pivotplan.model.cache.default_cache_dir`); a
        model not in it is built and stored there.

    Returns
    -------
    BatchResult
        ``rows``: two per problem (one per planner), in problem order. ``failures``:
        every solved plan that failed the checker or its replay, with its problem.
    """
    from ..model.prepare import prepare

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = prepare(spec, normalize=settings.normalize, units=settings.units, cache=cache)
    name = object_label(spec)
    problems, unsampled = _batch_problems(model, spec, name, tilt, settings)
    rows, solved, by_row = _planned_rows(model, problems, name, tilt, settings)
    for pid in unsampled:  # counted, never dropped: problems the study could not pose
        for planner in PLANNERS:
            rows.append(_unsampled_row(name, tilt, pid, planner))
    if settings.sim_per_batch > 0:
        _replay_sample(rows, solved, model, spec, tilt, settings)
    failures = []
    for i, (prob, p) in by_row.items():
        row = rows[i]
        if row.check_ok is False or row.sim_ok is False:
            failures.append(
                FailedPlan(
                    object=name,
                    tilt_limit_deg=float(tilt),
                    problem_id=prob.id,
                    planner=row.planner,
                    problem=prob.to_dict(),
                    plan=_standalone(p),
                    check_rules=row.check_rules if row.check_ok is False else "",
                    sim_reason=row.sim_reason if row.sim_ok is False else "",
                )
            )
    return BatchResult(rows, failures)


def _batch_problems(model, spec: str, name: str, tilt: float, settings: StudySettings):
    """The batch's problems (ids ``<object>-<tilt>-<k>``) and the ids that could not be sampled."""
    from ..planning.sampling import sample_problems

    # Seeded by the object's name (a collection name as given), not by how a path was typed.
    key = str(spec) if str(spec).startswith(("dexnet:", "ycb:")) else name
    rng = _batch_rng(settings.seed, key, tilt)
    problems, unsampled = [], []
    for n_i in range(settings.n):  # one at a time: the same draws as all at once
        pid = f"{name}-{tilt:g}-{n_i:04d}"
        try:
            (prob,) = sample_problems(model, 1, tilt_limit_deg=tilt, rng=rng, prefix=pid + "#")
        except ValueError:
            unsampled.append(pid)  # no orientation with a feasible grasp in 1000 draws
            continue
        # The id in the problem's own dict too: it is written into plans and problem files.
        raw = {**prob.raw, "id": pid} if prob.raw is not None else None
        problems.append(dataclasses.replace(prob, id=pid, raw=raw))
    return problems, unsampled


def _planned_rows(model, problems: list, name: str, tilt: float, settings: StudySettings):
    """Both planners on every problem, each solved plan checked.

    Returns the rows, the solved plans per planner as ``(row index, plan)``, and
    ``row index -> (problem, plan)`` of every solved plan.
    """
    from ..judges.check import check_plan
    from ..planning.planner import PlanningContext, plan

    V, F = model.mesh.vertices, model.mesh.faces
    rows: list[StudyRow] = []
    solved: dict[str, list] = {p: [] for p in PLANNERS}
    by_row: dict[int, tuple] = {}
    for planner in PLANNERS:
        ctx = PlanningContext(model, settings.planner)
        for prob in problems:
            t0 = time.perf_counter()
            p = plan(model, prob, planner, context=ctx)
            ms = (time.perf_counter() - t0) * 1000.0
            ok, rules = None, ""
            if p.solved:
                report = check_plan(p, V, F)
                ok, rules = report.ok, ";".join(sorted(report.by_rule()))
                solved[planner].append((len(rows), p))
                by_row[len(rows)] = (prob, p)
            rows.append(_plan_row(name, tilt, prob.id, planner, p, ms, ok, rules))
    return rows, solved, by_row


def _plan_row(name, tilt, pid, planner, p, ms: float, ok, rules: str) -> StudyRow:
    st = p.stats or {}
    return StudyRow(
        object=name,
        tilt_limit_deg=float(tilt),
        problem=pid,
        planner=planner,
        status=p.status.value,
        failed_level="" if p.solved else _level(p.reason),
        planning_ms=round(ms, 3),
        waypoints=len(p.waypoints),
        grasp_changes=int(st.get("grasp_changes", 0)) if p.solved else 0,
        breaking_contacts=int(st.get("breaking_contacts", 0)) if p.solved else 0,
        rotation_rad=round(math.radians(float(st.get("gripper_rotation_deg", 0.0))), 6) if p.solved else 0.0,
        translation_m=round(float(st.get("gripper_translation", 0.0)), 6) if p.solved else 0.0,
        check_ok=ok,
        check_rules=rules,
        sim_ok=None,
        sim_final_error_deg=None,
    )


def _unsampled_row(name: str, tilt: float, pid: str, planner: str) -> StudyRow:
    return StudyRow(
        name,
        float(tilt),
        pid,
        planner,
        "error",
        "sampling: no feasible start or goal state",
        0.0,
        0,
        0,
        0,
        0.0,
        0.0,
        None,
        "",
        None,
        None,
    )


def _replay_sample(rows: list, solved: dict, model, spec: str, tilt: float, settings: StudySettings) -> None:
    """Replay a seeded sample of each planner's solved plans in MuJoCo (if installed), into ``rows``."""
    try:
        from ..judges.replay import simulate_plan
    except ImportError:
        return
    V, F = model.mesh.vertices, model.mesh.faces
    pick = _batch_rng(settings.seed + 1, str(spec), tilt)
    for planner in PLANNERS:
        cands = solved[planner]
        if not cands:
            continue
        chosen = pick.choice(len(cands), size=min(settings.sim_per_batch, len(cands)), replace=False)
        for i in sorted(chosen):
            row_index, p = cands[i]
            try:
                r = simulate_plan(p, V, F)
            except PivotplanError as exc:  # the replay could not run: a failure, said so
                rows[row_index] = _replace(
                    rows[row_index],
                    sim_ok=False,
                    sim_reason=f"the replay could not run: {exc}"[:300],
                    sim_failure=REPLAY_ERROR,
                )
                continue
            reasons = [str(x) for x in r.reasons] if not r.success else []
            if not r.success and not reasons:
                reasons = ["the replay failed (no reason given)"]
            kinds = list(dict.fromkeys(sim_failure_kind(x) for x in reasons))
            rows[row_index] = _replace(
                rows[row_index],
                sim_ok=r.success,
                sim_final_error_deg=round(r.final_orientation_error_deg, 4),
                sim_reason=" | ".join(reasons),
                sim_failure=";".join(kinds),
            )


def _replace(row: StudyRow, **changes) -> StudyRow:
    from dataclasses import replace

    return replace(row, **changes)
