"""A small shared thread pool for perception's independent work items, with results in input order.

open3d's ICP, cKDTree queries and numpy's array loops release the GIL, so per-model ranking and
per-hypothesis refinement overlap on threads. Each item is a pure function of state that no item
changes (the scorer's claims and accepted objects change only between rounds), and results are
consumed in input order, so the outcome is bit for bit the same for any number of threads (each
open3d call still runs on one thread: open3d's own parallel reductions are what changed the last
bits from run to run; see pose_estimation).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")

_POOLS: dict[int, ThreadPoolExecutor] = {}
_LOCK = threading.Lock()


def _pool(threads: int) -> ThreadPoolExecutor:
    with _LOCK:
        if threads not in _POOLS:
            _POOLS[threads] = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="od_perception")
        return _POOLS[threads]


def ordered_map(fn: Callable[[T], R], items: Iterable[T], threads: int) -> list[R]:
    """[fn(x) for x in items], on ``threads`` threads when more than one (in input order either way;
    an exception of any item is raised here)."""
    items = list(items)
    if threads <= 1 or len(items) <= 1 or threading.current_thread().name.startswith("od_perception"):
        return [fn(x) for x in items]
    return list(_pool(threads).map(fn, items))
