"""Translate between ROS messages and the core's numpy types and dataclasses.

No node, no ``rclpy.init()``: plain functions on bare messages, so they are unit-tested alone.
Conventions: metres, radians, seconds; poses ``[x, y, z, qx, qy, qz, qw]`` in the world frame
(= robot base frame, frame_id "world"); point clouds (N, 3) float32 x, y, z. Inputs from the
wire are validated and bad ones raise ValueError with a sentence saying what is wrong.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from sensor_msgs.msg import JointState, PointCloud2, PointField
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from od_grasp_planner import robot_description as rd
from od_grasp_planner.outcomes import ErrorCode, InvalidInput
from od_grasp_planner.scene_files import Scene, SceneObject, check_object_position
from od_grasp_planner.trajectory import Trajectory
from od_grasp_planner.transforms import QUATERNION_NORM_TOLERANCE
from od_interfaces_py.msg import ObjectPose, ObjectPoseArray, UnknownObject

WORLD_FRAME = "world"
REPEAT_TOL_RAD = 1e-6
MAX_TRAJECTORY_S = 300.0  # a longer trajectory is a wrong value, not a motion (s)


# --- time ----------------------------------------------------------------------------------------
def seconds_to_duration(seconds: float) -> Duration:
    """builtin_interfaces/Duration from seconds (>= 0)."""
    if not math.isfinite(seconds) or seconds < 0:
        raise ValueError(f"a duration must be a finite number of seconds >= 0, got {seconds}")
    sec = int(math.floor(seconds))
    nanosec = int(round((seconds - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return Duration(sec=sec, nanosec=nanosec)


def duration_to_seconds(duration: Duration) -> float:
    return duration.sec + duration.nanosec * 1e-9


# --- poses ---------------------------------------------------------------------------------------
def pose_to_msg(pose: Sequence[float] | np.ndarray) -> Pose:
    """geometry_msgs/Pose from ``[x, y, z, qx, qy, qz, qw]``."""
    p = np.asarray(pose, dtype=float).reshape(-1)
    if p.shape != (7,):
        raise ValueError(f"a pose has 7 numbers [x, y, z, qx, qy, qz, qw], got {p.shape[0]}")
    return Pose(
        position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
        orientation=Quaternion(x=float(p[3]), y=float(p[4]), z=float(p[5]), w=float(p[6])),
    )


def msg_to_pose(msg: Pose, what: str = "pose") -> np.ndarray:
    """``[x, y, z, qx, qy, qz, qw]`` from a Pose; the quaternion is normalised.

    Raises:
        InvalidInput (a ValueError, code INVALID_POSE): a non-finite value, or a quaternion whose
            norm is not 1 (+/- 1e-3).
    """
    p, q = msg.position, msg.orientation
    pose = np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w], dtype=float)
    if not np.all(np.isfinite(pose)):
        raise InvalidInput(ErrorCode.INVALID_POSE, f"{what} contains NaN or infinite values")
    norm = float(np.linalg.norm(pose[3:]))
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise InvalidInput(ErrorCode.INVALID_POSE, f"{what} has a quaternion of norm {norm:.6f}, expected 1")
    if abs(norm - 1.0) > 1e-12:  # leave exact unit quaternions bit-identical to the sender's
        pose[3:] /= norm
    return pose


# --- scenes --------------------------------------------------------------------------------------
def scene_to_msg(
    scene: Scene, catalogue=None, stamp: Time | None = None, fitness: Sequence[float] | None = None,
    frame_id: str = WORLD_FRAME,
) -> ObjectPoseArray:
    """ObjectPoseArray from a Scene (ground truth: fitness 1, rmse 0 unless given).

    ``catalogue`` (optional) supplies the object ids; without it ids are 0.
    """
    msg = ObjectPoseArray()
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    for i, obj in enumerate(scene.objects):
        oid = catalogue.get(obj.name).id if catalogue is not None and obj.name in catalogue else 0
        msg.objects.append(
            ObjectPose(id=int(oid), name=obj.name, pose=pose_to_msg(obj.pose),
                       fitness=float(fitness[i]) if fitness is not None else 1.0, inlier_rmse=0.0)
        )
    for centre, half in scene.unknown:
        c, h = np.asarray(centre, dtype=float), np.asarray(half, dtype=float)
        msg.unknown.append(UnknownObject(
            center=Point(x=float(c[0]), y=float(c[1]), z=float(c[2])),
            half_extents=Vector3(x=float(h[0]), y=float(h[1]), z=float(h[2])),
        ))
    return msg


def msg_to_scene(msg: ObjectPoseArray, catalogue=None) -> Scene:
    """Scene from an ObjectPoseArray.

    Raises:
        InvalidInput (a ValueError) with its code: a frame other than "world" (or empty) or a
            non-finite pose, a bad quaternion, an unknown obstacle with non-finite or negative
            extents (INVALID_POSE); an object name not in ``catalogue``, when given
            (UNKNOWN_OBJECT); a duplicate name (INVALID_REQUEST).
    """
    if msg.header.frame_id not in ("", WORLD_FRAME):
        raise InvalidInput(ErrorCode.INVALID_POSE,
                           f"objects must be in frame '{WORLD_FRAME}', got '{msg.header.frame_id}'")
    objects: list[SceneObject] = []
    seen: set[str] = set()
    for o in msg.objects:
        if catalogue is not None and o.name not in catalogue:
            raise InvalidInput(ErrorCode.UNKNOWN_OBJECT,
                               f"unknown object {o.name!r}; known objects: {', '.join(catalogue.names)}")
        if o.name in seen:
            raise InvalidInput(ErrorCode.INVALID_REQUEST, f"object {o.name!r} appears twice")
        seen.add(o.name)
        objects.append(SceneObject(o.name, msg_to_pose(o.pose, f"pose of {o.name!r}")))
        if problem := check_object_position(o.name, objects[-1].pose):  # x = 1e300 leaked an IK error
            raise InvalidInput(ErrorCode.INVALID_POSE, problem)
    unknown = []
    for k, u in enumerate(msg.unknown):
        c = np.array([u.center.x, u.center.y, u.center.z], dtype=float)
        h = np.array([u.half_extents.x, u.half_extents.y, u.half_extents.z], dtype=float)
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(h)) and np.all(h >= 0)):
            raise InvalidInput(ErrorCode.INVALID_POSE,
                               f"unknown obstacle {k} needs a finite centre and finite half extents >= 0")
        if (problem := check_object_position(f"unknown obstacle {k}", c)) or np.any(h > 10.0):
            raise InvalidInput(ErrorCode.INVALID_POSE, problem or f"unknown obstacle {k} has half extents above 10 m")
        unknown.append((c, h))
    return Scene(objects, unknown)


# --- joint trajectories --------------------------------------------------------------------------
def drop_repeated_points(times: np.ndarray, positions: np.ndarray, tol_rad: float = REPEAT_TOL_RAD):
    """Times rounded to the message's nanoseconds, without points that repeat the previous one.

    A JointTrajectory needs strictly increasing time_from_start; a point less than ``tol_rad``
    from the previous one that gets no later time after rounding (a zero-length segment, e.g. the
    measured joints bridged to a path that starts there) is dropped. Different positions at one
    time are kept (the receiver rejects them: that would be an infinite speed).
    """
    times = np.round(np.asarray(times, dtype=float) * 1e9) / 1e9
    positions = np.asarray(positions, dtype=float)
    if len(times) < 2:
        return times, positions
    keep = [0]
    for k in range(1, len(times)):
        last = keep[-1]
        if times[k] <= times[last] and np.abs(positions[k] - positions[last]).max() <= tol_rad:
            continue
        keep.append(k)
    return times[keep], positions[keep]


def trajectory_to_msg(trajectory: Trajectory) -> JointTrajectory:
    """JointTrajectory (header left empty) from a Trajectory, times rounded to nanoseconds
    (drop_repeated_points)."""
    times, positions = drop_repeated_points(trajectory.times_s, trajectory.positions)
    msg = JointTrajectory(joint_names=list(trajectory.joint_names))
    for k, t in enumerate(times):
        msg.points.append(JointTrajectoryPoint(positions=positions[k].tolist(),
                                               time_from_start=seconds_to_duration(float(t))))
    return msg


def msg_to_trajectory(msg: JointTrajectory, speed_fraction: float = 1.0,
                      expected_names: Sequence[str] = rd.JOINT_NAMES) -> Trajectory:
    """The validated Trajectory (trajectory.py: finite, strictly increasing times, joint limits)
    of a JointTrajectory, columns in ``expected_names`` order.

    Raises:
        InvalidInput (a ValueError, code INVALID_REQUEST): no points; joint names that are not
            exactly ``expected_names`` (any order); a point with the wrong number of positions; a
            time_from_start that is not a valid Duration (sec < 0, nanosec >= 1e9, beyond
            MAX_TRAJECTORY_S); whatever Trajectory refuses.
    """
    names = list(msg.joint_names)
    expected = list(expected_names)
    if sorted(names) != sorted(expected) or len(set(names)) != len(names):
        missing = [n for n in expected if n not in names]
        extra = [n for n in names if n not in expected]
        raise InvalidInput(ErrorCode.INVALID_REQUEST,
                           f"wrong joint names {names}: expected {expected}"
                           + (f"; missing {missing}" if missing else "") + (f"; unexpected {extra}" if extra else ""))
    if not msg.points:
        raise InvalidInput(ErrorCode.INVALID_REQUEST, "the trajectory has no points")
    columns = [names.index(n) for n in expected]
    times = np.empty(len(msg.points))
    positions = np.empty((len(msg.points), len(expected)))
    for k, point in enumerate(msg.points):
        if len(point.positions) != len(names):
            raise InvalidInput(ErrorCode.INVALID_REQUEST,
                               f"point {k} has {len(point.positions)} positions for {len(names)} joints")
        d = point.time_from_start  # nanosec = 4e9 executed as 4 s; sec = 2^31 - 1 ran for 68 years
        if d.sec < 0 or d.nanosec >= 1_000_000_000 or d.sec > MAX_TRAJECTORY_S:
            raise InvalidInput(ErrorCode.INVALID_REQUEST,
                               f"point {k}: time_from_start {d.sec} s + {d.nanosec} ns is not a valid duration "
                               f"(0 <= sec <= {MAX_TRAJECTORY_S:.0f}, nanosec < 1e9)")
        times[k] = duration_to_seconds(d)
        positions[k] = np.asarray(point.positions, dtype=float)[columns]
    return Trajectory(times, positions, speed_fraction if 0 < speed_fraction <= 1 else 1.0)


# --- joint states --------------------------------------------------------------------------------
def joint_state_msg(names: Sequence[str], positions: Sequence[float], velocities: Sequence[float] | None = None,
                    stamp: Time | None = None) -> JointState:
    msg = JointState(name=list(names), position=[float(v) for v in positions])
    if velocities is not None:
        msg.velocity = [float(v) for v in velocities]
    if stamp is not None:
        msg.header.stamp = stamp
    return msg


def arm_positions_from_joint_state(msg: JointState, names: Sequence[str] = rd.JOINT_NAMES) -> np.ndarray:
    """(J,) positions of ``names`` from a JointState (which may carry more joints, in any order).

    Raises:
        ValueError: a named joint is missing, or a position is NaN/infinite.
    """
    index = {n: i for i, n in enumerate(msg.name)}
    missing = [n for n in names if n not in index]
    if missing or len(msg.position) != len(msg.name):
        raise ValueError(f"joint state lacks positions for {missing or 'all joints'}")
    q = np.array([msg.position[index[n]] for n in names], dtype=float)
    if not np.all(np.isfinite(q)):
        raise ValueError("joint state contains NaN or infinite positions")
    return q


# --- point clouds --------------------------------------------------------------------------------
_XYZ_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4")])


def points_to_cloud(points: np.ndarray, stamp: Time | None = None, frame_id: str = WORLD_FRAME) -> PointCloud2:
    """Unorganised PointCloud2 (height 1) with float32 fields x, y, z from (N, 3) points."""
    pts = np.ascontiguousarray(np.asarray(points, dtype="<f4").reshape(-1, 3))
    msg = PointCloud2(height=1, width=len(pts), is_bigendian=False, point_step=12, row_step=12 * len(pts),
                      is_dense=bool(np.all(np.isfinite(pts))))
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    msg.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, n in enumerate("xyz")]
    msg.data = pts.tobytes()
    return msg
