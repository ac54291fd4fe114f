"""In CI missing test data is a failure, not a skip (``PIVOTPLAN_REQUIRE_DATA``).

``.ci/run`` sets ``PIVOTPLAN_REQUIRE_DATA=1``; tests/conftest.py then refuses to start a
session without the Dex-Net meshes, saying where it looked. Without the variable the
tests that need them skip, as on a laptop without the data.
"""

import os
import subprocess
import sys

from .conftest import REPO

# A test that needs the Dex-Net meshes (skipped without them) and one that needs nothing.
NEEDS_DATA = "tests/test_check.py::test_valid_plans_pass[dexnet-mug]"
NEEDS_NOTHING = "tests/test_problem.py::test_valid_problem_round_trip"


def _pytest(test: str, objects, require: str | None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "PIVOTPLAN_REQUIRE_DATA"}
    env["PIVOTPLAN_OBJECTS"] = str(objects)
    if require is not None:
        env["PIVOTPLAN_REQUIRE_DATA"] = require
    return subprocess.run(
        [sys.executable, "-m", "pytest", test, "-q", "-p", "no:cacheprovider"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_missing_data_fails_when_required(tmp_path):
    r = _pytest(NEEDS_DATA, tmp_path, "1")
    out = r.stdout + r.stderr
    assert r.returncode != 0, out
    assert str(tmp_path / "dexnet") in out and "PIVOTPLAN_OBJECTS" in out
    assert "PIVOTPLAN_REQUIRE_DATA" in out
    # Any test: the session does not start without the data.
    assert _pytest(NEEDS_NOTHING, tmp_path, "1").returncode != 0


def test_missing_data_skips_otherwise(tmp_path):
    for require in (None, "0", ""):
        r = _pytest(NEEDS_DATA, tmp_path, require)
        assert r.returncode == 0 and "1 skipped" in r.stdout, r.stdout + r.stderr


def test_required_data_that_is_there_lets_the_session_run(tmp_path):
    (tmp_path / "dexnet").mkdir()
    (tmp_path / "dexnet" / "placeholder.stl").write_text("solid placeholder\nendsolid placeholder\n")
    r = _pytest(NEEDS_NOTHING, tmp_path, "1")
    assert r.returncode == 0 and "1 passed" in r.stdout, r.stdout + r.stderr
