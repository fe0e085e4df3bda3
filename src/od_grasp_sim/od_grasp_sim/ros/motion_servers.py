"""sim_node's action servers: /arm/execute_trajectory and /gripper/command on a ServedWorld.

Each goal is checked, run through ServedWorld.run_motion (feedback every FEEDBACK_PERIOD_S of wall
time, cancel checked after every physics step) and answered with an error code (RobotCode),
a message and ``finished``, the time the goal's motion stopped. Every goal, even a refused one, is
followed by an observation (``publish_observations``), so a client waiting for a fresh one gets it.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node

from od_grasp_planner import robot_description as rd
from od_grasp_planner.outcomes import RobotCode
from od_grasp_planner.ros import msg_conversions as mc
from od_grasp_sim.served_world import MotionCancelled, ServedWorld
from od_interfaces_py.action import ExecuteTrajectory, GripperCommand

FEEDBACK_PERIOD_S = 0.1  # wall-clock seconds between action feedback messages


def gripper_goal_error(request: GripperCommand.Goal) -> str:
    """Why a gripper goal cannot run ("" when it can): command OPEN or CLOSE, an OPEN width within
    [0, MAX_OPENING_M] m, finite width and max_effort (N), max_effort >= 0."""
    if request.command not in (GripperCommand.Goal.OPEN, GripperCommand.Goal.CLOSE):
        return f"unknown gripper command {request.command}; use OPEN (0) or CLOSE (1)"
    if request.command == GripperCommand.Goal.OPEN and not 0.0 <= request.width <= rd.MAX_OPENING_M + 1e-9:
        return f"width must be within [0, {rd.MAX_OPENING_M}] m, got {request.width}"
    if not np.isfinite(request.width) or not np.isfinite(request.max_effort) or request.max_effort < 0:
        return "width and max_effort must be finite, max_effort >= 0"
    return ""


class MotionServers:
    """The two action servers of ``node`` on ``served`` (time_scale() read at each goal)."""

    def __init__(self, node: Node, served: ServedWorld, time_scale: Callable[[], float],
                 publish_observations: Callable[[], None], callback_group=None, result_timeout_s: float = 10.0):
        self.node, self.served, self.time_scale = node, served, time_scale
        self.publish_observations = publish_observations
        # A finished goal (its request: the whole trajectory) is kept result_timeout_s for a late
        # result request; rclpy's 900 s kept every trajectory of a 15-minute run in memory.
        accept = {"goal_callback": lambda _: GoalResponse.ACCEPT, "cancel_callback": lambda _: CancelResponse.ACCEPT,
                  "callback_group": callback_group, "result_timeout": max(1, round(result_timeout_s))}
        self.servers = [
            ActionServer(node, ExecuteTrajectory, "/arm/execute_trajectory", self._execute_trajectory, **accept),
            ActionServer(node, GripperCommand, "/gripper/command", self._gripper_command, **accept),
        ]

    def _now(self):
        return self.node.get_clock().now().to_msg()

    def _run(self, goal_handle, motion, feedback):
        """ServedWorld.run_motion with this goal's cancel and feedback; (result, code, error, finished)."""
        last = [time.monotonic()]

        def hook() -> None:
            if goal_handle.is_cancel_requested:
                raise MotionCancelled
            if time.monotonic() - last[0] >= FEEDBACK_PERIOD_S:
                last[0] = time.monotonic()
                goal_handle.publish_feedback(feedback())

        try:
            out, code, error, finished = self.served.run_motion(motion, hook, float(self.time_scale()), self._now)
        finally:
            self.publish_observations()
        if code == RobotCode.BUSY:
            self.node.get_logger().warning("rejected a motion goal: another motion is executing")
        return out, code, error, finished

    def _refuse(self, goal_handle, result, message: str, what: str):
        result.error_code, result.message, result.finished = RobotCode.INVALID_GOAL, message, self._now()
        self.node.get_logger().warning(f"{what}: {message}")
        self.publish_observations()
        goal_handle.abort()
        return result

    def _execute_trajectory(self, goal_handle):
        result, served = ExecuteTrajectory.Result(), self.served
        try:
            trajectory = mc.msg_to_trajectory(goal_handle.request.trajectory)
        except ValueError as exc:
            result.final_positions = served.arm_positions
            return self._refuse(goal_handle, result, f"invalid trajectory: {exc}", "trajectory refused")
        total = max(trajectory.duration_s, 1e-6)
        t0 = served.world.sim_time_s

        def feedback():
            return ExecuteTrajectory.Feedback(progress=min(1.0, (served.world.sim_time_s - t0) / total),
                                              positions=served.arm_positions)

        out, code, error, result.finished = self._run(
            goal_handle, lambda: served.backend.execute_trajectory(trajectory), feedback)
        result.final_positions = served.arm_positions
        result.duration = served.world.sim_time_s - t0
        if out is None or not out.success:
            result.error_code, result.message = (code, error) if out is None else (out.code, out.reason)
            self.node.get_logger().warning(f"trajectory failed: {result.message}")
            goal_handle.canceled() if result.error_code == RobotCode.CANCELLED else goal_handle.abort()
            return result
        result.success, result.message = True, f"reached the goal in {out.duration_s:.2f} s"
        goal_handle.succeed()
        return result

    def _gripper_command(self, goal_handle):
        request, result, served = goal_handle.request, GripperCommand.Result(), self.served
        error = gripper_goal_error(request)
        if error:
            result.width = served.gripper_width_m
            return self._refuse(goal_handle, result, error, "gripper command refused")
        if request.command == GripperCommand.Goal.OPEN:
            def run():
                return served.backend.open_gripper(float(request.width))
        else:
            def run():
                return served.backend.close_gripper(float(request.max_effort))
        out, code, error, result.finished = self._run(
            goal_handle, run, lambda: GripperCommand.Feedback(width=served.gripper_width_m))
        result.width = served.gripper_width_m
        if out is None:
            result.error_code, result.message = code, error
            goal_handle.canceled() if code == RobotCode.CANCELLED else goal_handle.abort()
            return result
        result.stalled, result.success, result.error_code = bool(out.stalled), bool(out.success), int(out.code)
        result.message = out.reason or f"width {out.width_m * 1000:.1f} mm, stalled {result.stalled}"
        goal_handle.succeed() if result.success else goal_handle.abort()
        return result
