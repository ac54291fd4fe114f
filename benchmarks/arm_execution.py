"""Arm execution at real size: do the UR5e and the Panda follow the solved plans, and pass the checker?

YCB objects at their true size (or, `--family dexnet`, the paper's 13 Dex-Net objects at
the size of their files, 5.7-15.8 cm), prepared for two grippers (the Robotiq 2F-85 preset
and the default 14 cm gripper); problems sampled per object and tilt limit as in
`validity_real_size.py` (the same seeds), solved by the pivoting planner. Every solved
plan is exported for each arm from its default base (`export_trajectory`, with the
gripper's flange mounting and the object's bounding-box diagonal as its size) and
every exported trajectory is checked (`check_trajectory`). Prints, per arm, gripper
and tilt limit: the solved plans, how many were exported and how many of those pass
the checker (it should be all), the refusals by rule, the export time per exported
plan and its samples; for a UR arm also the time `ur_follow_many` takes to follow
the plan's waypoints from all 8 IK branches at the first one, and in how many plans
some branch reaches every waypoint (waypoints only: no free-motion steps, no jump or
table check, so it is a necessary condition for an export, not the exporter's rule).
Then every trajectory that fails the checker, with its rules.

    python benchmarks/arm_execution.py [--n 10] [--tilts 40,60] [--arms ur5e,panda]
        [--objects 038_padlock,...] [--grippers robotiq-2f85,default] [--seed 0] [--workers 1]
        [--arm-aware] [--replay N]

With ``--replay N`` the first N checked trajectories per arm and object/gripper pair are
also replayed in MuJoCo with the arm (``simulate_trajectory``), and the table says how
many succeed. Exports pass the object's mesh, so the links are checked against it.
"""

from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402

import numpy as np  # noqa: E402

# The problems of validity_real_size.py (same seeds per object and tilt limit).
from validity_real_size import _problems  # noqa: E402

# Accepted by `prepare` with both grippers; bounding-box diagonals 10-38 cm.
OBJECTS = (
    "038_padlock 061_foam_brick 007_tuna_fish_can 009_gelatin_box 005_tomato_soup_can 025_mug "
    "035_power_drill 048_hammer"
).split()
GRIPPERS = ("robotiq-2f85", "default")
# The paper's 13 Dex-Net objects at the size of their files (millimetres): 5.7-15.8 cm.
DEXNET = (
    "bar_clamp chair climbing_hold clipper endstop_holder mug nozzle part1 part3 pipe_connector_simplified "
    "power_plug turbine_housing_simplified vase_simplified"
).split()
RULES = ("unreachable", "joint-limit", "branch-jump", "arm-collision")


def run_job(job: tuple) -> list[dict]:
    """Prepare one object for one gripper, plan its problems and export every solved plan."""
    import pivotplan
    from pivotplan.model.gripper import Gripper
    from pivotplan.planning.planner import PlannerSettings, PlanningContext
    from pivotplan.robots import arm as arm_named

    family, name, gripper_name, n, tilts, seed, arm_names, arm_aware, replay = job
    gripper = Gripper.preset(gripper_name)
    T_flange_gripper = gripper.flange_to_gripper()
    arms = [arm_named(a) for a in arm_names]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = pivotplan.prepare(f"{family}:{name}", gripper=gripper)
    except pivotplan.PivotplanError as exc:
        return [{"object": name, "gripper": gripper_name, "refused": str(exc)}]
    size = float(model.mesh.diagonal)
    # Plain planning, then every arm; or (--arm-aware) each arm planning for itself.
    contexts = (
        [(PlanningContext(model, PlannerSettings(robot=a.name)), [a]) for a in arms]
        if arm_aware
        else [(PlanningContext(model), arms)]
    )
    rows = []
    for ctx, ctx_arms in contexts:
        rows += _plan_and_export(
            model, name, gripper_name, n, tilts, seed, ctx, ctx_arms, size, T_flange_gripper, replay
        )
    return rows


def _plan_and_export(
    model, name, gripper_name, n, tilts, seed, ctx, arms, size, T_flange_gripper, replay
) -> list[dict]:
    from pivotplan.execute.export import ExportError, export_trajectory
    from pivotplan.geometry.rotations import transform_from_pose
    from pivotplan.judges.trajectory import check_trajectory
    from pivotplan.planning.planner import plan
    from pivotplan.robots.ur_ik import ur_follow_many, ur_ik_batch

    rows = []
    replayed: dict = {}
    for tilt in tilts:
        for prob in _problems(model, name, tilt, n, seed):
            t_plan = time.perf_counter()
            p = plan(model, prob, context=ctx)
            t_plan = time.perf_counter() - t_plan
            planner_arm = ctx.reach.arm.name if ctx.reach is not None else "none"
            rows.append(
                {
                    "object": name,
                    "gripper": gripper_name,
                    "tilt": tilt,
                    "problem": prob.id,
                    "planned_for": planner_arm,
                    "solved": bool(p.solved),
                    "plan_ms_all": t_plan * 1e3,
                }
            )
            if not p.solved:
                continue
            T_world_gripper = np.array(
                [transform_from_pose(w.gripper_pos, w.gripper_quat_wxyz) for w in p.waypoints]
            )
            for a in arms:
                row = {
                    "object": name,
                    "gripper": gripper_name,
                    "tilt": tilt,
                    "problem": prob.id,
                    "arm": a.name,
                    "plan_ms": t_plan * 1e3,
                }
                t0 = time.perf_counter()
                try:
                    traj = export_trajectory(
                        p, a, T_flange_gripper, object_size=size, object_points=model.mesh.vertices
                    )
                except ExportError as exc:
                    row.update(export_s=time.perf_counter() - t0, refused=exc.rule, message=str(exc))
                else:
                    row.update(export_s=time.perf_counter() - t0, samples=len(traj))
                    report = check_trajectory(traj, p)
                    row["check"] = report.ok
                    row["rules"] = ";".join(sorted({v.rule for v in report.violations}))
                    row["violations"] = [v.message for v in report.violations[:3]]
                    if replay and report.ok and replayed.get(a.name, 0) < replay:
                        from pivotplan.judges.replay.arm_engine import simulate_trajectory

                        replayed[a.name] = replayed.get(a.name, 0) + 1
                        t0 = time.perf_counter()
                        sim = simulate_trajectory(p, traj, model.mesh.vertices, model.mesh.faces)
                        row.update(replay_s=time.perf_counter() - t0, replay_ok=bool(sim.success))
                if a.kinematics == "ur-dh":
                    T_base_flange = (
                        np.linalg.inv(a.T_world_base) @ T_world_gripper @ np.linalg.inv(T_flange_gripper)
                    )
                    t0 = time.perf_counter()
                    q0, ok = ur_ik_batch(a, T_base_flange[:1], q_ref=a.q_home)
                    _, reached = ur_follow_many(a, T_base_flange, q0[0, ok[0]])
                    row["follow_ms"] = (time.perf_counter() - t0) * 1e3
                    row["followed"] = bool(np.any(reached == len(T_base_flange)))
                    row["waypoints"] = len(T_base_flange)
                rows.append(row)
    return rows


def _pct(x: list[float], q: float) -> float:
    return float(np.percentile(x, q)) if x else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10, help="problems per object, gripper and tilt limit")
    parser.add_argument("--family", choices=("ycb", "dexnet"), default="ycb", help="object collection")
    parser.add_argument("--objects", default=None, help="comma-separated names (default: the family's list)")
    parser.add_argument("--tilts", default="40,60", help="tilt limits, degrees")
    parser.add_argument("--grippers", default=",".join(GRIPPERS), help="gripper presets")
    parser.add_argument("--arms", default="ur5e,panda")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1, help="processes (times are per process)")
    parser.add_argument(
        "--arm-aware",
        action="store_true",
        help="each arm plans for itself (PlannerSettings(robot=...)) instead of exporting plain plans",
    )
    parser.add_argument(
        "--replay",
        type=int,
        default=0,
        help="replay the first N checked trajectories per arm and object/gripper pair in MuJoCo with the arm",
    )
    args = parser.parse_args()
    tilts = [float(t) for t in args.tilts.split(",")]
    arms = args.arms.split(",")
    jobs = [
        (args.family, name, g, args.n, tilts, args.seed, arms, args.arm_aware, args.replay)
        for name in (args.objects.split(",") if args.objects else OBJECTS if args.family == "ycb" else DEXNET)
        for g in args.grippers.split(",")
    ]
    t_start = time.perf_counter()
    rows: list[dict] = []
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
        for job, part in zip(jobs, pool.map(run_job, jobs), strict=True):
            rows += part
            print(
                f"  {job[1]} / {job[2]}: {len(part)} exports ({time.perf_counter() - t_start:.0f} s)",
                flush=True,
            )
    refused_objects = [r for r in rows if "refused" in r and "arm" not in r]
    problems = [r for r in rows if "planned_for" in r]
    rows = [r for r in rows if "arm" in r]
    print(
        f"{len(jobs)} {args.family} object/gripper pairs ({len(refused_objects)} refused by prepare), "
        f"{args.n} problems "
        f"each at tilt limits {args.tilts}, seed {args.seed}; {time.perf_counter() - t_start:.0f} s on "
        f"{args.workers} worker(s); "
        + ("arm-aware planning" if args.arm_aware else "plain planning, then export")
    )
    for r in refused_objects:
        print(f"  refused: {r['object']} / {r['gripper']}: {r['refused'][:120]}")
    print()
    print(
        "| arm | gripper | tilt | solved | exported | pass check | unreachable | joint-limit | branch-jump "
        "| arm-collision | export s median / p95 | samples median | UR follow 8 branches ms median / p95 "
        "| a branch through all waypoints | planning ms median | replay with the arm |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    grippers = args.grippers.split(",")
    groups = [(a, g, t) for a in arms for g in grippers for t in tilts] + [(a, "all", None) for a in arms]
    for a, g, t in groups:
        sel = [r for r in rows if r["arm"] == a and g in ("all", r["gripper"]) and t in (None, r["tilt"])]
        if not sel:
            continue
        done = [r for r in sel if "samples" in r]
        times = [r["export_s"] for r in done]
        follow = [r["follow_ms"] for r in sel if "follow_ms" in r]
        refused = [sum(r.get("refused") == rule for r in sel) for rule in RULES]
        follow_cell = f"{np.median(follow):.2f} / {_pct(follow, 95):.2f}" if follow else "-"
        followed = f"{sum(r['followed'] for r in sel)}/{len(sel)}" if follow else "-"
        print(
            f"| {a} | {g} | {'all' if t is None else f'{t:g}'} | {len(sel)} | {len(done)} | "
            f"{sum(r['check'] for r in done)}/{len(done)} | " + " | ".join(str(k) for k in refused) + " | "
            f"{_pct(times, 50):.2f} / {_pct(times, 95):.2f} | "
            f"{_pct([r['samples'] for r in done], 50):.0f} | {follow_cell} | {followed} | "
            f"{_pct([r['plan_ms'] for r in sel], 50):.1f} | "
            + (
                f"{sum(r['replay_ok'] for r in sel if 'replay_ok' in r)}/{sum('replay_ok' in r for r in sel)}"
                if any("replay_ok" in r for r in sel)
                else "-"
            )
            + " |"
        )
    print()
    print("Planning, every problem (solved or not), per arm the planner planned for:")
    print()
    print("| planned for | tilt | problems | solved | planning ms median / p95 |")
    print("|---|---|---|---|---|")
    for who in sorted({r["planned_for"] for r in problems}):
        for t in [*tilts, None]:
            sel = [r for r in problems if r["planned_for"] == who and t in (None, r["tilt"])]
            ms = [r["plan_ms_all"] for r in sel]
            label = "all" if t is None else f"{t:g}"
            print(
                f"| {who} | {label} | {len(sel)} | {sum(r['solved'] for r in sel)} | "
                f"{_pct(ms, 50):.1f} / {_pct(ms, 95):.1f} |"
            )
    bad = [r for r in rows if r.get("check") is False]
    print()
    print(f"Trajectories that fail the checker: {len(bad)}")
    for r in bad:
        print(
            f"  {r['arm']} {r['gripper']} {r['problem']}: {r['rules']}: {' | '.join(r['violations'])[:160]}"
        )
    for r in rows:
        if r.get("replay_ok") is False:
            print(f"  replay failed: {r['arm']} {r['gripper']} {r['problem']}")
    print()
    print("Refusals:")
    for r in rows:
        if r.get("refused") in RULES:
            print(f"  {r['arm']} {r['gripper']} {r['problem']}: {r['message'][:150]}")
    other = [r for r in rows if r.get("refused") not in (None, *RULES)]
    for r in other:
        print(f"  {r['arm']} {r['gripper']} {r['problem']}: refused by another rule: {r['message'][:160]}")


if __name__ == "__main__":
    main()
