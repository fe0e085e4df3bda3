"""Message conversions on bare messages (no rclpy.init, no node)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rclpy")

from od_grasp_planner import robot_description as rd  # noqa: E402
from od_grasp_planner.outcomes import ErrorCode, InvalidInput  # noqa: E402
from od_grasp_planner.plan_types import Attempt, GraspCandidate, LeftObject, PickPlan, TablePlan  # noqa: E402
from od_grasp_planner.planner_interface import MotionKind, MotionRequest, MotionResult  # noqa: E402
from od_grasp_planner.ros import msg_conversions as mc  # noqa: E402
from od_grasp_planner.ros import plan_conversions as pc  # noqa: E402
from od_grasp_planner.scene_files import Scene, SceneObject  # noqa: E402
from od_grasp_planner.trajectory import Trajectory  # noqa: E402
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
    return Trajectory(times, positions, 0.5)


def test_trajectory_round_trip_and_reordering():
    trajectory = _trajectory()
    msg = mc.trajectory_to_msg(trajectory)
    assert msg.points[2].time_from_start.sec == 1 and msg.points[2].time_from_start.nanosec == 250_000_000
    back = mc.msg_to_trajectory(msg, 0.5)
    np.testing.assert_allclose(back.times_s, trajectory.times_s)  # the planner's times, not re-timed
    np.testing.assert_allclose(back.positions, trajectory.positions)
    assert back.speed_fraction == 0.5
    # Joints given in another order come back in JOINT_NAMES order.
    perm = [5, 4, 3, 2, 1, 0]
    msg.joint_names = [rd.JOINT_NAMES[i] for i in perm]
    for point in msg.points:
        point.positions = [point.positions[i] for i in perm]
    np.testing.assert_allclose(mc.msg_to_trajectory(msg).positions, trajectory.positions)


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
    msg = mc.trajectory_to_msg(_trajectory())
    mutate(msg)
    with pytest.raises(InvalidInput, match=pattern) as refused:
        mc.msg_to_trajectory(msg)
    assert refused.value.code == ErrorCode.INVALID_REQUEST


def test_a_bridge_shorter_than_a_nanosecond_is_dropped_so_the_message_is_valid():
    q = np.zeros(6)
    # The measured joints bridged to a path that starts (almost) there: a segment shorter than 1 ns.
    trajectory = Trajectory(np.array([0.0, 2.5e-11, 0.5, 1.0]), np.array([q, q + 1e-10, q + 0.1, q + 0.2]))
    back = mc.msg_to_trajectory(mc.trajectory_to_msg(trajectory))
    np.testing.assert_allclose(back.times_s, [0.0, 0.5, 1.0])
    t, p = mc.drop_repeated_points(np.array([0.0, 0.0]), np.array([q, q + 0.5]))
    assert len(t) == 2  # distinct points at one time are kept for the receiver to reject


def test_joint_state_extraction():
    names = list(reversed(rd.JOINT_NAMES)) + list(rd.GRIPPER_JOINT_NAMES)
    values = list(range(6, 0, -1)) + [0.01, 0.02]
    q = mc.arm_positions_from_joint_state(mc.joint_state_msg(names, values))
    np.testing.assert_allclose(q, [1, 2, 3, 4, 5, 6])
    with pytest.raises(ValueError, match="lacks positions"):
        mc.arm_positions_from_joint_state(mc.joint_state_msg(rd.JOINT_NAMES[:3], [0, 0, 0]))


def test_point_cloud_round_trip_and_foreign_layouts():
    """points_to_cloud read back by perception's reader (od_perception.ros.cloud_reading), the one
    PointCloud2 reader of the product."""
    from od_perception.ros.cloud_reading import CloudReadError, read_xyz

    rng = np.random.default_rng(0)
    pts = rng.normal(size=(1000, 3)).astype(np.float32)
    msg = mc.points_to_cloud(pts)
    assert msg.width == 1000 and msg.point_step == 12 and msg.is_dense
    np.testing.assert_array_equal(read_xyz(msg), pts)
    # A 16-byte layout with rgb after xyz (as many drivers publish), and a NaN point dropped.
    from sensor_msgs.msg import PointCloud2, PointField

    rec = np.zeros(4, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgb", "<f4")])
    rec["x"], rec["y"], rec["z"] = [1, 2, 3, np.nan], [4, 5, 6, 7], [7, 8, 9, 1]
    wide = PointCloud2(height=2, width=2, point_step=16, row_step=32, is_dense=False)
    wide.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                   for i, n in enumerate(["x", "y", "z", "rgb"])]
    wide.data = rec.tobytes()
    read = read_xyz(wide)
    assert read.shape == (4, 3)  # the reader keeps non-finite rows (perception reports them)
    np.testing.assert_array_equal(read[np.isfinite(read).all(axis=1)], [[1, 4, 7], [2, 5, 8], [3, 6, 9]])
    wide.fields = wide.fields[:2]
    with pytest.raises(CloudReadError, match="no field z"):
        read_xyz(wide)
    short = mc.points_to_cloud(pts)
    short.data = short.data[:100]
    with pytest.raises(CloudReadError, match="bytes"):
        read_xyz(short)


def _plan(**changes) -> TablePlan:
    grasp = pose_to_matrix(np.array([0.65, 0.0, 0.1, 0, 0.7071068, 0, 0.7071068]))
    candidate = GraspCandidate("leshi", 7, grasp, 0.08, roll_rad=0.3, score=0.9, obstruction=0.25)
    path = np.array([rd.HOME_JOINTS, rd.HOME_JOINTS + 0.02, rd.HOME_JOINTS + 0.05])
    approach = np.array([path[-1], path[-1] + 0.01])
    motions = {"pregrasp": Trajectory.from_path(path, 0.5), "approach": Trajectory.from_path(approach, 0.5)}
    plan = TablePlan(
        method="od", success=True, reason="grasp leshi", names=["leshi", "box"],
        matrix=np.array([[0, 0.25, 0], [0, 0, 0.1]]), order=["leshi", "box"], order_cost=0.25, order_optimal=True,
        pick=PickPlan(candidate, path[-1], approach[-1], motions, 3), trials=3, num_candidates=12,
        timings_s={"candidates": 0.1, "obstruction": 0.2, "order": 0.0, "configuration": 0.3, "total": 0.61},
        attempts=[Attempt("box", 2, ErrorCode.OUT_OF_REACH, "pre-grasp out of reach"),
                  Attempt("leshi", 9, ErrorCode.NO_PATH, "no path"), Attempt("leshi", 7, ErrorCode.NONE, "feasible")],
    )
    for k, v in changes.items():
        setattr(plan, k, v)
    return plan


def test_plan_to_msg():
    plan = _plan()
    msg = pc.plan_to_msg(plan)
    assert msg.method == "od" and msg.success and msg.error_code == 0 and msg.order == ["leshi", "box"]
    assert list(msg.attempt_codes) == [11, 12, 0]
    rows, cols, m = pc.obstruction_from_msg(msg)
    assert rows == ["leshi", "box"] and cols == ["leshi", "box", "unknown"]
    np.testing.assert_allclose(m, plan.matrix)
    g = msg.grasps[0]
    assert g.object_name == "leshi" and g.grasp_id == 7 and g.opening == pytest.approx(0.08)
    assert g.pregrasp_pose.position.z == pytest.approx(0.1 + plan.candidate.approach_distance_m, abs=1e-9)
    np.testing.assert_allclose(g.joint_goal, plan.pick.q_pregrasp)
    sent = mc.msg_to_trajectory(msg.pregrasp_trajectory)
    np.testing.assert_allclose(sent.times_s, plan.pick.motions["pregrasp"].times_s, atol=1e-9)  # as timed
    assert len(msg.approach_trajectory.points) == 2
    assert msg.timings.total == pytest.approx(0.61) and msg.timings.order == 0.0
    failed = pc.plan_to_msg(_plan(success=False, reason="nothing reachable", code=ErrorCode.NO_FEASIBLE_GRASP,
                                  pick=None, matrix=None, order_cost=math.inf))
    assert not failed.success and failed.message == "nothing reachable" and not failed.grasps
    assert failed.order_cost == 0.0 and failed.error_code == ErrorCode.NO_FEASIBLE_GRASP


def test_plan_round_trip_through_the_message():
    plan = _plan()
    plan.sequence = [plan.pick]
    plan.left = [LeftObject("box", ErrorCode.NO_FEASIBLE_GRASP, "nothing reachable")]
    back = pc.msg_to_plan(pc.plan_to_msg(plan))
    assert (back.method, back.success, back.reason, back.order, back.names) == ("od", True, "grasp leshi",
                                                                              plan.order, plan.names)
    assert back.attempts == plan.attempts and back.unreachable == 1 and back.code == ErrorCode.NONE
    assert (back.candidate.object_name, back.candidate.grasp_id) == ("leshi", 7)
    assert (back.trials, back.num_candidates) == (3, 12)
    np.testing.assert_allclose(back.candidate.world_from_grasp, plan.candidate.world_from_grasp, atol=1e-7)
    np.testing.assert_allclose(back.matrix, plan.matrix)
    for name, sent in plan.pick.motions.items():
        np.testing.assert_allclose(back.pick.motions[name].positions, sent.positions)
        np.testing.assert_allclose(back.pick.motions[name].times_s, sent.times_s, atol=1e-9)
    np.testing.assert_allclose(back.pick.q_grasp, plan.pick.q_grasp)
    assert back.timings_s == pytest.approx(plan.timings_s)
    assert [p.object_name for p in back.sequence] == ["leshi"]
    assert set(back.sequence[0].motions) == set(plan.pick.motions)
    assert back.left == plan.left


def test_motion_request_and_result_round_trip():
    scene = Scene([SceneObject("leshi", np.array([0.65, 0.0, 0.123, 0, 0, 0, 1.0]))])
    request = MotionRequest(MotionKind.RAISE, rd.HOME_JOINTS, scene, "leshi", rd.HOME_JOINTS + 0.01, 0.06, 0.4)
    back = pc.msg_to_motion_request(pc.motion_request_to_msg(request))
    assert (back.kind, back.held_object, back.opening_m, back.distance_m) == (MotionKind.RAISE, "leshi", 0.06, 0.4)
    np.testing.assert_allclose(back.attach_q, request.attach_q)
    from od_interfaces_py.srv import PlanMotion

    result = MotionResult(ErrorCode.NONE, "", _trajectory(), 1.0)
    got = pc.msg_to_motion_result(pc.motion_result_to_msg(result, PlanMotion.Response()))
    assert got.success and got.trajectory.speed_fraction == 0.5
    np.testing.assert_allclose(got.trajectory.times_s, result.trajectory.times_s)
    blocked = pc.msg_to_motion_result(pc.motion_result_to_msg(
        MotionResult(ErrorCode.MOTION_BLOCKED, "lift blocked", None, 0.2), PlanMotion.Response()))
    assert blocked.code == ErrorCode.MOTION_BLOCKED and blocked.trajectory is None and blocked.fraction == 0.2
    bad = pc.motion_request_to_msg(request)
    bad.kind = 42
    with pytest.raises(InvalidInput) as refused:
        pc.msg_to_motion_request(bad)
    assert refused.value.code == ErrorCode.INVALID_REQUEST


def test_error_code_constants_match_the_core_enums():
    """The interfaces' constants are the core's codes: same names, same numbers."""
    from od_grasp_planner.outcomes import RobotCode
    from od_interfaces_py.action import ClearTable, ExecuteTrajectory, GripperCommand
    from od_interfaces_py.srv import PlanClearTable, PlanMotion

    for owner, enum, complete in ((PlanClearTable.Response, ErrorCode, False), (PlanMotion.Response, ErrorCode, False),
                                  (ClearTable.Result, ErrorCode, True), (ExecuteTrajectory.Result, RobotCode, False),
                                  (GripperCommand.Result, RobotCode, False)):
        constants = {n: getattr(owner, n) for n in dir(owner) if n.isupper() and isinstance(getattr(owner, n), int)}
        assert constants, owner
        for name, value in constants.items():
            assert enum[name] == value, (owner, name)
        if complete:
            assert set(constants) == {c.name for c in enum}
