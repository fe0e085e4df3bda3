"""perception_node: depth point cloud in, recognised objects out (od_perception.estimate_objects).

Subscribes to /camera/depth/points (sensor_msgs/PointCloud2, sensor-data QoS, world frame) and
publishes /od/objects (od_interfaces_py/ObjectPoseArray, latched) stamped with the cloud's
acquisition time. ``mode: continuous`` processes every cloud that arrives while the node is idle
(clouds arriving during a run are dropped, the newest is kept); ``mode: on_demand`` processes only
when /od/perception/trigger (std_srvs/Trigger) is called, on the newest cloud. An empty cloud, a
cloud without a table, a cloud in another frame or a stale cloud gives a warning (and, on
trigger, success = false with the reason); the node keeps serving. x, y, z may come in any
order and as FLOAT32 or FLOAT64 (cloud_reading); an unreadable cloud publishes nothing. A cloud
that could not be perceived (no valid point, too few points, no table, too large: the result's
PerceptionStatus is not OK) publishes an empty array with that status in ``status`` (the
ObjectPoseArray constants carry PerceptionStatus's numbers) and the warnings in ``message``, so a
consumer tells "nothing could be seen" from an empty table (status OK, no objects); the executor
waits for a fresh observation after each motion and re-observes on such a status.

``second_view`` (off by default): ``always`` fuses the newest /camera2/depth/points (frame ``world``,
a second fixed camera at ``second_camera_position_m``) with each cloud, ``on_doubt`` only when the
first view's result leaves a doubt (od_perception.second_view). A missing, unreadable or stale
second cloud (more than ``max_view_offset_s`` from the first) gives a warning and the first view's
result. /od/perception/look_again (od_interfaces_py/LookAgain, ros/look_again.py) fuses the second
view into the newest cloud on request, whatever the doubt rule says: the clear-table loop asks for
it before it stops with objects left.
"""

from __future__ import annotations

import dataclasses
import threading
import time

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2
from std_srvs.srv import Trigger

from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_planner.ros import msg_conversions as mc
from od_grasp_planner.ros.node_runtime import run_node
from od_grasp_planner.ros.parameters import NodeParameters, ParamSpec
from od_grasp_planner.ros.qos import LATCHED
from od_interfaces_py.msg import ObjectPoseArray
from od_interfaces_py.srv import LookAgain
from od_perception.perception_params import PerceptionParams, params_from_mapping
from od_perception.pose_estimation import PerceptionResult, PerceptionStatus
from od_perception.ros.cloud_reading import CloudReadError, read_xyz
from od_perception.ros.latest_only import LatestOnly
from od_perception.ros.look_again import LOOK_AGAIN_SERVICE, look_again
from od_perception.ros.second_view_input import SECOND_CLOUD_TOPIC, SecondViewInput
from od_perception.second_view import POLICIES, perceive_views

CAMERA_PARAM = "camera_position_m"
POSITION_DESCRIPTIONS = {
    CAMERA_PARAM: "camera optical centre in world (x, y, z), m: which surfaces it can see",
    "projector_position_m": "structured-light projector centre in world (x, y, z), m: where no return is expected",
    "second_camera_position_m": "second camera's optical centre in world (x, y, z), m (/camera2/depth/points)",
    "second_projector_position_m": "second camera's projector centre in world (x, y, z), m",
}

NODE_PARAMS = (
    ParamSpec("mode", "continuous", "continuous (every cloud) or on_demand (only on /od/perception/trigger)",
              choices=("continuous", "on_demand")),
    ParamSpec("max_cloud_age_s", 5.0, "a trigger refuses clouds older than this, s (0 = no limit)", (0.0, 3600.0)),
    ParamSpec("seed", 0, "seed of the RANSAC and registration steps", (0, 2**31 - 1)),
    ParamSpec("second_view", "off", "fuse /camera2/depth/points: off, always, or on_doubt (when the first view"
              " leaves an unexplained cluster or an object with nothing visible below, and on"
              " /od/perception/look_again: off refuses it)", choices=POLICIES),
)


def status_constant(status: PerceptionStatus) -> int:
    """The ObjectPoseArray status constant of the same name as ``status`` (AttributeError if none)."""
    return int(getattr(ObjectPoseArray, status.name))


def _perception_specs() -> tuple[ParamSpec, ...]:
    """One ParamSpec per scalar field of PerceptionParams (defaults from the dataclass)."""
    return tuple(
        ParamSpec(f.name, f.default, f"perception: {f.name} (see od_perception/config/perception.yaml)")
        for f in dataclasses.fields(PerceptionParams) if f.name not in POSITION_DESCRIPTIONS
    )


class PerceptionNode(Node):
    def __init__(self) -> None:
        super().__init__("perception_node")
        self.params = NodeParameters(self, NODE_PARAMS + _perception_specs())
        defaults = PerceptionParams()
        positions = {name: list(self.declare_parameter(name, list(getattr(defaults, name)), ParameterDescriptor(
            description=text)).value) for name, text in POSITION_DESCRIPTIONS.items()}
        scalar = {k: v for k, v in self.params.as_dict().items() if k not in {s.name for s in NODE_PARAMS}}
        self.perception = params_from_mapping({**scalar, **positions}, "perception_node parameters")
        self.catalogue = load_catalogue()
        self._latest: tuple[PointCloud2, float] | None = None
        self.last_published: ObjectPoseArray | None = None  # by _process (read under _busy)
        self._busy = threading.Lock()  # one cloud at a time, continuous or triggered
        # Continuous mode: a cloud arriving while the previous one is processed is next, not
        # dropped (the first cloud after a motion is the observation the executor waits for).
        self._continuous = LatestOnly(self._process_exclusively)
        self.objects_pub = self.create_publisher(ObjectPoseArray, "/od/objects", LATCHED)
        work = MutuallyExclusiveCallbackGroup()
        self.create_subscription(PointCloud2, "/camera/depth/points", self._on_cloud, qos_profile_sensor_data,
                                 callback_group=ReentrantCallbackGroup())
        self.create_service(Trigger, "/od/perception/trigger", self._on_trigger, callback_group=work)
        self.create_service(LookAgain, LOOK_AGAIN_SERVICE, lambda req, res: look_again(self, req, res),
                            callback_group=work)
        self.second = SecondViewInput()
        self.create_subscription(PointCloud2, SECOND_CLOUD_TOPIC, self.second.on_cloud, qos_profile_sensor_data,
                                 callback_group=ReentrantCallbackGroup())
        self.get_logger().info(f"perception in {self.params.mode} mode on /camera/depth/points")

    def _on_cloud(self, msg: PointCloud2) -> None:
        self._latest = (msg, time.monotonic())
        if self.params.mode == "continuous":
            self._continuous.submit(msg)

    def _process_exclusively(self, msg: PointCloud2) -> PerceptionResult | None:
        with self._busy:
            return self._process(msg)

    def _on_trigger(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self._latest is None:
            response.message = "no point cloud received yet on /camera/depth/points (is the camera or sim_node up?)"
            self.get_logger().warning(response.message)
            return response
        msg, received = self._latest
        age = time.monotonic() - received
        limit = self.params.max_cloud_age_s
        if limit > 0 and age > limit:
            response.message = f"the newest cloud is stale: received {age:.1f} s ago (limit {limit} s)"
            self.get_logger().warning(response.message)
            return response
        result = self._process_exclusively(msg)
        response.success = result is not None and not result.warnings
        response.message = self._summary(result) if result is not None else "the cloud could not be read"
        return response

    def _process(self, msg: PointCloud2, views: list | None = None,
                 reasons: list[str] | None = None) -> PerceptionResult | None:
        """Recognise the objects of one cloud and publish them; None when the cloud is unusable.
        ``views`` (a look again): fuse these second views, for ``reasons``, whatever second_view says."""
        if msg.header.frame_id not in ("world", ""):
            self.get_logger().warning(f"cloud in frame {msg.header.frame_id!r}, expected 'world': ignored")
            return None
        try:
            points = read_xyz(msg)
        except CloudReadError as exc:
            self.get_logger().warning(f"unreadable cloud: {exc}; nothing published")
            return None
        policy, why_not = self.params.second_view, None
        if views is not None:
            policy = "always"
        elif policy != "off":
            views, why_not = self.second.view_for(msg.header.stamp, self.perception)
        else:
            views = []
        result, doubts, _ = perceive_views(points, self.catalogue, self.perception, self.params.seed, None, views,
                                           policy)
        reasons = reasons or doubts
        if why_not and (self.params.second_view == "always" or reasons):  # a second view was wanted
            result.warnings.insert(0, why_not)
        elif reasons:
            self.get_logger().info("second view fused: " + "; ".join(reasons))
        for warning in result.warnings:
            self.get_logger().warning(warning)
        out = mc.scene_to_msg(result.to_scene(), self.catalogue, stamp=msg.header.stamp)
        out.status = status_constant(result.status)
        if result.status != PerceptionStatus.OK:
            # Published all the same (empty, with the status): the executor waits for an observation
            # after every motion and re-observes on a status other than OK.
            out.message = f"{result.status.name}: " + "; ".join(result.warnings)
            self.get_logger().warning(f"cloud not perceived ({result.status.name}): publishing no objects")
        fitness = {o.name: (o.fitness, o.inlier_rmse_m) for o in result.objects}
        for obj in out.objects:
            obj.fitness, obj.inlier_rmse = fitness.get(obj.name, (0.0, 0.0))
        for box, cluster in zip(out.unknown, result.unknown, strict=True):
            box.num_points = int(cluster.n_points)
        self.last_published = out
        self.objects_pub.publish(out)
        self.get_logger().info(self._summary(result))
        return result

    @staticmethod
    def _summary(result: PerceptionResult) -> str:
        names = ", ".join(o.name for o in result.objects) or "none"
        text = f"{len(result.objects)} objects ({names}), {len(result.unknown)} unknown, {result.time_s:.2f} s"
        return text + ("; " + "; ".join(result.warnings) if result.warnings else "")


def main(args: list[str] | None = None) -> int:
    return run_node(PerceptionNode, "perception_node", num_threads=3, args=args)


if __name__ == "__main__":
    raise SystemExit(main())
