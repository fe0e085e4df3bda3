"""Play a bag into the graph: raw CDR on each topic, at the recorded timing and QoS.

Message k (bag time t_k) is published at wall time w_0 + (t_k - t_0) / rate: the player sleeps
until 2 ms before it, then waits actively, so the inter-message error stays well under a
millisecond on an idle machine. With ``clock`` it publishes rosgraph_msgs/Clock on /clock at the
bag time of every message and every ``clock_period_s`` between them (nodes with use_sim_time
follow bag time). A topic whose message package is missing here (tf2_msgs, in the PyPI wheels)
is skipped and listed in ``skipped``.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from od_grasp_planner.bag_files import Bag, BagError
from od_grasp_planner.bag_types import CLOCK_TOPIC
from od_grasp_planner.ros.bag_qos import message_class, profile_from_offered

SPIN_WAIT_S = 0.002


@dataclass
class PlayStats:
    """Per published message: bag time (ns) and wall time its publish call began (s, perf_counter)."""

    bag_ns: list[int] = field(default_factory=list)
    wall_s: list[float] = field(default_factory=list)
    rate: float = 1.0
    start_s: float | None = None

    @property
    def count(self) -> int:
        return len(self.bag_ns)

    def interval_errors_s(self) -> np.ndarray:
        """Wall interval minus bag interval / rate between consecutive messages, seconds."""
        if self.count < 2:
            return np.zeros(0)
        bag = np.diff(np.asarray(self.bag_ns, dtype=np.int64)) * 1e-9 / self.rate
        return np.diff(np.asarray(self.wall_s)) - bag

    def lateness_s(self) -> np.ndarray:
        """Wall time of each publish minus its schedule (play start + bag offset / rate), seconds.

        Never negative for a player that keeps the recorded timing; on a loaded machine it grows,
        so tests bound it from below only.
        """
        if self.count == 0 or self.start_s is None:
            return np.zeros(0)
        offsets = (np.asarray(self.bag_ns, dtype=np.int64) - self.bag_ns[0]) * 1e-9 / self.rate
        return np.asarray(self.wall_s) - (self.start_s + offsets)


class BagPlayer:
    """Publishers for a bag's topics on ``node`` and a timed play loop."""

    def __init__(self, node: Node, bag: Bag, topics: list[str] | None = None, rate: float = 1.0,
                 clock: bool = False, clock_period_s: float = 0.01):
        if not rate > 0:
            raise BagError(f"{bag.path}: --rate must be positive, got {rate}")
        unknown = [t for t in topics or () if t not in bag.topics]
        if unknown:
            raise BagError(f"{bag.path}: topic {unknown[0]} is not in the bag (it has {', '.join(sorted(bag.topics))})")
        self.node, self.bag, self.rate = node, bag, float(rate)
        self.skipped: dict[str, str] = {}
        self.publishers = {}
        for name in topics or sorted(bag.topics):
            topic = bag.topics[name]
            try:
                cls = message_class(topic.msgtype)
            except BagError as exc:
                self.skipped[name] = str(exc)
                continue
            self.publishers[name] = node.create_publisher(cls, name, profile_from_offered(topic.qos))
        self.clock_pub = None
        if clock:
            from rosgraph_msgs.msg import Clock

            self._clock_cls = Clock
            self.clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(
                depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.clock_period_s = clock_period_s

    def wait_for_subscribers(self, topics: list[str], timeout_s: float) -> list[str]:
        """Wait until each named topic's publisher has a matched subscription; returns those still unmatched."""
        deadline = time.monotonic() + timeout_s
        pending = [t for t in topics if t in self.publishers]
        while pending and time.monotonic() < deadline:
            pending = [t for t in pending if self.publishers[t].get_subscription_count() == 0]
            time.sleep(0.01)
        return pending

    def _publish_clock(self, bag_ns: int) -> None:
        msg = self._clock_cls()
        msg.clock.sec, msg.clock.nanosec = int(bag_ns // 1_000_000_000), int(bag_ns % 1_000_000_000)
        self.clock_pub.publish(msg)

    def _wait_until(self, target_s: float, wall0: float, bag0: int, stop: threading.Event | None) -> bool:
        """Sleep (publishing /clock meanwhile) until perf_counter() >= target_s; False when stopped."""
        while True:
            now = time.perf_counter()
            if stop is not None and stop.is_set():
                return False
            if now >= target_s:
                return True
            if self.clock_pub is not None:
                self._publish_clock(bag0 + int((now - wall0) * self.rate * 1e9))
                wake = min(target_s, now + self.clock_period_s)
            else:
                wake = target_s
            if wake - now > SPIN_WAIT_S:
                time.sleep(wake - now - SPIN_WAIT_S)
            elif wake == target_s:
                while time.perf_counter() < target_s:
                    pass

    def play(self, start_ns: int | None = None, stop_ns: int | None = None,
             stop: threading.Event | None = None, stats: PlayStats | None = None) -> PlayStats:
        """Publish the messages in ``[start_ns, stop_ns)`` at their recorded timing; returns the stats."""
        stats = stats if stats is not None else PlayStats(rate=self.rate)
        wall0 = bag0 = None
        for topic, t_ns, data in self.bag.messages(list(self.publishers), start_ns, stop_ns):
            if wall0 is None:
                wall0, bag0 = time.perf_counter(), t_ns
                stats.start_s = wall0 if stats.start_s is None else stats.start_s
            if not self._wait_until(wall0 + (t_ns - bag0) * 1e-9 / self.rate, wall0, bag0, stop):
                break
            if self.clock_pub is not None:
                self._publish_clock(t_ns)
            stats.bag_ns.append(t_ns)
            stats.wall_s.append(time.perf_counter())
            self.publishers[topic].publish(data)
        return stats
