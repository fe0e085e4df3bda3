"""Faults through the real node graph: every bad request gets an answer with a clear message, the
node keeps serving (the next good request succeeds), and a node killed mid-run ends the
executor's goal with a message naming what is missing; after a restart the graph works again."""

from __future__ import annotations

import os
import signal
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from tests.integration.graphs import FAULT_OVERRIDES, start_graph

pytestmark = [pytest.mark.ros, pytest.mark.integration, pytest.mark.slow]


@pytest.fixture(scope="module")
def graph(tmp_path_factory, ros_domain_id):
    yield from start_graph(tmp_path_factory, ros_domain_id, "fault_logs", FAULT_OVERRIDES)


def _client(node):
    return SimpleNamespace(node=node)


def _call(client_node, srv_type, name, request, timeout_s=60.0):
    from od_grasp_planner.ros.demo import wait_future

    client = client_node.create_client(srv_type, name)
    try:
        assert client.wait_for_service(timeout_sec=10.0), f"{name} not available"
        return wait_future(client.call_async(request), timeout_s, what=f"{name} reply")
    finally:
        client_node.destroy_client(client)


def _action(client_node, action_type, name, goal, timeout_s=60.0):
    """(status, result) of one goal."""
    from od_grasp_planner.ros.action_client import SafeActionClient
    from od_grasp_planner.ros.demo import wait_future

    client = SafeActionClient(client_node, action_type, name)
    try:
        assert client.wait_for_server(timeout_sec=10.0), f"{name} not available"
        handle = wait_future(client.send_goal_async(goal), 10.0, what="goal response")
        assert handle.accepted
        outcome = wait_future(handle.get_result_async(), timeout_s, what="result")
        return outcome.status, outcome.result
    finally:
        client.destroy()


def test_plan_on_an_empty_table_and_unknown_method(graph, client_node):
    from od_interfaces_py.srv import PlanClearTable

    reply = _call(client_node, PlanClearTable, "/od/plan_clear_table", PlanClearTable.Request(method="od"))
    assert not reply.success and "table is empty" in reply.message
    assert reply.error_code == PlanClearTable.Response.NO_OBJECTS
    whole = _call(client_node, PlanClearTable, "/od/plan_clear_table",
                  PlanClearTable.Request(method="od", whole_table=True))
    assert not whole.success and whole.error_code == PlanClearTable.Response.NO_OBJECTS
    reply = _call(client_node, PlanClearTable, "/od/plan_clear_table", PlanClearTable.Request(method="astar"))
    assert not reply.success and "unknown method 'astar'" in reply.message


def test_plan_on_an_observation_that_could_not_be_perceived_is_refused(graph, client_node):
    """An ObjectPoseArray whose status is not OK says nothing could be seen: planner_node used to
    plan it as an empty table (NO_OBJECTS); now MISSING_INPUT, naming the status."""
    from od_interfaces_py.msg import ObjectPoseArray
    from od_interfaces_py.srv import PlanClearTable

    blind = ObjectPoseArray(status=ObjectPoseArray.NO_TABLE, message="no table plane found")
    blind.header.frame_id = "world"
    reply = _call(client_node, PlanClearTable, "/od/plan_clear_table",
                  PlanClearTable.Request(method="od", use_given_objects=True, objects=blind))
    assert not reply.success and reply.error_code == PlanClearTable.Response.MISSING_INPUT, reply.message
    assert "could not be perceived (status 4: no table plane found)" in reply.message


def test_plan_with_nan_or_unknown_input_then_success(graph, client_node):
    from od_grasp_planner.robot_description import HOME_JOINTS
    from od_interfaces_py.msg import ObjectPose, ObjectPoseArray
    from od_interfaces_py.srv import PlanClearTable

    def request(name="leshi", x=0.65, start=()):
        objects = ObjectPoseArray(objects=[ObjectPose(name=name)])
        objects.header.frame_id = "world"
        pose = objects.objects[0].pose
        pose.position.x, pose.position.z, pose.orientation.w = x, 0.07, 1.0
        return PlanClearTable.Request(method="od", use_given_objects=True, objects=objects, start_joints=list(start))

    codes = PlanClearTable.Response
    for whole_table in (False, True):
        for req, expected, code in (
                (request(x=float("nan")), "NaN", codes.INVALID_POSE),
                (request(name="teapot"), "unknown object 'teapot'", codes.UNKNOWN_OBJECT),
                (request(start=[0.0, float("nan"), 0, 0, 0, 0]), "start joints must be 6 finite numbers",
                 codes.INVALID_START_STATE),
                (request(start=[0.0, 0.1, 0.2]), "start joints must be 6 finite numbers", codes.INVALID_START_STATE)):
            req.whole_table = whole_table
            reply = _call(client_node, PlanClearTable, "/od/plan_clear_table", req)
            assert not reply.success and expected in reply.message, reply.message
            assert reply.error_code == code, (reply.error_code, reply.message)
    reply = _call(client_node, PlanClearTable, "/od/plan_clear_table", request(start=HOME_JOINTS.tolist()))
    assert reply.plan.method == "od" and reply.plan.obstruction.row_names == ["leshi"], reply.message
    assert reply.error_code == reply.plan.error_code


def test_plan_before_any_objects_arrive(node_processes, client_node):
    from od_grasp_planner.ros.graph_readiness import wait_for_graph
    from od_interfaces_py.srv import PlanClearTable

    # A second planner on /od/objects (nobody publishes it here), on its own service name.
    remaps = ["__node:=lonely_planner", "/od/plan_clear_table:=/lonely/plan", "/od/plan:=/lonely/od_plan",
              "/od/markers:=/lonely/markers"]
    args = [a for r in remaps for a in ("-r", r)] + ["-p", "object_source:=perception"]
    proc = node_processes("lonely_planner", "od_grasp_planner.ros.planner_node", "--ros-args", *args)
    assert not wait_for_graph(client_node, services=("/lonely/plan",), timeout_s=30, alive=proc.is_running), \
        proc.log_tail()
    reply = _call(client_node, PlanClearTable, "/lonely/plan", PlanClearTable.Request(method="od"))
    assert not reply.success and "no objects received yet on /od/objects" in reply.message
    assert proc.is_running()


def test_plan_request_waits_for_objects_that_arrive_just_after_it(node_processes, client_node, catalogue):
    """Right after start-up a latched objects message may not have reached the planner yet; a plan
    request then waits for it (input_wait_s) instead of answering that none was received."""
    from od_grasp_planner.robot_description import HOME_JOINTS
    from od_grasp_planner.ros import msg_conversions as mc
    from od_grasp_planner.ros.demo import wait_future
    from od_grasp_planner.ros.graph_readiness import wait_for_graph
    from od_grasp_planner.ros.qos import LATCHED
    from od_grasp_planner.scene_files import Scene, SceneObject
    from od_interfaces_py.msg import ObjectPoseArray
    from od_interfaces_py.srv import PlanClearTable

    remaps = ["__node:=waiting_planner", "/od/plan_clear_table:=/waiting/plan", "/od/plan:=/waiting/od_plan",
              "/od/markers:=/waiting/markers", "/od/objects:=/waiting/objects"]
    args = [a for r in remaps for a in ("-r", r)] + ["-p", "object_source:=perception", "-p", "input_wait_s:=10.0"]
    proc = node_processes("waiting_planner", "od_grasp_planner.ros.planner_node", "--ros-args", *args)
    assert not wait_for_graph(client_node, services=("/waiting/plan",), timeout_s=30, alive=proc.is_running), \
        proc.log_tail()
    client = client_node.create_client(PlanClearTable, "/waiting/plan")
    try:
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(PlanClearTable.Request(method="od", start_joints=HOME_JOINTS.tolist()))
        time.sleep(0.5)  # the request is being served: its objects are published only now
        publisher = client_node.create_publisher(ObjectPoseArray, "/waiting/objects", LATCHED)
        scene = Scene([SceneObject("leshi", np.array([0.65, 0.0, 0.07, 0.0, 0.0, 0.0, 1.0]))])
        publisher.publish(mc.scene_to_msg(scene, catalogue, client_node.get_clock().now().to_msg()))
        reply = wait_future(future, 60.0)
    finally:
        client_node.destroy_client(client)
    assert reply.success, reply.message
    assert list(reply.plan.order) == ["leshi"]
    assert proc.is_running()


def test_reset_scene_errors_then_success(graph, client_node):
    from od_interfaces_py.srv import ResetScene

    for request, expected in (
        (ResetScene.Request(num_objects=0), "num_objects must be between 1 and 6, got 0"),
        (ResetScene.Request(num_objects=7), "num_objects must be between 1 and 6, got 7"),
        (ResetScene.Request(scene_text="leshi 0.65 0.0 0.05 0 0 0 1\nmofang 0.6 oops 0.05 0 0 0 1\n"),
         "scene_text:2: non-numeric"),
        (ResetScene.Request(scene_text="teapot 0.65 0 0.05 0 0 0 1"), "scene_text:1: unknown object 'teapot'"),
    ):
        reply = _call(client_node, ResetScene, "/od/sim/reset_scene", request)
        assert not reply.success and expected in reply.message, reply.message
    reply = _call(client_node, ResetScene, "/od/sim/reset_scene", ResetScene.Request(num_objects=2, seed=3))
    assert reply.success and len(reply.objects.objects) == 2


def _trajectory(q_start, q_goal):
    from od_grasp_planner.ros.msg_conversions import trajectory_to_msg
    from od_grasp_planner.trajectory import Trajectory

    return trajectory_to_msg(Trajectory([0.0, 0.5], np.array([q_start, q_goal])))


def test_bad_trajectories_are_refused_with_reasons(graph, client_node):
    from od_grasp_planner import robot_description as rd
    from od_interfaces_py.action import ExecuteTrajectory

    q0 = rd.HOME_JOINTS
    q1 = q0 + np.array([0.2, 0, 0, 0, 0, 0.2])
    wrong_names = _trajectory(q0, q1)
    wrong_names.joint_names = ["shoulder", *rd.JOINT_NAMES[1:]]
    nan = _trajectory(q0, q1)
    nan.points[1].positions[3] = float("nan")
    beyond = _trajectory(q0, q1)
    beyond.points[1].positions[0] = 3.2
    backwards = _trajectory(q0, q1)
    backwards.points[1].time_from_start.sec, backwards.points[1].time_from_start.nanosec = 0, 0
    for trajectory, expected in ((wrong_names, "wrong joint names"), (nan, "NaN"),
                                 (beyond, "joint_1 = 3.2000 rad is above the upper limit"),
                                 (backwards, "increase strictly")):
        status, result = _action(client_node, ExecuteTrajectory, "/arm/execute_trajectory",
                                 ExecuteTrajectory.Goal(trajectory=trajectory))
        assert not result.success and expected in result.message, result.message
        assert result.error_code == ExecuteTrajectory.Result.INVALID_GOAL
        assert len(result.final_positions) == 6
    status, result = _action(client_node, ExecuteTrajectory, "/arm/execute_trajectory",
                             ExecuteTrajectory.Goal(trajectory=_trajectory(q0, q1)))
    assert result.success, result.message
    np.testing.assert_allclose(result.final_positions, q1, atol=0.02)
    status, result = _action(client_node, ExecuteTrajectory, "/arm/execute_trajectory",
                             ExecuteTrajectory.Goal(trajectory=_trajectory(q1, q0)))
    assert result.success, result.message


def test_gripper_refuses_a_width_out_of_range(graph, client_node):
    from od_interfaces_py.action import GripperCommand

    _, result = _action(client_node, GripperCommand, "/gripper/command", GripperCommand.Goal(command=0, width=0.5))
    assert not result.success and "width must be within [0, 0.14] m" in result.message
    assert result.error_code == GripperCommand.Result.INVALID_GOAL
    _, result = _action(client_node, GripperCommand, "/gripper/command", GripperCommand.Goal(command=0, width=0.1))
    assert result.success and result.width == pytest.approx(0.1, abs=0.005)


def test_clear_table_unknown_method_then_single_goal_and_cancel(graph, client_node):
    from action_msgs.msg import GoalStatus

    from od_grasp_planner.ros.action_client import SafeActionClient
    from od_grasp_planner.ros.demo import reset_scene, wait_future
    from od_interfaces_py.action import ClearTable

    status, result = _action(client_node, ClearTable, "/od/clear_table", ClearTable.Goal(method="random"))
    assert status == GoalStatus.STATUS_ABORTED and "unknown method 'random'" in result.message
    assert result.error_code == ClearTable.Result.INVALID_REQUEST

    assert reset_scene(_client(client_node), 3, 2, graph=graph).success
    client = SafeActionClient(client_node, ClearTable, "/od/clear_table")
    try:
        assert client.wait_for_server(timeout_sec=10.0)
        started = threading.Event()
        first = wait_future(client.send_goal_async(ClearTable.Goal(method="od"),
                                                   feedback_callback=lambda m: started.set()), 10.0)
        assert first.accepted and started.wait(30.0)
        second = wait_future(client.send_goal_async(ClearTable.Goal(method="od")), 10.0)
        assert not second.accepted, "a second goal must be rejected while one runs"
        wait_future(first.cancel_goal_async(), 10.0)
        outcome = wait_future(first.get_result_async(), 60.0)
        assert outcome.status == GoalStatus.STATUS_CANCELED and "cancelled" in outcome.result.message, \
            (outcome.status, outcome.result.message)
        assert outcome.result.error_code == ClearTable.Result.CANCELLED
    finally:
        client.destroy()
    # max_picks: one pick, then stop with a message saying so.
    status, result = _action(client_node, ClearTable, "/od/clear_table", ClearTable.Goal(method="od", max_picks=1),
                             timeout_s=120.0)
    assert len(result.picked) == 1 and "max_picks" in result.message, result.message
    assert result.error_code == ClearTable.Result.MAX_PICKS


def test_whole_table_plan_through_the_graph_and_busy_while_a_goal_runs(graph, client_node):
    """A whole-table plan over the service: every pick with continuous timed motions and codes; on
    the live table it is refused with BUSY while a clear-table goal runs, and served again after."""
    from od_grasp_planner.ros import plan_conversions as pc
    from od_grasp_planner.ros.action_client import SafeActionClient
    from od_grasp_planner.ros.demo import reset_scene, wait_future
    from od_interfaces_py.action import ClearTable
    from od_interfaces_py.srv import PlanClearTable

    reply = reset_scene(_client(client_node), 3, 2, graph=graph)
    assert reply.success, reply.message
    whole = _call(client_node, PlanClearTable, "/od/plan_clear_table",
                  PlanClearTable.Request(method="od", whole_table=True))
    assert whole.success and whole.error_code == PlanClearTable.Response.NONE, whole.message
    plan = pc.msg_to_plan(whole.plan)
    assert len(plan.sequence) + len(plan.left) == 3 and plan.sequence
    q = None
    for pick in plan.sequence:
        for name, trajectory in pick.motions.items():
            assert q is None or np.abs(trajectory.start - q).max() < 1e-6, (pick.object_name, name)
            q = trajectory.end
    client = SafeActionClient(client_node, ClearTable, "/od/clear_table")
    try:
        assert client.wait_for_server(timeout_sec=10.0)
        moving = threading.Event()
        handle = wait_future(client.send_goal_async(
            ClearTable.Goal(method="od", max_picks=1),
            feedback_callback=lambda m: moving.set() if m.feedback.stage == "approach" else None), 10.0)
        assert handle.accepted and moving.wait(60.0)
        busy = _call(client_node, PlanClearTable, "/od/plan_clear_table",
                     PlanClearTable.Request(method="od", whole_table=True))
        assert not busy.success and busy.error_code == PlanClearTable.Response.BUSY, busy.message
        outcome = wait_future(handle.get_result_async(), 120.0)
    finally:
        client.destroy()
    assert outcome.result.error_code in (ClearTable.Result.MAX_PICKS, ClearTable.Result.NONE), outcome.result.message
    # The goal's final status reaches the planner on the action's status topic some time after the
    # result (0.5 s was assumed; a loaded CI can take longer): BUSY until then, served after.
    deadline = time.monotonic() + 15.0
    while True:
        again = _call(client_node, PlanClearTable, "/od/plan_clear_table",
                      PlanClearTable.Request(method="od", whole_table=True))
        if again.error_code != PlanClearTable.Response.BUSY or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert again.success and again.error_code == PlanClearTable.Response.NONE, again.message


def test_killed_sim_node_ends_the_goal_naming_what_is_missing_then_recovers(graph, client_node):
    from action_msgs.msg import GoalStatus

    from od_grasp_planner.ros.action_client import SafeActionClient
    from od_grasp_planner.ros.demo import reset_scene, wait_future
    from od_interfaces_py.action import ClearTable

    assert reset_scene(_client(client_node), 3, 2, graph=graph).success
    client = SafeActionClient(client_node, ClearTable, "/od/clear_table")
    try:
        assert client.wait_for_server(timeout_sec=10.0)
        moving = threading.Event()
        handle = wait_future(client.send_goal_async(
            ClearTable.Goal(method="od"),
            feedback_callback=lambda m: moving.set() if m.feedback.stage == "approach" else None), 10.0)
        assert handle.accepted and moving.wait(60.0)
        os.killpg(graph.processes["sim_node"].pid, signal.SIGKILL)
        outcome = wait_future(handle.get_result_async(), 60.0)
    finally:
        client.destroy()
    assert outcome.status == GoalStatus.STATUS_ABORTED
    message = outcome.result.message
    assert any(name in message for name in ("/arm/execute_trajectory", "/gripper/command", "/joint_states",
                                            "/od/sim/ground_truth")), message
    assert outcome.result.error_code in (ClearTable.Result.ROBOT_UNAVAILABLE, ClearTable.Result.CANNOT_RETURN_HOME)
    assert "executor_node" not in graph.dead() and "planner_node" not in graph.dead()

    graph.restart("sim_node")
    reply, error = None, ""
    for _ in range(3):  # the killed node's endpoints linger on the graph until their lease expires
        try:
            reply = reset_scene(_client(client_node), 2, 3, graph=graph, timeout_s=15.0)
            break
        except RuntimeError as exc:
            error = str(exc)
    assert reply is not None and reply.success, error or reply.message
    status, result = _action(client_node, ClearTable, "/od/clear_table", ClearTable.Goal(method="od", max_picks=1),
                             timeout_s=120.0)
    assert len(result.picked) == 1, result.message


def test_bringup_reports_a_node_that_cannot_start(tmp_path, ros_domain_id):
    from od_grasp_planner.ros.bringup import Bringup, BringupError, load_system_config

    params = tmp_path / "bad_planner.yaml"
    params.write_text("planner_node:\n  ros__parameters:\n    order_time_limit_s: -1.0\n")
    system = tmp_path / "system.yaml"
    system.write_text(f"startup_timeout_s: 30\nnodes:\n  planner_node:\n    module: od_grasp_planner.ros.planner_node\n"
                      f"    params_file: {params}\n    services: [/bad/plan]\n")
    graph = Bringup(load_system_config(system), ros_domain_id + 1, tmp_path / "logs")
    with pytest.raises(BringupError) as info:
        graph.start()
    message = str(info.value)
    assert "planner_node exited with code 2" in message
    assert "order_time_limit_s" in message and "cannot start" in message
    assert graph.processes and all(not p.is_running() for p in graph.processes.values())  # stopped after the error
