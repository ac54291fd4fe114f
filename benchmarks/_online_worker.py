"""Worker of ``online_planning.py``: plans the given problems with the pivotplan found on
``sys.path`` (the current tree or an older commit's) and writes one JSON line per problem.

    python _online_worker.py JOB.json OUT.jsonl

``JOB.json``: ``{"objects": [{"object": "dexnet:mug", "normalize": true,
"problems": "mug.jsonl"}, ...], "planners": ["pivoting", "pick_and_place"]}``. For each
object and planner a warm :class:`PlanningContext` is made and one problem is planned
untimed (kernel compilation, caches); then every problem is timed. Kept to the API every
version of pivotplan since the study has: ``prepare``, ``PlanningContext``, ``plan``,
``load_problems``. The solved plans' poses go to ``OUT.jsonl.npz``, keyed
``planner|object|problem id``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402


def _motion(plan) -> tuple[str, np.ndarray]:
    """The plan's modes and grasps as text, and its poses ``(n, 14)``: object position and
    quaternion, gripper position and quaternion."""
    text = " ".join(f"{w.mode}:{w.grasp}" for w in plan.waypoints)
    poses = [
        [*w.object_pos, *w.object_quat_wxyz, *w.gripper_pos, *w.gripper_quat_wxyz] for w in plan.waypoints
    ]
    return text, np.array(poses, dtype=float).reshape(-1, 14)


def main(job_path: str, out_path: str) -> None:
    import pivotplan
    from pivotplan.planning.planner import PlanningContext, plan
    from pivotplan.plans.problem import load_problems

    with open(job_path) as f:
        job = json.load(f)
    motions: dict[str, np.ndarray] = {}
    with open(out_path, "w") as out:
        for item in job["objects"]:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                model = pivotplan.prepare(item["object"], normalize=item["normalize"])
            problems = load_problems(item["problems"])
            for planner in job["planners"]:
                ctx = PlanningContext(model)
                plan(model, problems[0], planner, context=ctx)  # warm: not timed
                for p in problems:
                    c0, t0 = time.process_time(), time.perf_counter()
                    result = plan(model, p, planner, context=ctx)
                    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                    row = {
                        "object": item["object"],
                        "planner": planner,
                        "id": p.id,
                        "tilt": p.tilt_limit_deg,
                        "status": str(result.status),
                        "reason": result.reason,
                        "ms": wall * 1000.0,
                        "cpu_ms": cpu * 1000.0,
                        "rotation": result.stats.get("gripper_rotation_deg") if result.solved else None,
                        "waypoints": len(result.waypoints),
                    }
                    if result.solved:
                        key = f"{planner}|{item['object']}|{p.id}"
                        text, motions[key] = _motion(result)
                        row["motion"] = text
                    out.write(json.dumps(row) + "\n")
                out.flush()
            print(f"  {item['object']}: {len(problems)} problems", file=sys.stderr, flush=True)
    np.savez(out_path + ".npz", **motions)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
