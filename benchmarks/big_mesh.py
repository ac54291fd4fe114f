"""Big-mesh benchmark: `pivotplan prepare` of scans of up to 5 million faces.

Writes the test meshes (a scan-like rounded block with bumps and 20 um of noise, and a
smooth ball, from subdivided icospheres, 8 cm across) into a folder, then runs
``pivotplan prepare FILE --no-cache`` on each in its own process and prints a Markdown
table: faces in the file, faces kept, the error bound of the reduction (the file's
surface to the reduced one) and the measured distance back, both as a share of the
diagonal, what happened, wall time, and the prepare process's own CPU time and peak
resident memory.

    python benchmarks/big_mesh.py [--dir DIR] [--sizes 7,8,9] [--shapes scan,ball]

Sizes are icosphere subdivisions: 7 is 327,680 faces, 8 is 1,310,720, 9 is 5,242,880.
Meshes already in DIR are reused. The machine's other work makes timings noisy; CPU time
is the process's own.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def write_mesh(shape: str, subdivisions: int, path: Path) -> None:
    """The test mesh, written by a child process (trimesh's subdivision of 5 million faces
    takes 2 GB, which the measured process must not inherit)."""
    code = f"""
import numpy as np, trimesh
sphere = trimesh.creation.icosphere(subdivisions={subdivisions})
v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces)
if {shape!r} == "ball":
    v = 0.04 * v
else:  # a rounded 8 x 6 x 4 cm block with low bumps and 20 um of scanner noise
    block = v / ((np.abs(v) ** 6).sum(axis=1) ** (1 / 6))[:, None] * np.array([0.04, 0.03, 0.02])
    bumps = 0.0008 * np.sin(9 * v[:, 0]) * np.cos(7 * v[:, 1]) * np.sin(5 * v[:, 2] + 1)
    noise = np.random.default_rng(0).normal(0.0, 2e-5, len(v))
    v = block + (bumps + noise)[:, None] * v
trimesh.Trimesh(v, f, process=False).export({str(path)!r})
"""
    subprocess.run([sys.executable, "-c", code], check=True)


def measure(path: Path) -> dict:
    """``pivotplan prepare --json`` on one mesh, in a child: its result, wall time, and the
    child's own CPU time and peak RSS (``os.wait4``: of that process alone)."""
    with tempfile.TemporaryFile(mode="w+") as out, tempfile.TemporaryFile(mode="w+") as err:
        t = time.perf_counter()
        child = subprocess.Popen(
            [sys.executable, "-m", "pivotplan", "prepare", str(path), "--no-cache", "--json"],
            stdout=out,
            stderr=err,
        )
        _, status, usage = os.wait4(child.pid, 0)
        wall = time.perf_counter() - t
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read().strip()
    result = {
        "rc": os.waitstatus_to_exitcode(status),
        "wall": wall,
        "cpu": usage.ru_utime + usage.ru_stime,
        "peak_mb": usage.ru_maxrss / 1024,
    }
    if result["rc"] == 0:
        result["summary"] = json.loads(stdout)
    else:
        result["error"] = stderr.splitlines()[-1] if stderr else "?"
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dir", type=Path, default=None, help="folder for the test meshes")
    parser.add_argument("--sizes", default="7,8,9", help="icosphere subdivisions (9: 5.2 M faces)")
    parser.add_argument("--shapes", default="scan,ball", help="scan (rounded noisy block), ball")
    args = parser.parse_args()
    folder = args.dir or Path(tempfile.gettempdir()) / "pivotplan-big-meshes"
    folder.mkdir(parents=True, exist_ok=True)
    sizes = [int(s) for s in args.sizes.split(",")]
    shapes = args.shapes.split(",")

    print(
        "| mesh | faces in | faces kept | bound (% diag) | back (% diag) | result | wall s | "
        "CPU s | peak RSS MB |"
    )
    print("|---|---:|---:|---:|---:|---|---:|---:|---:|")
    for size in sizes:
        for shape in shapes:
            path = folder / f"{shape}{size}.stl"
            if not path.exists():
                write_mesh(shape, size, path)
            r = measure(path)
            faces_in = f"{20 * 4**size:,}"
            if r["rc"] == 0:
                s = r["summary"]
                red = s.get("reduction")
                kept = f"{s['faces']:,}"
                bound = f"{100 * red['bound_fraction']:.3f}" if red else "-"
                back = f"{100 * red['back_fraction']:.3f}" if red else "-"
                result = f"model: {s['placements']} placements, {s['grasps']} grasps"
            else:
                kept = bound = back = "-"
                result = f"exit {r['rc']}: {r['error'][:90]}"
            print(
                f"| {path.name} | {faces_in} | {kept} | {bound} | {back} | {result} | {r['wall']:.1f} | "
                f"{r['cpu']:.1f} | {r['peak_mb']:.0f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
