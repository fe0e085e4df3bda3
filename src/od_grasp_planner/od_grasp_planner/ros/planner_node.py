"""planner_node: the one planner of the graph. Serves /od/plan_clear_table (the next grasp, or with
whole_table the whole sequence: pipeline.plan_table / sequence_planning.plan_sequence) and
/od/plan_motion (lift, raise, carry, home, back-out: pick_motions.plan_motion).

Inputs: the latest objects (/od/sim/ground_truth when object_source = ground_truth, else
/od/objects; latched QoS), /joint_states, and the clear-table action's status (a whole-table
request on the live table is refused with BUSY while a clear-table goal runs: that table is
moving). Outputs: the plan in the service response and latched on /od/plan, and RViz markers on
/od/markers. Every failure is a response with an error code and a message; the node keeps serving.
Requests are served one at a time, in arrival order; one whose ``deadline`` has passed when its
turn comes is answered DEADLINE_PASSED without planning, and planning stops at it between stages
and trials (planning_deadline.py).
"""

from __future__ import annotations

import threading
import time
from dataclasses import replace

import numpy as np
from action_msgs.msg import GoalStatus, GoalStatusArray
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState

from od_grasp_planner.configuration_planning import ConfigurationParams
from od_grasp_planner.fall_prediction import load_fall_predictor
from od_grasp_planner.fall_screening import FallScreen
from od_grasp_planner.heap_trim import trim_heap
from od_grasp_planner.outcomes import ErrorCode, InvalidInput
from od_grasp_planner.pick_motions import plan_motion
from od_grasp_planner.pipeline import METHODS, PlannerContext, PlannerParams, plan_table
from od_grasp_planner.ros import msg_conversions as mc
from od_grasp_planner.ros import plan_conversions as pc
from od_grasp_planner.ros.graph_readiness import wait_until
from od_grasp_planner.ros.node_runtime import run_node
from od_grasp_planner.ros.parameters import NodeParameters, ParamSpec, planner_params
from od_grasp_planner.ros.plan_publisher import PlanPublisher
from od_grasp_planner.ros.planner_requests import late_message, parse_grasp, refuse
from od_grasp_planner.ros.qos import LATCHED
from od_grasp_planner.ros.request_deadline import deadline_from_msg
from od_grasp_planner.sequence_planning import plan_sequence
from od_interfaces_py.msg import ObjectPoseArray
from od_interfaces_py.srv import PlanClearTable, PlanMotion

ACTIVE = (GoalStatus.STATUS_ACCEPTED, GoalStatus.STATUS_EXECUTING, GoalStatus.STATUS_CANCELING)
OBJECT_TOPICS = {"ground_truth": "/od/sim/ground_truth", "perception": "/od/objects"}

PARAMS = (
    ParamSpec("object_source", "ground_truth", "where objects come from: ground_truth (/od/sim/ground_truth) or "
              "perception (/od/objects)", choices=tuple(OBJECT_TOPICS), read_only=True),
    ParamSpec("max_joint_state_age_s", 2.0, "refuse to plan when the last /joint_states is older, s (0 = no limit)",
              (0.0, 3600.0)),
    ParamSpec("max_objects_age_s", 0.0, "refuse to plan when the objects message is older, s (0 = no limit)",
              (0.0, 3600.0)),
    ParamSpec("input_wait_s", 5.0, "how long a plan request waits for the first objects / joint-state message "
              "when none has arrived yet (e.g. right after start-up, before discovery), s", (0.0, 60.0)),
    ParamSpec("order_time_limit_s", 0.1, "branch-and-bound time budget, s", (0.001, 60.0)),
    ParamSpec("planning_check_budget", ConfigurationParams().planning_check_budget, "collision checks the "
              "joint paths of one motion-planning trial may spend (counted, not timed: plans repeat under load)",
              (100, 10_000_000)),
    ParamSpec("max_trials", 0, "motion-planning trials per call (0 = every candidate)", (0, 100000)),
    ParamSpec("seed", 0, "OMPL seed (trial k uses seed + k)", (0, 2**31 - 1)),
    ParamSpec("speed_fraction", 0.5, "fraction of the joint speed limits planned motions are timed at", (0.05, 1.0)),
    ParamSpec("carry_speed_fraction", 0.2, "the same for the raise and carry with an object in hand", (0.05, 1.0)),
    ParamSpec("object_padding_m", 0.0, "collision padding around scene objects, m (a margin for poses known "
              "to a few mm)", (0.0, 0.05), read_only=True),
    ParamSpec("transit_clearance_m", 0.005, "margin kept from scene objects on joint-space transits, m (not "
              "from those already that close at the transit's ends)", (0.0, 0.05), read_only=True),
    ParamSpec("predict_falls", PlannerParams().predict_falls, "OD: play each feasible pick in the fall predictor "
              "first and reject one predicted to make another object fall (GR is never screened)"),
    ParamSpec("fall_predictor", "", "the FallPredictor to build, 'package.module:Factory' (called with the "
              "catalogue; system.yaml names the simulator's); empty = none, picks are not screened",
              read_only=True),
    ParamSpec("publish_markers", True, "publish /od/markers after each plan"),
    ParamSpec("trim_heap_after_plan", True, "hand the freed heap back to the system after each request (glibc "
              "malloc_trim): bounds the resident memory"),
    ParamSpec("max_marker_candidates", 300, "candidate arrows drawn at most", (0, 10000)),
)


class PlannerNode(Node):
    def __init__(self) -> None:
        super().__init__("planner_node")
        self.params = p = NodeParameters(self, PARAMS)
        self.planner = PlannerContext.create(object_padding_m=p.object_padding_m,
                                             transit_clearance_m=p.transit_clearance_m)
        if self.params.fall_predictor:
            # Bad configuration fails the start (ValueError: exit code 2) rather than planning unscreened.
            self.planner.pick_screen = FallScreen(load_fall_predictor(self.params.fall_predictor,
                                                                      self.planner.catalogue))
        elif self.params.predict_falls:
            self.get_logger().warning("predict_falls is on but no fall_predictor is named: picks are not screened")
        self._lock = threading.Lock()  # the context (collision model) serves one call at a time
        self._objects: tuple[ObjectPoseArray, float] | None = None
        self._joints: tuple[JointState, float] | None = None
        self._goal_active = False
        # Requests are served one at a time in their own group: waiting requests stay queued in the
        # executor instead of each holding one of its threads on the planning lock, so the input
        # subscriptions always find a thread (5 concurrent callers on 4 threads starved /joint_states
        # until the planner refused "joint state is stale").
        inputs, requests = ReentrantCallbackGroup(), MutuallyExclusiveCallbackGroup()
        topic = OBJECT_TOPICS[p.object_source]
        self.create_subscription(ObjectPoseArray, topic, self._on_objects, LATCHED, callback_group=inputs)
        self.create_subscription(JointState, "/joint_states", self._on_joints, 10, callback_group=inputs)
        self.create_subscription(GoalStatusArray, "/od/clear_table/_action/status", self._on_status, 10,
                                 callback_group=inputs)
        self.publisher = PlanPublisher(self, self.planner.catalogue, lambda: self.params.max_marker_candidates)
        self.create_service(PlanClearTable, "/od/plan_clear_table", self._plan, callback_group=requests)
        self.create_service(PlanMotion, "/od/plan_motion", self._plan_motion, callback_group=requests)
        self.get_logger().info(f"planning on objects from {topic}")

    def _on_objects(self, msg: ObjectPoseArray) -> None:
        self._objects = (msg, time.monotonic())

    def _on_joints(self, msg: JointState) -> None:
        self._joints = (msg, time.monotonic())

    def _on_status(self, msg: GoalStatusArray) -> None:
        self._goal_active = any(s.status in ACTIVE for s in msg.status_list)

    def _await_first_inputs(self, request: PlanClearTable.Request) -> None:
        """Wait up to input_wait_s for the messages the request needs and none of which has arrived
        (a latched objects message reaches a new subscriber only once discovery has matched them)."""
        wait_until(lambda: (request.use_given_objects or self._objects is not None)
                   and (len(request.start_joints) > 0 or self._joints is not None), self.params.input_wait_s)

    def _inputs(self, request: PlanClearTable.Request):
        """(scene, start joints, excluded grasps), or InvalidInput saying what is missing, stale or invalid."""
        p = self.params
        excluded = {parse_grasp(g) for g in request.excluded_grasps}
        if request.use_given_objects:
            objects, t_obj = request.objects, time.monotonic()
        elif self._objects is None:
            raise InvalidInput(ErrorCode.MISSING_INPUT, f"no objects received yet on {OBJECT_TOPICS[p.object_source]}")
        else:
            objects, t_obj = self._objects
        if objects.status != ObjectPoseArray.OK:  # nothing could be seen: not an empty table
            raise InvalidInput(ErrorCode.MISSING_INPUT, f"the observation could not be perceived (status "
                               f"{objects.status}: {objects.message or 'no reason given'}); re-observe")
        scene = mc.msg_to_scene(objects, self.planner.catalogue)
        if not scene.objects:
            raise InvalidInput(ErrorCode.NO_OBJECTS, "the table is empty: no objects to plan for")
        now = time.monotonic()
        if p.max_objects_age_s > 0 and now - t_obj > p.max_objects_age_s:
            raise InvalidInput(ErrorCode.MISSING_INPUT, f"objects are stale: last message {now - t_obj:.1f} s ago "
                               f"(limit {p.max_objects_age_s} s)")
        if len(request.start_joints):
            return scene, np.asarray(request.start_joints, dtype=float), excluded
        if self._joints is None:
            raise InvalidInput(ErrorCode.MISSING_INPUT, "no /joint_states received yet (is the robot driver or "
                               "sim_node running?)")
        joints, t_joint = self._joints
        if p.max_joint_state_age_s > 0 and now - t_joint > p.max_joint_state_age_s:
            raise InvalidInput(ErrorCode.MISSING_INPUT, f"joint state is stale: last /joint_states {now - t_joint:.1f}"
                               f" s ago (limit {p.max_joint_state_age_s} s)")
        return scene, mc.arm_positions_from_joint_state(joints), excluded

    def _apply_params(self) -> None:
        p = self.params
        self.planner.params = planner_params(
            p.order_time_limit_s, planning_check_budget=p.planning_check_budget, seed=p.seed, max_trials=p.max_trials,
            speed_fraction=p.speed_fraction, carry_speed_fraction=p.carry_speed_fraction)
        self.planner.params = replace(self.planner.params, predict_falls=p.predict_falls)

    def _plan(self, request: PlanClearTable.Request, response: PlanClearTable.Response) -> PlanClearTable.Response:
        stamp = self.get_clock().now().to_msg()
        response.plan.method, response.plan.header.stamp, response.plan.header.frame_id = request.method, stamp, "world"
        if request.method not in METHODS:
            return refuse(response, ErrorCode.INVALID_REQUEST,
                           f"unknown method {request.method!r}; expected one of {', '.join(METHODS)}")
        deadline = deadline_from_msg(request.deadline, self.get_clock())
        if deadline.passed():  # issue 13: a request that waited in the queue past its deadline is not planned
            return refuse(response, ErrorCode.DEADLINE_PASSED, late_message(deadline))
        if request.whole_table and not request.use_given_objects and self._goal_active:
            return refuse(response, ErrorCode.BUSY, "busy: a clear-table goal is running and the table is moving; "
                           "ask for a whole-table plan of given objects, or after the goal")
        try:
            self._await_first_inputs(request)
            scene, start_q, excluded = self._inputs(request)
            with self._lock:
                self._apply_params()
                planner = plan_sequence if request.whole_table else plan_table
                plan = planner(scene, request.method, start_q, self.planner, excluded_grasps=excluded,
                               deadline=deadline)
                self._trim()
        except ValueError as exc:  # InvalidInput carries its code; any other bad value is a bad request
            self.get_logger().warning(f"cannot plan: {exc}")
            return refuse(response, getattr(exc, "code", ErrorCode.INVALID_REQUEST), f"cannot plan: {exc}")
        response.plan = pc.plan_to_msg(plan, stamp)
        response.success, response.error_code, response.message = plan.success, int(plan.code), plan.reason
        self.publisher.publish(response.plan, scene, plan, bool(self.params.publish_markers))
        self.get_logger().info(f"{request.method}: {plan.reason} ({plan.timings_s.get('total', 0.0):.2f} s)")
        return response

    def _plan_motion(self, request: PlanMotion.Request, response: PlanMotion.Response) -> PlanMotion.Response:
        deadline = deadline_from_msg(request.deadline, self.get_clock())
        if deadline.passed():
            return refuse(response, ErrorCode.DEADLINE_PASSED, late_message(deadline))
        try:
            motion = pc.msg_to_motion_request(request, self.planner.catalogue)
            with self._lock:
                self._apply_params()
                p = self.planner.params
                result = plan_motion(motion, self.planner.collision_model, p.configuration, p.motion)
                self._trim()
        except ValueError as exc:
            self.get_logger().warning(f"cannot plan the motion: {exc}")
            return refuse(response, getattr(exc, "code", ErrorCode.INVALID_REQUEST), f"cannot plan the motion: {exc}")
        return pc.motion_result_to_msg(result, response)

    def _trim(self) -> None:
        """issue 13: glibc keeps each executor thread's freed arena (the fall predictor's worlds): RSS rose
        120 -> 232 MiB in 17 goals of a soak."""
        if self.params.trim_heap_after_plan:
            trim_heap()

    def close(self) -> None:
        self.publisher.close()


def main(args: list[str] | None = None) -> int:
    return run_node(PlannerNode, "planner_node", num_threads=4, args=args)


if __name__ == "__main__":
    raise SystemExit(main())
