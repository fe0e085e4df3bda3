"""Message types, topics and QoS of od-grasp's rosbag2 bags, without rclpy.

The typestore is rosbags' Jazzy store plus this project's own interfaces, parsed from the
``.msg`` files rosidl built them from (``share/od_interfaces_py/msg`` of the install, or the
source tree), so the definitions and RIHS01 type hashes stored in a bag are exactly the ones a
ROS 2 Jazzy graph announces (checked in tests against rosidl's JSON type descriptions and the
hashes rclpy publishers report). Messages built here are rosbags dataclasses, serialised to CDR
with ``serialize``; the byte layout of each equals what the nodes publish (the cloud is the
unorganised float32 x, y, z PointCloud2 of ``msg_conversions.points_to_cloud``).

Topics and their offered QoS as a recorder stores them (``TOPICS``): latched state topics
(ObjectPoseArray, GraspPlan, MarkerArray, the scene label, /tf_static) reliable +
transient-local depth 1; the cloud sensor-data QoS (best effort, volatile, depth 5);
/joint_states reliable, volatile, depth 10. Time stamps are integer nanoseconds since the epoch.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from od_grasp_planner.resources import package_data_path
from od_grasp_planner.scene_files import Scene
from od_grasp_planner.transforms import matrix_to_pose

INTERFACE_PACKAGE = "od_interfaces_py"
WORLD_FRAME = "world"
CAMERA_FRAME = "camera_optical"

CLOUD_TOPIC = "/camera/depth/points"
JOINT_STATES_TOPIC = "/joint_states"
GROUND_TRUTH_TOPIC = "/od/sim/ground_truth"
OBJECTS_TOPIC = "/od/objects"
PLAN_TOPIC = "/od/plan"
MARKERS_TOPIC = "/od/markers"
SCENE_TOPIC = "/od/scene"  # std_msgs/String: the label of the scene starting at this message's time
TF_STATIC_TOPIC = "/tf_static"
CLOCK_TOPIC = "/clock"

# RMW_DURATION_INFINITE as Jazzy's rosbag2 writes it into offered_qos_profiles.
_INFINITE = QosTime(9223372036, 854775807)
_ZERO = QosTime(0, 0)


def _qos(reliability: QosReliability, durability: QosDurability, depth: int) -> Qos:
    return Qos(QosHistory.KEEP_LAST, depth, reliability, durability, _INFINITE, _INFINITE,
               QosLiveliness.AUTOMATIC, _INFINITE, False)


LATCHED_QOS = _qos(QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, 1)
SENSOR_QOS = _qos(QosReliability.BEST_EFFORT, QosDurability.VOLATILE, 5)
STREAM_QOS = _qos(QosReliability.RELIABLE, QosDurability.VOLATILE, 10)


@dataclass(frozen=True)
class TopicSpec:
    """A topic of the od-grasp graph: message type (``pkg/msg/Name``) and the QoS its publisher offers."""

    name: str
    msgtype: str
    qos: Qos


TOPICS: dict[str, TopicSpec] = {t.name: t for t in (
    TopicSpec(CLOUD_TOPIC, "sensor_msgs/msg/PointCloud2", SENSOR_QOS),
    TopicSpec(JOINT_STATES_TOPIC, "sensor_msgs/msg/JointState", STREAM_QOS),
    TopicSpec(GROUND_TRUTH_TOPIC, "od_interfaces_py/msg/ObjectPoseArray", LATCHED_QOS),
    TopicSpec(OBJECTS_TOPIC, "od_interfaces_py/msg/ObjectPoseArray", LATCHED_QOS),
    TopicSpec(PLAN_TOPIC, "od_interfaces_py/msg/GraspPlan", LATCHED_QOS),
    TopicSpec(MARKERS_TOPIC, "visualization_msgs/msg/MarkerArray", LATCHED_QOS),
    TopicSpec(SCENE_TOPIC, "std_msgs/msg/String", LATCHED_QOS),
    TopicSpec(TF_STATIC_TOPIC, "tf2_msgs/msg/TFMessage", LATCHED_QOS),
)}
# What `od-bag record` records by default: the graph's state topics.
STATE_TOPICS = (CLOUD_TOPIC, JOINT_STATES_TOPIC, OBJECTS_TOPIC, GROUND_TRUTH_TOPIC, PLAN_TOPIC, MARKERS_TOPIC)


def interface_msg_dir() -> Path:
    """Directory holding od_interfaces_py's ``.msg`` files (installed share/ first, then the source tree)."""
    try:
        return package_data_path(INTERFACE_PACKAGE, "msg")
    except FileNotFoundError:
        source = Path(__file__).resolve().parents[2] / INTERFACE_PACKAGE / "msg"
        if source.is_dir():
            return source
        raise


@functools.lru_cache(maxsize=1)
def load_typestore() -> Typestore:
    """rosbags' ROS 2 Jazzy typestore with od_interfaces_py's messages registered (cached)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(interface_msg_dir().glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"{INTERFACE_PACKAGE}/msg/{path.stem}"))
    store.register(types)
    return store


def serialize(msg, msgtype: str) -> bytes:
    """CDR bytes of a typestore message (rclpy's deserialiser and publishers need bytes, not a memoryview)."""
    return bytes(load_typestore().serialize_cdr(msg, msgtype))


def deserialize(data: bytes, msgtype: str):
    """Typestore message from CDR bytes (raises on malformed data)."""
    return load_typestore().deserialize_cdr(data, msgtype)


# --- message builders (rosbags dataclasses) -----------------------------------------------------
def _types():
    return load_typestore().types


def _stamp(stamp_ns: int):
    return _types()["builtin_interfaces/msg/Time"](sec=int(stamp_ns // 1_000_000_000),
                                                   nanosec=int(stamp_ns % 1_000_000_000))


def _header(stamp_ns: int, frame_id: str = WORLD_FRAME):
    return _types()["std_msgs/msg/Header"](stamp=_stamp(stamp_ns), frame_id=frame_id)


def stamp_to_ns(stamp) -> int:
    """Nanoseconds since the epoch of a builtin_interfaces/Time (typestore or rclpy message)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def cloud_message(points: np.ndarray, stamp_ns: int, frame_id: str = WORLD_FRAME):
    """sensor_msgs/PointCloud2 (height 1, float32 x y z at offsets 0 4 8, little endian) from (N, 3) metres."""
    t = _types()
    pts = np.ascontiguousarray(np.asarray(points, dtype="<f4").reshape(-1, 3))
    fields = [t["sensor_msgs/msg/PointField"](name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate("xyz")]
    return t["sensor_msgs/msg/PointCloud2"](
        header=_header(stamp_ns, frame_id), height=1, width=len(pts), fields=fields, is_bigendian=False,
        point_step=12, row_step=12 * len(pts), data=np.frombuffer(pts.tobytes(), dtype=np.uint8),
        is_dense=bool(np.all(np.isfinite(pts))))


def joint_state_message(names, positions, velocities, stamp_ns: int):
    """sensor_msgs/JointState (radians, rad/s; empty frame id, as sim_node publishes it)."""
    return _types()["sensor_msgs/msg/JointState"](
        header=_header(stamp_ns, ""), name=list(names), position=np.asarray(positions, dtype=np.float64),
        velocity=np.asarray(velocities, dtype=np.float64), effort=np.zeros(0, dtype=np.float64))


def _pose(pose):
    t, p = _types(), [float(v) for v in pose]
    return t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
                                       orientation=t["geometry_msgs/msg/Quaternion"](x=p[3], y=p[4], z=p[5], w=p[6]))


def scene_message(scene: Scene, catalogue, stamp_ns: int):
    """od_interfaces_py/ObjectPoseArray of ground truth (fitness 1, rmse 0), as msg_conversions.scene_to_msg."""
    t = _types()
    objects = [t["od_interfaces_py/msg/ObjectPose"](
        id=int(catalogue.get(o.name).id) if o.name in catalogue else 0, name=o.name, pose=_pose(o.pose),
        fitness=1.0, inlier_rmse=0.0) for o in scene.objects]
    unknown = [t["od_interfaces_py/msg/UnknownObject"](
        center=t["geometry_msgs/msg/Point"](x=float(c[0]), y=float(c[1]), z=float(c[2])),
        half_extents=t["geometry_msgs/msg/Vector3"](x=float(h[0]), y=float(h[1]), z=float(h[2])), num_points=0)
        for c, h in scene.unknown]
    return t["od_interfaces_py/msg/ObjectPoseArray"](header=_header(stamp_ns), status=0, message="", objects=objects,
                                                     unknown=unknown)


def static_transform_message(world_from_camera: np.ndarray, stamp_ns: int, child_frame: str = CAMERA_FRAME):
    """tf2_msgs/TFMessage with one transform: the camera's optical frame in ``world`` (4x4, metres)."""
    t = _types()
    pose = matrix_to_pose(np.asarray(world_from_camera, dtype=float))
    transform = t["geometry_msgs/msg/Transform"](
        translation=t["geometry_msgs/msg/Vector3"](x=float(pose[0]), y=float(pose[1]), z=float(pose[2])),
        rotation=t["geometry_msgs/msg/Quaternion"](x=float(pose[3]), y=float(pose[4]), z=float(pose[5]),
                                                   w=float(pose[6])))
    stamped = t["geometry_msgs/msg/TransformStamped"](header=_header(stamp_ns), child_frame_id=child_frame,
                                                      transform=transform)
    return t["tf2_msgs/msg/TFMessage"](transforms=[stamped])


def string_message(text: str):
    """std_msgs/String."""
    return _types()["std_msgs/msg/String"](data=str(text))


def camera_position_from_tf(msg, child_frame: str = CAMERA_FRAME) -> np.ndarray | None:
    """(3,) world position of ``child_frame`` from a TFMessage (typestore), or None when it is absent."""
    for tr in msg.transforms:
        if tr.child_frame_id == child_frame and tr.header.frame_id == WORLD_FRAME:
            v = tr.transform.translation
            return np.array([v.x, v.y, v.z], dtype=float)
    return None
