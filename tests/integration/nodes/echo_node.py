"""A minimal od_interfaces_py peer for the harness test: publishes a latched ObjectPoseArray and
answers PlanClearTable by echoing the method (rejecting unknown ones)."""

from __future__ import annotations

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from od_interfaces_py.msg import ObjectPose, ObjectPoseArray
from od_interfaces_py.srv import PlanClearTable


class EchoNode(Node):
    def __init__(self) -> None:
        super().__init__("echo_node")
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._pub = self.create_publisher(ObjectPoseArray, "/test/objects", qos)
        msg = ObjectPoseArray()
        msg.header.frame_id = "world"
        obj = ObjectPose(id=4, name="leshi", fitness=1.0)
        obj.pose.position.x = 0.65
        obj.pose.orientation.w = 1.0
        msg.objects.append(obj)
        self._pub.publish(msg)
        self._srv = self.create_service(PlanClearTable, "/test/plan", self._plan_callback)

    def _plan_callback(self, request, response):
        response.success = request.method in ("od", "gr")
        response.message = f"echo {request.method}" if response.success else f"unknown method {request.method!r}"
        response.plan.method = request.method
        return response


def main() -> None:
    rclpy.init()
    node = EchoNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
