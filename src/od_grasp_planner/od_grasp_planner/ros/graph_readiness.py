"""Wait for services, action servers and publishers on the ROS graph, always with a deadline."""

from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.node import Node


def wait_until(predicate: Callable[[], bool], timeout_s: float, alive: Callable[[], bool] | None = None) -> bool:
    """Poll ``predicate`` every 20 ms until it holds (True), the deadline, or ``alive()`` turns false."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        if alive is not None and not alive():
            return False
        time.sleep(0.02)
    return predicate()


def service_ready(node: Node, name: str) -> bool:
    return any(n == name for n, _ in node.get_service_names_and_types())


def action_server_ready(node: Node, name: str) -> bool:
    """True when the action's goal service exists (an action server is up)."""
    return service_ready(node, name.rstrip("/") + "/_action/send_goal")


def topic_published(node: Node, name: str) -> bool:
    return node.count_publishers(name) > 0


def wait_for_graph(
    node: Node,
    services: tuple[str, ...] = (),
    actions: tuple[str, ...] = (),
    topics: tuple[str, ...] = (),
    timeout_s: float = 20.0,
    alive: Callable[[], bool] | None = None,
) -> list[str]:
    """Wait until every named service, action server and published topic exists.

    Graph queries need no spinning. Returns the names still missing at the deadline (or when
    ``alive()`` turns false), so the caller can say exactly what did not come up.
    """
    checks = [(s, lambda s=s: service_ready(node, s)) for s in services]
    checks += [(a, lambda a=a: action_server_ready(node, a)) for a in actions]
    checks += [(t, lambda t=t: topic_published(node, t)) for t in topics]
    wait_until(lambda: all(check() for _, check in checks), timeout_s, alive)
    return [name for name, check in checks if not check()]
