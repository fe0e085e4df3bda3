"""The Planner (planner_interface.py) over ROS: planner_node's /od/plan_clear_table and
/od/plan_motion, called with the caller's scene, joints and excluded grasps.

The executor node's clear-table loop plans through it, so the executor's process holds no
collision model and no motion planner. Must be called from a thread other than the executor
threads that spin ``node``.
"""

from __future__ import annotations

import time

import numpy as np
from rclpy.node import Node

from od_grasp_planner.outcomes import ErrorCode
from od_grasp_planner.plan_types import TablePlan
from od_grasp_planner.planner_interface import MotionRequest, MotionResult
from od_grasp_planner.ros import msg_conversions as mc
from od_grasp_planner.ros import plan_conversions as pc
from od_grasp_planner.ros.request_deadline import deadline_to_msg
from od_grasp_planner.ros.server_watch import Loss
from od_interfaces_py.srv import PlanClearTable, PlanMotion

PLAN_SERVICE = "/od/plan_clear_table"
MOTION_SERVICE = "/od/plan_motion"


ANSWER_GRACE_S = 2.0  # waited past the request's deadline for the planner's DEADLINE_PASSED answer
MAX_SENDS = 3  # a request is sent again (server_watch.Loss.resend) at most this many times in all
FIRST_ANSWER_SILENCE_S = 3.0  # to a server that never answered us: sent again after this silence (doubling)


class PlannerUnavailable(RuntimeError):
    """A planning service is missing, its node died while planning, or it did not answer in time."""


class PlanDeadlinePassed(PlannerUnavailable):
    """The planner answered DEADLINE_PASSED: it could not plan within the request's deadline."""


class ServicePlanner:
    """``timeout_s``: each request's deadline (sent with it, so the planner drops a late one).
    ``watch`` (server_watch.ServerWatch, optional): ends a wait at once when planner_node dies, and
    sends a request again when it went to a server that had already been replaced."""

    def __init__(self, node: Node, callback_group=None, timeout_s: float = 60.0, watch=None):
        self.node, self.timeout_s, self.watch = node, timeout_s, watch
        self.resends = 0  # requests sent again because their server had been replaced (server_watch.Loss)
        self._answered_pid: str | None = None  # the supervisor's pid of the server that answered us last
        self.table_client = node.create_client(PlanClearTable, PLAN_SERVICE, callback_group=callback_group)
        self.motion_client = node.create_client(PlanMotion, MOTION_SERVICE, callback_group=callback_group)

    def available(self, wait_s: float = 0.0) -> bool:
        deadline = time.monotonic() + wait_s
        for client in (self.table_client, self.motion_client):
            if not client.wait_for_service(timeout_sec=max(0.0, deadline - time.monotonic())):
                return False
        return True

    def _call(self, client, service: str, request):
        if not client.service_is_ready():
            raise PlannerUnavailable(f"planning service {service} is not available (is planner_node running?)")
        request.deadline = deadline_to_msg(self.node.get_clock(), self.timeout_s)
        give_up = time.monotonic() + self.timeout_s + ANSWER_GRACE_S
        futures: list = []  # every copy sent: the first answer of any is the answer (the copies are the same request)
        try:
            for sends in range(1, MAX_SENDS + 1):
                sent = self.watch.sent(service) if self.watch is not None else None
                pid = getattr(sent, "pid", None)
                # A server that has not answered us since it started (a restart) may not have matched our
                # request writer yet although the graph shows it: the request can vanish without any sign.
                # The last copy waits for the deadline: a slow first plan is not a lost request.
                silent = pid is not None and pid != self._answered_pid and sends < MAX_SENDS
                silence_s = FIRST_ANSWER_SILENCE_S * 2 ** (sends - 1) if silent else None
                futures.append(client.call_async(request))
                loss = self._wait(futures, sent, give_up, silence_s)
                answered = next((f for f in futures if f.done()), None)
                if answered is not None:
                    self._answered_pid = pid
                    break
                if loss is None:
                    raise PlannerUnavailable(f"planning service {service} did not answer within "
                                             f"{self.timeout_s:.0f} s")
                if not loss.resend or sends == MAX_SENDS:
                    raise PlannerUnavailable(f"{loss.why}: the {service} request is lost")
                self.resends += 1
                self.node.get_logger().warning(f"{loss.why}: sending the {service} request again")
        finally:
            for future in futures:
                if not future.done():
                    client.remove_pending_request(future)
        response = answered.result()
        if response.error_code == ErrorCode.DEADLINE_PASSED:
            raise PlanDeadlinePassed(f"{service}: {response.message} (deadline {self.timeout_s:.0f} s)")
        return response

    def _wait(self, futures: list, sent, give_up: float, silence_s: float | None = None):
        """Wait until one of ``futures`` is done or ``give_up`` (monotonic s); the watch's Loss if it saw
        one first, or a resend Loss after ``silence_s`` without an answer (None: no such limit)."""

        def done() -> bool:
            return any(f.done() for f in futures)

        start = next_look = time.monotonic()
        while not done() and time.monotonic() < give_up:
            time.sleep(0.001)
            if sent is not None and time.monotonic() > next_look + 0.2 and not done():
                next_look = time.monotonic()
                if loss := self.watch.lost(sent):  # issue 13: a dead planner never answers; do not wait it out
                    return loss
                if silence_s is not None and next_look - start > silence_s:
                    return Loss(f"no answer in {silence_s:g} s from the {sent.service} server started since "
                                "our last answer", resend=True)
        return None

    def plan_table(self, scene, method: str, start_q: np.ndarray, excluded_grasps=frozenset(),
                   whole_table: bool = False) -> TablePlan:
        """Plan ``scene`` from ``start_q`` (rad) with ``method``; a TablePlan (failures carry a code).

        Raises:
            PlannerUnavailable: no service, or no answer within ``timeout_s``.
        """
        request = PlanClearTable.Request(method=method, use_given_objects=True, objects=mc.scene_to_msg(scene),
                                         start_joints=np.asarray(start_q, dtype=float).tolist(),
                                         excluded_grasps=[f"{name}/{gid}" for name, gid in sorted(excluded_grasps)],
                                         whole_table=whole_table)
        response = self._call(self.table_client, PLAN_SERVICE, request)
        plan = pc.msg_to_plan(response.plan)
        plan.code, plan.reason = type(plan.code)(int(response.error_code)), response.message
        return plan

    def plan_sequence(self, scene, method: str, start_q: np.ndarray, excluded_grasps=frozenset()) -> TablePlan:
        """The whole-table plan through /od/plan_clear_table (whole_table = true)."""
        return self.plan_table(scene, method, start_q, excluded_grasps, whole_table=True)

    def plan_motion(self, request: MotionRequest) -> MotionResult:
        """One motion through /od/plan_motion (PlannerUnavailable as for plan_table)."""
        response = self._call(self.motion_client, MOTION_SERVICE, pc.motion_request_to_msg(request))
        return pc.msg_to_motion_result(response)
