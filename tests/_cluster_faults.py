"""Batch functions for the cluster tests: the real study batch, with a fault injected.

Kept apart from the test module (no pytest, no fixtures): the Dask workers import it by
name to run the batches the tests submit.
"""

from __future__ import annotations

import os

from pivotplan.study.run import study_batch


def dies_once(spec, tilt, settings, *, cache=None, marker: str, kill: tuple[str, float]):
    """:func:`study_batch`, except that the first run of the batch ``kill`` (object, tilt
    limit) ends its own process at once (no exception, no cleanup: as a worker killed by
    the machine), leaving ``marker`` (its pid) to say that it did."""
    if (str(spec), float(tilt)) == kill:
        try:
            with open(marker, "x") as f:  # exclusive: only the first run
                f.write(f"killed worker {os.getpid()}\n")
        except FileExistsError:
            pass
        else:
            os._exit(1)
    return study_batch(spec, tilt, settings, cache=cache)
