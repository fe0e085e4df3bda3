"""sim_node's motion action servers forget a finished goal after ``action_result_timeout_s``.

rclpy keeps a finished goal (its request, the whole trajectory, and its result) for 900 s by
default, for a client that asks for the result late. In a 100-goal soak that held every
trajectory of the last 15 minutes: sim_node grew 13-19 %. A late result request after the
timeout is answered with STATUS_UNKNOWN; before it, with the result.
"""

from __future__ import annotations

import time

import pytest

pytest.importorskip("rclpy")

from action_msgs.msg import GoalStatus  # noqa: E402

from od_grasp_planner.object_catalogue import load_catalogue  # noqa: E402
from tests.conftest import spun_in_background  # noqa: E402

pytestmark = pytest.mark.ros


@pytest.fixture
def served_node(ros_context):
    from rclpy.executors import MultiThreadedExecutor

    from od_grasp_sim.ros.motion_servers import MotionServers
    from od_grasp_sim.served_world import ServedWorld

    node = ros_context.create_node("test_motion_servers")
    served = ServedWorld(load_catalogue(), 0)
    node.motion_servers = MotionServers(node, served, lambda: 100.0, lambda: None, result_timeout_s=1.0)
    yield from spun_in_background(node, MultiThreadedExecutor(num_threads=2))
    served.close()


def _wait(future, timeout_s: float = 30.0):
    deadline = time.monotonic() + timeout_s
    while not future.done() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert future.done(), "no answer"
    return future.result()


def test_a_finished_goal_is_forgotten_after_the_result_timeout(served_node, client_node):
    from rclpy.action import ActionClient

    from od_interfaces_py.action import GripperCommand

    client = ActionClient(client_node, GripperCommand, "/gripper/command")
    assert client.wait_for_server(timeout_sec=10.0)
    handle = _wait(client.send_goal_async(GripperCommand.Goal(command=GripperCommand.Goal.OPEN, width=0.1)))
    assert handle.accepted
    assert _wait(handle.get_result_async()).status == GoalStatus.STATUS_SUCCEEDED
    assert _wait(handle.get_result_async()).status == GoalStatus.STATUS_SUCCEEDED  # asked again: still kept
    deadline = time.monotonic() + 20.0  # the server expires goals on its own clock: allow for a loaded machine
    status = GoalStatus.STATUS_SUCCEEDED
    while status != GoalStatus.STATUS_UNKNOWN and time.monotonic() < deadline:
        time.sleep(0.5)
        status = _wait(handle.get_result_async()).status
    assert status == GoalStatus.STATUS_UNKNOWN, "the finished goal is still kept"
    client.destroy()
