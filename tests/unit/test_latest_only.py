"""LatestOnly: the newest submitted item is always processed, older ones are skipped, one at a time."""

from __future__ import annotations

import threading
import time

from od_perception.ros.latest_only import LatestOnly


def test_items_arriving_during_processing_leave_only_the_newest_to_process():
    processed, running, overlap = [], [0], []
    guard = threading.Lock()

    def process(item: int) -> None:
        with guard:
            running[0] += 1
            overlap.append(running[0])
        time.sleep(0.03)
        processed.append(item)
        with guard:
            running[0] -= 1

    worker = LatestOnly(process)
    threads = []
    for item in range(20):  # one thread per arrival, as a reentrant subscription callback does
        threads.append(threading.Thread(target=worker.submit, args=(item,)))
        threads[-1].start()
        time.sleep(0.005)
    for t in threads:
        t.join(timeout=5.0)
    assert processed[-1] == 19, processed  # the newest is never dropped
    assert processed == sorted(processed) and len(processed) < 20  # out-of-date ones are skipped
    assert max(overlap) == 1  # never two at once


def test_an_item_submitted_when_idle_is_processed_at_once_in_the_callers_thread():
    seen = []
    worker = LatestOnly(lambda item: seen.append((item, threading.get_ident())))
    worker.submit("a")
    worker.submit("b")
    assert seen == [("a", threading.get_ident()), ("b", threading.get_ident())]
