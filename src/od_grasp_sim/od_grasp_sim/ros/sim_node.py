"""sim_node: the pybullet world standing in for the robot, the gripper and the depth camera.

Publishes /joint_states (arm joint_1..6 in rad, fingers in m of travel), /camera/depth/points
(PointCloud2 in "world", sensor-data QoS; after each reset and motion, and on a timer when
cloud_rate_hz > 0, only while someone subscribes; with sim.yaml's second_camera enabled also
/camera2/depth/points from the second camera, rendered in the same instant and stamped alike)
and /od/sim/ground_truth (ObjectPoseArray, latched) after each reset and motion, each stamped
when it was captured. Serves
/od/sim/reset_scene and the action servers /arm/execute_trajectory and /gripper/command, whose
results carry ``finished``, the time the goal's motion stopped: an observation stamped at or
after it is fresh. One motion at a time; every pybullet call is made
under one lock. time_scale = simulated seconds per wall-clock second (1 = real time; large values
step the physics as fast as the CPU allows).
"""

from __future__ import annotations

import os

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState, PointCloud2

from od_grasp_planner import robot_description as rd
from od_grasp_planner.heap_trim import trim_heap
from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_planner.ros import msg_conversions as mc
from od_grasp_planner.ros.large_data_transport import use_large_data_profile
from od_grasp_planner.ros.node_runtime import run_node
from od_grasp_planner.ros.parameters import NodeParameters, ParamSpec
from od_grasp_planner.ros.qos import LATCHED
from od_grasp_sim.ros.goal_activity import GoalActivity
from od_grasp_sim.ros.motion_servers import MotionServers
from od_grasp_sim.ros.reset_service import ResetService
from od_grasp_sim.served_world import ServedWorld
from od_grasp_sim.sim_config import load_sim_config
from od_interfaces_py.msg import ObjectPoseArray

PARAMS = (
    ParamSpec("time_scale", 1.0, "simulated seconds per wall-clock second (1 = real time, 20 = 20x faster; "
              "above about 100 the physics runs as fast as the CPU allows)", (0.05, 1.0e6)),
    ParamSpec("seed", 0, "seed of the world's random generator", (0, 2**31 - 1), read_only=True),
    ParamSpec("num_objects", 0, "objects dropped at start-up with 'seed' (0 = empty table until reset_scene)", (0, 6)),
    ParamSpec("joint_state_rate_hz", 50.0, "/joint_states publish rate, Hz (wall clock)", (1.0, 500.0)),
    ParamSpec("publish_cloud", True, "publish /camera/depth/points (rendering costs CPU; only with subscribers)"),
    ParamSpec("cloud_rate_hz", 0.0, "extra periodic cloud rate, Hz (0 = only after resets and motions)", (0.0, 30.0)),
    ParamSpec("goal_status_grace_s", 0.5, "a reset waits this long for a running /od/clear_table goal's final "
              "status (it may arrive after the goal's result), s", (0.0, 10.0)),
    ParamSpec("trim_heap_after_capture", True, "hand the freed heap back to the system after each cloud "
              "(glibc malloc_trim; about 12 % more CPU per capture): bounds sim_node's resident memory"),
    ParamSpec("action_result_timeout_s", 10.0, "how long the motion action servers keep a finished goal (its "
              "request, the whole trajectory, and its result) for a late result request, s (rclpy's default, "
              "900 s, held about 100 KiB per 150-point trajectory: sim_node grew 13-19 % in 100-goal soaks)",
              (1.0, 900.0), read_only=True),
    ParamSpec("gui", False, "open the pybullet GUI (needs a display)", read_only=True),
)


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__("sim_node")
        self.params = p = NodeParameters(self, PARAMS)
        self.catalogue = load_catalogue()
        self.sim_config = load_sim_config()  # config/sim.yaml: physics, camera, backend, drops
        self.served = ServedWorld(self.catalogue, int(p.seed), gui=bool(p.gui), config=self.sim_config)
        self._camera = None
        group = ReentrantCallbackGroup()
        self.joint_pub = self.create_publisher(JointState, "/joint_states", 10)
        self.cloud_pub = self.create_publisher(PointCloud2, "/camera/depth/points", qos_profile_sensor_data)
        # sim.yaml second_camera.enabled: a second fixed camera on /camera2/depth/points, same stamp (issue 18).
        self.cloud2_pub = self.create_publisher(PointCloud2, "/camera2/depth/points", qos_profile_sensor_data) \
            if self.sim_config.second_camera.enabled else None
        self._camera2 = None
        self.truth_pub = self.create_publisher(ObjectPoseArray, "/od/sim/ground_truth", LATCHED)
        timers = MutuallyExclusiveCallbackGroup()
        self.create_timer(1.0 / p.joint_state_rate_hz, self._publish_joint_state, callback_group=timers)
        if p.cloud_rate_hz > 0:  # own group: a capture does not hold up /joint_states
            self.create_timer(1.0 / p.cloud_rate_hz, self._publish_cloud,
                              callback_group=MutuallyExclusiveCallbackGroup())
        self.reset_service = ResetService(
            self, self.served, GoalActivity(self, "/od/clear_table", group), lambda: int(self.params.seed),
            lambda: self.params.goal_status_grace_s, self._publish_reset, callback_group=group)
        self.motion_servers = MotionServers(self, self.served, lambda: self.params.time_scale,
                                            self._publish_observations, callback_group=group,
                                            result_timeout_s=p.action_result_timeout_s)
        if p.num_objects > 0:
            self.served.drop(int(p.num_objects), int(p.seed))
        self._publish_observations()

    def _publish_joint_state(self) -> None:
        q, qd = self.served.state
        names = (*rd.JOINT_NAMES, *rd.GRIPPER_JOINT_NAMES)
        self.joint_pub.publish(mc.joint_state_msg(names, q, qd, self.get_clock().now().to_msg()))

    def _publish_cloud(self) -> None:
        if not self.params.publish_cloud or self.cloud_pub.get_subscription_count() == 0:
            return
        served = self.served
        with served.sim_lock:  # stamped at capture: nothing moves while the lock is held
            self._camera = self._camera or self.sim_config.make_camera()  # config/sim.yaml's camera
            image = self._camera.render(served.world.client, exclude_body_ids=(served.world.robot.body_id,))
            second = self.cloud2_pub is not None and self.cloud2_pub.get_subscription_count() > 0
            if second:
                self._camera2 = self._camera2 or self.sim_config.make_second_camera()
                image2 = self._camera2.render(served.world.client, exclude_body_ids=(served.world.robot.body_id,))
            stamp = self.get_clock().now().to_msg()
        frame = self._camera.measure(image)  # the noise model, outside the simulation lock
        if second:  # first, so that a perception fusing both finds the second when the first arrives
            self.cloud2_pub.publish(mc.points_to_cloud(self._camera2.measure(image2).points_world, stamp))
        self.cloud_pub.publish(mc.points_to_cloud(frame.points_world, stamp))
        if self.params.trim_heap_after_capture:
            trim_heap()

    def _publish_observations(self) -> None:
        with self.served.sim_lock:
            scene = self.served.world.object_poses()
            stamp = self.get_clock().now().to_msg()
        self.truth_pub.publish(mc.scene_to_msg(scene, self.catalogue, stamp))
        self._publish_cloud()

    def _publish_reset(self, objects: ObjectPoseArray) -> None:
        self.truth_pub.publish(objects)
        self._publish_cloud()

    def close(self) -> None:
        self.served.close()


def main(args: list[str] | None = None) -> int:
    # The clouds (about 3.6 MB each) leave whole through shared memory instead of as UDP fragments
    # that a loaded receiver loses (large_data_transport.py; issue 18: 0-8 of 30 clouds arrived
    # without it, 30 of 30 with it). That profile binds UDP to loopback: only on a local graph.
    if os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST" and not os.environ.get("ROS_STATIC_PEERS"):
        use_large_data_profile()
    return run_node(SimNode, "sim_node", num_threads=4, args=args)


if __name__ == "__main__":
    raise SystemExit(main())
