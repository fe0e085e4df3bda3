"""Forward and closed-form inverse kinematics of the IRB 120 (kinematics.py)."""

import numpy as np
import pytest

from od_grasp_planner.kinematics import (
    flange_from_tip,
    forward_kinematics,
    inverse_kinematics,
    link_transforms,
    link_transforms_many,
    within_limits,
)
from od_grasp_planner.robot_description import HOME_JOINTS, JOINT_LOWER, JOINT_UPPER, TOOL_OFFSET_M


def _random_joints(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(JOINT_LOWER, JOINT_UPPER, (n, 6))


def test_zero_configuration_matches_the_published_flange_position():
    flange = link_transforms(np.zeros(6))[6]
    np.testing.assert_allclose(flange[:3, 3], [0.374, 0.0, 0.630], atol=1e-12)
    tip = forward_kinematics(np.zeros(6))
    np.testing.assert_allclose(tip[:3, 3], [0.374 + TOOL_OFFSET_M, 0.0, 0.630], atol=1e-12)
    np.testing.assert_allclose(tip, flange @ flange_from_tip(), atol=1e-12)


def test_chain_follows_joint_origins_and_axes():
    # Joint 2 (about y) at +90 degrees swings everything above the shoulder to point along +x...
    q = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0])
    frames = link_transforms(q)
    np.testing.assert_allclose(frames[3][:3, 3], [0.27, 0.0, 0.29], atol=1e-12)
    # ...and joint 1 at +90 degrees turns the arm to +y.
    q = np.array([np.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(forward_kinematics(q)[:3, 3], [0.0, 0.579, 0.63], atol=1e-12)


def test_single_and_vectorised_forms_agree():
    qs = _random_joints(50, seed=3)
    many = link_transforms_many(qs)
    for q, frames in zip(qs, many, strict=True):  # bit for bit: batched collision checks rely on it
        np.testing.assert_array_equal(link_transforms(q), frames)
    np.testing.assert_allclose(forward_kinematics(qs)[7], forward_kinematics(qs[7]), atol=1e-12)


def test_ik_reproduces_random_poses_and_contains_the_sample():
    qs = _random_joints(300, seed=1)
    poses = forward_kinematics(qs)
    for q, pose in zip(qs, poses, strict=True):
        sols = inverse_kinematics(pose, q_ref=q, all_joint6_turns=True)
        assert len(sols) >= 1
        assert np.all(within_limits(sols))
        assert np.all(sols >= JOINT_LOWER) and np.all(sols <= JOINT_UPPER)
        np.testing.assert_allclose(forward_kinematics(sols), np.broadcast_to(pose, (len(sols), 4, 4)), atol=1e-6)
        # sorted by distance to q_ref, the sampled configuration itself comes first
        np.testing.assert_allclose(sols[0], q, atol=1e-6)


def test_ik_default_returns_at_most_eight_sorted_by_distance_to_home():
    poses = forward_kinematics(_random_joints(100, seed=2))
    for pose in poses:
        sols = inverse_kinematics(pose)
        assert len(sols) <= 8
        d = np.linalg.norm(sols - HOME_JOINTS, axis=1)
        assert np.all(np.diff(d) >= -1e-12)


def test_ik_handles_the_wrist_singularity():
    q = np.array([0.3, 0.1, 0.2, 0.7, 0.0, -0.4])  # q5 = 0: only q4 + q6 is determined
    pose = forward_kinematics(q)
    sols = inverse_kinematics(pose, q_ref=q)
    assert len(sols) >= 1
    np.testing.assert_allclose(forward_kinematics(sols), np.broadcast_to(pose, (len(sols), 4, 4)), atol=1e-6)
    np.testing.assert_allclose(sols[0], q, atol=1e-6)


def test_unreachable_pose_has_no_solution():
    pose = np.eye(4)
    pose[:3, 3] = [1.5, 0.0, 0.1]
    assert inverse_kinematics(pose).shape == (0, 6)


def test_bad_input_raises_value_error():
    with pytest.raises(ValueError):
        inverse_kinematics(np.eye(3))
    bad = np.eye(4)
    bad[:3, :3] *= 2.0
    with pytest.raises(ValueError):
        inverse_kinematics(bad)
    with pytest.raises(ValueError):
        forward_kinematics(np.zeros(5))
    with pytest.raises(ValueError):
        link_transforms(np.array([0.0, 0.0, np.nan, 0.0, 0.0, 0.0]))
