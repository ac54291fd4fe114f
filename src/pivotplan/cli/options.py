"""Option types and option groups shared by the commands, and the exit codes."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ..errors import SettingsError

#: Exit codes, the same for every command: the command did its job and every verdict is
#: positive (every problem solved, every plan valid, every replay succeeded) ...
EXIT_OK = 0
#: ... it did its job and some verdict is negative (a problem the planner answers
#: infeasible, a plan that fails ``check``, a replay that fails). A plan file that is not
#: solved has no motion to judge: ``check`` and ``simulate`` report it and go on (exit 0).
EXIT_FAILED = 1
#: ... the input is wrong (unreadable, inconsistent or unwritable files, bad options):
#: one line on stderr says what and what to do.
EXIT_INPUT = 2
#: ... a bug of pivotplan's (one line; PIVOTPLAN_DEBUG=1 shows the traceback).
EXIT_INTERNAL = 3


def parse_hausdorff(text: str) -> float | str:
    text = text.strip()
    if text.endswith("%"):
        try:
            frac = float(text[:-1])
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"--hausdorff takes metres (e.g. 0.002) or a percentage (e.g. 1%), got {text!r}"
            ) from None
        if not (np.isfinite(frac) and 0 <= frac < 100):
            raise argparse.ArgumentTypeError("--hausdorff percentage must be in [0, 100)")
        return text
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--hausdorff takes metres (e.g. 0.002) or a percentage of the diagonal (e.g. 1%), got {text!r}"
        ) from None
    if not (np.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError("--hausdorff must be >= 0")
    return value


def parse_vec3(text: str) -> tuple[float, float, float]:
    """Three finite numbers ``x,y,z`` (commas or spaces), for --com and the workspace box."""
    try:
        parts = [float(p) for p in text.replace(",", " ").split()]
    except ValueError:
        parts = []
    if len(parts) != 3 or not all(np.isfinite(parts)):
        raise argparse.ArgumentTypeError(f"expected three numbers x,y,z in metres, got {text!r}")
    return (parts[0], parts[1], parts[2])


def parse_base(text: str) -> tuple[float, ...]:
    """``x,y,z`` or ``x,y,z,yaw_deg``: where the arm's base stands in the world."""
    try:
        parts = [float(p) for p in text.replace(",", " ").split()]
    except ValueError:
        parts = []
    if len(parts) not in (3, 4) or not all(np.isfinite(parts)):
        raise argparse.ArgumentTypeError(f"expected x,y,z[,yaw_deg] (metres, degrees), got {text!r}")
    return tuple(parts)


def arm_options(p: argparse.ArgumentParser, *, robot_help: str) -> None:
    """``--robot``, ``--robot-base`` and ``--gripper``: which arm, where, holding what (for
    ``export``, ``simulate`` and ``render``)."""
    g = p.add_argument_group("arm options")
    g.add_argument("--robot", default=None, help=robot_help)
    g.add_argument(
        "--robot-base",
        type=parse_base,
        default=None,
        metavar="X,Y,Z[,YAW_DEG]",
        help="the arm's base in the world (default: the plan's, else the arm's own in front of the table)",
    )
    g.add_argument(
        "--gripper",
        default=None,
        help="the hand the plan was made with, on the flange (default: 'default')",
    )


def robot_options(g, *, robot_help: str) -> None:
    """``--robot`` and ``--robot-base`` of the planning commands (``plan``, ``problems``)."""
    g.add_argument("--robot", default=None, help=robot_help)
    g.add_argument(
        "--robot-base",
        type=parse_base,
        default=None,
        metavar="X,Y,Z[,YAW_DEG]",
        help="the arm's base in the world (default: the arm's own, in front of the table)",
    )


def tilt_deg(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a tilt limit is a number of degrees, got {text!r}") from None
    if not 0 <= v <= 90:
        raise argparse.ArgumentTypeError(f"the tilt limit must be within 0 to 90 degrees, got {v:g}")
    return v


def finite(text: str, *, what: str, zero_ok: bool) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if not (np.isfinite(v) and (v >= 0 if zero_ok else v > 0)):
        raise argparse.ArgumentTypeError(
            f"expected {what}, finite and {'>=' if zero_ok else '>'} 0, got {v:g}"
        )
    return v


def positive(text: str) -> float:
    return finite(text, what="a number", zero_ok=False)


def length(text: str) -> float:
    return finite(text, what="a length in metres", zero_ok=True)


def friction(text: str) -> tuple[float, tuple[float, float] | None]:
    """``0.5`` (nominal; known within +-40%) or ``0.3:0.7`` (an interval): (nominal, range)."""
    lo_text, sep, hi_text = text.partition(":")
    if not sep:
        return finite(text, what="a friction coefficient", zero_ok=False), None
    lo = finite(lo_text, what="a friction coefficient", zero_ok=False)
    hi = finite(hi_text, what="a friction coefficient", zero_ok=False)
    if lo > hi:
        raise argparse.ArgumentTypeError(f"--friction LO:HI needs LO <= HI, got {text!r}")
    return (lo + hi) / 2.0, (lo, hi)


def force_ratio(text: str) -> float:
    if text.strip().lower() in ("inf", "none"):
        return float("inf")
    v = finite(text, what="a number of object weights (or inf)", zero_ok=False)
    if v < 1:
        raise argparse.ArgumentTypeError(f"the table force bound is at least 1 object weight, got {v:g}")
    return v


def object_options(p: argparse.ArgumentParser, *, batch: bool = False) -> None:
    """The OBJECT argument and the object options (``batch``: a folder or list is taken too)."""
    p.add_argument(
        "object",
        help="mesh file (STL/OBJ/PLY/OFF/GLB) or built-in name, e.g. ycb:035_power_drill"
        + ("; or a folder of meshes, or a .txt file of objects one per line, to build all" if batch else ""),
    )
    g = p.add_argument_group("object options")
    g.add_argument(
        "--units",
        choices=["m", "cm", "mm"],
        help="units of the mesh file (default: the collection's, else m)",
    )
    g.add_argument(
        "--normalize",
        action="store_true",
        help="scale the object to fit a 1 m cube (the paper's study)",
    )
    g.add_argument(
        "--hausdorff",
        type=parse_hausdorff,
        default="1%",
        help="Hausdorff bound of the simplified hull: metres, or a percentage of the diagonal (default 1%%)",
    )
    g.add_argument(
        "--grasp-seed",
        type=int,
        default=0,
        help="seed of the grasp sampler, part of the model (default 0; problems have their own --seed)",
    )
    g.add_argument("--com", type=parse_vec3, help="centre of mass x,y,z in the object frame, metres")
    g.add_argument(
        "--gripper",
        default=None,
        help="the hand: robotiq-2f85, robotiq-2f140, franka-hand, default (14 cm stroke), unit (for 1 m "
        "objects), or a JSON file of dimensions (default: 'default', 'unit' with --normalize)",
    )
    g.add_argument("--max-grasps", type=int, default=None, help="grasps kept after trimming (default 100)")
    g.add_argument(
        "--cache",
        default=None,
        help="model cache folder (default $PIVOTPLAN_CACHE or the user cache)",
    )
    g.add_argument("--no-cache", action="store_true", help="neither read nor write the model cache")


def planning_options(p: argparse.ArgumentParser, *, tilt: bool = True) -> None:
    g = p.add_argument_group("planning options")
    if tilt:  # bench poses its problems at its own tilt limits (--tilts)
        g.add_argument(
            "--tilt-limit-deg",
            type=tilt_deg,
            default=40.0,
            help="tilt limit for problems that do not give one (default 40)",
        )
    g.add_argument(
        "--friction",
        type=friction,
        default=(0.5, None),
        metavar="MU|LO:HI",
        help="table friction: a nominal value, known within +-40%%, or the interval it is known "
        "within, e.g. 0.3:0.7 (default 0.5, i.e. 0.3:0.7); slides are planned only where they "
        "hold for the whole interval; MU:MU trusts the value",
    )
    g.add_argument(
        "--no-robust",
        action="store_true",
        help="plan on the simplified hull only, without Theorem 3's contact sets",
    )
    g.add_argument("--workspace-min", type=parse_vec3, help="workspace box corner x,y,z (m)")
    g.add_argument("--workspace-max", type=parse_vec3, help="workspace box corner x,y,z (m)")
    g.add_argument(
        "--com-margin",
        type=length,
        default=None,
        help="uncertainty of the centre of mass, m (default 1%% of the object's diagonal)",
    )
    g.add_argument(
        "--lever-margin",
        type=length,
        default=None,
        help="least horizontal distance between grasp axis and table contact while pivoting, m, "
        "on top of what --height-error and --max-normal-force need (default 0)",
    )
    g.add_argument(
        "--grasp-error",
        type=length,
        default=0.0003,
        help="how far the fingertips may land from the planned grasp, m (default 0.0003)",
    )
    g.add_argument(
        "--height-error",
        type=length,
        default=0.0003,
        help="error of the grasp axis height over the table, m (default 0.0003): with the grasp "
        "error it turns a pivoting object by about dz / lever, so pivots keep the contact far "
        "enough from under the axis to stay within --pivot-error-deg",
    )
    g.add_argument(
        "--pivot-error-deg",
        type=positive,
        default=4.0,
        help="object-angle error that height and grasp errors may leave where a pivot ends "
        "(in a roll, at the goal, at a release; default 4)",
    )
    g.add_argument(
        "--pivot-swing-deg",
        type=positive,
        default=10.0,
        help="the larger error they may cause while a pivot goes on (default 10)",
    )
    robot_options(
        g,
        robot_help="an arm that must execute every held motion: ur5e or panda (default: none, only the "
        "workspace box and the tilt limit)",
    )
    g.add_argument(
        "--max-normal-force",
        type=force_ratio,
        default=10.0,
        metavar="WEIGHTS",
        help="largest table normal force while pivoting, in object weights (default 10; inf: no bound)",
    )


def gripper_from_arg(arg: str | None):
    from ..model.gripper import Gripper

    if arg is None:
        return None
    path = Path(arg)
    if not path.is_file():
        if path.suffix.lower() == ".json":
            raise SettingsError(f"--gripper {arg}: no such file")
        return Gripper.preset(arg)  # a preset name, or an error listing them
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SettingsError(f"cannot read gripper file {arg}: {exc}") from None
    if not isinstance(data, dict):
        raise SettingsError(f"gripper file {arg} must hold a JSON object of dimensions")
    return Gripper.from_dict(data)


def planner_settings(args):
    from ..planning.planner import PlannerSettings

    mu, mu_range = args.friction
    kw = {
        "tilt_limit_deg": getattr(args, "tilt_limit_deg", 40.0),
        "friction_table": mu,
        "friction_range": mu_range,
        "robust": not args.no_robust,
        "grasp_margin": args.grasp_error,
        "height_error": args.height_error,
        "pivot_error_deg": args.pivot_error_deg,
        "pivot_swing_deg": args.pivot_swing_deg,
        "max_normal_force": args.max_normal_force,
        "robot": args.robot,
        "robot_base": args.robot_base,
    }
    if args.workspace_min is not None:
        kw["workspace_min"] = args.workspace_min
    if args.workspace_max is not None:
        kw["workspace_max"] = args.workspace_max
    kw["com_margin"] = args.com_margin
    if args.lever_margin is not None:
        kw["lever_margin"] = args.lever_margin
    return PlannerSettings(**kw)


def dask_options(p: argparse.ArgumentParser, *, models: str) -> None:
    """``--dask [ADDRESS]`` and ``--dask-timeout``: run the work on a Dask cluster (the cluster extra).

    ``models`` says what the workers do about the object models (it differs by command).
    """
    g = p.add_argument_group("cluster options (the cluster extra: pip install 'pivotplan[cluster]')")
    g.add_argument(
        "--dask",
        nargs="?",
        const="local",
        default=None,
        metavar="ADDRESS",
        help="run on Dask: a bare --dask (put it after the objects) starts a local cluster of one process "
        "per core (or --workers), --dask tcp://HOST:8786 uses that scheduler's workers, which must read the "
        f"meshes at the same paths; {models}",
    )
    g.add_argument(
        "--dask-timeout",
        type=positive,
        default=10.0,
        metavar="SECONDS",
        help="how long to wait for the scheduler and its first worker (default 10)",
    )


def open_dask(args, *, workers: int | None):
    """The Dask executor of ``--dask`` (a context manager), or a SettingsError that names the extra."""
    try:
        from ..study.cluster import check_address, dask_executor
    except ImportError as exc:
        raise SettingsError(
            f"--dask needs Dask distributed ({exc.name or exc} is not installed): "
            "pip install 'pivotplan[cluster]'"
        ) from None
    check_address(args.dask)
    return dask_executor(args.dask, workers=workers, timeout_s=args.dask_timeout)
