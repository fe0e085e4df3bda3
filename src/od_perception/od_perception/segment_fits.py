"""Geometric fits of one smooth segment (points P, normals N: (N, 3), world frame, metres).

- plane: centroid and the PCA eigenvector of least variance (oriented like the mean normal);
  rms = sqrt(smallest eigenvalue);
- cylinder side: the axis a is the eigenvector of least eigenvalue of sum n n^T (a side's normals
  are perpendicular to its axis); the points projected on the plane perpendicular to a get an
  algebraic (Kasa) circle fit: minimise sum (x^2 + y^2 - 2 c . x - k)^2, r = sqrt(k + |c|^2);
- RANSAC variants for segments that mix surfaces (region growing can join a can's side with a box
  face or the next can of a stack). Cylinder side: axis candidates are cross products of random
  normal pairs, the best has the most normals within 12 degrees of perpendicular; circles through
  random point triples of those points (radius within the catalogue's range) are scored by points
  within 2 mm of the circle whose normals point radially outwards (30 degrees); the inliers'
  longest run along the axis without a 1 cm gap is kept. Plane: 3-point RANSAC, 1.5 mm distance and
  25-degree normal agreement; along both in-plane principal directions of the inliers, runs
  (without a 1 cm gap) holding under 10 % of them are dropped (a can's side touching the plane
  along a line would stretch the face). The random generator is passed in (seeded).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_MIN_RUN_SHARE = 0.1  # a plane's gap-separated run of inliers smaller than this share is dropped


@dataclass(frozen=True)
class SegmentFit:
    """Geometry of one smooth segment."""

    centroid: np.ndarray
    plane_normal: np.ndarray
    plane_rms_m: float
    extent_m: float
    axis: np.ndarray | None = None
    axis_point: np.ndarray | None = None
    radius_m: float = 0.0
    circle_rms_m: float = np.inf
    axial_range: tuple[float, float] = (0.0, 0.0)


def frame_with_axis(axis: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
    """3x3 rotation whose z column is ``axis`` (x column from ``reference`` when not parallel)."""
    z = axis / np.linalg.norm(axis)
    ref = np.array([1.0, 0.0, 0.0]) if reference is None else np.asarray(reference, dtype=float)
    if abs(np.dot(ref, z)) > 0.95 * np.linalg.norm(ref):
        ref = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = ref - np.dot(ref, z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def fit_segment(points: np.ndarray, normals: np.ndarray, axis: np.ndarray | None = None) -> SegmentFit:
    """Plane and cylinder fits of one segment ((N, 3) points and normals, N >= 3); ``axis`` fixes
    the cylinder axis instead of estimating it from the normals."""
    centroid = points.mean(axis=0)
    centred = points - centroid
    evals, evecs = np.linalg.eigh(centred.T @ centred / len(points))
    normal = evecs[:, 0] if np.dot(evecs[:, 0], normals.mean(axis=0)) >= 0 else -evecs[:, 0]
    extent = float(2.0 * np.sqrt(max(evals[2], 0.0)) * np.sqrt(3.0))
    plane_rms = float(np.sqrt(max(evals[0], 0.0)))
    if axis is None:
        n_evals, n_evecs = np.linalg.eigh(normals.T @ normals / len(normals))
        if n_evals[1] < 0.02:  # normals all parallel: no curvature to fit a cylinder to
            return SegmentFit(centroid, normal, plane_rms, extent)
        axis = n_evecs[:, 0]
    rot = frame_with_axis(axis)
    xy = centred @ rot[:, :2]
    a = np.column_stack([2 * xy, np.ones(len(xy))])
    sol, *_ = np.linalg.lstsq(a, np.sum(xy**2, axis=1), rcond=None)
    radius = float(np.sqrt(max(sol[2] + sol[0] ** 2 + sol[1] ** 2, 0.0)))
    circle_rms = float(np.sqrt(np.mean((np.linalg.norm(xy - sol[:2], axis=1) - radius) ** 2)))
    axis_point = centroid + rot[:, :2] @ sol[:2]
    t = (points - axis_point) @ axis
    axial = (float(t.min()), float(t.max()))
    return SegmentFit(centroid, normal, plane_rms, extent, axis, axis_point, radius, circle_rms, axial)


def robust_cylinder_fit(
    points: np.ndarray,
    normals: np.ndarray,
    rng: np.random.Generator,
    radius_range_m: tuple[float, float],
    tolerance_m: float = 0.002,
    samples: int = 64,
) -> tuple[SegmentFit, np.ndarray] | None:
    """RANSAC cylinder side in a segment that mixes surfaces; (fit over the inliers, inlier mask).

    Axis candidates are cross products of random normal pairs (the normals of a cylinder side are
    perpendicular to its axis); the best one has the most normals within 12 degrees of
    perpendicular. Circles through random point triples of those points (projected along the axis,
    radius within ``radius_range_m``) are scored by points within ``tolerance_m`` of the circle.
    """
    n = len(points)
    if n < 10:
        return None
    i, j = rng.integers(n, size=(2, samples))
    axes = np.cross(normals[i], normals[j])
    norm = np.linalg.norm(axes, axis=1)
    axes = axes[norm > np.sin(np.radians(20.0))] / norm[norm > np.sin(np.radians(20.0)), None]
    if len(axes) == 0:
        return None
    perpendicular = np.abs(normals @ axes.T) < np.sin(np.radians(12.0))
    best = int(np.argmax(perpendicular.sum(axis=0)))
    side = perpendicular[:, best]
    if side.sum() < 10:
        return None
    _, evecs = np.linalg.eigh(normals[side].T @ normals[side])
    axis = evecs[:, 0]
    rot = frame_with_axis(axis)
    xy = points @ rot[:, :2]
    k = rng.integers(n, size=(samples, 3))
    centre, radius = _circumcircles(xy[k[:, 0]], xy[k[:, 1]], xy[k[:, 2]])
    ok = np.isfinite(radius) & (radius >= radius_range_m[0]) & (radius <= radius_range_m[1])
    if not ok.any():
        return None
    centre, radius = centre[ok], radius[ok]
    offset = xy[:, None, :] - centre[None]
    rho = np.linalg.norm(offset, axis=2)
    # Inliers lie on the circle and their normals point radially outwards (30 degrees).
    radial = np.einsum("nkj,nj->nk", offset, normals @ rot[:, :2]) > np.cos(np.radians(30.0)) * rho
    inlier_sets = (np.abs(rho - radius[None]) < tolerance_m) & radial & side[:, None]
    b = int(np.argmax(inlier_sets.sum(axis=0)))
    inliers = inlier_sets[:, b]
    if inliers.sum() < 10:
        return None
    inliers &= _longest_run(points @ axis, inliers, gap_m=0.01)
    fit = fit_segment(points[inliers], normals[inliers], axis)
    return fit, inliers


def _longest_run(t: np.ndarray, mask: np.ndarray, gap_m: float) -> np.ndarray:
    """Mask of the masked values of ``t`` in the longest run without a gap wider than ``gap_m``."""
    idx = np.flatnonzero(mask)
    order = idx[np.argsort(t[idx])]
    breaks = np.flatnonzero(np.diff(t[order]) > gap_m)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks + 1, [len(order)]])
    r = int(np.argmax(ends - starts))
    out = np.zeros(len(t), dtype=bool)
    out[order[starts[r]:ends[r]]] = True
    return out


def _substantial_runs(t: np.ndarray, mask: np.ndarray, gap_m: float, min_share: float) -> np.ndarray:
    """Mask of the masked values of ``t`` in runs without a gap wider than ``gap_m`` that hold at
    least ``min_share`` of the masked values (the largest run always stays)."""
    idx = np.flatnonzero(mask)
    order = idx[np.argsort(t[idx])]
    breaks = np.flatnonzero(np.diff(t[order]) > gap_m)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks + 1, [len(order)]])
    sizes = ends - starts
    out = np.zeros(len(t), dtype=bool)
    for a, b, n in zip(starts, ends, sizes, strict=True):
        if n >= min_share * len(order) or n == sizes.max():
            out[order[a:b]] = True
    return out


def _circumcircles(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres (K, 2) and radii (K,) of the circles through 2D point triples (inf when collinear)."""
    d = 2.0 * (a[:, 0] * (b[:, 1] - c[:, 1]) + b[:, 0] * (c[:, 1] - a[:, 1]) + c[:, 0] * (a[:, 1] - b[:, 1]))
    safe = np.where(np.abs(d) > 1e-12, d, np.nan)
    a2, b2, c2 = (np.sum(v * v, axis=1) for v in (a, b, c))
    ux = (a2 * (b[:, 1] - c[:, 1]) + b2 * (c[:, 1] - a[:, 1]) + c2 * (a[:, 1] - b[:, 1])) / safe
    uy = (a2 * (c[:, 0] - b[:, 0]) + b2 * (a[:, 0] - c[:, 0]) + c2 * (b[:, 0] - a[:, 0])) / safe
    centre = np.column_stack([ux, uy])
    radius = np.linalg.norm(a - centre, axis=1)
    return centre, np.where(np.isfinite(radius), radius, np.inf)


def robust_plane_fit(
    points: np.ndarray, normals: np.ndarray, rng: np.random.Generator, tolerance_m: float = 0.0015, samples: int = 48
) -> tuple[SegmentFit, np.ndarray] | None:
    """RANSAC plane (3-point samples) in a mixed segment; (fit over the inliers, inlier mask)."""
    n = len(points)
    if n < 10:
        return None
    k = rng.integers(n, size=(samples, 3))
    nrm = np.cross(points[k[:, 1]] - points[k[:, 0]], points[k[:, 2]] - points[k[:, 0]])
    length = np.linalg.norm(nrm, axis=1)
    good = length > 1e-9
    if not good.any():
        return None
    nrm = nrm[good] / length[good, None]
    dist = np.abs(points @ nrm.T - np.sum(points[k[good, 0]] * nrm, axis=1))
    # Inliers must also have normals agreeing with the plane (25 degrees).
    agree = np.abs(normals @ nrm.T) > np.cos(np.radians(25.0))
    inlier_sets = (dist < tolerance_m) & agree
    b = int(np.argmax(inlier_sets.sum(axis=0)))
    inliers = inlier_sets[:, b]
    if inliers.sum() < 10:
        return None
    # A plane through a face also touches the side of a can standing on or beside it along a line:
    # those few points would stretch the face's rectangle. Along both in-plane principal directions
    # of the inliers, gap-free runs holding under _MIN_RUN_SHARE of them are dropped.
    centred = points[inliers] - points[inliers].mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    for direction in vt[:2]:
        inliers &= _substantial_runs(points @ direction, inliers, gap_m=0.01, min_share=_MIN_RUN_SHARE)
    if inliers.sum() < 10:
        return None
    return fit_segment(points[inliers], normals[inliers]), inliers
