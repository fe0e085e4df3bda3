"""RosRobotBackend helpers that need no running graph."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

from od_grasp_planner.ros import msg_conversions as mc  # noqa: E402
from od_grasp_planner.trajectory import Trajectory  # noqa: E402

pytestmark = pytest.mark.ros


@pytest.fixture
def spun():
    """Nodes in a context of their own (shut down afterwards, so nothing of it outlives the test),
    spun by one MultiThreadedExecutor in a background thread once ``spun.start()`` is called."""
    import threading

    import rclpy
    from rclpy.executors import MultiThreadedExecutor

    context = rclpy.Context()
    rclpy.init(context=context)
    executor = MultiThreadedExecutor(num_threads=4, context=context)
    nodes = []

    def add(name: str):
        node = rclpy.create_node(name, context=context)
        executor.add_node(node)
        nodes.append(node)
        return node

    thread = threading.Thread(target=executor.spin, daemon=True)
    add.start = thread.start
    yield add
    executor.shutdown(timeout_sec=2.0)
    thread.join(timeout=5.0)
    for node in nodes:
        node.destroy_node()
    context.try_shutdown()


@pytest.mark.parametrize("report_finished", [True, False], ids=["finished-in-result", "no-finished-stamp"])
def test_a_capture_made_after_the_goal_was_sent_but_before_the_motion_is_not_an_observation(
        spun, catalogue, report_finished):
    """The robot takes a moment to start a goal; a cloud captured then (stamped after the goal was
    sent) still shows the world before the motion, and must not be returned by observe()."""
    import threading
    import time

    from rclpy.action import ActionServer

    from od_grasp_planner.ros.qos import LATCHED
    from od_grasp_planner.ros.ros_backend import BackendTimeouts, RosRobotBackend
    from od_grasp_planner.scene_files import Scene, SceneObject
    from od_interfaces_py.action import ExecuteTrajectory
    from od_interfaces_py.msg import ObjectPoseArray

    topic = "/test_backend/objects"
    robot = spun("fake_robot_for_backend_test")
    objects_pub = robot.create_publisher(ObjectPoseArray, topic, LATCHED)

    def publish(z: float) -> None:
        scene = Scene((SceneObject("mofang", (0.5, 0.0, z, 0.0, 0.0, 0.0, 1.0)),))
        objects_pub.publish(mc.scene_to_msg(scene, catalogue, robot.get_clock().now().to_msg()))

    def execute(goal_handle):
        publish(0.10)  # captured after the goal was sent, before the arm moved: stale
        time.sleep(0.05)  # the motion
        result = ExecuteTrajectory.Result(success=True, message="reached", final_positions=[0.1] * 6, duration=0.05)
        if report_finished:
            result.finished = robot.get_clock().now().to_msg()
        # The first capture after the motion arrives a little after the result.
        threading.Timer(0.3, publish, args=(0.20,)).start()
        goal_handle.succeed()
        return result

    server = ActionServer(robot, ExecuteTrajectory, "/arm/execute_trajectory", execute)
    backend = RosRobotBackend(spun("backend_under_test"), topic, timeouts=BackendTimeouts(observe_s=5.0))
    spun.start()
    try:
        step = backend.execute_trajectory(Trajectory(np.array([0.0, 0.05]), np.zeros((2, 6))))
        assert step.success, step.reason
        seen = backend.observe()
        assert seen.get("mofang").pose[2] == pytest.approx(0.20), "observe() gave the capture from before the motion"
        # No /joint_states here: where the arm stopped comes from the result, measured at the stop.
        np.testing.assert_array_equal(backend.joint_positions(), [0.1] * 6)
    finally:
        server.destroy()


def test_observation_problem_names_a_status_other_than_ok(spun, catalogue):
    """observe() of a message perception_node could not perceive (status NO_TABLE) is empty, and
    observation_problem() says why, so the executor's PlausibleObserver re-observes it."""
    import time

    from od_grasp_planner.ros.qos import LATCHED
    from od_grasp_planner.ros.ros_backend import BackendTimeouts, RosRobotBackend
    from od_grasp_planner.scene_files import Scene, SceneObject
    from od_interfaces_py.msg import ObjectPoseArray

    topic = "/test_backend/objects_status"
    source = spun("fake_perception_for_backend_test")
    pub = source.create_publisher(ObjectPoseArray, topic, LATCHED)
    backend = RosRobotBackend(spun("backend_status_under_test"), topic, timeouts=BackendTimeouts(observe_s=5.0))
    spun.start()
    assert backend.observation_problem() == ""  # nothing observed yet
    bad = ObjectPoseArray(status=ObjectPoseArray.NO_TABLE, message="no table: no horizontal plane")
    bad.header.frame_id = "world"
    bad.header.stamp = source.get_clock().now().to_msg()
    pub.publish(bad)
    assert backend.observe().names == []
    assert backend.observation_problem() == "NO_TABLE: no table: no horizontal plane"
    time.sleep(0.01)
    backend.expect_new_observation()
    scene = Scene((SceneObject("mofang", (0.6, 0.0, 0.05, 0.0, 0.0, 0.0, 1.0)),))
    pub.publish(mc.scene_to_msg(scene, catalogue, source.get_clock().now().to_msg()))
    assert backend.observe().names == ["mofang"] and backend.observation_problem() == ""


def test_a_robot_node_lost_during_a_motion_ends_it_at_once(spun):
    """Issue 13: sim_node killed during a motion and restarted by od-bringup before the motion's
    deadline made the loop go on in the new, empty world ("table cleared: 0 picked, 1 fallen").
    With ``lost`` saying so, the wait ends within its next look (0.5 s) with RobotUnavailable, and
    so do joint-state reads and observations."""
    import time

    from rclpy.action import ActionServer

    from od_grasp_planner.ros.ros_backend import RobotUnavailable, RosRobotBackend
    from od_interfaces_py.action import ExecuteTrajectory

    robot = spun("fake_robot_that_dies")

    def execute(goal_handle):
        time.sleep(3.0)  # the motion that never reports (its node is dead)
        goal_handle.abort()
        return ExecuteTrajectory.Result(success=False, message="gone")

    server = ActionServer(robot, ExecuteTrajectory, "/arm/execute_trajectory", execute)
    backend = RosRobotBackend(spun("backend_that_loses_its_robot"), "/test_backend/objects_lost")
    spun.start()
    died_at = time.monotonic() + 0.3
    why = "sim_node was restarted (pid 1 -> 2) after the goal started"
    backend.lost = lambda: why if time.monotonic() > died_at else ""
    try:
        t0 = time.monotonic()
        with pytest.raises(RobotUnavailable, match="sim_node was restarted"):
            backend.execute_trajectory(Trajectory(np.array([0.0, 0.05]), np.zeros((2, 6))))
        assert time.monotonic() - t0 < 2.0
        for call in (backend.joint_positions, backend.observe):
            with pytest.raises(RobotUnavailable, match="sim_node was restarted"):
                call()
    finally:
        server.destroy()


def test_a_robot_node_lost_while_waiting_for_an_observation_ends_the_wait_at_once(spun):
    """Soak 8, goal 138: sim_node killed while the executor waited for a fresh observation (perception
    still working on the last cloud); the goal ended 4.5 s after the kill, when the wait returned,
    where a kill during a motion ends within 0.5 s. The observation and joint-state waits now look
    at ``lost`` too, instead of waiting out observe_s (15 s in the soak) for a world that is gone."""
    import time

    from od_grasp_planner.ros.ros_backend import BackendTimeouts, RobotUnavailable, RosRobotBackend

    backend = RosRobotBackend(spun("backend_waiting_for_objects"), "/test_backend/objects_never",
                              timeouts=BackendTimeouts(observe_s=10.0))
    spun.start()
    died_at = time.monotonic() + 0.3
    backend.lost = lambda: "sim_node is down (od-bringup: died)" if time.monotonic() > died_at else ""
    t0 = time.monotonic()
    with pytest.raises(RobotUnavailable, match="sim_node is down"):
        backend.observe()
    assert time.monotonic() - t0 < 3.0, f"the wait ended {time.monotonic() - t0:.1f} s after it began"


def test_a_cancelled_motion_has_ended_on_the_robot_before_the_backend_returns(spun):
    """Soak 8: on a cancel the executor sent its next command while the cancelled motion was still
    stopping, and sim_node refused it as busy. The backend now waits until the server has ended the
    goal it gave up on; a robot that takes 0.4 s to stop has stopped when the call returns."""
    import threading
    import time

    from rclpy.action import ActionServer, CancelResponse

    from od_grasp_planner.robot_interface import RobotCode
    from od_grasp_planner.ros.ros_backend import RosRobotBackend
    from od_interfaces_py.action import ExecuteTrajectory

    robot = spun("fake_robot_slow_to_stop")
    ended = threading.Event()

    def execute(goal_handle):
        while not goal_handle.is_cancel_requested:
            time.sleep(0.01)
        time.sleep(0.4)  # braking
        ended.set()
        goal_handle.canceled()
        return ExecuteTrajectory.Result(success=False, message="cancelled", finished=robot.get_clock().now().to_msg())

    server = ActionServer(robot, ExecuteTrajectory, "/arm/execute_trajectory", execute,
                          cancel_callback=lambda _: CancelResponse.ACCEPT)
    cancel_at = time.monotonic() + 0.3
    backend = RosRobotBackend(spun("backend_that_cancels"), "/test_backend/objects_cancel",
                              should_cancel=lambda: time.monotonic() > cancel_at)
    spun.start()
    try:
        step = backend.execute_trajectory(Trajectory(np.array([0.0, 30.0]), np.zeros((2, 6))))
        assert not step.success and step.code == RobotCode.CANCELLED, step
        assert ended.is_set(), "the backend returned while the robot was still stopping"
    finally:
        server.destroy()
