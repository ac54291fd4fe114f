"""Studies and batch model building on a real Dask cluster: the same rows and the same cache
files as a serial run, a killed worker's batch retried, ``--resume`` skipping finished work,
and clear errors for ``--dask`` (the cluster extra)."""

from __future__ import annotations

import functools
import json
import logging
import os
import subprocess
import sys
import time

import pytest

from pivotplan.cli.main import main
from pivotplan.objects.primitives import primitive
from pivotplan.study.journal import JOURNAL_NAME, StudyJournal, study_fingerprint
from pivotplan.study.report import read_rows
from pivotplan.study.run import StudySettings, run_study

from . import _cluster_faults
from .conftest import OBJECTS

pytest.importorskip("distributed")

#: 2 objects x 2 tilt limits x 2 problems: 4 batches, about a second of planning.
SETTINGS = StudySettings(n=2, tilts=(30.0, 60.0), seed=3, sim_per_batch=0, normalize=False)
BENCH = ["--no-normalize", "--n", "2", "--tilts", "30,60", "--seed", "3", "--sim-per-batch", "0"]


@pytest.fixture(scope="module")
def objects(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cluster-objects")
    for name, size in (("box", 0.05), ("l-bracket", 0.06)):
        primitive(name, size).export(folder / f"{name}.stl")
    return [str(folder / "box.stl"), str(folder / "l-bracket.stl")]


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cluster-cache")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A real LocalCluster: 2 worker processes of 1 thread, each with the kernels loaded."""
    import dask
    from distributed import Client, LocalCluster

    from pivotplan.planning.context import warm_up
    from pivotplan.study.cluster import WarmKernels

    warm_up()  # into numba's cache first, as the CLI does: the workers load it
    with pytest.MonkeyPatch.context() as mp:
        # The workers inherit this environment: never the user's model cache.
        mp.setenv("PIVOTPLAN_CACHE", str(tmp_path_factory.mktemp("worker-default-cache")))
        mp.setenv("PIVOTPLAN_OBJECTS", str(OBJECTS))
        with (
            dask.config.set({"distributed.scheduler.allowed-failures": 3}),
            LocalCluster(
                n_workers=2,
                processes=True,
                threads_per_worker=1,
                dashboard_address=":0",
                silence_logs=logging.ERROR,
            ) as local,
            Client(local, set_as_default=False) as client,
        ):
            client.register_plugin(WarmKernels())
            yield client


@pytest.fixture(scope="module")
def serial(objects, cache):
    """The study in this process, the reference."""
    return run_study(objects, SETTINGS, cache=cache)


def _untimed(rows) -> list[dict]:
    """Rows as dicts without the one measured column."""
    return [{k: v for k, v in r.as_dict().items() if k != "planning_ms"} for r in rows]


def _spec(objects, label):
    (spec,) = [o for o in objects if os.path.splitext(os.path.basename(o))[0] == label]
    return spec


def _untimed_csv(path) -> list[dict]:
    rows = read_rows(path)
    for r in rows:
        r.pop("planning_ms")
    return rows


def test_the_study_on_dask_gives_the_serial_rows(cluster, objects, cache, serial):
    seen = []
    result = run_study(
        objects,
        SETTINGS,
        executor=cluster.get_executor(retries=2, pure=False),
        workers=2,
        cache=cache,
        progress=lambda done, total: seen.append((done, total)),
    )
    assert not result.failed_batches and len(serial.rows) == 2 * 2 * 2 * 2
    assert _untimed(result.rows) == _untimed(serial.rows)
    assert seen == [(k, 4) for k in range(1, 5)]
    assert set(result.batch_seconds) == {(o, t) for o in objects for t in SETTINGS.tilts}


def test_a_killed_workers_batch_is_retried_and_the_rows_are_the_same(
    cluster, objects, cache, serial, tmp_path
):
    marker = tmp_path / "killed"
    before = set(cluster.run(os.getpid).values())
    batch = functools.partial(_cluster_faults.dies_once, marker=str(marker), kill=(objects[1], 60.0))
    result = run_study(
        objects,
        SETTINGS,
        executor=cluster.get_executor(retries=2, pure=False),
        workers=2,
        cache=cache,
        batch=batch,
    )
    # A worker process really ended in a batch (it wrote its pid, then os._exit), the nanny
    # started another, and the scheduler ran the lost batch again: nothing is missing.
    assert marker.is_file()
    killed = int(marker.read_text().split()[-1])
    assert killed in before
    cluster.wait_for_workers(2, timeout=30)
    assert killed not in set(cluster.run(os.getpid).values())
    assert not result.failed_batches
    assert _untimed(result.rows) == _untimed(serial.rows)


def test_batch_built_cache_files_are_byte_identical_to_a_serial_build(cluster, objects, tmp_path, capsys):
    folder = tmp_path / "meshes"
    folder.mkdir()
    for spec in objects:
        (folder / os.path.basename(spec)).write_bytes(open(spec, "rb").read())
    (folder / "broken.stl").write_bytes(b"solid nothing\nendsolid nothing\n")  # no triangles: refused
    one, many = tmp_path / "serial-cache", tmp_path / "dask-cache"
    assert main(["prepare", str(folder), "--cache", str(one)]) == 1  # one refused
    serial_out = capsys.readouterr().out
    address = cluster.scheduler.address
    assert main(["prepare", str(folder), "--dask", address, "--cache", str(many)]) == 1
    out = capsys.readouterr().out
    for text in (serial_out, out):
        lines = text.splitlines()
        assert sum(line.startswith("built ") for line in lines) == 2
        (refused,) = [line for line in lines if line.startswith("refused ")]
        assert "broken.stl: " in refused and len(refused) > len("refused  broken.stl: ") + 10
        assert "3 objects: 2 built, 0 cached, 1 refused" in lines[-1]
    assert "Dask scheduler at" in out.splitlines()[-1]
    files = sorted(p.name for p in one.iterdir())
    assert len(files) == 2 and files == sorted(p.name for p in many.iterdir())
    for name in files:
        assert (one / name).read_bytes() == (many / name).read_bytes(), name
    # Built once: a second batch finds them all.
    assert main(["prepare", str(folder), "--dask", address, "--cache", str(many)]) == 1
    assert "2 cached, 1 refused" in capsys.readouterr().out


def test_resume_runs_only_the_batches_not_in_the_journal(objects, cache, serial, tmp_path):
    path = tmp_path / JOURNAL_NAME
    fingerprint = study_fingerprint(objects, SETTINGS)
    with StudyJournal(path, fingerprint, resume=False) as journal:
        first = run_study(objects, SETTINGS, cache=cache, on_batch=journal.record)
    lines = path.read_bytes().split(b"\n")
    assert len(lines) == 1 + 4 + 1  # the study, 4 batches, the final newline
    # Interrupted after two batches, while writing the third (its line cut off).
    path.write_bytes(b"\n".join(lines[:3]) + b"\n" + lines[3][:50])
    ran = []

    def counting(spec, tilt, settings, *, cache=None):
        from pivotplan.study.run import study_batch

        ran.append((spec, tilt))
        return study_batch(spec, tilt, settings, cache=cache)

    with StudyJournal(path, fingerprint, resume=True) as journal:
        assert len(journal.finished) == 2
        done = set(journal.finished)
        result = run_study(
            objects, SETTINGS, cache=cache, finished=journal.finished, on_batch=journal.record, batch=counting
        )
    assert len(ran) == 2 and not done & set(ran) and result.resumed == 2
    assert _untimed(result.rows) == _untimed(serial.rows)
    # The finished batches' rows are the journal's, to the last digit (their times too).
    journaled = [r for r in first.rows if (_spec(objects, r.object), r.tilt_limit_deg) in done]
    assert len(journaled) == 2 * 2 * 2
    assert all(r in result.rows for r in journaled)
    with StudyJournal(path, fingerprint, resume=True) as journal:  # whole again, the cut line gone
        assert len(journal.finished) == 4
        assert all(json.loads(line) for line in path.read_bytes().splitlines())


def test_bench_on_dask_resumes_and_refuses_another_studys_journal(cluster, objects, cache, tmp_path, capsys):
    address = cluster.scheduler.address
    out = tmp_path / "bench"
    common = ["bench", *objects, *BENCH, "--no-progress", "--cache", str(cache), "--out-dir", str(out)]
    assert main([*common, "--dask", address]) == 0
    assert "Dask scheduler at" in capsys.readouterr().err
    full = _untimed_csv(out / "problems.csv")
    journal = out / JOURNAL_NAME
    lines = journal.read_bytes().splitlines(keepends=True)
    journal.write_bytes(b"".join(lines[:2]))  # one batch finished before the run died
    assert main([*common, "--dask", address, "--resume"]) == 0
    assert "resuming: 1 of 4 batches" in capsys.readouterr().err
    assert _untimed_csv(out / "problems.csv") == full
    assert len(journal.read_bytes().splitlines()) == 1 + 4
    # Other settings: refused in one line, nothing run, the journal left as it was.
    before = journal.read_bytes()
    assert main([*common, "--dask", address, "--resume", "--seed", "4"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "another study" in err and "seed 3 there, 4 here" in err
    assert journal.read_bytes() == before


def test_dask_errors_are_one_line_and_quick(objects, tmp_path, capsys):
    t0 = time.perf_counter()
    args = ["bench", objects[0], *BENCH, "--no-progress", "--out-dir", str(tmp_path / "o")]
    assert main([*args, "--dask", "tcp://127.0.0.1:9", "--dask-timeout", "1"]) == 2
    err = capsys.readouterr().err
    assert time.perf_counter() - t0 < 15
    assert err.count("\n") == 1 and "no Dask scheduler answered" in err and "Traceback" not in err
    # Objects after a bare --dask are taken as its address: said, with what to do.
    assert main(["bench", "--dask", objects[0], *BENCH[1:]]) == 2
    assert "not a scheduler address" in capsys.readouterr().err
    # One object's prepare has nothing to spread.
    assert main(["prepare", objects[0], "--dask", "--cache", str(tmp_path / "c")]) == 2
    assert "folder of meshes" in capsys.readouterr().err


def test_the_core_never_imports_dask():
    code = (
        "import sys, pivotplan, pivotplan.study.run, pivotplan.study.journal, pivotplan.model.batch, "
        "pivotplan.cli.main;"
        "bad = [m for m in ('dask', 'distributed') if m in sys.modules]; assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_an_address_that_is_not_a_dask_scheduler_is_one_line(tmp_path, capsys):
    # Another service on the port (here one that answers every connection with an HTTP
    # error): Dask's handshake reads a frame length from foreign bytes. Said in one line,
    # exit 2, no half-made client left to print a traceback at exit.
    import socket
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    stop = threading.Event()

    def answer() -> None:
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            with conn:
                conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n" * 64)

    thread = threading.Thread(target=answer, daemon=True)
    thread.start()
    try:
        port = server.getsockname()[1]
        args = ["bench", "dexnet:mug", *BENCH, "--no-progress", "--out-dir", str(tmp_path / "o")]
        assert main([*args, "--dask", f"tcp://127.0.0.1:{port}", "--dask-timeout", "2"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "not in Dask's protocol" in err and "Traceback" not in err
    finally:
        stop.set()
        thread.join()
        server.close()


def _trim_threshold_env():
    return os.environ.get("MALLOC_TRIM_THRESHOLD_")


def test_workers_plan_with_the_usual_heap_thresholds(cluster, monkeypatch):
    # Dask's nanny sets MALLOC_TRIM_THRESHOLD_, which made planning 35-40% slower in a
    # worker (every large array a fresh mmap). Our local cluster leaves it out; on any
    # other worker (the fixture's cluster has Dask's default environment) the plugin puts
    # glibc's thresholds back, which it can do where the variable is set.
    from pivotplan.study.cluster import _planning_heap, dask_executor

    assert set(cluster.run(_trim_threshold_env).values()) == {"65536"}
    if sys.platform.startswith("linux"):
        assert all(cluster.run(_planning_heap).values())
    # (A nanny also sets it in the process that starts it: the fixture's did, here.)
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    with dask_executor(workers=1, warm=False) as dx:
        assert set(dx.client.run(_trim_threshold_env).values()) == {None}
