"""sim_node's /od/sim/reset_scene: validate (reset_requests.check_reset_request), refuse while a
clear-table goal or a motion runs, reset the ServedWorld and judge the settled table
(reset_requests.judge_settled). Every refusal has a ResetCode and a message; the node keeps serving.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.node import Node

from od_grasp_planner.ros import msg_conversions as mc
from od_grasp_sim.reset_requests import ResetCode, ResetRefused, check_reset_request, judge_settled
from od_grasp_sim.ros.goal_activity import GoalActivity
from od_grasp_sim.served_world import ServedWorld
from od_interfaces_py.msg import ObjectPoseArray
from od_interfaces_py.srv import ResetScene


class ResetService:
    """The reset service of ``node``. A given scene is loaded in a world seeded with ``world_seed()``;
    a reset waits up to ``grace_s()`` for a running goal's final status (GoalActivity.running)."""

    def __init__(self, node: Node, served: ServedWorld, clear_table: GoalActivity, world_seed: Callable[[], int],
                 grace_s: Callable[[], float], publish_objects: Callable[[ObjectPoseArray], None],
                 callback_group=None):
        self.node, self.served, self.clear_table = node, served, clear_table
        self.world_seed, self.grace_s, self.publish_objects = world_seed, grace_s, publish_objects
        node.create_service(ResetScene, "/od/sim/reset_scene", self._reset_scene, callback_group=callback_group)

    def _reset_scene(self, request: ResetScene.Request, response: ResetScene.Response) -> ResetScene.Response:
        served, log = self.served, self.node.get_logger()
        try:
            plan = check_reset_request(int(request.num_objects), int(request.seed), request.scene_text,
                                       served.catalogue)
            busy = self.clear_table.running(self.grace_s())
            if busy:
                raise ResetRefused(ResetCode.BUSY_GOAL, f"busy: {busy}")
            if not served.motion_lock.acquire(blocking=False):
                raise ResetRefused(ResetCode.BUSY_MOTION, "busy: a motion is executing; reset after it ends")
        except ResetRefused as exc:
            return self._refuse(response, exc.code, str(exc))
        try:
            settled = served.apply_reset(plan, int(self.world_seed()))
        except Exception as exc:  # a simulator failure answers; it never ends the node
            log.error(f"reset failed: {exc!r}")
            return self._refuse(response, ResetCode.INTERNAL_ERROR, f"the simulator failed to reset: {exc}")
        finally:
            served.motion_lock.release()
        response.objects = mc.scene_to_msg(settled, served.catalogue, self.node.get_clock().now().to_msg())
        self.publish_objects(response.objects)
        code, response.message = judge_settled(plan, settled)
        response.error_code, response.success = int(code), code == ResetCode.NONE
        if response.success:  # (rclpy refuses two severities from one call site)
            log.info(response.message)
        else:
            log.warning(response.message)
        return response

    def _refuse(self, response: ResetScene.Response, code: ResetCode, message: str) -> ResetScene.Response:
        response.success, response.error_code, response.message = False, int(code), message
        self.node.get_logger().warning(f"reset refused: {message}")
        return response
