"""The real node graph (sim_node, planner_node, executor_node as processes) clears a table.

The sim runs 50x faster than real time. The same scene is also cleared by the headless loop in
this process: the graph must pick the same objects in the same order (it runs the same core loop,
only through ROS actions and topics).
"""

from __future__ import annotations

import threading
from types import SimpleNamespace

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.integration, pytest.mark.slow]

SEED, N_OBJECTS = 2, 3  # a 3-object drop that the headless loop clears without a fallen object
STAGES = {"plan", "pregrasp", "approach", "close", "lift", "verify", "carry", "release", "home"}


@pytest.fixture(scope="module")
def graph(tmp_path_factory, ros_domain_id):
    pytest.importorskip("rclpy")
    from od_grasp_planner.ros.bringup import Bringup, load_system_config

    # Clouds also on a timer: a 3.6 MB best-effort message can be dropped on a loaded machine.
    config = load_system_config(overrides={"sim_node": {"time_scale": 50.0, "cloud_rate_hz": 2.0}})
    with Bringup(config, ros_domain_id, tmp_path_factory.mktemp("graph_logs")) as g:
        yield g


def _client(node):
    return SimpleNamespace(node=node)


def test_graph_clears_a_three_object_table_like_the_headless_loop(graph, client_node):
    from od_grasp_planner.clear_table import clear_table
    from od_grasp_planner.fall_screening import FallScreen
    from od_grasp_planner.in_process_planner import InProcessPlanner
    from od_grasp_planner.outcomes import ErrorCode
    from od_grasp_planner.pipeline import PlannerContext
    from od_grasp_planner.ros.demo import clear_table_goal, reset_scene
    from od_grasp_sim.benchmark import SceneSpec, make_observer, prepare_world
    from od_grasp_sim.execution import BulletBackend
    from od_grasp_sim.fall_predictor import BulletFallPredictor

    reply = reset_scene(_client(client_node), N_OBJECTS, SEED, graph=graph)
    assert reply.success, reply.message
    names = [o.name for o in reply.objects.objects]
    assert len(names) == N_OBJECTS

    feedback = []
    accepted, status, result = clear_table_goal(_client(client_node), "od", 0, lambda m: feedback.append(m.feedback),
                                                graph, timeout_s=150.0)
    assert accepted
    assert result.success, f"{result.message}; sim log:\n{graph.processes['sim_node'].log_tail(10)}"
    assert result.error_code == ErrorCode.NONE
    assert sorted(result.picked) == sorted(names) and not result.aborted
    assert set(result.fallen) <= set(names)
    assert {f.stage for f in feedback} >= STAGES
    counts = [f.picked_count for f in feedback]
    assert counts == sorted(counts) and counts[-1] in (N_OBJECTS - 1, N_OBJECTS)
    assert result.planning_timings.total > 0 and result.execution_time > 0 and result.wall_time > 0
    assert not graph.dead()

    context = PlannerContext.create()
    # The graph's planner screens OD's picks with the simulator's fall predictor (system.yaml): so does this loop.
    context.pick_screen = FallScreen(BulletFallPredictor(context.catalogue))
    world, scene = prepare_world(SceneSpec(N_OBJECTS, 0), context.catalogue, SEED)
    try:
        assert scene.names == names, "the sim node and the benchmark must drop the same scene for a seed"
        headless = clear_table(make_observer(world, "ground_truth", SEED), BulletBackend(world),
                               InProcessPlanner(context), "od")
    finally:
        world.close()
    assert list(result.picked) == headless.picked
    assert sorted(result.fallen) == sorted(headless.fallen)


def test_plan_is_latched_with_markers(graph, client_node):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from visualization_msgs.msg import Marker, MarkerArray

    from od_grasp_planner.ros.demo import reset_scene, wait_future
    from od_interfaces_py.msg import GraspPlan
    from od_interfaces_py.srv import PlanClearTable

    assert reset_scene(_client(client_node), 4, 1, graph=graph).success
    plan_client = client_node.create_client(PlanClearTable, "/od/plan_clear_table")
    assert plan_client.wait_for_service(timeout_sec=10.0)
    # The planner may not have the new latched objects yet: the plan must be for these 4 objects.
    for _ in range(20):
        reply = wait_future(plan_client.call_async(PlanClearTable.Request(method="od")), 60.0)
        if len(reply.plan.obstruction.row_names) == 4:
            break
    assert reply.success, reply.message
    plan = reply.plan
    assert len(plan.order) == 4 and plan.obstruction.column_names[-1] == "unknown"
    assert len(plan.obstruction.values) == 4 * 5
    assert plan.grasps and plan.grasps[0].object_name in plan.order
    assert len(plan.pregrasp_trajectory.points) >= 2 and plan.timings.total > 0

    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    got_plan, got_markers = threading.Event(), threading.Event()
    plans, markers = [], []
    client_node.create_subscription(GraspPlan, "/od/plan", lambda m: (plans.append(m), got_plan.set()), latched)
    client_node.create_subscription(MarkerArray, "/od/markers", lambda m: (markers.append(m), got_markers.set()),
                                    latched)
    assert got_plan.wait(10.0) and got_markers.wait(10.0)
    assert list(plans[-1].order) == list(plan.order)
    namespaces = {m.ns for m in markers[-1].markers}
    assert {"objects", "candidates", "chosen"} <= namespaces
    arrows = [m for m in markers[-1].markers if m.ns == "candidates"]
    assert arrows and all(m.type == Marker.ARROW and len(m.points) == 2 for m in arrows)


def test_planning_through_the_service_matches_in_process(graph, client_node):
    import numpy as np
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    from od_grasp_planner.pipeline import PlannerContext, PlannerParams, plan_table
    from od_grasp_planner.robot_description import HOME_JOINTS
    from od_grasp_planner.ros.demo import reset_scene
    from od_grasp_planner.ros.msg_conversions import msg_to_scene
    from od_grasp_planner.ros.service_planner import ServicePlanner

    reply = reset_scene(_client(client_node), 5, 4, graph=graph)
    assert reply.success, reply.message
    scene = msg_to_scene(reply.objects)
    planner = ServicePlanner(client_node)
    assert planner.available(10.0)
    # Branch and bound is time-limited: give both sides time to prove the order optimal (the node's
    # parameter is changed at run time through the standard parameter service).
    setter = client_node.create_client(SetParameters, "/planner_node/set_parameters")
    assert setter.wait_for_service(timeout_sec=10.0)
    value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=10.0)
    answer = setter.call(SetParameters.Request(parameters=[Parameter(name="order_time_limit_s", value=value)]),
                         timeout_sec=10.0)
    assert answer.results[0].successful, answer.results[0].reason
    bad = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=-1.0)
    answer = setter.call(SetParameters.Request(parameters=[Parameter(name="order_time_limit_s", value=bad)]),
                         timeout_sec=10.0)
    assert not answer.results[0].successful and answer.results[0].reason
    context = PlannerContext.create(params=PlannerParams(order_time_limit_s=10.0))

    def same(remote, local):
        assert remote.order_optimal == local.order_optimal
        assert remote.success == local.success and remote.order == local.order, (remote.reason, local.reason)
        if local.success:
            assert (remote.candidate.object_name, remote.candidate.grasp_id) == \
                (local.candidate.object_name, local.candidate.grasp_id)
            for name, planned in local.pick.motions.items():  # the planner's timed trajectories, as timed
                np.testing.assert_allclose(remote.pick.motions[name].positions, planned.positions, atol=1e-9)
                np.testing.assert_allclose(remote.pick.motions[name].times_s, planned.times_s, atol=1e-8)
            np.testing.assert_allclose(remote.candidate.world_from_grasp, local.candidate.world_from_grasp, atol=1e-9)
        if local.matrix is not None:
            np.testing.assert_allclose(remote.matrix, local.matrix, atol=1e-12)

    for method in ("od", "gr"):
        same(planner.plan_table(scene, method, HOME_JOINTS), plan_table(scene, method, HOME_JOINTS, context))
    first = plan_table(scene, "od", HOME_JOINTS, context)
    assert first.success
    excluded = {(first.candidate.object_name, first.candidate.grasp_id)}
    remote = planner.plan_table(scene, "od", HOME_JOINTS, excluded_grasps=excluded)
    same(remote, plan_table(scene, "od", HOME_JOINTS, context, excluded_grasps=excluded))
    assert (remote.candidate.object_name, remote.candidate.grasp_id) not in excluded


def test_depth_cloud_after_a_reset(graph, client_node):
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import PointCloud2

    from od_grasp_planner.ros.demo import reset_scene
    from od_grasp_planner.ros.graph_readiness import wait_until
    from od_perception.ros.cloud_reading import read_xyz

    clouds: list[PointCloud2] = []
    got = threading.Event()
    sub = client_node.create_subscription(PointCloud2, "/camera/depth/points",
                                          lambda m: (clouds.append(m), got.set()), qos_profile_sensor_data)
    try:
        assert wait_until(lambda: sub.get_publisher_count() > 0, 10.0)
        # The sim renders only while someone subscribes; it must also have matched us before the reset.
        assert wait_until(lambda: graph.probe_node().count_subscribers("/camera/depth/points") > 0, 10.0)
        assert reset_scene(_client(client_node), 2, 5, graph=graph).success
        assert got.wait(20.0), "no point cloud after a reset"
        cloud = clouds[-1]
        assert cloud.header.frame_id == "world"
        points = read_xyz(cloud)
        assert len(points) > 10000
        on_table = points[(abs(points[:, 0] - 0.65) < 0.2) & (abs(points[:, 1]) < 0.2)]
        assert len(on_table) > 1000 and on_table[:, 2].max() > 0.04  # the table top and objects above it
    finally:
        client_node.destroy_subscription(sub)
