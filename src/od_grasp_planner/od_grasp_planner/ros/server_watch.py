"""Did the node serving a request die while the caller waits for the answer? (issue 13)

A request sent to a server whose process dies is never answered, and a SIGKILLed server's
endpoints stay on the ROS graph until their DDS lease expires, so ``service_is_ready`` goes on
saying yes (a goal that lost planner_node used to wait the plan service's 60 s). Two signs,
checked while the caller waits:

- od-bringup's /diagnostics (graph_diagnostics.py): the node's status is not "running", or its
  pid changed since the request was sent. The supervisor looks every 0.2 s and publishes a change
  at once, so this is seen within about half a second.
- the graph: every reply writer of the service seen when the request was sent has left (its
  lease expired), or a new one appeared.

A new reply writer while the supervisor's pid is the one of the send means the request was sent
after a restart, to a server the caller had not fully discovered yet (the dead one's endpoints
linger, so ``service_is_ready`` said yes): such a request may never arrive, and the caller sends
it again (``Loss.resend``). Planning requests are pure functions of their fields, so a second
copy is harmless. Without a supervisor a new writer is treated the same way. So is, with a
supervisor whose pid is still the send's, the only writer known at the send leaving the graph
(its lease expired: it was the dead server's; the new one may not have been seen at the send).

Without any sign the caller's own deadline still ends the wait.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from od_grasp_planner.ros.graph_diagnostics import DIAGNOSTICS_TOPIC


@dataclass(frozen=True)
class Loss:
    """Why a request can no longer be answered; ``resend``: its server was already replaced when it
    was sent (send it again), rather than lost while it was planning (give up)."""

    why: str
    resend: bool = False


@dataclass(frozen=True)
class Sent:
    """What served ``service`` when a request was sent: reply writer ids, the supervisor's pid."""

    service: str
    writers: frozenset[tuple[int, ...]]
    pid: str | None


class ServerWatch:
    """Watches ``node_name`` (the node serving the services) for the caller's requests."""

    def __init__(self, node: Node, node_name: str, callback_group=None):
        self.node, self.node_name = node, node_name
        self._key = f"od-bringup: {node_name}"
        self._lock = threading.Lock()
        self._status: dict[str, str] | None = None  # the supervisor's last word on the node (None: no supervisor)
        node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diagnostics, 10,
                                 callback_group=callback_group)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == self._key:
                with self._lock:
                    self._status = {"message": status.message, **{kv.key: kv.value for kv in status.values}}

    def _writers(self, service: str) -> frozenset[tuple[int, ...]]:
        infos = self.node.get_publishers_info_by_topic(f"rr{service}Reply", no_mangle=True)
        return frozenset(tuple(i.endpoint_gid) for i in infos)

    def down(self) -> str:
        """Why the supervisor says the node is not running now ('' when it runs or nobody says)."""
        with self._lock:
            status = self._status
        if status is None or status.get("state") == "running":
            return ""
        return f"{self.node_name} is down (od-bringup: {status['message']})"

    def pid(self) -> str | None:
        """The node's pid as the supervisor last reported it (None: no report)."""
        with self._lock:
            return None if self._status is None else self._status.get("pid") or None

    def since(self, pid: str | None, what: str = "the request was sent") -> str:
        """Why the node that had ``pid`` is gone: down now, or restarted since ('' when neither is known)."""
        if down := self.down():
            return down
        now = self.pid()
        if pid is not None and now is not None and now != pid:
            return f"{self.node_name} was restarted (pid {pid} -> {now}) after {what}"
        return ""

    def sent(self, service: str) -> Sent:
        """Call right before sending a request to ``service``."""
        return Sent(service, self._writers(service), self.pid())

    def lost(self, sent: Sent) -> Loss | None:
        """Why the request ``sent`` can no longer be answered (None while it can)."""
        if why := self.since(sent.pid):
            return Loss(why)
        if not sent.writers:  # none known at the send (discovery not there yet): nothing to compare with
            return None
        writers = self._writers(sent.service)
        if not (sent.writers & writers):
            if sent.pid is None:
                return Loss(f"the server of {sent.service} left the graph ({self.node_name} died?)")
            # The supervisor says the send's process still runs: what left was a dead server's lingering
            # endpoint, the only one known at the send, so the request may have gone to nobody.
            return Loss(f"the {sent.service} server known at the send left the graph while {self.node_name} "
                        f"runs (pid {sent.pid}): a dead server's endpoint", resend=True)
        if writers - sent.writers:
            return Loss(f"a new server of {sent.service} appeared ({self.node_name} restarted?)", resend=True)
        return None


def wait_until_up(watch: ServerWatch, timeout_s: float) -> str:
    """Wait up to ``timeout_s`` while the supervisor says the node is down (a restart pending);
    '' once it runs, else why it is down."""
    deadline = time.monotonic() + timeout_s
    while (down := watch.down()) and time.monotonic() < deadline:
        time.sleep(0.1)
    return down
