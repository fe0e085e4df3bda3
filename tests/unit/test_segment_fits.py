"""Plane and can-side fits of segments, least squares and RANSAC."""

import numpy as np
import pytest

from od_perception.segment_fits import fit_segment, frame_with_axis, robust_cylinder_fit, robust_plane_fit


def _can_side(radius, centre_xy, z_range, rng, noise=0.0005):
    phi, z = np.meshgrid(np.linspace(-1.2, 1.2, 30), np.arange(*z_range, 0.004))
    pts = np.column_stack([centre_xy[0] - radius * np.cos(phi.ravel()), centre_xy[1] + radius * np.sin(phi.ravel()),
                           z.ravel()])
    nrm = np.column_stack([-np.cos(phi.ravel()), np.sin(phi.ravel()), np.zeros(phi.size)])
    return pts + rng.normal(0, noise, pts.shape), nrm


def test_least_squares_fits_of_a_can_side_and_a_plane():
    rng = np.random.default_rng(0)
    pts, nrm = _can_side(0.033, (0.6, 0.0), (0.03, 0.2), rng)
    fit = fit_segment(pts, nrm)
    assert fit.radius_m == pytest.approx(0.033, abs=0.001) and abs(fit.axis[2]) > 0.999
    assert fit.axial_range[1] - fit.axial_range[0] == pytest.approx(0.168, abs=0.005)
    assert np.allclose(fit.axis_point[:2], [0.6, 0.0], atol=0.001)
    g = np.arange(0, 0.06, 0.004)
    xx, yy = np.meshgrid(g, g)
    flat = np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, 0.08)])
    plane = fit_segment(flat, np.tile([0.0, 0.0, 1.0], (len(flat), 1)))
    assert plane.plane_rms_m < 1e-9 and plane.axis is None and plane.plane_normal[2] == pytest.approx(1.0)


def test_ransac_can_fit_ignores_a_box_face_merged_into_the_segment():
    rng = np.random.default_rng(1)
    pts, nrm = _can_side(0.035, (0.6, 0.0), (0.03, 0.15), rng)
    # A box resting on the can (1.5 cm above its top edge), its front face tangent to the can's side.
    yy, zz = np.meshgrid(np.arange(-0.03, 0.03, 0.004), np.arange(0.165, 0.21, 0.004))
    face = np.column_stack([np.full(yy.size, 0.565), yy.ravel(), zz.ravel()])
    face_n = np.tile([-1.0, 0.0, 0.0], (len(face), 1))
    mixed_p, mixed_n = np.vstack([pts, face]), np.vstack([nrm, face_n])
    assert fit_segment(mixed_p, mixed_n).circle_rms_m > 0.002  # the plain fit is spoilt
    fit, inliers = robust_cylinder_fit(mixed_p, mixed_n, np.random.default_rng(0), (0.017, 0.041))
    assert fit.radius_m == pytest.approx(0.035, abs=0.0015)
    assert inliers[: len(pts)].mean() > 0.9 and not inliers[len(pts):].any()
    assert fit.axial_range[1] - fit.axial_range[0] < 0.13  # the face above does not lengthen the can
    plane, plane_in = robust_plane_fit(mixed_p, mixed_n, np.random.default_rng(0))
    assert plane_in[len(pts):].mean() > 0.9 and abs(plane.plane_normal[0]) > 0.99


def test_frame_with_axis_is_a_rotation_with_that_z():
    for axis in (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), np.array([0.3, -0.2, 0.9])):
        r = frame_with_axis(axis)
        assert np.allclose(r.T @ r, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
        assert np.allclose(r[:, 2], axis / np.linalg.norm(axis))


def test_ransac_plane_drops_a_few_tangent_can_points_beyond_a_gap():
    rng = np.random.default_rng(2)
    yy, zz = np.meshgrid(np.arange(-0.03, 0.03, 0.004), np.arange(0.03, 0.17, 0.004))
    face = np.column_stack([np.full(yy.size, 0.565), yy.ravel(), zz.ravel()])
    # A dozen points of a can side above, where it touches the face's plane, 2 cm past the face.
    line = np.column_stack([np.full(12, 0.565), np.zeros(12), 0.19 + 0.006 * np.arange(12)])
    pts = np.vstack([face, line]) + rng.normal(0, 0.0003, (len(face) + 12, 3))
    nrm = np.tile([-1.0, 0.0, 0.0], (len(pts), 1))
    plane, inliers = robust_plane_fit(pts, nrm, np.random.default_rng(0))
    assert inliers[: len(face)].mean() > 0.9 and not inliers[len(face):].any()
