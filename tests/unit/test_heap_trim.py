"""glibc heap control the nodes use: at most 2 malloc arenas unless the environment chose."""

import os
import subprocess
import sys

import pytest

from od_grasp_planner.heap_trim import limit_malloc_arenas

GLIBC = sys.platform.startswith("linux")


@pytest.mark.skipif(not GLIBC, reason="glibc only")
def test_arenas_are_limited_unless_the_environment_chose(monkeypatch):
    code = "from od_grasp_planner.heap_trim import limit_malloc_arenas; print(limit_malloc_arenas(2))"
    env = {k: v for k, v in os.environ.items() if k != "MALLOC_ARENA_MAX"}
    assert subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True).stdout.strip() == "True"
    env["MALLOC_ARENA_MAX"] = "4"
    assert subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True).stdout.strip() == "False"
    with pytest.raises(ValueError, match="at least 1"):
        limit_malloc_arenas(0)

