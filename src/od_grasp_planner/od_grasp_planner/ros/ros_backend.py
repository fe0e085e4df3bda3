"""RobotBackend over ROS: the clear-table loop drives a robot through its actions and topics.

Arm: /arm/execute_trajectory (ExecuteTrajectory); gripper: /gripper/command (GripperCommand);
joint state: the arm's final positions in the last trajectory result (measured when it stopped),
else the first /joint_states stamped after the last goal ended; observation: the first objects
message stamped at or after the last motion's ``finished`` time in its result (so every
observation was captured after the motion stopped, as it would be on hardware; a capture made
after a goal was sent but before the robot started it is stale). Every wait has a deadline: a
missing or dead server becomes a failed StepResult / GripperResult naming it, or a
RobotUnavailable exception where the protocol has no result (joint state, observe). ``lost``
(optional, e.g. server_watch.ServerWatch.since for sim_node) says the robot's node died or was
restarted during the goal: every command, joint-state read and observation then raises
RobotUnavailable with its reason (a restarted simulator is another world: continuing would report
its empty table as cleared).
Must be used from a thread other than the executor threads that spin ``node``.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import JointState

from od_grasp_planner.outcomes import RobotCode
from od_grasp_planner.robot_interface import GripperResult, StepResult
from od_grasp_planner.ros import msg_conversions as mc
from od_grasp_planner.ros.action_client import SafeActionClient as ActionClient
from od_grasp_planner.ros.qos import LATCHED
from od_grasp_planner.scene_files import Scene
from od_grasp_planner.trajectory import Trajectory
from od_interfaces_py.action import ExecuteTrajectory, GripperCommand
from od_interfaces_py.msg import ObjectPoseArray

ARM_ACTION = "/arm/execute_trajectory"
GRIPPER_ACTION = "/gripper/command"
JOINT_STATES = "/joint_states"


class RobotUnavailable(RuntimeError):
    """A server, topic or node the robot needs is missing or stopped answering (message names it)."""


@dataclass(frozen=True)
class BackendTimeouts:
    """Deadlines, seconds. A motion may take ``motion_factor`` x its nominal duration + ``motion_margin_s``."""

    server_wait_s: float = 5.0
    goal_accept_s: float = 5.0
    motion_factor: float = 2.0
    motion_margin_s: float = 10.0
    gripper_s: float = 15.0
    observe_s: float = 5.0
    joint_state_max_age_s: float = 2.0
    stop_wait_s: float = 5.0  # a goal given up on (cancelled, late): how long to wait for its server to end it


class RosRobotBackend:
    """RobotBackend (od_grasp_planner.robot_interface) with ROS action clients and subscriptions."""

    def __init__(self, node: Node, objects_topic: str, callback_group=None,
                 timeouts: BackendTimeouts = BackendTimeouts(), should_cancel: Callable[[], bool] | None = None):
        self.node, self.objects_topic, self.timeouts = node, objects_topic, timeouts
        self.should_cancel = should_cancel
        self.lost: Callable[[], str] | None = None
        self.arm = ActionClient(node, ExecuteTrajectory, ARM_ACTION, callback_group=callback_group)
        self.gripper = ActionClient(node, GripperCommand, GRIPPER_ACTION, callback_group=callback_group)
        self._cond = threading.Condition()
        self._joints: tuple[JointState, float] | None = None
        self._objects: ObjectPoseArray | None = None
        self._observed: ObjectPoseArray | None = None  # the message the last observe() returned
        self._fresh_after_ns = 0  # observations must be stamped at or after this (ROS time, ns): the last motion's end
        self._joints_after_ns = 0  # joint states must be stamped at or after this (end of the last motion)
        self._arm_at_stop: np.ndarray | None = None  # (6,) rad from the last arm result, until the next goal
        node.create_subscription(JointState, JOINT_STATES, self._on_joints, 10, callback_group=callback_group)
        node.create_subscription(ObjectPoseArray, objects_topic, self._on_objects, LATCHED,
                                 callback_group=callback_group)

    # --- subscriptions --------------------------------------------------------------------------
    def _on_joints(self, msg: JointState) -> None:
        with self._cond:
            self._joints = (msg, time.monotonic())
            self._cond.notify_all()

    def _on_objects(self, msg: ObjectPoseArray) -> None:
        with self._cond:
            self._objects = msg
            self._cond.notify_all()

    def missing(self) -> list[str]:
        """What the robot needs that is not there now: servers, publishers, a recent joint state.

        (A SIGKILLed node's servers and publishers stay on the graph until their DDS lease
        expires; the joint-state age shows it is gone at once.)"""
        out = [f"action server {n}" for n, c in ((ARM_ACTION, self.arm), (GRIPPER_ACTION, self.gripper))
               if not c.server_is_ready()]
        out += [f"publisher of {t}" for t in (JOINT_STATES, self.objects_topic) if self.node.count_publishers(t) == 0]
        joints = self._joints
        if joints is None:
            out.append(f"{JOINT_STATES} messages (none received)")
        elif time.monotonic() - joints[1] > self.timeouts.joint_state_max_age_s:
            out.append(f"{JOINT_STATES} messages (last one {time.monotonic() - joints[1]:.1f} s ago)")
        return out

    def wait_ready(self, timeout_s: float | None = None) -> list[str]:
        """Wait until nothing is missing (or the deadline); returns what is still missing."""
        deadline = time.monotonic() + (self.timeouts.server_wait_s if timeout_s is None else timeout_s)
        while (missing := self.missing()) and time.monotonic() < deadline:
            time.sleep(0.05)
        return missing

    def expect_new_observation(self) -> None:
        """From now on observe() only takes objects stamped at or after now.

        For a streamed source (perception, whose latest message may predate a change made to the
        table since the last motion, such as a scene reset): called when a goal starts."""
        with self._cond:
            self._fresh_after_ns = max(self._fresh_after_ns, self.node.get_clock().now().nanoseconds)

    @property
    def observations_after_ns(self) -> int:
        """Observations are fresh when stamped at or after this (ROS time, ns): the last motion's end."""
        return self._fresh_after_ns

    def _check_lost(self) -> None:
        if self.lost is not None and (why := self.lost()):
            raise RobotUnavailable(why)

    # --- RobotBackend ---------------------------------------------------------------------------
    def joint_positions(self) -> np.ndarray:
        """Arm joints (rad) where the last trajectory stopped (its result's final_positions, measured
        then: nothing moved the arm since), else from the first /joint_states stamped after the
        last goal ended (waiting for the next message saved up to one /joint_states period per motion)."""
        self._check_lost()
        deadline = time.monotonic() + self.timeouts.joint_state_max_age_s
        with self._cond:
            if self._arm_at_stop is not None:
                return self._arm_at_stop.copy()
            while True:
                if self._joints is not None:
                    msg, received = self._joints
                    fresh = Time.from_msg(msg.header.stamp).nanoseconds >= self._joints_after_ns
                    if fresh and time.monotonic() - received <= self.timeouts.joint_state_max_age_s:
                        return mc.arm_positions_from_joint_state(msg)
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    if self._joints is None:
                        raise RobotUnavailable(f"no {JOINT_STATES} received (is the robot driver or sim_node running?)")
                    age = time.monotonic() - self._joints[1]
                    raise RobotUnavailable(f"{JOINT_STATES} stopped: last message {age:.1f} s ago (did sim_node die?)")
                self._cond.wait(min(remaining, 0.05))
                self._check_lost()  # issue 13: the robot's node lost while we wait ends the wait at once

    def observe(self) -> Scene:
        """The first objects message stamped at or after the last motion's end, within observe_s."""
        self._check_lost()
        deadline = time.monotonic() + self.timeouts.observe_s
        with self._cond:
            while True:
                msg = self._objects
                if msg is not None and Time.from_msg(msg.header.stamp).nanoseconds >= self._fresh_after_ns:
                    self._observed = msg
                    return mc.msg_to_scene(msg)
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    if msg is None:
                        last = "none received"
                    else:
                        lag_s = (self._fresh_after_ns - Time.from_msg(msg.header.stamp).nanoseconds) / 1e9
                        last = f"the last one is {lag_s:.2f} s older"
                    raise RobotUnavailable(f"no fresh objects on {self.objects_topic} within "
                                           f"{self.timeouts.observe_s:.0f} s after the last motion ({last}; "
                                           f"is its publisher running?)")
                self._cond.wait(min(remaining, 0.1))
                self._check_lost()

    def observation_problem(self) -> str:
        """Why the source could not perceive the last observation ("" when it did, or none yet):
        the ObjectPoseArray status other than OK, by name, and its message."""
        msg = self._observed
        if msg is None or msg.status == ObjectPoseArray.OK:
            return ""
        name = next((n for n in dir(ObjectPoseArray) if n.isupper() and getattr(ObjectPoseArray, n) == msg.status),
                    f"status {msg.status}")
        return f"{name}: {msg.message}" if msg.message else name

    def execute_trajectory(self, trajectory: Trajectory) -> StepResult:
        goal = ExecuteTrajectory.Goal(trajectory=mc.trajectory_to_msg(trajectory))
        deadline = trajectory.duration_s * self.timeouts.motion_factor + self.timeouts.motion_margin_s
        result, code, error = self._run_goal(self.arm, ARM_ACTION, goal, deadline)
        if result is None:
            return StepResult(False, error, code=code)
        final = np.asarray(result.final_positions, dtype=float)
        if final.shape == (6,) and np.all(np.isfinite(final)):
            self._arm_at_stop = final
        return StepResult(bool(result.success), "" if result.success else result.message, float(result.duration),
                          RobotCode(int(result.error_code)))

    def open_gripper(self, width_m: float) -> GripperResult:
        return self._gripper(GripperCommand.Goal(command=GripperCommand.Goal.OPEN, width=float(width_m)))

    def close_gripper(self, max_effort_n: float = 0.0) -> GripperResult:
        return self._gripper(GripperCommand.Goal(command=GripperCommand.Goal.CLOSE, max_effort=float(max_effort_n)))

    def _gripper(self, goal: GripperCommand.Goal) -> GripperResult:
        result, code, error = self._run_goal(self.gripper, GRIPPER_ACTION, goal, self.timeouts.gripper_s)
        if result is None:
            return GripperResult(False, error, code=code)
        return GripperResult(bool(result.success), "" if result.success else result.message, float(result.width),
                             bool(result.stalled), RobotCode(int(result.error_code)))

    # --- goals ----------------------------------------------------------------------------------
    def _wait(self, future, deadline: float, client: ActionClient, name: str) -> tuple[RobotCode, str]:
        """(NONE, '') when the future completed; else why not (deadline, server gone, cancel requested)."""
        last_check = time.monotonic()
        while not future.done():  # polled: a done-callback would need the (possibly busy) executor
            time.sleep(0.001)  # 1 ms: a pick waits on some 16 futures (as ServicePlanner polls)
            now = time.monotonic()
            if now > deadline:
                return RobotCode.TIMEOUT, f"{name} did not answer within its deadline"
            if now - last_check > 0.5:
                last_check = now
                self._check_lost()
                if not client.server_is_ready():
                    return RobotCode.UNAVAILABLE, f"action server {name} disappeared (its node died?)"
            if self.should_cancel is not None and self.should_cancel():
                return RobotCode.CANCELLED, "cancelled"
        return RobotCode.NONE, ""

    def _end_goal(self, handle, result_future, client: ActionClient, name: str) -> None:
        """Cancel a goal given up on and wait until its server has ended it (at most stop_wait_s).

        The next goal used to be sent at once, while the motion was still stopping, and the robot
        refused it as busy (soak 8: sim_node's "rejected a motion goal" after cancels). The ended
        goal's stop time, when its result has one, is when observations become fresh."""
        handle.cancel_goal_async()
        deadline = last_check = time.monotonic()
        deadline += self.timeouts.stop_wait_s
        while not result_future.done():
            time.sleep(0.002)
            now = time.monotonic()
            if now > deadline:
                self.node.get_logger().warning(f"{name}: the cancelled goal did not end within "
                                               f"{self.timeouts.stop_wait_s:.0f} s; going on")
                return
            if now - last_check > 0.5:
                last_check = now
                if not client.server_is_ready() or (self.lost is not None and self.lost()):
                    return  # nobody left to end it (the lost node is reported by the next call)
        finished_ns = Time.from_msg(result_future.result().result.finished).nanoseconds
        self._joints_after_ns = self.node.get_clock().now().nanoseconds
        self._fresh_after_ns = max(self._fresh_after_ns, finished_ns)

    def _run_goal(self, client: ActionClient, name: str, goal, duration_s: float):
        """Send a goal and wait for its result; returns (result, NONE, '') or (None, code, reason)."""
        self._check_lost()
        if not client.wait_for_server(timeout_sec=self.timeouts.server_wait_s):
            return None, RobotCode.UNAVAILABLE, (f"action server {name} is not available "
                                                 f"(waited {self.timeouts.server_wait_s:.0f} s)")
        # Until a result says when the motion stopped, anything captured after the send may show it
        # (a goal that times out, is cancelled or refused has no stop time; the server publishes
        # after it anyway, and an event-driven source such as ground truth publishes nothing later).
        self._fresh_after_ns = self.node.get_clock().now().nanoseconds
        self._arm_at_stop = None
        sent = client.send_goal_async(goal)
        code, error = self._wait(sent, time.monotonic() + self.timeouts.goal_accept_s, client, name)
        if code != RobotCode.NONE:
            return None, code, f"{name}: goal not accepted: {error}"
        handle = sent.result()
        if not handle.accepted:
            return None, RobotCode.REJECTED, f"{name} rejected the goal"
        result_future = handle.get_result_async()
        code, error = self._wait(result_future, time.monotonic() + duration_s, client, name)
        if code != RobotCode.NONE:
            if code != RobotCode.UNAVAILABLE:
                self._end_goal(handle, result_future, client, name)
            return None, code, f"{name}: {error}"
        result = result_future.result().result
        self._joints_after_ns = self.node.get_clock().now().nanoseconds
        # The server's stop time is exact (a capture stamped at or after it shows the result); without
        # one (zero), the time the result arrived is later than the stop, so it is safe.
        finished_ns = Time.from_msg(result.finished).nanoseconds
        self._fresh_after_ns = finished_ns if finished_ns > 0 else self._joints_after_ns
        return result, RobotCode.NONE, ""
