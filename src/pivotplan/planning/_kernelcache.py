"""numba's on-disk cache for a kernel that calls kernels of other files.

numba keys a cached kernel by the stamp of the one file that defines it: a kernel that
calls kernels defined in other files would keep their old machine code after those files
change (numba issues #1833 and #9483; numba links the callees into the caller's cached
code). :func:`guard_cache` keeps, beside the kernel's cache, the stamps of the files it
depends on and empties the kernel's cache when they differ, so that numba compiles it
again. Reading this module needs no numba.
"""

from __future__ import annotations

import os
from types import ModuleType

__all__ = ["guard_cache"]


def guard_cache(kernel, *modules: ModuleType) -> bool:
    """Empty ``kernel``'s on-disk cache when a file of ``modules`` changed since it was cached.

    Parameters
    ----------
    kernel : numba dispatcher
        Made with ``cache=True``; call this before its first call (module import time).
    *modules : module
        The modules whose kernels it calls (their files' size and modification time, as
        numba stamps a kernel's own file).

    Returns
    -------
    bool
        Whether the cache was emptied (False also when the kernel has no on-disk cache or
        its folder cannot be written: then numba does not cache it either).
    """
    cache = getattr(kernel, "_cache", None)
    folder = getattr(cache, "cache_path", None)
    if cache is None or folder is None:
        return False
    stamps = []
    for mod in modules:
        st = os.stat(str(mod.__file__))
        stamps.append(f"{mod.__name__} {st.st_mtime_ns} {st.st_size}")
    text = "\n".join(stamps) + "\n"
    path = os.path.join(folder, f"{kernel.__module__.rsplit('.', 1)[-1]}.{kernel.__qualname__}.deps")
    try:
        with open(path, encoding="ascii") as f:
            if f.read() == text:
                return False
    except (OSError, UnicodeDecodeError):
        pass
    try:
        cache.flush()
        os.makedirs(folder, exist_ok=True)
        tmp = f"{path}.{os.getpid()}.tmp"
        with open(tmp, "w", encoding="ascii") as f:
            f.write(text)
        os.replace(tmp, path)  # a reader sees the old stamps or the new, never half
    except OSError:
        return False
    return True
