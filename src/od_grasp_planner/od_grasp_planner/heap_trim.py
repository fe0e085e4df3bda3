"""Hand the heap that a node freed back to the system, after a capture (glibc ``malloc_trim``).

sim_node renders a depth image and builds a 0.8 MB cloud per capture on several threads; glibc
keeps the freed pages of each thread's arena resident, so its RSS swung between 240 and 390 MiB
from goal to goal and rose by 5-29 % per incarnation in the 200-goal soak (2026-12-16) with no
Python object retained (tracemalloc) and no growth in one thread (200 resets: +5.7 MiB, flattening).
Trimming after every capture bounds it for about 12 % more CPU per capture (0.5 ms for the trim,
the rest faulting the pages in again; alternating runs, 199 -> 222 ms median). Measured with a
cloud subscriber at 5 clouds/s over 40 resets (load 5-6): RSS 186-288 MiB untrimmed, 136-207 MiB
trimmed after every capture, 144-331 MiB trimmed on a 5 s timer instead (the peaks come from the
captures themselves). Fixing glibc's mmap threshold instead doubled the render's CPU time.

planner_node trims after each request (``trim_heap_after_plan``): the fall predictor builds a
pybullet world per prediction on the executor's threads, and one incarnation rose 120 -> 232 MiB
in 17 goals of a soak (2026-12-16). Without ROS, 40 plans of random 1-2-object tables in one
thread: 97 -> 108 MiB untrimmed, 95-96 MiB trimmed. (Here, in od_grasp_planner, so that both nodes
can use it.)

Trimming does not return what stays fragmented in up to 8 x cores arenas (glibc's default for
a process with many threads: rclpy's executor, Fast DDS's own). Every node therefore limits
itself to ``NODE_MALLOC_ARENAS`` (2) arenas before rclpy starts any thread (``limit_malloc_arenas``,
glibc ``mallopt(M_ARENA_MAX)``, the same as ``MALLOC_ARENA_MAX=2``, which a user's environment
still overrides). Soak (fifth shift, 100 plain and cancelled goals, no kills, the same seeds):
planner_node +13.8 % (164 -> 187 MiB, rising in steps to the end) with the default arenas, +6.5 %
(143 -> 157 MiB, flat from goal 60) with 2; executor_node +5.7 / +3.4 %; sim_node +13.0 / +13.6 %
(its slow creep is not the arenas).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os

M_ARENA_MAX = -8  # glibc's mallopt parameter number (malloc.h)
NODE_MALLOC_ARENAS = 2


@functools.cache
def _libc_function(symbol: str):
    name = ctypes.util.find_library("c")
    try:
        return getattr(ctypes.CDLL(name), symbol) if name else None
    except (OSError, AttributeError):
        return None


def _malloc_trim():
    return _libc_function("malloc_trim")


def limit_malloc_arenas(count: int = NODE_MALLOC_ARENAS) -> bool:
    """At most ``count`` malloc arenas for this process (True when glibc took it; False where there
    is no glibc, or when MALLOC_ARENA_MAX is set in the environment: the user's choice stands).
    Call before threads start: an arena a thread already has stays."""
    if count < 1:
        raise ValueError(f"count must be at least 1, got {count}")
    mallopt = _libc_function("mallopt")
    if mallopt is None or os.environ.get("MALLOC_ARENA_MAX"):
        return False
    return bool(mallopt(M_ARENA_MAX, int(count)))


def trim_heap() -> bool:
    """Release free heap pages of every arena (True when glibc did; False where there is no glibc)."""
    trim = _malloc_trim()
    return bool(trim(0)) if trim is not None else False
