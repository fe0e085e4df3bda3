"""The executor's client of /od/perception/look_again (od_interfaces_py/LookAgain, issue 18).

``LookAgainClient(node, group, timeout_s)()`` is clear_table's ``look_again``: the clear-table loop
calls it when no feasible grasp remains while objects are left. It asks perception_node for the
newest capture (stamped at or after the last motion's end, RosRobotBackend.observations_after_ns)
fused with the second camera and returns the fused observation as a Scene, or None, with a log line
naming the outcome code, when there is no other look to be had (no such service within a second,
no answer within ``timeout_s``, or an error code: second_view off, no second cloud, ...). The loop
then stops as it would have without it.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from builtin_interfaces.msg import Time
from rclpy.node import Node

from od_grasp_planner.ros import msg_conversions as mc
from od_grasp_planner.scene_files import Scene
from od_interfaces_py.srv import LookAgain

LOOK_AGAIN_SERVICE = "/od/perception/look_again"
SERVICE_WAIT_S = 1.0  # s: perception_node without the service (or second_view) should not delay the stop
CODE_NAMES = {getattr(LookAgain.Response, n): n for n in dir(LookAgain.Response)
              if n.isupper() and isinstance(getattr(LookAgain.Response, n), int)}


class LookAgainClient:
    """``()`` -> the fused Scene, or None (module docstring)."""

    def __init__(self, node: Node, callback_group, timeout_s: float, not_before_ns: Callable[[], int]):
        self.node, self.timeout_s, self.not_before_ns = node, timeout_s, not_before_ns
        self.client = node.create_client(LookAgain, LOOK_AGAIN_SERVICE, callback_group=callback_group)
        self.last_code: int | None = None  # of the last answer (None: no answer)

    def __call__(self) -> Scene | None:
        log, self.last_code = self.node.get_logger(), None
        if not self.client.wait_for_service(timeout_sec=SERVICE_WAIT_S):
            log.info(f"no {LOOK_AGAIN_SERVICE} service: stopping with the objects left")
            return None
        ns = max(0, int(self.not_before_ns()))
        request = LookAgain.Request(reason=LookAgain.Request.OBJECTS_LEFT,
                                    not_before=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000))
        answered = threading.Event()
        future = self.client.call_async(request)
        future.add_done_callback(lambda _f: answered.set())
        if not answered.wait(self.timeout_s) or future.result() is None:
            self.client.remove_pending_request(future)
            log.warning(f"{LOOK_AGAIN_SERVICE}: no answer within {self.timeout_s:g} s: stopping with the objects left")
            return None
        response = future.result()
        self.last_code = int(response.error_code)
        name = CODE_NAMES.get(self.last_code, str(self.last_code))
        if response.error_code != LookAgain.Response.NONE:
            log.info(f"{LOOK_AGAIN_SERVICE}: {name}: {response.message}; stopping with the objects left")
            return None
        try:
            scene = mc.msg_to_scene(response.objects)
        except ValueError as exc:
            log.warning(f"{LOOK_AGAIN_SERVICE}: unusable answer ({exc}): stopping with the objects left")
            return None
        log.info(f"looked again: {response.message}")
        return scene
