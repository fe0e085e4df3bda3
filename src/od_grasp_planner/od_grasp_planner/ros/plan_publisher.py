"""Publishes each plan latched on /od/plan and its RViz markers on /od/markers off the service's
critical path: a plan request is answered first, and a worker thread builds and publishes the
markers after it. When plans come faster than they are drawn, only the newest waiting one is
published. Markers are built only while /od/markers has a subscriber: building and serialising
some 300 markers costs 60-140 ms of CPU per plan (measured on a 6-object table), which during a
clear-table run competed with the next motion request for the planner's process and the cores.
The newest plan's markers wait until a subscriber appears (checked every MARKER_POLL_S), so one
that joins late still gets them, as from a latched topic.
"""

from __future__ import annotations

import threading

from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from od_grasp_planner.ros.markers import plan_markers, sequence_markers
from od_grasp_planner.ros.qos import LATCHED
from od_interfaces_py.msg import GraspPlan

MARKER_POLL_S = 0.25  # how often the worker looks for a new /od/markers subscriber, s


class PlanPublisher:
    def __init__(self, node: Node, catalogue, max_candidates_fn):
        """``max_candidates_fn()``: how many candidate arrows to draw (read for every plan)."""
        self.catalogue, self.max_candidates_fn = catalogue, max_candidates_fn
        self.plan_pub = node.create_publisher(GraspPlan, "/od/plan", LATCHED)
        self.marker_pub = node.create_publisher(MarkerArray, "/od/markers", LATCHED)
        self._cond = threading.Condition()
        self._waiting = None
        self._undrawn = None  # (scene, plan, stamp) whose markers wait for a subscriber
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="plan_publisher", daemon=True)
        self._thread.start()

    def publish(self, msg: GraspPlan, scene, plan, with_markers: bool) -> None:
        """Queue the plan message (and, when ``with_markers``, the markers of ``plan`` on ``scene``)."""
        with self._cond:
            self._waiting = (msg, scene, plan, with_markers)
            self._cond.notify()

    def _run(self) -> None:
        while True:
            with self._cond:
                while self._waiting is None and not self._closed:
                    if self._undrawn is not None and self.marker_pub.get_subscription_count() > 0:
                        break
                    self._cond.wait(MARKER_POLL_S if self._undrawn is not None else None)
                if self._closed:
                    return
                waiting, self._waiting = self._waiting, None
            if waiting is not None:
                msg, scene, plan, with_markers = waiting
                self.plan_pub.publish(msg)
                self._undrawn = (scene, plan, msg.header.stamp) if with_markers else None
            if self._undrawn is not None and self.marker_pub.get_subscription_count() > 0:
                self._draw(*self._undrawn)
                self._undrawn = None

    def _draw(self, scene, plan, stamp) -> None:
        markers = plan_markers(scene, self.catalogue, plan.candidates, plan.candidate, stamp, self.max_candidates_fn())
        markers.markers.extend(sequence_markers(scene, plan.sequence, stamp))
        self.marker_pub.publish(markers)

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify()
        self._thread.join(timeout=2.0)
