"""Dask distributed as the executor of studies and batch model building (the ``cluster`` extra).

:func:`dask_executor` gives a ``concurrent.futures`` executor on Dask: an embedded
``LocalCluster`` on this machine (processes, one per core, one thread each) or the
scheduler at an address (``tcp://host:8786``). Every worker loads the planner's compiled
kernels once when it joins (:class:`WarmKernels`; on one machine they share numba's cache,
which the caller fills first), and tasks are submitted with retries: a task whose worker
dies is run again elsewhere (the scheduler's ``allowed-failures``, 3 by default), one that
raises is retried ``retries`` times.

What the workers read: the object meshes and the model cache at the paths the caller
gives (on one machine, the caller's; on a cluster, a shared file system or the same
paths on every node). A worker that does not find a model in the cache builds it and
stores it there (the same bytes, wherever it is built), so a cluster without a shared
cache only builds more.

This module imports Dask at import time: import it only when ``--dask`` is asked for
(the core never does, so an install without the extra plans as before).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import re
from collections.abc import Iterator
from concurrent.futures import Executor
from dataclasses import dataclass

import dask
from distributed import Client, LocalCluster
from distributed.diagnostics.plugin import WorkerPlugin

from ..errors import SettingsError

__all__ = ["LOCAL", "DaskExecutor", "WarmKernels", "check_address", "dask_executor"]

#: The ``--dask`` value (also given by a bare ``--dask``) of an embedded local cluster.
LOCAL = "local"
_ADDRESS = re.compile(r"^(?:(tcp|tls|inproc|ucx|ws|wss)://\S+|[\w.-]+:\d+)$")


def check_address(address: str) -> str:
    """``address`` if it names a Dask scheduler (``tcp://host:port``, ``host:port``) or
    is ``local``; else a SettingsError saying what is expected."""
    if address == LOCAL or _ADDRESS.match(address):
        return address
    raise SettingsError(
        f"--dask {address}: not a scheduler address; give tcp://HOST:PORT (e.g. tcp://10.0.0.5:8786), "
        "or a bare --dask (after the objects) for a local cluster"
    )


class WarmKernels(WorkerPlugin):
    """Load (or compile, once) the planner's kernels on each worker as it joins.

    On one machine the workers load them from the numba cache the caller filled (1-2 s);
    a node of a cluster compiles them once into its own (one to two minutes) unless it shares it
    (``NUMBA_CACHE_DIR``) or ran ``pivotplan warm``.
    """

    idempotent = True
    name = "pivotplan-warm-kernels"

    async def setup(self, worker) -> None:
        from ..planning.context import warm_up

        _planning_heap()
        # Off the worker's event loop, which must keep answering the scheduler meanwhile.
        await asyncio.get_running_loop().run_in_executor(None, warm_up)


def _no_scheduler(address: str, timeout_s: float) -> str | None:
    """Why nothing at ``address`` completes Dask's handshake within ``timeout_s``, or None."""
    from distributed.comm import connect

    async def handshake() -> None:
        comm = await connect(address, timeout=timeout_s)
        await comm.close()

    try:
        asyncio.run(asyncio.wait_for(handshake(), timeout_s + 1.0))
    except (OSError, TimeoutError) as exc:  # refused, unreachable, timed out
        return f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # something answered, in another protocol
        return f"something answers there, but not in Dask's protocol ({type(exc).__name__})"
    return None


def _planning_heap() -> bool:
    """Give glibc's allocator its usual large thresholds back in this process (a Dask
    worker); True when it was changed.

    Dask's nanny starts workers with ``MALLOC_TRIM_THRESHOLD_=65536``. Setting it turns
    off glibc's dynamic mmap threshold, so every array over 128 kB (the grid search's cost
    tables) is a fresh mmap, faulted in page by page: planning ran 35-40% slower in a
    worker than in a plain process. These are the values the dynamic threshold reaches.
    """
    if "MALLOC_TRIM_THRESHOLD_" not in os.environ:
        return False
    try:
        import ctypes
        import ctypes.util

        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc: nothing to undo
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3
    return bool(mallopt(m_mmap_threshold, 32 * 2**20)) and bool(mallopt(m_trim_threshold, 64 * 2**20))


@dataclass(frozen=True)
class DaskExecutor:
    """A Dask client ready for work.

    Attributes
    ----------
    executor : concurrent.futures.Executor
        Submits tasks with retries (``Client.get_executor``).
    client : distributed.Client
    workers : int
        Workers connected when the work starts.
    where : str
        Said to the user: ``a local Dask cluster of 2 workers``, ``the Dask scheduler at ...``.
    """

    executor: Executor
    client: Client
    workers: int
    where: str


@contextlib.contextmanager
def dask_executor(
    address: str = LOCAL,
    *,
    workers: int | None = None,
    timeout_s: float = 10.0,
    retries: int = 2,
    allowed_failures: int = 3,
    warm: bool = True,
) -> Iterator[DaskExecutor]:
    """Connect to (or start) a Dask cluster; closed (a local one shut down) on exit.

    Parameters
    ----------
    address : str
        ``local`` for an embedded ``LocalCluster``, else the scheduler's address.
    workers : int, optional
        Workers of a local cluster (default: the cores of this machine).
    timeout_s : float
        Seconds to wait for the scheduler to answer and for its first worker.
    retries : int
        Times a task that raises is run again (a task whose worker dies is rescheduled by
        the scheduler, up to ``allowed_failures`` deaths).
    allowed_failures : int
        Worker deaths a task may cause before it is given up (a local cluster's scheduler;
        an existing scheduler keeps its own setting).
    warm : bool
        Load the planner's kernels on every worker first (:class:`WarmKernels`).

    Raises
    ------
    SettingsError
        When no scheduler answers at ``address`` within ``timeout_s``, or it has no worker.
    """
    check_address(address)
    with contextlib.ExitStack() as stack:
        if address == LOCAL:
            n = workers or max(1, os.cpu_count() or 1)
            # The workers' environment without MALLOC_TRIM_THRESHOLD_ (see _planning_heap).
            environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}) or {})
            environ.pop("MALLOC_TRIM_THRESHOLD_", None)
            stack.enter_context(
                dask.config.set(
                    {
                        "distributed.scheduler.allowed-failures": allowed_failures,
                        "distributed.nanny.pre-spawn-environ": environ,
                    }
                )
            )
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=":0",  # any free port: never a clash with a running Dask
                    silence_logs=logging.ERROR,
                )
            )
            client = stack.enter_context(Client(cluster, set_as_default=False))
            where = f"a local Dask cluster of {n} worker{'s' if n != 1 else ''}"
        else:
            # A handshake first: a Client made against something that is not a Dask
            # scheduler (a wrong port, another service) fails in odd ways (a frame length
            # read from foreign bytes, a MemoryError) and leaves a half-made client behind.
            why = _no_scheduler(address, timeout_s)
            if why is None:
                try:
                    client = Client(address, timeout=timeout_s, set_as_default=False)
                except Exception as exc:  # any failure to connect is the user's to fix
                    why = f"{type(exc).__name__}: {exc}"
            if why is not None:
                raise SettingsError(
                    f"--dask {address}: no Dask scheduler answered ({why}); start one with `dask scheduler` "
                    "and workers with `dask worker ADDRESS`, or give a bare --dask for a local cluster"
                )
            stack.enter_context(client)
            try:
                client.wait_for_workers(1, timeout=timeout_s)
            except (OSError, TimeoutError) as exc:
                raise SettingsError(
                    f"--dask {address}: the scheduler has no workers ({exc}); start some with "
                    f"`dask worker {address}`"
                ) from None
            n = len(client.scheduler_info(n_workers=-1)["workers"])
            where = f"the Dask scheduler at {address} ({n} worker{'s' if n != 1 else ''})"
        if warm:
            client.register_plugin(WarmKernels())
        # pure=False: every submission runs, whatever a long-lived cluster remembers.
        executor = client.get_executor(retries=retries, pure=False)
        yield DaskExecutor(executor, client, n, where)
