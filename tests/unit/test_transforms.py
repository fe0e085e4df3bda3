import numpy as np

from od_grasp_planner.transforms import (
    angle_between,
    invert_transform,
    matrix_to_pose,
    matrix_to_quaternion,
    pose_to_matrix,
    quaternion_to_matrix,
    rotation_about_axis,
)


def test_quaternion_round_trip_on_random_rotations():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    r = quaternion_to_matrix(q)
    assert np.allclose(r @ np.swapaxes(r, 1, 2), np.eye(3), atol=1e-12)
    for qi, ri in zip(q, r, strict=True):
        back = matrix_to_quaternion(ri)
        assert np.allclose(back, qi if qi[3] >= 0 else -qi, atol=1e-9)


def test_pose_matrix_and_inverse():
    pose = np.array([0.1, -0.2, 0.3, 0.0, 0.0, np.sin(0.4), np.cos(0.4)])
    t = pose_to_matrix(pose)
    assert np.allclose(matrix_to_pose(t), pose)
    assert np.allclose(t @ invert_transform(t), np.eye(4))
    assert np.allclose(t[:3, :3], rotation_about_axis(np.array([0, 0, 1.0]), 0.8))


def test_angle_between():
    assert np.isclose(angle_between(np.array([1.0, 0, 0]), np.array([0, 1.0, 0])), np.pi / 2)
    assert np.allclose(angle_between(np.eye(3), np.array([1.0, 0, 0])), [0, np.pi / 2, np.pi / 2])
