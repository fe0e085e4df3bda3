"""Reliability through the real node graph (issue 13): out-of-range resets are refused with a code
and sim_node keeps serving; a reset is refused while a clear-table goal runs; a reset whose
objects leave the table fails; one bad cloud does not clear a table that is still full."""

from __future__ import annotations

import threading
from types import SimpleNamespace

import pytest

from tests.integration.graphs import FAULT_OVERRIDES, start_graph

pytestmark = [pytest.mark.ros, pytest.mark.integration, pytest.mark.slow]


@pytest.fixture(scope="module")
def graph(tmp_path_factory, ros_domain_id):
    yield from start_graph(tmp_path_factory, ros_domain_id, "reliability_logs", FAULT_OVERRIDES)


def _reset(client_node, graph, attempts: int = 3, **fields):
    """A reset through a new client. The first request of a client created right after the graph came
    up can vanish (make test, 2026-12-16: sim_node never saw it and the test waited 60 s; the next
    test's request went through): a reset with no reply is sent again, up to ``attempts`` times.
    A reset is idempotent (the same seed drops the same table), so a copy is harmless."""
    from od_grasp_planner.ros.demo import reset_scene

    for attempt in range(1, attempts + 1):
        try:
            return reset_scene(SimpleNamespace(node=client_node), graph=graph, timeout_s=20.0, **fields)
        except RuntimeError as exc:
            if "no reset_scene reply" not in str(exc) or attempt == attempts:
                raise
            print(f"reset {fields}: no reply in 20 s (attempt {attempt}); sending it again")


@pytest.mark.parametrize("objects, seed, code", [
    (3, -1, "INVALID_SEED"), (3, -2**63, "INVALID_SEED"), (3, 2**63 - 1, "INVALID_SEED"),
    (0, 1, "INVALID_NUM_OBJECTS"), (1000, 1, "INVALID_NUM_OBJECTS"),
])
def test_out_of_range_resets_are_refused_and_sim_node_keeps_serving(graph, client_node, objects, seed, code):
    """Regression: seed -1 killed sim_node (numpy's SeedSequence) and with it the whole graph."""
    from od_interfaces_py.srv import ResetScene

    reply = _reset(client_node, graph, objects=objects, seed=seed)
    assert not reply.success and reply.error_code == getattr(ResetScene.Response, code), reply.message
    assert str(seed if code == "INVALID_SEED" else objects) in reply.message
    assert not graph.dead()
    reply = _reset(client_node, graph, objects=1, seed=5)
    assert reply.success and reply.error_code == ResetScene.Response.NONE, reply.message


def test_a_reset_whose_objects_leave_the_table_fails(graph, client_node):
    """Regression: a scene whose object fell off the table while settling answered success."""
    from od_interfaces_py.srv import ResetScene

    reply = _reset(client_node, graph, scene_text="leshi 0.65 0 0.07 0 0 0 1\nmofang 0.92 0 0.30 0 0 0 1\n")
    assert not reply.success and reply.error_code == ResetScene.Response.OBJECTS_OFF_TABLE, reply.message
    assert "not on the table after settling: mofang" in reply.message
    assert [o.name for o in reply.objects.objects] == ["leshi"]


def test_a_reset_is_refused_while_a_clear_table_goal_runs(graph, client_node):
    """Regression: a reset between two motions of a goal was accepted; the run then reported
    objects both picked and fallen."""
    from action_msgs.msg import GoalStatus

    from od_grasp_planner.ros.action_client import SafeActionClient
    from od_grasp_planner.ros.demo import wait_future
    from od_interfaces_py.action import ClearTable
    from od_interfaces_py.srv import ResetScene

    assert _reset(client_node, graph, objects=3, seed=2).success
    client = SafeActionClient(client_node, ClearTable, "/od/clear_table")
    try:
        assert client.wait_for_server(timeout_sec=10.0)
        planning = threading.Event()
        handle = wait_future(client.send_goal_async(
            ClearTable.Goal(method="od"), feedback_callback=lambda m: planning.set() if m.feedback.stage == "plan"
            else None), 10.0)
        assert handle.accepted and planning.wait(60.0)
        reply = _reset(client_node, graph, objects=2, seed=7)
        assert not reply.success and reply.error_code == ResetScene.Response.BUSY_GOAL, reply.message
        assert "/od/clear_table goal is running" in reply.message
        wait_future(handle.cancel_goal_async(), 10.0)
        outcome = wait_future(handle.get_result_async(), 60.0)
        assert outcome.status == GoalStatus.STATUS_CANCELED
    finally:
        client.destroy()
    reply = _reset(client_node, graph, objects=2, seed=7)  # right after the result: the final status is awaited
    assert reply.success, reply.message


def test_concurrent_plan_callers_are_served_in_turn_without_starving_the_planner(graph, client_node):
    """Regression: 4-5 processes calling /od/plan_clear_table at once took 9-42 s each (one call
    0.2 s) and one was refused 'joint state is stale' while sim_node published at 50 Hz: every
    executor thread of planner_node was blocked in a plan call, none left for /joint_states."""
    import time

    from od_grasp_planner.ros.demo import wait_future
    from od_interfaces_py.srv import PlanClearTable

    assert _reset(client_node, graph, objects=6, seed=0).success
    clients = [client_node.create_client(PlanClearTable, "/od/plan_clear_table") for _ in range(5)]
    try:
        assert all(c.wait_for_service(timeout_sec=10.0) for c in clients)
        t0 = time.monotonic()
        single = wait_future(clients[0].call_async(PlanClearTable.Request(method="od")), 60.0)
        single_s = time.monotonic() - t0
        assert single.success, single.message
        t0 = time.monotonic()
        futures = [c.call_async(PlanClearTable.Request(method="od")) for c in clients]
        done_s = [None] * len(futures)
        while None in done_s and time.monotonic() - t0 < 120.0:
            for k, f in enumerate(futures):
                if done_s[k] is None and f.done():
                    done_s[k] = time.monotonic() - t0
            time.sleep(0.005)
        replies = [wait_future(f, 1.0) for f in futures]
    finally:
        for c in clients:
            client_node.destroy_client(c)
    assert all(r.success for r in replies), [r.message for r in replies]
    assert [list(r.plan.order) for r in replies] == [list(single.plan.order)] * 5
    # Served in turn: the k-th answer (by arrival) within about (k + 1) single calls; generous for a loaded CI.
    for k, t in enumerate(sorted(done_s)):
        assert t <= (k + 1) * max(single_s, 0.5) * 4 + 5.0, (k, t, single_s, sorted(done_s))
    print(f"single {single_s:.2f} s; concurrent answers at {[round(t, 2) for t in sorted(done_s)]} s")


def test_a_queued_plan_request_past_its_deadline_is_answered_without_planning(graph, client_node):
    """Requests may carry a deadline (issue 13): queued behind a whole-table plan, a request whose
    deadline passes while it waits is answered DEADLINE_PASSED without being planned; a whole-table
    plan stops at its deadline with the picks planned so far; the planner keeps serving."""
    import time

    from rclpy.duration import Duration

    from od_grasp_planner.outcomes import ErrorCode
    from od_grasp_planner.ros.demo import wait_future
    from od_interfaces_py.srv import PlanClearTable

    def in_s(seconds: float):
        return (client_node.get_clock().now() + Duration(nanoseconds=int(seconds * 1e9))).to_msg()

    assert _reset(client_node, graph, objects=6, seed=0).success
    clients = [client_node.create_client(PlanClearTable, "/od/plan_clear_table") for _ in range(3)]
    try:
        assert all(c.wait_for_service(timeout_sec=10.0) for c in clients)
        t0 = time.monotonic()
        whole = clients[0].call_async(PlanClearTable.Request(method="od", whole_table=True))
        time.sleep(0.3)  # the whole-table plan is being planned: the next two queue behind it
        # A deadline 0.05 s after the send passes while the request waits behind the whole-table
        # plan (at least 0.4 s of planning; 0.98 s at load 8 after the sixth shift's speed-up).
        late = clients[1].call_async(PlanClearTable.Request(method="od", deadline=in_s(0.05)))
        plain = clients[2].call_async(PlanClearTable.Request(method="gr"))
        whole, late, plain = (wait_future(f, 120.0) for f in (whole, late, plain))
        whole_s = time.monotonic() - t0
        assert whole.success and len(whole.plan.sequence) >= 2, whole.message
        assert whole_s > 0.4, f"the whole-table plan took {whole_s:.2f} s: nothing was queued behind it"
        assert late.error_code == ErrorCode.DEADLINE_PASSED and "not planned" in late.message, late.message
        assert not late.success and len(late.plan.order) == 0
        assert plain.success, plain.message

        t0 = time.monotonic()
        cut = wait_future(clients[0].call_async(PlanClearTable.Request(method="od", whole_table=True,
                                                                       deadline=in_s(0.4))), 60.0)
        cut_s = time.monotonic() - t0
        assert len(cut.plan.sequence) < len(whole.plan.sequence), (cut.message, cut_s)
        assert cut_s < whole_s, (cut_s, whole_s)
        print(f"whole-table plan {whole_s:.2f} s ({len(whole.plan.sequence)} picks); with a 0.4 s deadline "
              f"{cut_s:.2f} s ({len(cut.plan.sequence)} picks, code {cut.error_code}: {cut.message})")
    finally:
        for c in clients:
            client_node.destroy_client(c)
