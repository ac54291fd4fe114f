"""Saying so when something is slow: a one-shot notice after a delay."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterator

__all__ = ["notice_if_slow"]


@contextlib.contextmanager
def notice_if_slow(notice: Callable[[], None] | None, seconds: float = 1.0) -> Iterator[None]:
    """Call ``notice()`` once, from a timer thread, if the block takes more than ``seconds``
    (numba compiling a kernel on a fresh install, say); nothing if it is quicker, or
    without a notice."""
    timer = threading.Timer(seconds, notice) if notice is not None else None
    if timer is not None:
        timer.daemon = True
        timer.start()
    try:
        yield
    finally:
        if timer is not None:
            timer.cancel()
