"""The guard of numba's on-disk cache for kernels calling kernels of other files."""

import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("numba")

_CALLEE = "from numba import njit\n\n\n@njit(cache=True)\ndef g():\n    return {value}\n"
_CALLER = textwrap.dedent(
    """
    import sys

    from numba import njit

    import callee
    from pivotplan.planning._kernelcache import guard_cache


    @njit(cache=True)
    def f():
        return callee.g()


    emptied = guard_cache(f, callee) if sys.argv[1] == "guarded" else False
    print(f(), emptied)
    """
)


def _run(folder, mode):
    cmd = [sys.executable, str(folder / "caller.py"), mode]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=folder, check=True)
    value, emptied = out.stdout.split()
    return int(value), emptied == "True"


@pytest.mark.parametrize("mode", ["unguarded", "guarded"])
def test_a_changed_callee_file_recompiles_the_guarded_caller_only(tmp_path, mode):
    # numba stamps a cached kernel with its own file only: after the callee's file changes,
    # the unguarded caller still runs the callee's old code (numba issue #1833); the
    # guarded one empties its cache once and runs the new code.
    (tmp_path / "caller.py").write_text(_CALLER)
    (tmp_path / "callee.py").write_text(_CALLEE.format(value=1))
    assert _run(tmp_path, mode) == (1, mode == "guarded")  # first run: compiled and cached
    assert _run(tmp_path, mode) == (1, False)  # loaded from the cache
    (tmp_path / "callee.py").write_text(_CALLEE.format(value=22))  # another size, another time
    if mode == "unguarded":
        assert _run(tmp_path, mode) == (1, False)  # the stale code: why the guard exists
    else:
        assert _run(tmp_path, mode) == (22, True)
        assert _run(tmp_path, mode) == (22, False)


def test_a_kernel_without_an_on_disk_cache_is_left_alone():
    # Without cache=True numba keeps nothing on disk: there is nothing to empty and no
    # stamp file to write.
    from numba import njit

    from pivotplan.planning import _positions
    from pivotplan.planning._kernelcache import guard_cache

    @njit
    def f():
        return 1

    assert guard_cache(f, _positions) is False
    assert f() == 1
