import itertools
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from pivotplan.cli.main import main

from .conftest import SUMMARY_KEYS, needs_dexnet


@pytest.fixture
def box_file(write_mesh):
    return write_mesh(trimesh.creation.box(extents=[0.08, 0.05, 0.03]), name="box.stl")


def test_prepare_json_has_the_documented_keys(box_file, capsys, tmp_path):
    cache = ["--cache", str(tmp_path / "cache")]  # its own: other tests prepare the same box
    assert main(["prepare", str(box_file), "--json", *cache]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in (*SUMMARY_KEYS, "seconds"):
        assert key in out
    assert out["placements"] == 6 and out["watertight"] is True and out["cached"] is False
    assert main(["prepare", str(box_file), "--json", *cache]) == 0
    assert json.loads(capsys.readouterr().out)["cached"] is True


def test_prepare_and_info_print_readable_summaries(box_file, capsys):
    assert main(["prepare", str(box_file)]) == 0
    text = capsys.readouterr().out
    assert "placements  6 stable" in text and "Hausdorff" in text
    assert main(["info", str(box_file)]) == 0
    text = capsys.readouterr().out
    assert "|G_v|" in text and "gripper:" in text


def test_options_change_the_model(box_file, capsys):
    assert main(["prepare", str(box_file), "--json", "--hausdorff", "0.0005", "--grasp-seed", "7"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["hausdorff_bound"] == 0.0005 and out["seed"] == 7
    assert main(["prepare", str(box_file), "--json", "--normalize"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["diagonal"] == pytest.approx(np.linalg.norm([1, 5 / 8, 3 / 8]))
    assert np.array(out["mesh_to_object"])[0, 0] == pytest.approx(1 / 0.08)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["prepare", "/no/such/file.stl"], "not found"),
        (["prepare", "ycb:nothing"], "no object 'nothing'"),
        (["prepare", "BOX", "--units", "m", "--com", "1,2"], "three numbers"),
        (["prepare", "BOX", "--hausdorff", "lots"], "--hausdorff"),
        (["prepare", "BOX", "--gripper", "/no/gripper.json"], "--gripper"),
        (["prepare", "BOX", "--com", "5,5,5"], "outside the object's convex hull"),
        (["plan", "BOX", "--random", "--lever-margin", "-0.01"], "--lever-margin"),
        (["plan", "BOX", "--random", "--com-margin", "nan"], "--com-margin"),
    ],
)
def test_bad_input_gives_a_message_and_non_zero_exit(box_file, capsys, argv, message):
    argv = [str(box_file) if a == "BOX" else a for a in argv]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse rejects malformed options itself
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_broken_files_through_the_console_script(tmp_path, write_mesh):
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 0\nv 0 nan 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    mm = write_mesh(trimesh.creation.box(extents=[80, 50, 30]), name="in_mm.stl")
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(bytes(range(256)) * 4)
    for path, message in [(nan, "NaN"), (mm, "--units mm"), (garbage, "")]:
        run = subprocess.run(
            [sys.executable, "-m", "pivotplan", "prepare", str(path)],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert run.returncode == 2, run.stderr
        assert run.stderr.startswith("error: ") and message in run.stderr
        assert "Traceback" not in run.stderr


@needs_dexnet
def test_objects_lists_builtins(capsys):
    assert main(["objects", "dexnet", "--json"]) == 0
    names = json.loads(capsys.readouterr().out)
    assert len(names) == 13 and "dexnet:mug" in names
    assert main(["objects", "ycb"]) == 0
    assert "ycb:035_power_drill" in capsys.readouterr().out.split()


def test_problems_then_plan_with_json_lines(box_file, tmp_path, capsys):
    out = tmp_path / "problems.jsonl"
    assert (
        main(
            [
                "problems",
                str(box_file),
                "--n",
                "3",
                "--seed",
                "2",
                "--tilt-limit-deg",
                "40",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    lines = out.read_text().splitlines()
    assert len(lines) == 3 and all(json.loads(x)["schema"] == "pivotplan.problem/1" for x in lines)
    capsys.readouterr()
    plans = tmp_path / "plans"
    assert main(["plan", str(box_file), "--problems", str(out), "--out-dir", str(plans), "--json"]) == 0
    rows = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert len(rows) == 3
    for row in rows:
        assert {"id", "status", "planning_ms", "grasp_changes", "breaking_contacts"} <= set(row)
        assert (plans / f"{row['id']}.json").exists()
    # The same problems again give the same plans (determinism across runs).
    first = sorted(p.read_text() for p in plans.glob("*.json"))
    assert main(["plan", str(box_file), "--problems", str(out), "--out-dir", str(plans), "--json"]) == 0
    again = sorted(p.read_text() for p in plans.glob("*.json"))
    strip = [json.loads(t) for t in first], [json.loads(t) for t in again]
    for a, b in zip(*strip, strict=True):
        a["stats"].pop("planning_ms"), b["stats"].pop("planning_ms")
        assert a == b


def test_margins_reach_the_plan_file(box_file, tmp_path):
    args = ["plan", str(box_file), "--random", "--seed", "1", "--grasp-seed", "1", "--out-dir", str(tmp_path)]
    assert main([*args, "--com-margin", "0.002", "--lever-margin", "0.003"]) == 0
    (f,) = tmp_path.glob("*.json")
    settings = json.loads(f.read_text())["settings"]
    assert settings["com_margin"] == 0.002 and settings["lever_margin"] == 0.003


def _angle_deg(qa, qb) -> float:
    """Rotation angle between two unit quaternions, degrees."""
    return float(np.degrees(2.0 * np.arccos(min(1.0, abs(float(np.dot(qa, qb)))))))


def _done_line(data: dict) -> str:
    s = data["stats"]
    return (
        f"Done: {len(data['waypoints']):,} waypoints, {s['grasp_changes']} grasp "
        f"change{'s' if s['grasp_changes'] != 1 else ''}, {s['breaking_contacts']} breaking "
        f"contact{'s' if s['breaking_contacts'] != 1 else ''}, gripper rotation "
        f"{s['gripper_rotation_deg']:.0f} degrees and translation "
        f"{s['gripper_translation'] * 100:.1f} cm while holding; planned in "
        f"{s['planning_ms']:.1f} ms."
    )


def test_single_random_problem_is_narrated(box_file, tmp_path, capsys):
    # Seed 1 on this box is a solved problem (one regrasp: roll and pivot, release,
    # roll and pivot with another grasp); the narration must tell that plan, step by step.
    assert (
        main(
            [
                "plan",
                str(box_file),
                "--random",
                "--seed",
                "1",
                "--grasp-seed",
                "1",
                "--out-dir",
                str(tmp_path),
            ]
        )
        == 0
    )
    lines = capsys.readouterr().out.splitlines()
    path = tmp_path / "random-1-0000.json"
    data = json.loads(path.read_text())
    assert data["status"] == "solved"
    assert lines[0] == "problem random-1-0000: solved (pivoting, tilt limit 40 deg)"
    assert lines[-1] == f"plan written to {path}"
    assert lines[-2] == _done_line(data)
    # One numbered step per run of waypoints with the same mode and grasp, in order.
    wps = data["waypoints"]
    runs = [wps[0]]
    for a, b in itertools.pairwise(wps):
        if (a["mode"], a["grasp"]) != (b["mode"], b["grasp"]):
            runs.append(b)
    steps = lines[1:-2]
    assert len(steps) == len(runs) >= 3
    start = {"pivot": "Pivot with grasp {}: ", "roll": "Roll with grasp {}: ", "free": "Release: "}
    for n, (line, run) in enumerate(zip(steps, runs, strict=True), start=1):
        assert line.startswith(f"{n}. " + start[run["mode"]].format(run["grasp"])), line
    modes = {r["mode"] for r in runs}
    assert {"pivot", "roll", "free"} <= modes
    # Each regrasp is a release; the grasp changes with it.
    releases = [k for k, r in enumerate(runs) if r["mode"] == "free"]
    assert len(releases) == data["stats"]["grasp_changes"] == 1
    assert runs[releases[0] - 1]["grasp"] != runs[releases[0] + 1]["grasp"]
    # The steps account for every degree the object turns while held (each step's
    # angle is rounded to a degree).
    turned = [
        int(re.search(r"(?:the object turns|roll the object) (\d+) degrees", s).group(1))
        for s in steps
        if not s.split(" ", 1)[1].startswith("Release")
    ]
    held = sum(
        _angle_deg(a["object_quat_wxyz"], b["object_quat_wxyz"])
        for a, b in itertools.pairwise(wps)
        if "free" not in (a["mode"], b["mode"])
    )
    assert abs(sum(turned) - held) <= 0.5 * len(turned) + 1e-6


def test_narration_of_a_pure_roll(box_file, tmp_path, capsys):
    # Turning the box 30 degrees about the vertical with the same grasp and relative
    # angle needs neither a pivot nor a regrasp: one roll, the gripper turning with it.
    import pivotplan
    from pivotplan.geometry.rotations import matrix_from_axis_angle
    from pivotplan.plans.problem import Problem

    from .test_planner import _first_feasible, _state

    model = pivotplan.prepare(box_file)  # the cached model the CLI loads too
    R = np.eye(3)
    g, k = _first_feasible(model, R)
    yaw = matrix_from_axis_angle(np.array([0, 0, 1.0]), np.radians(30))
    prob = Problem("yaw", _state(model, R, g, k), _state(model, yaw, g, k), 40.0)
    argv = ["plan", str(box_file), "--problem", json.dumps(prob.to_dict()), "--out-dir", str(tmp_path)]
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    data = json.loads((tmp_path / "yaw.json").read_text())
    (key,) = data["grasps"]
    first, last = data["waypoints"][0], data["waypoints"][-1]
    move = np.linalg.norm(np.subtract(last["gripper_pos"], first["gripper_pos"]))
    assert lines[:-1] == [
        "problem yaw: solved (pivoting, tilt limit 40 deg)",
        f"1. Roll with grasp {key}: grip firmly and roll the object 30 degrees on the table, pressing "
        f"down compliantly; the gripper moves {move * 100:.1f} cm.",
        _done_line(data),
    ]
    assert lines[-2].startswith(
        f"Done: {len(data['waypoints'])} waypoints, 0 grasp changes, 0 breaking contacts, "
        "gripper rotation 30 degrees"
    )


def test_narration_of_an_infeasible_problem(box_file, tmp_path, capsys):
    # The solved problem of seed 1, with a tilt limit below the tilt of its initial
    # gripper: the problem breaks its own limit, so it is infeasible, and says why.
    assert (
        main(
            [
                "plan",
                str(box_file),
                "--random",
                "--seed",
                "1",
                "--grasp-seed",
                "1",
                "--out-dir",
                str(tmp_path),
            ]
        )
        == 0
    )
    problem = json.loads((tmp_path / "random-1-0000.json").read_text())["problem"]
    _, x, y, _ = problem["initial"]["gripper_quat_wxyz"]
    tilt = float(np.degrees(np.arccos(-(1.0 - 2.0 * (x * x + y * y)))))  # gripper z from straight down
    assert tilt > 12.0
    problem["tilt_limit_deg"] = 10.0
    capsys.readouterr()
    out = tmp_path / "infeasible"
    # Exit 1: the planner answered, and the answer is negative.
    assert main(["plan", str(box_file), "--problem", json.dumps(problem), "--out-dir", str(out)]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines == [
        "problem random-1-0000: infeasible (pivoting, tilt limit 10 deg)",
        f"No plan (infeasible): the initial gripper orientation is tilted {tilt:.1f} degrees, over the "
        "limit of 10",
        f"plan written to {out / 'random-1-0000.json'}",
    ]
    data = json.loads((out / "random-1-0000.json").read_text())
    assert data["status"] == "infeasible" and data["waypoints"] == []


def test_malformed_problem_lines_are_reported(box_file, tmp_path, capsys):
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"schema": "pivotplan.problem/1", "id": "x"}\nnot json\n')
    code = main(["plan", str(box_file), "--problems", str(bad), "--json", "--out-dir", str(tmp_path / "o")])
    assert code == 2
    rows = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [r["status"] for r in rows] == ["error", "error"]
    assert "'initial' is missing" in rows[0]["reason"] and "not valid JSON" in rows[1]["reason"]
    assert main(["plan", str(box_file)]) == 2  # no problem source given
    assert "exactly one of" in capsys.readouterr().err


def test_check_command_exit_codes(box_file, tmp_path, capsys):
    plans = tmp_path / "plans"
    assert (
        main(["plan", str(box_file), "--random", "--seed", "1", "--grasp-seed", "1", "--out-dir", str(plans)])
        == 0
    )
    (path,) = plans.glob("*.json")
    data = json.loads(path.read_text())
    assert data["status"] == "solved"  # seed 1 is a solved problem (see the narration test)
    capsys.readouterr()
    assert main(["check", str(path)]) == 0
    assert "valid" in capsys.readouterr().out
    data["settings"]["tilt_limit_deg"] = 0.0  # now every tilted waypoint breaks the rule
    data["problem"]["tilt_limit_deg"] = 0.0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    assert main(["check", str(bad), "--json"]) == 1
    out = json.loads(capsys.readouterr().out.splitlines()[0])
    assert out["valid"] is False and {v["rule"] for v in out["violations"]} >= {"tilt"}
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    assert main(["check", str(broken)]) == 2
    assert "not valid JSON" in capsys.readouterr().out


def test_warm_readies_the_kernels_and_says_so(capsys):
    assert main(["warm"]) == 0
    assert "kernels ready in" in capsys.readouterr().out
    assert main(["warm", "--robot", "kuka"]) == 2
    assert "unknown arm 'kuka'" in capsys.readouterr().err


@pytest.mark.slow
def test_a_cold_warm_says_it_is_compiling(tmp_path):
    # A fresh install (an empty numba cache): the compile is announced, not silent, and
    # the next run loads what it left.
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    cmd = [sys.executable, "-m", "pivotplan", "warm"]
    first = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert first.returncode == 0, first.stderr
    assert "compiling the planner's kernels once" in first.stderr
    second = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert second.returncode == 0 and "compiling" not in second.stderr
