"""Progress bars on stderr for the long steps (tqdm, only on a terminal)."""

from __future__ import annotations

import sys
from typing import Any


class Bar:
    """A tqdm progress bar per pipeline stage, on stderr, only for terminals."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.bar: Any = None  # a tqdm bar (tqdm ships no type stubs)
        self.stage: str | None = None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        from tqdm import tqdm

        if stage != self.stage:
            self.close()
            self.stage = stage
            self.bar = tqdm(total=total, desc=f"{stage:>15}", leave=False, file=sys.stderr)
        if self.bar.total != total:
            self.bar.total = total
        self.bar.n = done
        self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


class ItemBar:
    """A progress bar over a command's items (problems, plan files) on stderr, only on a
    terminal; the command's lines print above it with :func:`say`."""

    def __init__(self, total: int, desc: str, unit: str, *, enabled: bool):
        self.bar: Any = None
        if enabled and total > 1 and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=desc, unit=unit, leave=False, file=sys.stderr)

    def update(self, done: int) -> None:
        """``done`` items are finished."""
        if self.bar is not None:
            self.bar.n = done
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def say(text: str) -> None:
    """Print a line of results on stdout, above a progress bar if one is shown."""
    from tqdm import tqdm

    tqdm.write(text, file=sys.stdout)


def warm_arm(robot: str | None) -> None:
    """Load the compiled path tracker of a numerical arm (the Panda), saying so on stderr
    when it must be compiled; nothing for a UR arm (closed form) or none."""
    if robot is None:
        return
    from ..robots import arm
    from ..robots.batch_ik import warm_up_tracker

    if arm(robot).kinematics == "ur-dh":
        return

    def notice() -> None:
        print(
            "compiling the arm's path tracker once (about 10 s; later runs reuse it) ...",
            file=sys.stderr,
            flush=True,
        )

    warm_up_tracker(notice)


def warm_planner() -> None:
    """Load the planner's compiled kernels, saying so on stderr when they must be compiled."""
    from ..planning.context import warm_up

    def notice() -> None:
        print(
            "compiling the planner's kernels once (one to two minutes; later runs reuse them) ...",
            file=sys.stderr,
            flush=True,
        )

    warm_up(notice)
