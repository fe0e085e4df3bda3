"""The process harness works: a second process exchanges od_interfaces_py messages and a service."""

from __future__ import annotations

import threading
import time

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.integration]


def test_message_and_service_between_processes(client_node, node_processes):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from od_grasp_planner.ros.graph_readiness import wait_for_graph
    from od_interfaces_py.msg import ObjectPoseArray
    from od_interfaces_py.srv import PlanClearTable

    proc = node_processes("echo", "tests.integration.nodes.echo_node")
    missing = wait_for_graph(client_node, services=("/test/plan",), topics=("/test/objects",), timeout_s=20,
                             alive=proc.is_running)
    assert not missing, f"not ready: {missing}; log:\n{proc.log_tail()}"

    received: list[ObjectPoseArray] = []
    got = threading.Event()
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    client_node.create_subscription(ObjectPoseArray, "/test/objects", lambda m: (received.append(m), got.set()), qos)
    assert got.wait(10.0), "latched ObjectPoseArray never arrived"
    assert received[0].objects[0].name == "leshi"
    assert received[0].objects[0].pose.position.x == pytest.approx(0.65)

    client = client_node.create_client(PlanClearTable, "/test/plan")
    assert client.wait_for_service(timeout_sec=10.0)
    ok = client.call(PlanClearTable.Request(method="od"), timeout_sec=10.0)
    assert ok.success and ok.message == "echo od" and ok.plan.method == "od"
    bad = client.call(PlanClearTable.Request(method="xyz"), timeout_sec=10.0)
    assert not bad.success and "unknown method" in bad.message

    assert proc.stop() in (0, -2)
    assert not proc.is_running()


def test_a_callback_that_raises_does_not_end_the_node(client_node, node_processes):
    """Issue 13: an exception in a service callback ended the node (seen: rclpy's 'Logger severity
    cannot be changed between calls' in sim_node's reset)."""
    from std_srvs.srv import Trigger

    from od_grasp_planner.ros.graph_readiness import wait_for_graph

    proc = node_processes("faulty", "tests.integration.nodes.faulty_node")
    assert not wait_for_graph(client_node, services=("/test/faulty", "/test/healthy"), timeout_s=20,
                              alive=proc.is_running), proc.log_tail()
    raised = "a callback raised; faulty_node keeps serving"
    faulty = client_node.create_client(Trigger, "/test/faulty")
    assert faulty.wait_for_service(timeout_sec=10.0)
    # Never answered: the callback raises. A first request can go to nobody while the server's
    # request reader has not matched this client yet (seen under load), so it is sent again until
    # the node has logged the raise.
    deadline = time.monotonic() + 30.0
    while raised not in proc.log_tail(40) and time.monotonic() < deadline:
        faulty.call_async(Trigger.Request())
        time.sleep(1.0)
    assert raised in proc.log_tail(40), proc.log_tail(40)
    healthy = client_node.create_client(Trigger, "/test/healthy")
    assert healthy.wait_for_service(timeout_sec=10.0)
    answer = healthy.call(Trigger.Request(), timeout_sec=20.0)  # after the raise: still serving
    assert answer is not None and answer.message == "still serving"
    assert proc.is_running(), proc.log_tail()
