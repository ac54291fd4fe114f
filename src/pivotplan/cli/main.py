"""The ``pivotplan`` command line.

Every command that takes an OBJECT accepts the same object options and reuses
the cached model. Errors in the input are reported as one line on stderr with
exit code 2; no traceback is shown unless ``PIVOTPLAN_DEBUG=1``.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

from .._version import __version__
from ..errors import PivotplanError
from . import bench_command, judge_commands, model_commands, plan_commands, robot_commands, show_commands
from .options import EXIT_INPUT, EXIT_INTERNAL, EXIT_OK
from .parser import Parser


def build_parser() -> Parser:
    parser = Parser(
        prog="pivotplan",
        description="Plan any-pose reorientation with pivoting (Hou, Jia, Mason, ICRA 2018).",
    )
    parser.add_argument("--version", action="version", version=f"pivotplan {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    model_commands.add_prepare(sub)
    model_commands.add_info(sub)
    plan_commands.add_problems(sub)
    plan_commands.add_plan(sub)
    plan_commands.add_warm(sub)
    judge_commands.add_check(sub)
    judge_commands.add_simulate(sub)
    robot_commands.add_export(sub)
    show_commands.add_render(sub)
    show_commands.add_diagram(sub)
    show_commands.add_view(sub)
    bench_command.add_bench(sub)
    model_commands.add_objects(sub)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:  # said by the command's own parser, so that its options are suggested
        _command_parser(parser, args.command).error(f"unrecognized arguments: {' '.join(extra)}")
    warnings.showwarning = _show_warning
    try:
        return args.func(args)
    except PivotplanError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `pivotplan info --json | head`: the reader left
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return EXIT_OK
    except OSError as exc:  # a file the user named cannot be read or written: theirs to fix
        print(f"error: {_os_error(exc)}", file=sys.stderr)
        return EXIT_INPUT
    except Exception as exc:  # an internal error: say so without a traceback
        if os.environ.get("PIVOTPLAN_DEBUG"):
            raise
        print(
            f"internal error: {type(exc).__name__}: {exc} "
            "(set PIVOTPLAN_DEBUG=1 for the traceback; "
            "please report it)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


def _command_parser(parser: Parser, command: str) -> Parser:
    """The sub-parser of ``command``."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices[command]
    return parser


def _os_error(exc: OSError) -> str:
    """An OSError in words: what, which file, what to do."""
    what = exc.strerror or type(exc).__name__
    where = f" {exc.filename}" if exc.filename else ""
    if exc.filename2:
        where += f" -> {exc.filename2}"
    return f"{what}:{where} (check that the path exists and is writable, or choose another)"
