"""Crop, downsampling, table plane, normals, DBSCAN clusters and smooth segments."""

import numpy as np
import open3d as o3d
import pytest

from od_perception.cloud_preprocessing import (
    Workspace,
    as_points,
    cluster_points,
    crop_to_workspace,
    estimate_normals,
    fit_table_plane,
    smooth_segments,
    voxel_downsample,
)


def _grid_plane(z=0.02, size=0.2, step=0.002, centre=(0.65, 0.0)):
    g = np.arange(-size / 2, size / 2, step)
    xx, yy = np.meshgrid(g + centre[0], g + centre[1])
    return np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, z)])


def test_as_points_drops_non_finite_rows_and_rejects_bad_shapes():
    pts = as_points([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0], [1.0, 2.0, 3.0]])
    assert pts.shape == (2, 3)
    assert as_points([]).shape == (0, 3)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        as_points(np.zeros((4, 2)))


def test_crop_keeps_exactly_the_workspace_box():
    ws = Workspace(0.4, 0.9, 0.25, -0.01, 0.5)
    pts = np.array([[0.5, 0.0, 0.1], [0.39, 0.0, 0.1], [0.5, 0.3, 0.1], [0.5, -0.2, 0.6], [0.9, 0.25, 0.5]])
    assert np.array_equal(crop_to_workspace(pts, ws), pts[[0, 4]])


def test_voxel_downsample_leaves_one_point_per_voxel():
    pts = _grid_plane(step=0.001)
    down = voxel_downsample(pts, 0.004)
    assert len(down) < len(pts) / 10
    spacing = np.sort(np.linalg.norm(down[:, None, :2] - down[None, :50, :2], axis=2), axis=0)[1]
    assert np.all(spacing > 0.002)


def test_table_plane_found_with_noise_and_clutter():
    rng = np.random.default_rng(0)
    table = _grid_plane(z=0.021, step=0.004) + rng.normal(0, 0.001, (2500, 3)) * [0, 0, 1]
    clutter = rng.uniform([0.6, -0.05, 0.03], [0.7, 0.05, 0.15], (800, 3))
    o3d.utility.random.seed(0)
    plane = fit_table_plane(np.vstack([table, clutter]), 0.02, 0.03, 0.004, 200, 10.0)
    assert plane is not None
    assert plane.normal[2] > 0.999
    assert plane.height(np.array([[0.65, 0.0, 0.021]]))[0] == pytest.approx(0.0, abs=0.002)


def test_no_table_plane_when_the_only_plane_is_steep_or_absent():
    rng = np.random.default_rng(1)
    steep = np.column_stack([np.full(1000, 0.6), rng.uniform(-0.1, 0.1, 1000), rng.uniform(0.0, 0.04, 1000)])
    o3d.utility.random.seed(0)
    assert fit_table_plane(steep, 0.02, 0.03, 0.004, 200, 10.0) is None
    high = _grid_plane(z=0.3)
    assert fit_table_plane(high, 0.02, 0.03, 0.004, 200, 10.0) is None


def test_normals_point_to_the_viewpoint_and_variation_marks_edges():
    top = _grid_plane(z=0.08, size=0.06, step=0.004)
    side = top.copy()
    side[:, 2] = side[:, 0] - top[:, 0].min() + 0.02  # vertical face sharing the edge x = x_min
    side[:, 0] = top[:, 0].min()
    pts = np.vstack([top, side[side[:, 2] < 0.08]])
    normals, variation = estimate_normals(pts, np.array([0.2, 0.0, 0.8]), 12)
    centre = np.linalg.norm(pts[:, :2] - top[:, :2].mean(axis=0), axis=1) < 0.01
    on_top = centre & (pts[:, 2] == 0.08)
    assert np.all(normals[on_top, 2] > 0.99)
    near_edge = (np.abs(pts[:, 0] - top[:, 0].min()) < 0.003) & (np.abs(pts[:, 2] - 0.08) < 0.003)
    assert variation[near_edge].min() > 5 * np.median(variation[on_top]) + 1e-6


def test_smooth_segments_split_box_faces_and_keep_a_cylinder_side_whole():
    step = 0.004
    top = _grid_plane(z=0.08, size=0.06, step=step)
    g = np.arange(0.024, 0.08, step)
    yy, zz = np.meshgrid(np.arange(-0.03, 0.03, step), g)
    front = np.column_stack([np.full(yy.size, 0.62), yy.ravel(), zz.ravel()])
    phi, z = np.meshgrid(np.linspace(-1.3, 1.3, 40), np.arange(0.03, 0.15, step))  # the side facing the camera
    cyl = np.column_stack([0.45 - 0.03 * np.cos(phi.ravel()), 0.03 * np.sin(phi.ravel()), z.ravel()])
    pts = np.vstack([top, front, cyl])
    normals, variation = estimate_normals(pts, np.array([0.2, 0.0, 0.8]), 12)
    labels = smooth_segments(pts, normals, variation, 0.01, 20.0, 0.05)
    n_top, n_front = len(top), len(front)
    top_labels = labels[:n_top][labels[:n_top] >= 0]
    front_labels = labels[n_top:n_top + n_front][labels[n_top:n_top + n_front] >= 0]
    cyl_labels = labels[n_top + n_front:][labels[n_top + n_front:] >= 0]
    assert np.bincount(top_labels).max() > 0.8 * n_top
    main_top = np.bincount(top_labels).argmax()
    main_front = np.bincount(front_labels).argmax()
    main_cyl = np.bincount(cyl_labels).argmax()
    assert len({main_top, main_front, main_cyl}) == 3
    assert np.mean(cyl_labels == main_cyl) > 0.95


def test_dbscan_separates_two_blobs():
    rng = np.random.default_rng(2)
    a = rng.normal([0.6, 0.0, 0.05], 0.005, (200, 3))
    b = rng.normal([0.7, 0.0, 0.05], 0.005, (200, 3))
    labels = cluster_points(np.vstack([a, b]), 0.01, 5)
    assert len(set(labels[:200])) == 1 and len(set(labels[200:])) == 1 and labels[0] != labels[-1]
    assert cluster_points(np.zeros((0, 3)), 0.01, 5).shape == (0,)
