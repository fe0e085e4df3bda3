"""planner_node under hostile plan requests (hypothesis, bounded, deterministic): NaN, inf, huge
values, wrong lengths, unknown names, odd excluded-grasp strings ("leshi/²" leaked Python's
"invalid literal for int()"), start joints outside the limits, deadlines past, future and extreme.
Every request is answered with a message in the product's words and the node keeps serving."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tests.fuzz.conftest import assert_product_words, fuzz_settings

pytestmark = [pytest.mark.ros, pytest.mark.integration]

NAMES = st.sampled_from(["leshi", "mofang", "binggan", "teapot", "", "leshi\x00", "\ufeffleshi"])
NUMBER = st.one_of(st.floats(-1.0, 1.0), st.sampled_from([np.nan, np.inf, -np.inf, 1e300, -1e300, 0.65, 0.07]))
GRASPS = st.one_of(st.sampled_from(["leshi/²", "leshi/3", "leshi/", "/3", "leshi/-1", "leshi/99999999999999999999",
                                    "leshi/٣", "mofang/0x1", "teapot/1", "////", ""]), st.text(max_size=12))


@st.composite
def plan_requests(draw):
    from od_interfaces_py.msg import ObjectPose, ObjectPoseArray
    from od_interfaces_py.srv import PlanClearTable

    objects = ObjectPoseArray()
    objects.header.frame_id = draw(st.sampled_from(["world", "", "camera", "world "]))
    for name in draw(st.lists(NAMES, max_size=3)):
        o = ObjectPose(name=name)
        p = o.pose
        p.position.x, p.position.y, p.position.z = draw(NUMBER) + 0.65, draw(NUMBER) * 0.1, draw(NUMBER) * 0.1 + 0.07
        q = draw(st.one_of(st.just([0.0, 0.0, 0.0, 1.0]), st.lists(NUMBER, min_size=4, max_size=4)))
        p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = (float(v) for v in q)
        objects.objects.append(o)
    start = draw(st.one_of(st.just([]), st.lists(NUMBER, min_size=0, max_size=8),
                           st.lists(st.sampled_from([0.0, 10.0, 100.0, -3.0, 7.0]), min_size=6, max_size=6)))
    request = PlanClearTable.Request(
        method=draw(st.sampled_from(["od", "gr", "OD", "", "astar"])), use_given_objects=draw(st.booleans()),
        objects=objects, start_joints=[float(v) for v in start], excluded_grasps=draw(st.lists(GRASPS, max_size=3)))
    # Deadlines: none, long past, before the epoch, far future, the int32 / uint32 extremes.
    request.deadline.sec = draw(st.sampled_from([0, 0, 1, -1, -2**31, 2**31 - 1, 2_000_000_000]))
    request.deadline.nanosec = draw(st.sampled_from([0, 1, 999_999_999, 2**32 - 1]))
    return request


@pytest.fixture(scope="module")
def planner(module_node):
    args = ["-r", "__node:=fuzz_planner", "-r", "/od/plan_clear_table:=/fuzz/plan", "-r", "/od/plan:=/fuzz/od_plan",
            "-r", "/od/markers:=/fuzz/markers", "-r", "/od/sim/ground_truth:=/fuzz/ground_truth",
            "-r", "/joint_states:=/fuzz/joint_states",
            "-p", "input_wait_s:=0.0", "-p", "planning_check_budget:=2000", "-p", "max_trials:=3"]
    return module_node("fuzz_planner", "od_grasp_planner.ros.planner_node", "--ros-args", *args)


def _call(client_node, request, timeout_s=30.0):
    from od_grasp_planner.ros.demo import wait_future
    from od_interfaces_py.srv import PlanClearTable

    client = client_node.create_client(PlanClearTable, "/fuzz/plan")
    try:
        assert client.wait_for_service(timeout_sec=60.0)
        return wait_future(client.call_async(request), timeout_s, what="plan reply")
    finally:
        client_node.destroy_client(client)


def test_plan_requests(planner, client_node):
    from od_grasp_planner.robot_description import HOME_JOINTS
    from od_interfaces_py.msg import ObjectPose, ObjectPoseArray
    from od_interfaces_py.srv import PlanClearTable

    tried = []

    @fuzz_settings(60)
    @given(plan_requests())
    def check(request):
        tried.append(request)
        reply = _call(client_node, request)
        assert_product_words(reply.message)
        assert planner.is_running(), planner.log_tail()

    check()
    assert len(tried) == 60
    objects = ObjectPoseArray(objects=[ObjectPose(name="leshi")])
    objects.header.frame_id = "world"
    pose = objects.objects[0].pose
    pose.position.x, pose.position.z, pose.orientation.w = 0.65, 0.07, 1.0
    reply = _call(client_node, PlanClearTable.Request(method="od", use_given_objects=True, objects=objects,
                                                      start_joints=HOME_JOINTS.tolist()))
    assert list(reply.plan.order) == ["leshi"], reply.message


@pytest.mark.parametrize("start, expected", [
    ([10.0, 0, 0, 0, 0, 0], "joint_1 = 10.0000 rad is outside its limits"),
    ([100.0] * 6, "joint_1 = 100.0000 rad is outside its limits"),
])
def test_start_joints_outside_the_limits_are_named(planner, client_node, start, expected):
    """Regression: start joints outside the limits spent 15 trials, then 'pre-grasp out of reach'."""
    from od_interfaces_py.msg import ObjectPose, ObjectPoseArray
    from od_interfaces_py.srv import PlanClearTable

    objects = ObjectPoseArray(objects=[ObjectPose(name="leshi")])
    objects.header.frame_id = "world"
    pose = objects.objects[0].pose
    pose.position.x, pose.position.z, pose.orientation.w = 0.65, 0.07, 1.0
    reply = _call(client_node, PlanClearTable.Request(method="od", use_given_objects=True, objects=objects,
                                                      start_joints=start))
    assert not reply.success and expected in reply.message, reply.message


def test_an_odd_excluded_grasp_is_refused_in_words(planner, client_node):
    from od_interfaces_py.srv import PlanClearTable

    reply = _call(client_node, PlanClearTable.Request(method="od", excluded_grasps=["leshi/²"]))
    assert not reply.success and "excluded grasp 'leshi/²' is not 'object_name/grasp_id'" in reply.message
