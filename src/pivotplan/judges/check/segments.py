"""Segments: consecutive rows of a flat array that belong together (a waypoint's touching
vertices, a window's boxes), and the index arithmetic that gathers and reduces them."""

from __future__ import annotations

import numpy as np

__all__ = ["run_starts", "spread"]


def spread(size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For segments of ``size`` ``(s,)`` rows, each row's segment and its place within it.

    Returns
    -------
    owner : (m,) int
        ``m = size.sum()``; the segment of each row, ascending.
    place : (m,) int
        0, 1, ... ``size[owner] - 1`` within each segment.
    """
    owner = np.repeat(np.arange(len(size)), size)
    return owner, np.arange(len(owner)) - (np.cumsum(size) - size)[owner]


def run_starts(values: np.ndarray) -> np.ndarray:
    """``(n,)`` bool: where a run of equal consecutive values starts."""
    return np.concatenate(([True], values[1:] != values[:-1]))
