"""The study command: outputs exist, counts add up, results do not depend on workers."""

import json

import pytest

from pivotplan.study import StudyRow, StudySettings, summarize
from pivotplan.studyreport import read_rows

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
    from pivotplan.cli import main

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
    from pivotplan.cli import main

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
