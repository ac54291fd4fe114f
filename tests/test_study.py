"""The study command: outputs exist, counts add up, results do not depend on workers."""

import json

import pytest

from pivotplan.study.report import read_rows
from pivotplan.study.run import StudyRow, StudySettings, summarize

from .conftest import needs_dexnet


def _row(planner, tilt, status, **kw):
    base = dict(
        object="o",
        tilt_limit_deg=tilt,
        problem="p",
        planner=planner,
        status=status,
        failed_level="" if status == "solved" else "middle level",
        planning_ms=1.0,
        waypoints=10 if status == "solved" else 0,
        grasp_changes=0,
        breaking_contacts=0,
        rotation_rad=0.0,
        translation_m=0.0,
        check_ok=True if status == "solved" else None,
        check_rules="",
        sim_ok=None,
        sim_final_error_deg=None,
    )
    base.update(kw)
    return StudyRow(**base)


def test_summary_by_hand():
    rows = [
        _row("pivoting", 20.0, "solved", grasp_changes=1, rotation_rad=2.0, planning_ms=2.0),
        _row("pivoting", 20.0, "solved", grasp_changes=3, rotation_rad=4.0, planning_ms=4.0, sim_ok=True),
        _row("pivoting", 20.0, "infeasible", planning_ms=9.0),
        _row("pick_and_place", 20.0, "infeasible"),
    ]
    piv, pp = summarize(rows)
    assert (piv.planner, piv.problems, piv.solved) == ("pivoting", 3, 2)
    assert piv.grasp_changes == 2.0 and piv.rotation_rad == 3.0
    assert piv.mean_ms == pytest.approx(5.0) and piv.median_ms == 4.0
    assert (piv.simulated, piv.sim_ok, piv.checked_ok) == (1, 1, 2)
    assert piv.failed_levels == {"middle level": 1}
    assert pp.solved == 0 and pp.solved_share == 0.0


def test_settings_are_validated():
    from pivotplan import PivotplanError

    with pytest.raises(PivotplanError, match="tilt"):
        StudySettings(tilts=(100.0,))
    with pytest.raises(PivotplanError, match="problems"):
        StudySettings(n=0)


@needs_dexnet
def test_same_results_for_any_number_of_workers(tmp_path):
    from pivotplan.cli.main import main

    common = ["dexnet:mug", "--n", "3", "--tilts", "30,50", "--sim-per-batch", "0", "--no-progress"]
    assert main(["bench", *common, "--workers", "1", "--out-dir", str(tmp_path / "one")]) == 0
    assert main(["bench", *common, "--workers", "2", "--out-dir", str(tmp_path / "two")]) == 0
    a, b = (read_rows(tmp_path / d / "problems.csv") for d in ("one", "two"))
    for r in a + b:
        r.pop("planning_ms")
    assert a == b and len(a) == 2 * 3 * 2


@needs_dexnet
def test_quick_bench_smoke(tmp_path):
    pytest.importorskip("matplotlib")
    from pivotplan.cli.main import main

    out = tmp_path / "quick"
    assert main(["bench", "--quick", "--workers", "2", "--no-progress", "--out-dir", str(out)]) == 0
    for name in ("problems.csv", "summary.md", "summary.json", *(f"fig6{x}" for x in "abcd")):
        assert any(p.name.startswith(name) for p in out.iterdir()), name
    rows = read_rows(out / "problems.csv")
    meta = json.loads((out / "summary.json").read_text())
    objects, tilts = meta["meta"]["objects"], meta["meta"]["tilts"]
    assert len(objects) == 3 and tilts == [20.0, 40.0, 60.0]
    # Counts add up: every problem once per planner; every solved plan was checked and passed.
    assert len(rows) == 2 * 3 * 5 * 3
    for planner in ("pivoting", "pick_and_place"):
        assert sum(r["planner"] == planner for r in rows) == 3 * 5 * 3
    solved = [r for r in rows if r["status"] == "solved"]
    assert solved and all(r["check_ok"] == "True" for r in solved)
    assert all(r["check_ok"] == "" for r in rows if r["status"] != "solved")
    for s in meta["summary"]:
        sel = [
            r
            for r in rows
            if r["planner"] == s["planner"] and float(r["tilt_limit_deg"]) == s["tilt_limit_deg"]
        ]
        assert s["problems"] == len(sel)
        assert s["solved"] == sum(r["status"] == "solved" for r in sel)
    text = (out / "summary.md").read_text()
    assert "paper: pivoting" in text and "671/1200" in text


# --- Failures explained: sim_reason, failed plans written, counts in the summary -----------------


def test_sim_failure_kinds():
    from pivotplan.study.run import sim_failure_kind

    assert sim_failure_kind("toppled: 31 deg off the plan at waypoint 4") == "toppled"
    assert sim_failure_kind("slid: 6.0% of the size off the plan at waypoint 2") == "slid"
    assert sim_failure_kind("lost the table: lowest point 3.0% of the size high at waypoint 9") == (
        "lost the table"
    )
    assert sim_failure_kind("final orientation error 7.2 deg > 5.0 deg") == "final orientation error"
    assert sim_failure_kind("the physics diverged at t = 1.2 s (mjWARN_BADQACC); the replay stopped") == (
        "diverged"
    )
    assert sim_failure_kind("something new 12 deg") == "something new"


def test_summary_counts_failed_replays_and_rules_by_hand():
    rows = [
        _row("pivoting", 20.0, "solved", sim_ok=True),
        _row("pivoting", 20.0, "solved", sim_ok=False, sim_reason="toppled: 30 deg", sim_failure="toppled"),
        _row(
            "pivoting",
            20.0,
            "solved",
            sim_ok=False,
            sim_reason="toppled: 25 deg | slid: 9%",
            sim_failure="toppled;slid",
            check_ok=False,
            check_rules="no-slip;pivot-stable",
        ),
        _row("pick_and_place", 20.0, "solved", check_ok=False, check_rules="no-slip"),
    ]
    piv, pp = summarize(rows)
    assert (piv.simulated, piv.sim_ok, piv.sim_failed) == (3, 1, 2)
    assert piv.sim_failures == {"toppled": 2, "slid": 1}
    assert piv.check_rules == {"no-slip": 1, "pivot-stable": 1}
    assert (pp.sim_failed, pp.sim_failures, pp.check_rules) == (0, {}, {"no-slip": 1})


@pytest.fixture
def small_box(tmp_path):
    from pivotplan.objects.primitives import primitive

    path = tmp_path / "box.stl"
    primitive("box", 0.05).export(path)
    return path


def _bench(path, out, *, sim):
    from pivotplan.cli.main import main

    args = ["bench", str(path), "--n", "2", "--tilts", "40", "--workers", "1", "--no-progress"]
    return main([*args, "--sim-per-batch", str(sim), "--out-dir", str(out)])


def _forced_violation(plan, vertices, faces, *args, **kwargs):
    from pivotplan.judges.check import CheckReport, Violation

    return CheckReport(
        violations=(Violation(0, "forced-rule", 1.0, "forced by the test"),), checked_waypoints=1
    )


@pytest.mark.sim
def test_bench_csv_has_the_replay_reason(small_box, tmp_path):
    pytest.importorskip("mujoco")
    out = tmp_path / "out"
    status = _bench(small_box, out, sim=1)
    rows = read_rows(out / "problems.csv")
    assert list(rows[0])[-2:] == ["sim_reason", "sim_failure"]  # appended after the old columns
    assert list(rows[0])[: len(StudyRow.columns()) - 2] == StudyRow.columns()[:-2]
    replayed = [r for r in rows if r["sim_ok"] != ""]
    assert replayed  # the pivoting planner solves this box at 40 deg: one replay ran
    for r in rows:
        assert (r["sim_reason"] != "") == (r["sim_ok"] == "False")
        assert (r["sim_failure"] != "") == (r["sim_ok"] == "False")
    if status == 0:
        assert not (out / "failed").exists()


def test_bench_writes_plans_that_fail_check(small_box, tmp_path, monkeypatch, capsys):
    import pivotplan.judges.check
    from pivotplan.plans.planfile import Plan, load_plan_mesh
    from pivotplan.plans.problem import load_problems

    monkeypatch.setattr(pivotplan.judges.check, "check_plan", _forced_violation)
    out = tmp_path / "out"
    assert _bench(small_box, out, sim=0) == 1  # a solved plan failed the checker
    err = capsys.readouterr().err
    assert "failed the checker (2 x forced-rule)" in err
    assert str(out / "failed") in err and "pivotplan check" in err
    rows = read_rows(out / "problems.csv")
    bad = [r for r in rows if r["check_ok"] == "False"]
    assert bad and all(r["check_rules"] == "forced-rule" for r in bad)
    failed = out / "failed"
    for r in bad:
        plan_file = failed / f"{r['problem']}-{r['planner']}.json"
        plan = Plan.load(plan_file)
        assert plan.solved and plan.problem["id"] == r["problem"]
        (prob,) = load_problems(failed / "problems" / f"{r['problem']}.json")
        assert prob.id == r["problem"] and prob.tilt_limit_deg == 40.0
        assert prob.to_dict() == plan.problem
        # Standalone: the mesh is found from any folder and matches the plan's digest.
        monkeypatch.chdir(tmp_path.parent)
        V, F = load_plan_mesh(plan)
        assert len(V) and len(F)
    index = read_rows(failed / "index.csv")
    assert [(i["problem"], i["planner"], i["failed"]) for i in index] == [
        (r["problem"], r["planner"], "check") for r in bad
    ]
    text = (out / "summary.md").read_text()
    assert "## Failed plans" in text and "forced-rule" in text and "`failed/`" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["meta"]["failed_plans"] == len(bad)
    # The real checker passes them, and a clean rerun removes the stale folder.
    monkeypatch.undo()
    from pivotplan.cli.main import main

    assert main(["check", str(failed)]) == 0
    assert _bench(small_box, out, sim=0) == 0
    assert not failed.exists()


@pytest.mark.sim
def test_bench_writes_plans_that_fail_the_replay(small_box, tmp_path, monkeypatch, capsys):
    pytest.importorskip("mujoco")
    import dataclasses

    import pivotplan.judges.replay
    from pivotplan.plans.planfile import Plan

    real = pivotplan.judges.replay.simulate_plan

    def toppled(plan, vertices, faces, *args, **kwargs):
        report = real(plan, vertices, faces, *args, **kwargs)
        return dataclasses.replace(
            report, success=False, reasons=("toppled: 30 deg off the plan at waypoint 3",), toppled=True
        )

    monkeypatch.setattr(pivotplan.judges.replay, "simulate_plan", toppled)
    out = tmp_path / "out"
    assert _bench(small_box, out, sim=1) == 1
    err = capsys.readouterr().err
    assert "failed in simulation (1 x toppled)" in err and str(out / "failed") in err
    rows = read_rows(out / "problems.csv")
    (r,) = [r for r in rows if r["sim_ok"] == "False"]
    assert r["sim_reason"] == "toppled: 30 deg off the plan at waypoint 3" and r["sim_failure"] == "toppled"
    assert r["check_ok"] == "True" and r["check_rules"] == ""
    plan = Plan.load(out / "failed" / f"{r['problem']}-{r['planner']}.json")
    assert plan.solved
    assert (out / "failed" / "problems" / f"{r['problem']}.json").is_file()
    (index,) = read_rows(out / "failed" / "index.csv")
    assert index["failed"] == "sim" and index["sim_reason"] == r["sim_reason"]
    summary = json.loads((out / "summary.json").read_text())
    (piv,) = [s for s in summary["summary"] if s["planner"] == "pivoting"]
    assert (piv["sim_failed"], piv["sim_failures"]) == (1, {"toppled": 1})
    assert "1 x toppled" in (out / "summary.md").read_text()


def test_bench_takes_the_planning_options(small_box, tmp_path):
    # The uncertainties a user states reach every batch: a tight axis height error keeps
    # pivots away from under the axis, and the summary records what was planned with.
    from pivotplan.cli.main import main

    out = tmp_path / "out"
    args = ["bench", str(small_box), "--no-normalize", "--n", "6", "--tilts", "20", "--workers", "1"]
    args += ["--no-progress"]
    main(
        [
            *args,
            "--sim-per-batch",
            "0",
            "--out-dir",
            str(out),
            "--height-error",
            "0.004",
            "--friction",
            "0.4:0.6",
        ]
    )
    meta = json.loads((out / "summary.json").read_text())["meta"]["planner"]
    assert meta["height_error"] == 0.004 and meta["friction_range"] == [0.4, 0.6]
    strict = sum(
        r["status"] == "solved" for r in read_rows(out / "problems.csv") if r["planner"] == "pivoting"
    )
    main([*args, "--sim-per-batch", "0", "--out-dir", str(tmp_path / "loose"), "--height-error", "0"])
    loose = read_rows(tmp_path / "loose" / "problems.csv")
    assert sum(r["status"] == "solved" for r in loose if r["planner"] == "pivoting") > strict


def test_run_study_gives_the_same_rows_on_any_executor(small_box):
    # The study as a library function: in this process, on a process pool, and on any
    # concurrent.futures executor (here threads), with progress reported per batch.
    from concurrent.futures import ThreadPoolExecutor

    import pivotplan
    from pivotplan.study.run import run_study

    settings = StudySettings(n=3, tilts=(30.0, 60.0), seed=2, sim_per_batch=0, normalize=False)
    pivotplan.prepare(small_box)  # into the cache, as the CLI does first
    seen = []
    serial = run_study([small_box], settings, progress=lambda done, total: seen.append((done, total)))
    assert seen == [(1, 2), (2, 2)]
    assert not serial.failed_batches and serial.workers == 1
    assert [r.tilt_limit_deg for r in serial.rows] == [30.0] * 6 + [60.0] * 6

    def key(rows):
        return [
            (r.object, r.tilt_limit_deg, r.problem, r.planner, r.status, r.waypoints, r.check_ok)
            for r in rows
        ]

    with ThreadPoolExecutor(max_workers=2) as pool:
        threads = run_study([small_box], settings, executor=pool)
    assert key(threads.rows) == key(serial.rows)
    pooled = run_study([small_box], settings, workers=2)
    assert key(pooled.rows) == key(serial.rows) and pooled.workers == 2
    broken = run_study([small_box, "dexnet:no_such_object"], settings)
    assert key(broken.rows) == key(serial.rows)  # the bad object's batches are reported, not lost
    assert len(broken.failed_batches) == 2 and all("no_such_object" in m for m in broken.failed_batches)


def test_resume_refuses_a_journal_of_a_mesh_edited_since(tmp_path, capsys):
    # The same path, other contents: another study (resuming would mix two objects' rows).
    from pivotplan.cli.main import main
    from pivotplan.objects.primitives import primitive
    from pivotplan.study.journal import JOURNAL_NAME

    mesh = tmp_path / "part.stl"
    primitive("box", 0.05).export(mesh)
    out = tmp_path / "bench"
    args = ["bench", str(mesh), "--no-normalize", "--n", "2", "--tilts", "60", "--sim-per-batch", "0"]
    args += ["--no-progress", "--workers", "1", "--out-dir", str(out)]
    assert main(args) == 0
    primitive("l-bracket", 0.05).export(mesh)
    before = (out / JOURNAL_NAME).read_bytes()
    assert main([*args, "--resume"]) == 2
    err = capsys.readouterr().err
    assert "another study" in err and "meshes" in err
    assert (out / JOURNAL_NAME).read_bytes() == before
