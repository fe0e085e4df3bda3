"""The generated IRB 120 + 2F-140 URDF: committed file up to date, FK equal to the core chain, gripper geometry."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from od_grasp_planner import robot_description as rd
from od_grasp_planner.transforms import make_transform, rotation_about_axis
from od_grasp_sim.robot_model import RobotModel
from od_grasp_sim.urdf_generation import generate_robot_urdf, robot_urdf_path, write_robot_urdf


@pytest.fixture(scope="module")
def robot():
    client = p.connect(p.DIRECT)
    yield RobotModel(client)
    p.disconnect(physicsClientId=client)


def _random_joints(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(rd.JOINT_LOWER, rd.JOINT_UPPER, size=(n, 6))


def _chain_fk(q: np.ndarray) -> np.ndarray:
    """Reference world_from_tip straight from robot_description: translate, then rotate, per joint."""
    t = np.eye(4)
    for origin, axis, qi in zip(rd.JOINT_ORIGINS, rd.JOINT_AXES, q, strict=True):
        t = t @ make_transform(translation=origin) @ make_transform(rotation_about_axis(axis, qi))
    return t @ make_transform(translation=[rd.TOOL_OFFSET_M, 0.0, 0.0])


def test_committed_urdf_is_up_to_date():
    assert robot_urdf_path().read_text() == generate_robot_urdf(), "run python -m od_grasp_sim.urdf_generation"


def test_write_robot_urdf_writes_the_generated_text(tmp_path):
    path = write_robot_urdf(tmp_path / "robot.urdf")
    assert path.read_text() == generate_robot_urdf()


def test_tool_tip_matches_chain_fk_on_random_joints(robot):
    for q in _random_joints(25):
        robot.reset_joints(q)
        np.testing.assert_allclose(robot.world_from_tip(), _chain_fk(q), atol=1e-6)


def test_tool_tip_matches_core_forward_kinematics(robot):
    kinematics = pytest.importorskip("od_grasp_planner.kinematics")
    for q in _random_joints(25, seed=1):
        robot.reset_joints(q)
        np.testing.assert_allclose(robot.world_from_tip(), kinematics.forward_kinematics(q), atol=1e-6)


def test_flange_is_link_6_frame_at_zero(robot):
    robot.reset_joints(np.zeros(6))
    flange = robot.link_pose(robot.arm_joints[5])
    np.testing.assert_allclose(flange[:3, 3], [0.374, 0.0, 0.630], atol=1e-9)
    np.testing.assert_allclose(robot.world_from_tip()[:3, 3], [0.374 + rd.TOOL_OFFSET_M, 0.0, 0.630], atol=1e-9)


def test_joint_limits_and_velocities_come_from_robot_description(robot):
    for k, j in enumerate(robot.arm_joints):
        info = p.getJointInfo(robot.body_id, j, physicsClientId=robot.client)
        assert info[2] == p.JOINT_REVOLUTE
        assert info[8] == pytest.approx(rd.JOINT_LOWER[k], abs=1e-5)
        assert info[9] == pytest.approx(rd.JOINT_UPPER[k], abs=1e-5)
        assert info[11] == pytest.approx(rd.JOINT_MAX_VELOCITY[k], abs=1e-5)
        np.testing.assert_allclose(info[13], rd.JOINT_AXES[k])
    for j in robot.finger_joints:
        info = p.getJointInfo(robot.body_id, j, physicsClientId=robot.client)
        assert info[2] == p.JOINT_PRISMATIC
        assert (info[8], info[9]) == pytest.approx((0.0, rd.FINGER_TRAVEL_M))


def test_link_masses(robot):
    for name, mass in zip(rd.LINK_NAMES[1:], rd.LINK_MASSES[1:], strict=True):
        info = p.getDynamicsInfo(robot.body_id, robot.link_index[name], physicsClientId=robot.client)
        assert info[0] == pytest.approx(mass)


@pytest.mark.parametrize("travel", [(0.0, 0.0), (0.02, 0.03), (rd.FINGER_TRAVEL_M, rd.FINGER_TRAVEL_M)])
def test_finger_boxes_match_gripper_boxes(robot, travel):
    robot.reset_joints(np.zeros(6))  # tip frame axes = world axes
    robot.reset_fingers(*travel)
    opening = rd.MAX_OPENING_M - sum(travel)
    assert robot.opening_m() == pytest.approx(opening)
    tip = robot.world_from_tip()[:3, 3]
    palm, left, right = rd.gripper_boxes(opening)
    # Left finger moves by its own travel: its box centre follows q_left, not the symmetric opening.
    expected = {
        robot.palm_link: palm[0],
        robot.finger_links[0]: left[0] + [0, (rd.MAX_OPENING_M / 2 - travel[0]) - opening / 2, 0],
        robot.finger_links[1]: right[0] - [0, (rd.MAX_OPENING_M / 2 - travel[1]) - opening / 2, 0],
    }
    for link, (_, half) in zip(expected, (palm, left, right), strict=True):
        lo, hi = (np.array(v) - tip for v in p.getAABB(robot.body_id, link, physicsClientId=robot.client))
        np.testing.assert_allclose((lo + hi) / 2, expected[link], atol=1e-6)
        np.testing.assert_allclose((hi - lo) / 2, half, atol=2e-3)  # Bullet adds a small AABB margin


def test_finger_pads_have_high_friction(robot):
    for link in robot.finger_links:
        assert p.getDynamicsInfo(robot.body_id, link, physicsClientId=robot.client)[1] >= 1.5
