"""The box / cylinder fit of clusters outside the catalogue (issue 18), on synthetic clouds with noise."""

from __future__ import annotations

import numpy as np
import pytest

from od_grasp_planner.transforms import quaternion_to_matrix
from od_perception.primitive_fitting import fit_primitive

CAMERA = np.array([0.25, 0.0, 0.85])
TABLE_TOP = 0.02


def _visible(points_local: np.ndarray, normal_local: np.ndarray, rotation: np.ndarray, centre: np.ndarray):
    world = points_local @ rotation.T + centre
    return world if np.dot(rotation @ normal_local, CAMERA - centre) > 0 else np.zeros((0, 3))


def box_cloud(size, yaw, xy, rng, noise_m, k=3000):
    """Top face and the camera-facing sides of an upright box on the table, uniform samples + noise."""
    a, b, h = size
    c, s = np.cos(yaw), np.sin(yaw)
    rotation = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    centre = np.array([*xy, TABLE_TOP + h / 2])
    parts = [np.column_stack([rng.uniform(-a / 2, a / 2, k), rng.uniform(-b / 2, b / 2, k), np.full(k, h / 2)])
             @ rotation.T + centre]
    for axis, sign in ((0, 1), (0, -1), (1, 1), (1, -1)):
        extent = (a, b)
        side = np.zeros((k // 2, 3))
        side[:, axis] = sign * extent[axis] / 2
        side[:, 1 - axis] = rng.uniform(-extent[1 - axis] / 2, extent[1 - axis] / 2, k // 2)
        side[:, 2] = rng.uniform(-h / 2, h / 2, k // 2)
        parts.append(_visible(side, np.eye(3)[axis] * sign, rotation, centre))
    cloud = np.concatenate(parts)
    return cloud + rng.normal(0.0, noise_m, cloud.shape)


def cylinder_cloud(diameter, height, xy, rng, noise_m, k=4000):
    r = diameter / 2
    rho, theta = r * np.sqrt(rng.uniform(0, 1, k)), rng.uniform(0, 2 * np.pi, k)
    top = np.column_stack([rho * np.cos(theta), rho * np.sin(theta), np.full(k, height / 2)])
    theta = rng.uniform(0, 2 * np.pi, k)
    side = np.column_stack([r * np.cos(theta), r * np.sin(theta), rng.uniform(-height / 2, height / 2, k)])
    centre = np.array([*xy, TABLE_TOP + height / 2])
    side = side[side[:, :2] @ (CAMERA - centre)[:2] > 0]
    cloud = np.concatenate([top, side]) + centre
    return cloud + rng.normal(0.0, noise_m, cloud.shape)


@pytest.mark.parametrize("noise_m", [0.0, 0.0015])
@pytest.mark.parametrize("size, yaw", [((0.045, 0.045, 0.100), 0.3), ((0.090, 0.050, 0.035), 1.0),
                                       ((0.075, 0.075, 0.075), 0.0)])
def test_a_box_is_fitted_as_a_box_of_its_size(size, yaw, noise_m):
    rng = np.random.default_rng(1)
    fit = fit_primitive(box_cloud(size, yaw, (0.65, 0.05), rng, noise_m), np.array([0, 0, 1.0]), -TABLE_TOP)
    assert fit is not None and fit.shape == "box"
    footprint, true_footprint = sorted(fit.size_mm[:2]), sorted(1000 * np.array(size[:2]))
    assert np.allclose(footprint, true_footprint, atol=3 + 6 * (noise_m > 0))  # mm; noise widens the edges
    assert abs(fit.size_mm[2] - 1000 * size[2]) <= 2
    assert np.linalg.norm(fit.pose[:2] - [0.65, 0.05]) < 0.004
    assert abs(fit.pose[2] - (TABLE_TOP + size[2] / 2)) < 0.002
    x_axis = quaternion_to_matrix(fit.pose[3:])[:, 0]
    if size[0] != size[1]:  # the edge direction, modulo the box's quarter turns
        edge = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        assert max(abs(np.dot(x_axis, edge)), abs(np.cross(x_axis, edge)[2])) > np.cos(np.deg2rad(5))


@pytest.mark.parametrize("noise_m", [0.0, 0.0015])
@pytest.mark.parametrize("diameter, height", [(0.05, 0.06), (0.08, 0.11), (0.04, 0.17)])
def test_a_cylinder_is_fitted_as_a_cylinder_of_its_size(diameter, height, noise_m):
    rng = np.random.default_rng(2)
    fit = fit_primitive(cylinder_cloud(diameter, height, (0.6, -0.05), rng, noise_m), np.array([0, 0, 1.0]),
                        -TABLE_TOP)
    assert fit is not None and fit.shape == "cylinder"
    assert abs(fit.size_mm[0] - 1000 * diameter) <= 2 and abs(fit.size_mm[1] - 1000 * height) <= 2
    assert np.linalg.norm(fit.pose[:2] - [0.6, -0.05]) < 0.002
    assert np.allclose(quaternion_to_matrix(fit.pose[3:])[:, 2], [0, 0, 1], atol=1e-9)


def test_two_neighbours_of_one_height_are_not_one_box():
    rng = np.random.default_rng(3)
    pair = np.concatenate([box_cloud((0.06, 0.06, 0.06), 0.0, (0.60, 0.05), rng, 0.001),
                           cylinder_cloud(0.05, 0.06, (0.60, -0.01), rng, 0.001)])
    assert fit_primitive(pair, np.array([0, 0, 1.0]), -TABLE_TOP) is None


def test_refusals_small_flat_wide_and_bad_clouds():
    rng = np.random.default_rng(4)
    up = np.array([0, 0, 1.0])
    assert fit_primitive(np.zeros((0, 3)), up, -TABLE_TOP) is None
    assert fit_primitive(np.full((100, 3), np.nan), up, -TABLE_TOP) is None
    assert fit_primitive(box_cloud((0.05, 0.05, 0.05), 0.0, (0.6, 0.0), rng, 0.0)[:10], up, -TABLE_TOP) is None
    assert fit_primitive(box_cloud((0.06, 0.06, 0.004), 0.0, (0.6, 0.0), rng, 0.0), up, -TABLE_TOP) is None
    assert fit_primitive(box_cloud((0.20, 0.18, 0.15), 0.0, (0.6, 0.0), rng, 0.0), up, -TABLE_TOP) is None


def test_the_fit_is_deterministic():
    cloud = box_cloud((0.09, 0.05, 0.035), 1.0, (0.65, 0.05), np.random.default_rng(5), 0.0015)
    a, b = (fit_primitive(cloud, np.array([0, 0, 1.0]), -TABLE_TOP) for _ in range(2))
    assert a.size_mm == b.size_mm and np.array_equal(a.pose, b.pose)
