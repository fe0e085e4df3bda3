"""The "objects left" look, end to end through /od/perception/look_again (issue 18): a table whose
cube is hidden from the first camera is left with the cube by a one-camera run, and the cube is
picked when the loop asks perception_node (second_view on_doubt) for a fused look before it stops.

The robot and the planner are the scripted ones of tests/unit/test_look_again_loop.py (the tall can
stands for an object out of reach: it is left either way); the clouds are rendered from the table
as it is and handed to perception_node as its subscriptions would; the look goes over ROS."""

from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from od_grasp_planner.clear_table import clear_table  # noqa: E402
from od_grasp_planner.object_catalogue import load_catalogue  # noqa: E402
from od_grasp_planner.outcomes import ErrorCode  # noqa: E402
from od_grasp_planner.ros import msg_conversions as mc  # noqa: E402
from od_grasp_planner.scene_files import Scene  # noqa: E402
from od_interfaces_py.srv import LookAgain  # noqa: E402
from od_perception.synthetic_clouds import render_scene  # noqa: E402
from tests.unit.test_look_again_loop import ReachPlanner, TableWorld  # noqa: E402
from tests.unit.test_view_fusion import FIRST, SCENE, SECOND  # noqa: E402

pytestmark = pytest.mark.ros
CAT = load_catalogue()


class Cameras:
    """Both cameras' clouds of the table as it is now, given to the node (second first, as sim_node
    publishes them), one capture per observation, stamped 1 s apart."""

    def __init__(self, node, world: TableWorld) -> None:
        self.node, self.world, self.sec, self._cache = node, world, 100, {}

    def clouds(self):
        key = tuple(sorted(self.world.scene.names))
        if key not in self._cache:
            scene = self.world.scene
            self._cache[key] = tuple(render_scene(scene, CAT, cam, seed=s).points_world
                                     for cam, s in ((FIRST, 1), (SECOND, 2)))
        return self._cache[key]

    def observe(self) -> Scene:
        self.sec += 1
        first, second = self.clouds()
        stamp = Time(sec=self.sec)
        self.node.second.on_cloud(mc.points_to_cloud(second, stamp))
        self.node._on_cloud(mc.points_to_cloud(first, stamp))  # continuous mode: perceived and published now
        return mc.msg_to_scene(self.node.published[-1])

    def last_capture_ns(self) -> int:
        return self.sec * 1_000_000_000


def _run(node, client_node, second_view: str):
    from od_grasp_planner.ros.look_again_client import LookAgainClient

    node.set_parameters([Parameter("second_view", value=second_view)])
    world = TableWorld(SCENE)
    cameras = Cameras(node, world)
    look = LookAgainClient(client_node, None, 60.0, cameras.last_capture_ns)
    run = clear_table(cameras.observe, world, ReachPlanner(world, {"leshi"}), "od", look_again=look)
    return run, world, look


def test_the_hidden_cube_is_left_by_one_camera_and_picked_after_the_look(perception_node, client_node):
    node = perception_node
    run, world, look = _run(node, client_node, "off")
    assert run.code == ErrorCode.NO_FEASIBLE_GRASP and run.picked == ["wangwang"], run.message
    assert sorted(world.scene.names) == ["leshi", "mofang"]  # the cube was never seen
    assert look.last_code == LookAgain.Response.SECOND_VIEW_OFF

    run, world, look = _run(node, client_node, "on_doubt")
    assert sorted(run.picked) == ["mofang", "wangwang"] and run.aborted == ["leshi"], run.message
    assert world.scene.names == ["leshi"]
    assert look.last_code == LookAgain.Response.NONE


def test_the_look_answers_with_a_code_when_it_cannot_fuse(perception_node, client_node):
    node = perception_node
    from od_grasp_planner.ros.look_again_client import LookAgainClient

    R = LookAgain.Response
    world = TableWorld(SCENE)
    cameras = Cameras(node, world)
    look = LookAgainClient(client_node, None, 60.0, lambda: 0)
    node.set_parameters([Parameter("second_view", value="on_doubt")])
    assert look() is None and look.last_code == R.NO_CLOUD  # nothing received yet
    first, _ = cameras.clouds()
    node._on_cloud(mc.points_to_cloud(first, Time(sec=50)))  # no second cloud at all
    assert look() is None and look.last_code == R.NO_SECOND_VIEW
    node.second.on_cloud(mc.points_to_cloud(np.zeros((0, 3)), Time(sec=50)))  # an empty one
    assert look() is None and look.last_code == R.NO_SECOND_VIEW
    look.not_before_ns = lambda: 51 * 1_000_000_000  # only a capture newer than the one there is
    assert look() is None and look.last_code == R.NO_CLOUD
    scene = cameras.observe()
    assert sorted(scene.names) == ["leshi", "wangwang"]  # on_doubt: nothing in doubt in the first view
    fused = look()
    assert look.last_code == R.NONE and sorted(fused.names) == ["leshi", "mofang", "wangwang"]
    assert sorted(mc.msg_to_scene(node.published[-1]).names) == sorted(fused.names)  # published too
    future = look.client.call_async(LookAgain.Request(reason=7))  # not a reason the service knows
    deadline = time.monotonic() + 30.0
    while not future.done() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert future.done() and future.result().error_code == R.INVALID_REQUEST
