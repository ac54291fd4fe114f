"""Object models of many objects at once, on any executor: ``prepare_many(specs) -> [PreparedObject]``.

Each object is one task (:func:`prepare_one`), built into (or found in) the model cache
where it runs. A model's cache file depends only on its key (mesh, settings, version), so a
batch on a process pool or a Dask cluster writes the same bytes as a serial run. An object
whose model is refused (no placement, no grasp, a bad file) is reported with the reason and
does not stop the others.
"""

from __future__ import annotations

import enum
import os
import time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import PivotplanError

__all__ = ["PrepareStatus", "PreparedObject", "prepare_many", "prepare_one"]


class PrepareStatus(enum.StrEnum):
    """What became of one object of a batch."""

    BUILT = "built"  #: its model was built and stored in the cache
    CACHED = "cached"  #: a valid model was in the cache already
    REFUSED = "refused"  #: the object cannot be modelled (the reason says why)
    ERROR = "error"  #: its task failed (a worker died every time it ran, a bug)


@dataclass(frozen=True)
class PreparedObject:
    """One object of :func:`prepare_many`.

    Attributes
    ----------
    spec : str
        The object as given.
    status : PrepareStatus
    reason : str
        Why it was refused, or what failed; empty otherwise.
    cache_path : str or None
        Its cache file (built or cached).
    placements, grasps : int
        Counts of the model (0 when refused).
    seconds : float
        Seconds its task took where it ran (loading or building).
    warnings : tuple of str
        The warnings of its mesh repair and checks.
    """

    spec: str
    status: PrepareStatus
    reason: str = ""
    cache_path: str | None = None
    placements: int = 0
    grasps: int = 0
    seconds: float = 0.0
    warnings: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return self.status in (PrepareStatus.BUILT, PrepareStatus.CACHED)


def prepare_one(spec: str, options: dict[str, Any]) -> PreparedObject:
    """Build (or load) one object's model into the cache; refused models are answers, not errors.

    Parameters
    ----------
    spec : str
        A mesh file or a built-in name.
    options : dict
        Keyword arguments of :func:`pivotplan.model.prepare.prepare_with_report`
        (``cache`` should be a folder the task can reach).
    """
    from .prepare import prepare_with_report

    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            report = prepare_with_report(spec, **options)
        except PivotplanError as exc:
            said = tuple(dict.fromkeys(str(w.message) for w in caught))
            return PreparedObject(
                spec, PrepareStatus.REFUSED, str(exc), seconds=time.perf_counter() - t0, warnings=said
            )
    m = report.model
    return PreparedObject(
        spec,
        PrepareStatus.CACHED if report.cached else PrepareStatus.BUILT,
        cache_path=str(report.cache_path) if report.cache_path else None,
        placements=len(m.placements),
        grasps=len(m.grasps),
        seconds=time.perf_counter() - t0,
        warnings=tuple(dict.fromkeys(str(w.message) for w in caught)),
    )


def prepare_many(
    specs: Sequence[str | os.PathLike],
    *,
    executor: Executor | None = None,
    workers: int = 1,
    on_result: Callable[[PreparedObject, int, int], None] | None = None,
    **options: Any,
) -> list[PreparedObject]:
    """Build (or load) the models of many objects, in parallel when asked.

    Parameters
    ----------
    specs : sequence of str or path
        Objects: mesh files or built-in names (repeats are built once).
    executor : concurrent.futures.Executor, optional
        Runs the objects' tasks (e.g. a Dask client's ``get_executor()``).
    workers : int
        Without ``executor``: 1 builds in this process, more on a spawned process pool.
    on_result : callable, optional
        ``on_result(prepared, done, total)`` in this process as each object finishes.
    **options
        Keyword arguments of :func:`pivotplan.model.prepare.prepare_with_report` for every
        object (``units``, ``normalize``, ``gripper``, ``cache``, ...). A relative
        ``cache`` is made absolute here, so that every worker writes the same folder.

    Returns
    -------
    list of PreparedObject
        In the order given, one per distinct object.
    """
    names = list(dict.fromkeys(str(s) for s in specs))
    if isinstance(options.get("cache"), str | os.PathLike):
        options["cache"] = str(Path(options["cache"]).expanduser().resolve())
    done: dict[str, PreparedObject] = {}

    def arrived(p: PreparedObject) -> None:
        done[p.spec] = p
        if on_result is not None:
            on_result(p, len(done), len(names))

    if executor is None and workers <= 1:
        for spec in names:
            arrived(prepare_one(spec, options))
    elif names:
        pool = None
        if executor is None:
            import multiprocessing

            pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
        run = executor or pool
        assert run is not None
        try:
            futures = {run.submit(prepare_one, spec, options): spec for spec in names}
            for fut in as_completed(futures):
                try:
                    arrived(fut.result())
                except Exception as exc:  # the task itself failed: said, the others go on
                    arrived(PreparedObject(futures[fut], PrepareStatus.ERROR, f"{type(exc).__name__}: {exc}"))
        finally:
            if pool is not None:
                pool.shutdown()
    return [done[s] for s in names]
