"""executor_node: the /od/clear_table action over the core clear-table loop (clear_table.py).

The loop reaches the robot only through RosRobotBackend (arm and gripper actions, /joint_states,
fresh object observations), so it drives the simulator exactly as it would drive hardware, and
plans only through ServicePlanner (planner_node's /od/plan_clear_table and /od/plan_motion): this
process holds no collision model and no motion planner. One goal at a time (a second goal is
rejected while one runs); cancel is honoured between stages; max_picks stops the run after that
many picks. The result carries the loop's error code; anything missing (a server, a topic, a dead
node) ends the goal with ROBOT_UNAVAILABLE / PLANNER_UNAVAILABLE and a message naming it, and the
node keeps serving. planner_node dying during a plan call is seen within about a second
(server_watch.py: od-bringup's /diagnostics, or the graph) instead of after plan_timeout_s; the
result keeps the picks, falls and trials made before. Plan requests carry plan_timeout_s as their
deadline (DEADLINE_PASSED when the planner could not plan in time). On perceived objects, before the
loop stops with objects left it asks perception_node for a look with every camera
(/od/perception/look_again, look_again_client.py) and plans on that look (issue 18).
"""

from __future__ import annotations

import threading
import traceback
from dataclasses import replace

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from od_grasp_planner.clear_table import ClearTableParams, clear_table
from od_grasp_planner.observation_plausibility import PlausibleObserver
from od_grasp_planner.outcomes import ErrorCode
from od_grasp_planner.plan_types import STAGES
from od_grasp_planner.ros.look_again_client import LookAgainClient
from od_grasp_planner.ros.node_runtime import run_node
from od_grasp_planner.ros.parameters import NodeParameters, ParamSpec
from od_grasp_planner.ros.ros_backend import BackendTimeouts, RobotUnavailable, RosRobotBackend
from od_grasp_planner.ros.server_watch import ServerWatch, wait_until_up
from od_grasp_planner.ros.service_planner import PlanDeadlinePassed, PlannerUnavailable, ServicePlanner
from od_interfaces_py.action import ClearTable

OBJECT_TOPICS = {"ground_truth": "/od/sim/ground_truth", "perception": "/od/objects"}
METHODS = ("od", "gr")

PARAMS = (
    ParamSpec("object_source", "ground_truth", "observations: ground_truth (/od/sim/ground_truth) or perception "
              "(/od/objects)", choices=tuple(OBJECT_TOPICS), read_only=True),
    ParamSpec("server_wait_s", 5.0, "how long to wait for a missing server or topic before giving up, s", (0.1, 300.0)),
    ParamSpec("observe_timeout_s", 5.0, "deadline for a fresh observation after a motion, s", (0.1, 300.0)),
    ParamSpec("motion_margin_s", 10.0, "a motion may take 2 x its duration + this margin, s", (0.5, 600.0)),
    ParamSpec("stop_wait_s", 5.0, "a motion cancelled or late: wait this long for the robot to end it before "
              "the next command, s", (0.0, 60.0)),
    ParamSpec("lift_m", 0.10, "straight lift after closing the gripper, m", (0.02, 0.3)),
    ParamSpec("plan_timeout_s", 60.0, "deadline for an answer of planner_node's services, s", (0.5, 600.0)),
    ParamSpec("replan", "always", "always: plan the next grasp on every observation (the paper's loop); on_change: "
              "execute a whole-table plan step by step, replanning when the table departs from it",
              choices=("always", "on_change")),
    ParamSpec("change_tolerance_m", 0.01, "on_change: how far an object may be from its predicted position, m",
              (0.0, 0.2)),
    ParamSpec("look_again_timeout_s", 30.0, "perception: before stopping with objects left, ask perception_node "
              "for a look with every camera (/od/perception/look_again) and wait this long for it, s (0 = never)",
              (0.0, 600.0)),
)


class _PickCounter:
    """Deliveries so far, for max_picks (the loop polls should_cancel only between cycles, where
    its feedback has not yet counted the last delivery): an object counts once it was carried
    ("carry" stage) and the latest observation no longer shows it on the table, the loop's own
    definition of delivered."""

    def __init__(self) -> None:
        self.reported, self.carried, self.on_table = 0, set(), set()

    def stage(self, stage: str, name: str, picked_count: int) -> None:
        self.reported = max(self.reported, picked_count)
        if stage == "carry" and name:
            self.carried.add(name)

    def observed(self, scene):
        self.on_table = set(scene.names)
        return scene

    def count(self) -> int:
        return max(self.reported, len(self.carried - self.on_table))


class ExecutorNode(Node):
    def __init__(self) -> None:
        super().__init__("executor_node")
        self.params = NodeParameters(self, PARAMS)
        self._guard = threading.Lock()
        self._active = False  # a goal was accepted and has not ended
        group = ReentrantCallbackGroup()
        self.backend = RosRobotBackend(self, OBJECT_TOPICS[self.params.object_source], group)
        self.planner_watch = ServerWatch(self, "planner_node", group)  # a dead planner ends the goal at once
        self.sim_watch = ServerWatch(self, "sim_node", group)  # and so does a restarted simulator
        self.service_planner = ServicePlanner(self, group, watch=self.planner_watch)
        self.look_again = LookAgainClient(self, group, self.params.look_again_timeout_s,
                                          lambda: self.backend.observations_after_ns)
        self._server = ActionServer(self, ClearTable, "/od/clear_table", self._execute, callback_group=group,
                                    goal_callback=self._on_goal, cancel_callback=lambda _: CancelResponse.ACCEPT)

    def _on_goal(self, goal: ClearTable.Goal) -> GoalResponse:
        with self._guard:
            if self._active:
                self.get_logger().warning("rejecting a clear-table goal: one is already running")
                return GoalResponse.REJECT
            self._active = True
        return GoalResponse.ACCEPT

    def _execute(self, goal_handle) -> ClearTable.Result:
        try:
            return self._run(goal_handle)
        except Exception as exc:  # a bug must still end the goal with a message, and the node keeps serving
            self.get_logger().error(f"clear_table failed: {traceback.format_exc()}")
            return self._end(goal_handle, ClearTable.Result(error_code=ErrorCode.INTERNAL_ERROR),
                             f"internal error: {exc!r}", "abort")
        finally:
            with self._guard:
                self._active = False

    def _run(self, goal_handle) -> ClearTable.Result:
        goal, result, p = goal_handle.request, ClearTable.Result(), self.params
        picks = _PickCounter()

        def stop() -> bool:
            return goal_handle.is_cancel_requested or (goal.max_picks > 0 and picks.count() >= goal.max_picks)

        # issue 13: an implausible observation (e.g. from one all-NaN cloud) is re-observed before it is believed
        renew = self.backend.expect_new_observation if p.object_source == "perception" else None
        plausible = PlausibleObserver(self.backend.observe, renew=renew, problem=self.backend.observation_problem)

        def observe():
            return picks.observed(plausible())

        def feedback(stage: str, name: str, picked_count: int, cycle: int, message: str,
                     code: ErrorCode = ErrorCode.NONE) -> None:
            picks.stage(stage, name, picked_count)
            plausible.note_stage(stage, name)
            goal_handle.publish_feedback(ClearTable.Feedback(stage=stage, object_name=name, picked_count=picked_count,
                                                             cycle=cycle, message=message, error_code=int(code)))

        if goal.method not in METHODS:
            result.error_code = ErrorCode.INVALID_REQUEST
            return self._end(goal_handle, result, f"unknown method {goal.method!r}; expected one of "
                             f"{', '.join(METHODS)}", "abort")
        b = self.backend
        b.timeouts = BackendTimeouts(server_wait_s=p.server_wait_s, observe_s=p.observe_timeout_s,
                                     motion_margin_s=p.motion_margin_s, stop_wait_s=p.stop_wait_s)
        b.should_cancel = lambda: goal_handle.is_cancel_requested
        b.lost = None
        missing = b.wait_ready()
        if missing:
            result.error_code = ErrorCode.ROBOT_UNAVAILABLE
            return self._end(goal_handle, result, "cannot start: missing " + ", ".join(missing), "abort")
        self.service_planner.timeout_s = p.plan_timeout_s
        down = wait_until_up(self.planner_watch, p.server_wait_s)
        if down or not self.service_planner.available(p.server_wait_s):
            result.error_code = ErrorCode.PLANNER_UNAVAILABLE
            return self._end(goal_handle, result, f"cannot start: {down or 'planner_node services are missing'}",
                             "abort")
        sim_pid = self.sim_watch.pid()
        b.lost = lambda: self.sim_watch.since(sim_pid, "the goal started")
        if p.object_source == "perception":
            b.expect_new_observation()  # perceived objects lag the table: plan on a capture made from now on
        loop = replace(ClearTableParams(), lift_m=p.lift_m, replan=p.replan, change_tolerance_m=p.change_tolerance_m)
        feedback("observe", "", 0, 0, "planning through planner_node")
        try:
            look = self.look_again if p.object_source == "perception" and p.look_again_timeout_s > 0 else None
            self.look_again.timeout_s = p.look_again_timeout_s
            run = clear_table(observe, b, self.service_planner, goal.method, loop, feedback, stop, look_again=look)
        except (RobotUnavailable, PlannerUnavailable, ValueError) as exc:
            partial = getattr(exc, "partial_result", None)
            if partial is not None:  # issue 13: the result says what was done before the loss
                result.picked, result.fallen, result.aborted = partial.picked, partial.fallen, partial.aborted
                result.failed_grasps, result.trials = partial.failed_grasps, partial.trials
            missing = b.missing()
            detail = f" (missing now: {', '.join(missing)})" if missing else ""
            codes = {RobotUnavailable: ErrorCode.ROBOT_UNAVAILABLE, PlannerUnavailable: ErrorCode.PLANNER_UNAVAILABLE,
                     PlanDeadlinePassed: ErrorCode.DEADLINE_PASSED}
            result.error_code = codes.get(type(exc), ErrorCode.INVALID_REQUEST)
            return self._end(goal_handle, result, f"aborted: {exc}{detail}", "abort")
        result.error_code = int(run.code)
        result.success, result.picked, result.fallen, result.aborted = run.success, run.picked, run.fallen, run.aborted
        result.failed_grasps, result.trials = run.failed_grasps, run.trials
        for key in STAGES:
            setattr(result.planning_timings, key, float(run.planning_timings_s.get(key, 0.0)))
        result.execution_time, result.wall_time = float(run.execution_time_s), float(run.wall_time_s)
        if goal_handle.is_cancel_requested:
            result.error_code = ErrorCode.CANCELLED
            return self._end(goal_handle, result, f"cancelled after {len(run.picked)} picks", "cancel")
        if goal.max_picks > 0 and len(run.picked) >= goal.max_picks and not run.success:
            result.error_code = ErrorCode.MAX_PICKS
            return self._end(goal_handle, result, f"stopped after {len(run.picked)} picks (max_picks)", "succeed")
        if run.code == ErrorCode.CANNOT_RETURN_HOME and b.missing():
            run.message += f" (missing now: {', '.join(b.missing())})"
        return self._end(goal_handle, result, run.message, "succeed" if run.success else "abort")

    def _end(self, goal_handle, result: ClearTable.Result, message: str, how: str) -> ClearTable.Result:
        result.message = message
        {"succeed": goal_handle.succeed, "abort": goal_handle.abort, "cancel": goal_handle.canceled}[how]()
        if how == "succeed":
            self.get_logger().info(f"clear_table succeeded: {message}")
        else:
            self.get_logger().warning(f"clear_table {how}: {message}")
        return result


def main(args: list[str] | None = None) -> int:
    return run_node(ExecutorNode, "executor_node", num_threads=6, args=args)


if __name__ == "__main__":
    raise SystemExit(main())
