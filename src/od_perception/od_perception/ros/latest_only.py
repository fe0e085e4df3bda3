"""Process only the newest of items that arrive faster than they can be processed."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class LatestOnly(Generic[T]):
    """``submit(item)`` from any thread; items are processed one at a time, the newest waiting one next.

    A thread that submits while nothing is being processed processes its item, then whatever
    arrived meanwhile: only the newest of those (older ones are skipped, they are out of date). A
    thread that submits while another processes returns at once and leaves its item to that one.
    So the newest item is always processed, after at most the one in progress: a depth cloud that
    arrives during the processing of the previous one waits for it instead of being dropped.
    """

    def __init__(self, process: Callable[[T], object]) -> None:
        self._process = process
        self._lock = threading.Lock()
        self._newest: T | None = None
        self._submitted = 0  # items submitted so far
        self._taken = 0  # the number of the newest item taken for processing
        self._busy = False

    def submit(self, item: T) -> None:
        with self._lock:
            self._newest, self._submitted = item, self._submitted + 1
        while True:
            with self._lock:
                if self._busy or self._taken == self._submitted:
                    return
                self._busy, self._taken, item = True, self._submitted, self._newest
            try:
                self._process(item)
            finally:
                with self._lock:
                    self._busy = False
