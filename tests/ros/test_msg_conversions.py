"""Message conversions on bare messages (no rclpy.init, no node)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("rclpy")

from od_grasp_planner import robot_description as rd  # noqa: E402
from od_grasp_planner.plan_types import GraspCandidate  # noqa: E402
from od_grasp_planner.ros import msg_conversions as mc  # noqa: E402
from od_grasp_planner.scene_files import Scene, SceneObject  # noqa: E402
from od_grasp_planner.transforms import pose_to_matrix  # noqa: E402

pytestmark = pytest.mark.ros


def test_pose_round_trip_and_validation():
    pose = np.array([0.6, -0.1, 0.05, 0.0, 0.0, math.sin(0.3), math.cos(0.3)])
    back = mc.msg_to_pose(mc.pose_to_msg(pose))
    np.testing.assert_allclose(back, pose, atol=1e-12)
    bad = mc.pose_to_msg(pose)
    bad.position.x = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        mc.msg_to_pose(bad)
    bad = mc.pose_to_msg(pose)
    bad.orientation.w = 2.0
    with pytest.raises(ValueError, match="quaternion of norm"):
        mc.msg_to_pose(bad)
    with pytest.raises(ValueError, match="7 numbers"):
        mc.pose_to_msg([1.0, 2.0])


def test_scene_round_trip_with_unknown(catalogue):
    names = catalogue.names[:2]
    scene = Scene(
        [SceneObject(names[0], np.array([0.6, 0.0, 0.05, 0, 0, 0, 1.0])),
         SceneObject(names[1], np.array([0.7, 0.1, 0.04, 0, 0, 0.7071068, 0.7071068]))],
        [(np.array([0.65, -0.1, 0.05]), np.array([0.02, 0.03, 0.04]))],
    )
    msg = mc.scene_to_msg(scene, catalogue)
    assert msg.header.frame_id == "world"
    assert [o.id for o in msg.objects] == [catalogue.get(n).id for n in names]
    assert all(o.fitness == 1.0 for o in msg.objects)
    back = mc.msg_to_scene(msg, catalogue)
    assert back.names == list(names)
    for a, b in zip(scene.objects, back.objects, strict=True):
        np.testing.assert_allclose(a.pose, b.pose, atol=1e-6)
    np.testing.assert_allclose(back.unknown[0][0], scene.unknown[0][0])
    np.testing.assert_allclose(back.unknown[0][1], scene.unknown[0][1])


def test_scene_rejects_unknown_names_duplicates_and_frames(catalogue):
    scene = Scene([SceneObject(catalogue.names[0], np.array([0.6, 0, 0.05, 0, 0, 0, 1.0]))])
    msg = mc.scene_to_msg(scene, catalogue)
    msg.objects[0].name = "no_such_object"
    with pytest.raises(ValueError, match="unknown object 'no_such_object'"):
        mc.msg_to_scene(msg, catalogue)
    msg = mc.scene_to_msg(Scene(scene.objects * 2), catalogue)
    with pytest.raises(ValueError, match="appears twice"):
        mc.msg_to_scene(msg, catalogue)
    msg = mc.scene_to_msg(scene, catalogue)
    msg.header.frame_id = "camera"
    with pytest.raises(ValueError, match="frame 'world'"):
        mc.msg_to_scene(msg, catalogue)
    msg = mc.scene_to_msg(Scene([], [(np.zeros(3), np.array([0.1, -1.0, 0.1]))]))
    with pytest.raises(ValueError, match="half extents"):
        mc.msg_to_scene(msg)


def _trajectory():
    times = np.array([0.0, 0.5, 1.25])
    q0 = np.zeros(6)
    positions = np.array([q0, q0 + 0.1, q0 - 0.1])
    return times, positions


def test_trajectory_round_trip_and_reordering():
    times, positions = _trajectory()
    msg = mc.trajectory_to_msg(times, positions)
    assert msg.points[2].time_from_start.sec == 1 and msg.points[2].time_from_start.nanosec == 250_000_000
    t, q = mc.msg_to_trajectory(msg)
    np.testing.assert_allclose(t, times)
    np.testing.assert_allclose(q, positions)
    # Joints given in another order come back in JOINT_NAMES order.
    perm = [5, 4, 3, 2, 1, 0]
    shuffled = mc.trajectory_to_msg(times, positions[:, perm], [rd.JOINT_NAMES[i] for i in perm])
    _, q2 = mc.msg_to_trajectory(shuffled)
    np.testing.assert_allclose(q2, positions)


@pytest.mark.parametrize(
    "mutate, pattern",
    [
        (lambda m: setattr(m, "joint_names", ["a", "b", "c", "d", "e", "f"]), "wrong joint names"),
        (lambda m: setattr(m, "joint_names", list(rd.JOINT_NAMES[:5]) + ["joint_1"]), "wrong joint names"),
        (lambda m: m.points[1].positions.__setitem__(2, float("nan")), "point 1 has NaN"),
        (lambda m: m.points[2].positions.__setitem__(0, 3.5), "joint_1 = 3.5000 rad is above the upper limit"),
        (lambda m: m.points[0].positions.__setitem__(1, -2.5), "joint_2 = -2.5000 rad is below the lower limit"),
        (lambda m: setattr(m.points[2], "time_from_start", mc.seconds_to_duration(0.5)), "increase strictly"),
        (lambda m: m.points.__delitem__(slice(None)), "no points"),
        (lambda m: setattr(m.points[1], "positions", [0.0] * 5), "5 positions for 6 joints"),
    ],
)
def test_trajectory_validation(mutate, pattern):
    msg = mc.trajectory_to_msg(*_trajectory())
    mutate(msg)
    with pytest.raises(ValueError, match=pattern):
        mc.msg_to_trajectory(msg)


def test_time_path_respects_speed_limits():
    path = np.array([rd.HOME_JOINTS, rd.HOME_JOINTS + [1.0, 0, 0, 0, 0, 0], rd.HOME_JOINTS + [1.0, 0, 0, 0, 0, 2.0]])
    t = mc.time_path(path, speed_fraction=0.5)
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    speeds = np.abs(np.diff(path, axis=0)) / np.diff(t)[:, None]
    assert np.all(speeds <= 0.5 * rd.JOINT_MAX_VELOCITY + 1e-9)
    assert t[1] == pytest.approx(1.0 / (0.5 * rd.JOINT_MAX_VELOCITY[0]))


def test_joint_state_extraction():
    names = list(reversed(rd.JOINT_NAMES)) + list(rd.GRIPPER_JOINT_NAMES)
    values = list(range(6, 0, -1)) + [0.01, 0.02]
    q = mc.arm_positions_from_joint_state(mc.joint_state_msg(names, values))
    np.testing.assert_allclose(q, [1, 2, 3, 4, 5, 6])
    with pytest.raises(ValueError, match="lacks positions"):
        mc.arm_positions_from_joint_state(mc.joint_state_msg(rd.JOINT_NAMES[:3], [0, 0, 0]))


def test_point_cloud_round_trip_and_foreign_layouts():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(1000, 3)).astype(np.float32)
    msg = mc.points_to_cloud(pts)
    assert msg.width == 1000 and msg.point_step == 12 and msg.is_dense
    np.testing.assert_array_equal(mc.cloud_to_points(msg), pts)
    # A 16-byte layout with rgb after xyz (as many drivers publish), and a NaN point dropped.
    from sensor_msgs.msg import PointCloud2, PointField

    rec = np.zeros(4, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgb", "<f4")])
    rec["x"], rec["y"], rec["z"] = [1, 2, 3, np.nan], [4, 5, 6, 7], [7, 8, 9, 1]
    wide = PointCloud2(height=2, width=2, point_step=16, row_step=32, is_dense=False)
    wide.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                   for i, n in enumerate(["x", "y", "z", "rgb"])]
    wide.data = rec.tobytes()
    np.testing.assert_array_equal(mc.cloud_to_points(wide), [[1, 4, 7], [2, 5, 8], [3, 6, 9]])
    assert mc.cloud_to_points(wide, drop_invalid=False).shape == (4, 3)
    wide.fields = wide.fields[:2]
    with pytest.raises(ValueError, match="FLOAT32 field 'z'"):
        mc.cloud_to_points(wide)
    short = mc.points_to_cloud(pts)
    short.data = short.data[:100]
    with pytest.raises(ValueError, match="bytes"):
        mc.cloud_to_points(short)


def test_plan_to_msg():
    grasp = pose_to_matrix(np.array([0.65, 0.0, 0.1, 0, 0.7071068, 0, 0.7071068]))
    candidate = GraspCandidate("leshi", 7, grasp, 0.08, roll_rad=0.3, score=0.9, obstruction=0.25)
    path = np.array([rd.HOME_JOINTS, rd.HOME_JOINTS + 0.02, rd.HOME_JOINTS + 0.05])
    plan = SimpleNamespace(
        method="od", success=True, reason="", names=["leshi", "box"], matrix=np.array([[0, 0.25, 0], [0, 0, 0.1]]),
        order=["leshi", "box"], order_cost=0.25, order_optimal=True, candidate=candidate,
        q_pregrasp=path[-1], q_grasp=path[-1] + 0.01, path_to_pregrasp=path, approach_path=path[-1:] + [[0.0], [0.01]],
        trials=3, num_candidates=12, timings_s={"candidates": 0.1, "obstruction": 0.2, "total": 0.5},
        attempts=[("box", 2, "pre-grasp out of reach"), ("leshi", 9, "no path"), ("leshi", 7, "feasible")],
    )
    msg = mc.plan_to_msg(plan)
    assert mc.msg_to_plan(msg).attempts == plan.attempts
    assert msg.method == "od" and msg.success and msg.order == ["leshi", "box"]
    rows, cols, m = mc.obstruction_from_msg(msg)
    assert rows == ["leshi", "box"] and cols == ["leshi", "box", "unknown"]
    np.testing.assert_allclose(m, plan.matrix)
    g = msg.grasps[0]
    assert g.object_name == "leshi" and g.grasp_id == 7 and g.opening == pytest.approx(0.08)
    assert g.pregrasp_pose.position.z == pytest.approx(0.1 + candidate.approach_distance_m, abs=1e-9)
    np.testing.assert_allclose(g.joint_goal, path[-1])
    t, q = mc.msg_to_trajectory(msg.pregrasp_trajectory)
    np.testing.assert_allclose(q, path)
    assert len(msg.approach_trajectory.points) == 2
    assert msg.timings.total == pytest.approx(0.5) and msg.timings.order == 0.0
    changes = {"success": False, "reason": "nothing reachable", "candidate": None, "matrix": None,
               "path_to_pregrasp": None, "approach_path": None, "order_cost": math.inf}
    failed = SimpleNamespace(**{**plan.__dict__, **changes})
    msg = mc.plan_to_msg(failed)
    assert not msg.success and msg.message == "nothing reachable" and not msg.grasps and msg.order_cost == 0.0


def test_plan_round_trip_through_the_message():
    grasp = pose_to_matrix(np.array([0.65, 0.0, 0.1, 0, 0.7071068, 0, 0.7071068]))
    candidate = GraspCandidate("leshi", 7, grasp, 0.08, roll_rad=0.3, score=0.9, obstruction=0.25)
    path = np.array([rd.HOME_JOINTS, rd.HOME_JOINTS + 0.02, rd.HOME_JOINTS + 0.05])
    approach = np.array([path[-1], path[-1] + 0.01])
    plan = SimpleNamespace(
        method="od", success=True, reason="grasp leshi", names=["leshi", "box"],
        matrix=np.array([[0, 0.25, 0], [0, 0, 0.1]]), order=["leshi", "box"], order_cost=0.25, order_optimal=False,
        candidate=candidate, q_pregrasp=path[-1],
        q_grasp=approach[-1], path_to_pregrasp=path, approach_path=approach, trials=3, num_candidates=12,
        timings_s={"candidates": 0.1, "obstruction": 0.2, "order": 0.01, "configuration": 0.3, "total": 0.61},
        attempts=[("leshi", 7, "feasible")],
    )
    back = mc.msg_to_plan(mc.plan_to_msg(plan))
    assert (back.method, back.success, back.reason, back.order, back.names) == ("od", True, "grasp leshi",
                                                                              plan.order, plan.names)
    assert (back.candidate.object_name, back.candidate.grasp_id) == ("leshi", 7)
    assert (back.trials, back.num_candidates) == (3, 12)
    np.testing.assert_allclose(back.candidate.world_from_grasp, grasp, atol=1e-7)
    np.testing.assert_allclose(back.matrix, plan.matrix)
    np.testing.assert_allclose(back.path_to_pregrasp, path)
    np.testing.assert_allclose(back.approach_path, approach)
    np.testing.assert_allclose(back.q_grasp, approach[-1])
    assert back.timings_s == pytest.approx(plan.timings_s)
