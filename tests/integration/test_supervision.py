"""od-bringup restarts a node that dies and reports it (issue 13: a kill -9 of one node made
od-bringup stop every node). After the restart the graph serves again with nobody restarting it;
/diagnostics has one status per node with its restarts; --fail-fast keeps the old behaviour."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from types import SimpleNamespace

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.integration, pytest.mark.slow]


class Diagnostics:
    """The latest /diagnostics status per name."""

    def __init__(self, node):
        from diagnostic_msgs.msg import DiagnosticArray

        self.latest: dict[str, dict[str, str]] = {}
        self._cond = threading.Condition()
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_msg, 10)

    def _on_msg(self, msg) -> None:
        with self._cond:
            for s in msg.status:
                self.latest[s.name] = {"level": int.from_bytes(s.level, "little") if isinstance(s.level, bytes)
                                       else int(s.level), "message": s.message,
                                       **{kv.key: kv.value for kv in s.values}}
            self._cond.notify_all()

    def wait(self, predicate, timeout_s: float) -> dict[str, dict[str, str]]:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not predicate(self.latest):
                remaining = deadline - time.monotonic()
                assert remaining > 0, f"/diagnostics never showed it; last: {self.latest}"
                self._cond.wait(min(remaining, 0.2))
            return dict(self.latest)


def _start_bringup(tmp_path, domain_id, *extra):
    log = open(tmp_path / "bringup.out", "wb")  # noqa: SIM115 - closed by the fixture
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "od_grasp_planner.ros.bringup", "--set", "sim_node.time_scale=50",
                             "--log-dir", str(tmp_path / "logs"), *extra], env=env, stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    return proc, log


def _stop(proc, log) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    log.close()


def _running(name, restarts):
    key = f"od-bringup: {name}"
    return lambda d: key in d and d[key]["state"] == "running" and int(d[key]["restarts"]) == restarts and d[key]["pid"]


def _retry(call, attempts=4):
    """A killed node's endpoints linger on the graph until their lease expires: a call may go unanswered once."""
    error = ""
    for _ in range(attempts):
        try:
            return call()
        except RuntimeError as exc:
            error = str(exc)
    raise AssertionError(error)


def test_killed_nodes_are_restarted_and_the_graph_serves_again(tmp_path, ros_domain_id, client_node):
    from od_grasp_planner.robot_description import HOME_JOINTS
    from od_grasp_planner.ros.demo import reset_scene, wait_future
    from od_interfaces_py.srv import PlanClearTable

    diagnostics = Diagnostics(client_node)
    proc, log = _start_bringup(tmp_path, ros_domain_id)
    try:
        names = ("sim_node", "planner_node", "executor_node")
        status = diagnostics.wait(lambda d: all(_running(n, 0)(d) for n in names), 90.0)
        assert all(status[f"od-bringup: {n}"]["level"] == 0 for n in names)
        client = SimpleNamespace(node=client_node)
        for name in ("sim_node", "planner_node"):
            os.kill(int(status[f"od-bringup: {name}"]["pid"]), signal.SIGKILL)
            status = diagnostics.wait(_running(name, 1), 60.0)
            assert status[f"od-bringup: {name}"]["last_exit_code"] == "-9"
        reply = _retry(lambda: reset_scene(client, 2, 3, timeout_s=15.0))
        assert reply.success, reply.message

        def plan():
            planner = client_node.create_client(PlanClearTable, "/od/plan_clear_table")
            try:
                assert planner.wait_for_service(timeout_sec=10.0)
                request = PlanClearTable.Request(method="od", start_joints=HOME_JOINTS.tolist())
                return wait_future(planner.call_async(request), 20.0, what="plan reply")
            finally:
                client_node.destroy_client(planner)

        answer = _retry(plan)
        assert answer.success and len(answer.plan.order) == 2, answer.message
        assert proc.poll() is None
    finally:
        _stop(proc, log)
    console = (tmp_path / "bringup.out").read_text()
    for name in ("sim_node", "planner_node"):
        assert f"{name} died (exit code -9); restart 1 of 5" in console, console
        assert f"{name} restarted (pid" in console, console


def test_fail_fast_stops_the_graph_at_the_first_death(tmp_path, ros_domain_id, client_node):
    diagnostics = Diagnostics(client_node)
    proc, log = _start_bringup(tmp_path, ros_domain_id, "--fail-fast")
    try:
        status = diagnostics.wait(_running("sim_node", 0), 90.0)
        os.kill(int(status["od-bringup: sim_node"]["pid"]), signal.SIGKILL)
        assert proc.wait(60) == 1
    finally:
        _stop(proc, log)
    console = (tmp_path / "bringup.out").read_text()
    assert "sim_node died; gave up after 0 restarts: sim_node exited with code -9" in console, console



def _kill_at_the_second_approach_then_serve_again(tmp_path, ros_domain_id, client_node, victim: str, code: int):
    """kill -9 of ``victim`` at the second pick's approach of a 3-object goal; the goal must end
    with ``code`` within 20 s keeping its first pick, and after od-bringup's restart a new goal
    must clear a new table. Returns the killed goal's result."""
    from action_msgs.msg import GoalStatus

    from od_grasp_planner.ros.demo import clear_table_goal, reset_scene

    diagnostics = Diagnostics(client_node)
    proc, log = _start_bringup(tmp_path, ros_domain_id)
    client = SimpleNamespace(node=client_node)
    killed_at: list[float] = []
    try:
        status = diagnostics.wait(lambda d: all(_running(n, 0)(d) for n in ("sim_node", "planner_node")), 90.0)
        pid = int(status[f"od-bringup: {victim}"]["pid"])
        assert reset_scene(client, 3, 1, timeout_s=30.0).success

        def on_feedback(msg) -> None:
            f = msg.feedback
            if not killed_at and f.stage == "approach" and f.picked_count >= 1:
                os.kill(pid, signal.SIGKILL)
                killed_at.append(time.monotonic())

        accepted, state, killed = clear_table_goal(client, "od", feedback=on_feedback, timeout_s=120.0)
        ended = time.monotonic()
        assert accepted and killed_at, "the goal ended before its second approach"
        assert state == GoalStatus.STATUS_ABORTED and killed.error_code == code, killed
        assert ended - killed_at[0] < 20.0, f"the goal ended {ended - killed_at[0]:.1f} s after the kill"
        assert len(killed.picked) >= 1, killed  # the first pick is kept

        diagnostics.wait(_running(victim, 1), 60.0)
        assert _retry(lambda: reset_scene(client, 2, 3, timeout_s=30.0)).success
        accepted, state, result = clear_table_goal(client, "gr", timeout_s=120.0)
        assert accepted and state == GoalStatus.STATUS_SUCCEEDED and result.success, result.message
        return killed
    finally:
        _stop(proc, log)


def test_a_goal_that_loses_planner_node_ends_within_seconds_and_the_next_goal_is_served(tmp_path, ros_domain_id,
                                                                                          client_node):
    """kill -9 of planner_node at the second pick's approach of a 3-object goal: the goal used to
    wait the plan service's 60 s; now it aborts PLANNER_UNAVAILABLE within seconds naming
    planner_node, keeping the first pick; after od-bringup's restart a new goal clears the table
    (its first plan request may go to the restarted planner before the executor discovered it:
    that request is sent again, ServicePlanner)."""
    from od_grasp_planner.outcomes import ErrorCode

    killed = _kill_at_the_second_approach_then_serve_again(tmp_path, ros_domain_id, client_node, "planner_node",
                                                           ErrorCode.PLANNER_UNAVAILABLE)
    assert "planner_node" in killed.message and killed.trials >= 1, killed


def test_a_goal_whose_simulator_is_restarted_mid_motion_is_not_reported_cleared(tmp_path, ros_domain_id,
                                                                                  client_node):
    """kill -9 of sim_node at the second pick's approach: od-bringup restarts it (an empty world)
    before the motion's deadline; the loop used to go on in the new world and report the table
    cleared ("0 picked, 1 fallen", 2 of 68 goals of a soak). The goal ends ROBOT_UNAVAILABLE with
    its first pick, and after the restart a new goal clears a new table."""
    from od_grasp_planner.outcomes import ErrorCode

    _kill_at_the_second_approach_then_serve_again(tmp_path, ros_domain_id, client_node, "sim_node",
                                                  ErrorCode.ROBOT_UNAVAILABLE)
