"""Shape-aware initial pose guesses of catalogue objects from smooth surface segments.

Each segment (points P, normals N, world frame, metres) is fitted as a plane and as a can side
(segment_fits): a plane when its RMS is at most 1.5 mm, a can side when the circle fit's RMS is at
most 2 mm and under half the plane's (both for a small, nearly flat arc), otherwise sequential
RANSAC fits of both (up to three rounds of a can side then a plane, each on the points earlier fits
left: a stack of cans of two radii, or a box face with a can on it, is one segment).

Guesses (4x4 world_from_object):

- cylinder side (axis a, axial extent [t0, t1]): for each cylinder model whose radius fits the
  segment about that axis, centre on the axis with a cap at t0 or at t1, and, when
  t1 - t0 <= h_m + slack, also in the middle of the extent; a near-vertical can also standing on
  the table;
- plane: for each box model and each face (object axis k along the outward normal), the face's
  edges along the sides of the segment's minimum-area rectangle (both assignments), centred on the
  rectangle or with a model corner on each rectangle corner (occluded or merged coplanar faces);
  centre = face centre - n e_k. For each cylinder model whose cap can hold the segment: axis = n,
  centre = rectangle centre - n h / 2, and, for a rectangle side shorter than the diameter (a cap
  partly hidden), also shifted so that the disc touches either end of that side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from od_grasp_planner.object_catalogue import Catalogue, ObjectModel
from od_perception.perception_params import PerceptionParams
from od_perception.segment_fits import SegmentFit, fit_segment, frame_with_axis, robust_cylinder_fit, robust_plane_fit
from od_perception.symmetry import canonical_rotations

_PLANE_RMS_M = 0.0015  # a segment this flat (RMS off its plane) is a plane
_CIRCLE_RMS_M = 0.002  # a segment this close (RMS) to its fitted circle is a cylinder side
MAX_SINK_M = 0.01  # a guess whose lowest point is deeper below the table top is dropped
_MIXED_ROUNDS = 3  # sequential RANSAC rounds on a segment that mixes surfaces


@dataclass(frozen=True)
class Hypothesis:
    """An initial pose of a model, from segment ``segment``."""

    name: str
    world_from_object: np.ndarray
    segment: int


def min_area_rectangle(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-area bounding rectangle of 2D points: centre (2,), unit axes (2, 2) rows, sizes (2,)."""
    try:
        hull = xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):
        hull = xy
    edges = np.diff(np.vstack([hull, hull[:1]]), axis=0)
    angles = np.unique(np.mod(np.arctan2(edges[:, 1], edges[:, 0]), np.pi / 2))
    if len(angles) == 0:
        angles = np.zeros(1)
    c, s = np.cos(angles), np.sin(angles)
    u = np.stack([c, s], axis=1)
    v = np.stack([-s, c], axis=1)
    pu, pv = hull @ u.T, hull @ v.T
    area = (pu.max(0) - pu.min(0)) * (pv.max(0) - pv.min(0))
    b = int(np.argmin(area))
    lo = np.array([pu[:, b].min(), pv[:, b].min()])
    hi = np.array([pu[:, b].max(), pv[:, b].max()])
    axes = np.stack([u[b], v[b]])
    return axes.T @ ((lo + hi) / 2.0), axes, hi - lo


def cylinder_side_guesses(
    model: ObjectModel,
    fit: SegmentFit,
    points: np.ndarray,
    normals: np.ndarray,
    slack_m: float,
    table: tuple[np.ndarray, float] | None = None,
) -> list[np.ndarray]:
    """Guesses for a cylinder model on a cylinder-side segment (empty when its radius does not fit).

    The axis is the segment's; the axis position is fitted for the model's radius r_m: in the plane
    perpendicular to the axis each point p with in-plane unit normal n gives a centre p - r_m n,
    their median starts three Gauss-Newton steps of the least-squares centre of a circle of radius
    r_m; the model is kept when the RMS of |p - centre| - r_m is at most 2 mm. With ``table``
    (plane normal, offset) and an axis within 30 degrees of the plane normal, one more guess
    stands the can on the table (its bottom rim on the plane): the lower end of a standing can is
    often hidden behind others.
    """
    if fit.axis is None or len(points) < 3:
        return []
    axis = fit.axis if fit.axis[2] >= 0 else -fit.axis
    rot = frame_with_axis(axis)
    xy, nxy = points @ rot[:, :2], normals @ rot[:, :2]
    length = np.linalg.norm(nxy, axis=1)
    ok = length > 0.5  # normals clearly perpendicular to the axis
    if ok.sum() < 3:
        return []
    centre2 = _fixed_radius_centre(xy, np.median(xy[ok] - model.radius * nxy[ok] / length[ok, None], axis=0),
                                   model.radius)
    rms = float(np.sqrt(np.mean((np.linalg.norm(xy - centre2, axis=1) - model.radius) ** 2)))
    if rms > _CIRCLE_RMS_M:
        return []
    axis_point = rot[:, :2] @ centre2 + axis * float(np.mean(points @ axis))
    t = (points - axis_point) @ axis
    t0, t1 = float(t.min()), float(t.max())
    centres = {t0 + model.height / 2.0, t1 - model.height / 2.0}
    if t1 - t0 <= model.height + slack_m:
        centres.add((t0 + t1) / 2.0)
    # Longer than the model: coaxial objects (a can standing on a can); only a cap at either end.
    if table is not None:
        normal, offset = table
        c = float(axis @ normal)
        if c > np.cos(np.radians(30.0)):
            # Height above the plane of the centre at parameter t: h0 + c t; wanted: the lowest point on it.
            h0 = float(axis_point @ normal + offset)
            rest = c * model.height / 2.0 + model.radius * np.sqrt(max(1.0 - c * c, 0.0))
            centres.add((rest - h0) / c)
    return [_transform(rot, axis_point + tc * axis) for tc in sorted(centres)]


def _fixed_radius_centre(xy: np.ndarray, centre: np.ndarray, radius_m: float, steps: int = 3) -> np.ndarray:
    """Gauss-Newton steps from ``centre`` on sum_i (|xy_i - c| - r)^2 over c (2-D, metres): the
    least-squares centre of a circle of the model's radius r (the normals' median centre is biased
    by a millimetre where noisy normals tilt near the silhouette)."""
    c = np.asarray(centre, dtype=float)
    for _ in range(steps):
        d = xy - c
        rho = np.linalg.norm(d, axis=1)
        good = rho > 1e-9
        if good.sum() < 3:
            break
        jac = -d[good] / rho[good, None]
        step, *_ = np.linalg.lstsq(jac, -(rho[good] - radius_m), rcond=None)
        c = c + step
    return c


@dataclass(frozen=True)
class FaceRectangle:
    """Minimum-area rectangle of a planar segment: centre (3,), in-plane axes u, v, sizes (2,)."""

    centre: np.ndarray
    u: np.ndarray
    v: np.ndarray
    size: np.ndarray
    normal: np.ndarray


def face_rectangle(points: np.ndarray, fit: SegmentFit) -> FaceRectangle:
    """The bounding rectangle of a planar segment in its plane (world frame, metres)."""
    basis = frame_with_axis(fit.plane_normal)
    centre2, axes2, size2 = min_area_rectangle((points - fit.centroid) @ basis[:, :2])
    return FaceRectangle(fit.centroid + basis[:, :2] @ centre2, basis[:, :2] @ axes2[0], basis[:, :2] @ axes2[1],
                         size2, fit.plane_normal)


def planar_guesses(model: ObjectModel, rect: FaceRectangle, slack_m: float, merge_m: float = 0.08) -> list[np.ndarray]:
    """Box-face and cylinder-cap guesses for ``model`` on a planar segment's rectangle.

    A face guess is made when the rectangle fits the model face within ``slack_m``, or exceeds it
    along one side by at most ``merge_m`` (coplanar faces of touching boxes merged into one segment).
    A cap guess is centred on the rectangle and, along each side shorter than the diameter by more
    than ``slack_m`` (a cap partly hidden behind a nearer object), also with the disc touching
    either end of that side: offsets 0 and +-(r - s / 2) along it (s its length), all combinations.
    """
    n, u, v, size = rect.normal, rect.u, rect.v, rect.size
    if model.shape == "cylinder":
        r = model.radius
        if size.max() > 2 * r + slack_m:
            return []
        offsets = [[0.0, r - s / 2.0, s / 2.0 - r] if 2 * r - s > slack_m else [0.0] for s in size]
        rot = frame_with_axis(n)
        return [_transform(rot, rect.centre + du * u + dv * v - n * model.height / 2.0)
                for du in offsets[0] for dv in offsets[1]]
    half = np.asarray(model.half_extents)
    out = []
    for k in range(3):
        i, j = [a for a in range(3) if a != k]
        for du in (u, v):
            face_u, face_v = (half[i], half[j]) if du is u else (half[j], half[i])
            excess = size - 2 * np.array([face_u, face_v])
            if np.any(excess > slack_m + merge_m) or np.sum(excess > slack_m) > 1:
                continue
            rot = np.zeros((3, 3))
            rot[:, k], rot[:, i], rot[:, j] = n, du, np.cross(n, du)
            if np.linalg.det(rot) < 0:
                rot[:, j] *= -1.0
            face_centres = [rect.centre]
            if np.any(np.abs(excess) > slack_m):
                for su in (-1.0, 1.0):
                    for sv in (-1.0, 1.0):
                        corner = rect.centre + su * size[0] / 2 * u + sv * size[1] / 2 * v
                        face_centres.append(corner - su * face_u * u - sv * face_v * v)
            out += [_transform(rot, fc - n * half[k]) for fc in face_centres]
    return _dedupe_box(model, out)


def _dedupe_box(model: ObjectModel, poses: list[np.ndarray]) -> list[np.ndarray]:
    """Drop guesses equal to an earlier one up to the box's symmetry (centre within 1 mm)."""
    if len(poses) < 2:
        return poses
    stacked = np.array(poses)
    canon = canonical_rotations(model, stacked[:, :3, :3]).reshape(len(poses), 9)
    keys = np.hstack([stacked[:, :3, 3], canon]) / 1e-3
    _, first = np.unique(np.round(keys).astype(np.int64), axis=0, return_index=True)
    return [poses[i] for i in sorted(first)]


def lowest_height(model: ObjectModel, world_from_object: np.ndarray, normal: np.ndarray, offset: float) -> float:
    """Signed height (metres) of the model's lowest point above the plane normal . p + offset = 0."""
    rot, centre = world_from_object[:3, :3], world_from_object[:3, 3]
    h = float(centre @ normal + offset)
    if model.shape == "cylinder":
        c = abs(float(rot[:, 2] @ normal))
        return h - c * model.height / 2.0 - model.radius * np.sqrt(max(1.0 - c * c, 0.0))
    return h - float(np.abs(rot.T @ normal) @ np.asarray(model.half_extents))


def _transform(rot: np.ndarray, centre: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = rot, centre
    return t


def mixed_segment_surfaces(
    points: np.ndarray, normals: np.ndarray, rng: np.random.Generator, radius_range_m: tuple[float, float],
    min_points: int, rounds: int = _MIXED_ROUNDS,
) -> list[tuple[str, SegmentFit, np.ndarray, np.ndarray]]:
    """Surfaces of a segment that is neither one plane nor one can side (sequential RANSAC).

    Each round fits a RANSAC can side and a RANSAC plane (segment_fits) to the points no earlier
    round explained; a fit with at least ``min_points`` inliers is kept as a surface (kind, fit,
    points, normals), and the inliers of both leave the next round; at most ``rounds`` rounds,
    fewer when fewer than ``min_points`` points are left or a round finds nothing. (Fitting the
    plane only to what the can side left, in the same round, lost a leaning leshi: the can side
    took part of its points and the plane's guesses on the rest gave wangwang a better place.)
    Region growing joins the sides of a coaxial stack of cans of different radii, or a box face
    with the can on it: one RANSAC fit explains one of them, the next round the other.
    """
    surfaces: list[tuple[str, SegmentFit, np.ndarray, np.ndarray]] = []
    left = np.arange(len(points))
    for _ in range(rounds):
        if len(left) < min_points:
            break
        pts, nrm = points[left], normals[left]
        used = np.zeros(len(left), dtype=bool)
        for kind, robust in (("cylinder", robust_cylinder_fit(pts, nrm, rng, radius_range_m)),
                             ("plane", robust_plane_fit(pts, nrm, rng))):
            if robust is not None and robust[1].sum() >= min_points:
                surfaces.append((kind, robust[0], pts[robust[1]], nrm[robust[1]]))
                used |= robust[1]
        if not used.any():
            break
        left = left[~used]
    return surfaces


def generate_hypotheses(
    points: np.ndarray,
    normals: np.ndarray,
    segments: np.ndarray,
    catalogue: Catalogue,
    table_normal: np.ndarray,
    table_offset: float,
    params: PerceptionParams,
    rng: np.random.Generator,
) -> list[Hypothesis]:
    """Initial guesses from every segment of at least ``segment_min_points`` points.

    A segment that is neither a plane nor a cylinder side (touching objects merged by region
    growing) gets RANSAC cylinder and plane fits, and guesses from each. Guesses whose lowest point
    is more than 1 cm below the table plane are dropped.
    """
    cylinders = [m for m in catalogue if m.shape == "cylinder"]
    radii = [m.radius for m in cylinders] or [0.0]
    radius_range = (min(radii) - params.radius_tolerance_m, max(radii) + params.radius_tolerance_m)
    out: list[Hypothesis] = []
    for s in range(int(segments.max()) + 1 if len(segments) else 0):
        mask = segments == s
        if mask.sum() < params.segment_min_points:
            break  # segments are ordered by size
        pts, nrm = points[mask], normals[mask]
        fit = fit_segment(pts, nrm)
        surfaces: list[tuple[str, SegmentFit, np.ndarray, np.ndarray]] = []
        if fit.plane_rms_m <= _PLANE_RMS_M:
            surfaces.append(("plane", fit, pts, nrm))
        # A small patch of a can's side is nearly flat too: a clearly better circle fit adds a cylinder.
        # (The free radius of a small arc is unreliable: each model's radius is fitted on its own below.)
        if (fit.axis is not None and fit.circle_rms_m <= _CIRCLE_RMS_M and fit.circle_rms_m < 0.5 * fit.plane_rms_m
                and 0.5 * radius_range[0] <= fit.radius_m <= 2.0 * radius_range[1]):
            surfaces.append(("cylinder", fit, pts, nrm))
        if not surfaces:
            surfaces = mixed_segment_surfaces(pts, nrm, rng, radius_range, params.segment_min_points)
        for kind, sfit, spts, snrm in surfaces:
            rect = face_rectangle(spts, sfit) if kind == "plane" else None
            for model in catalogue:
                if rect is not None:
                    poses = planar_guesses(model, rect, params.length_slack_m)
                elif model.shape == "cylinder":
                    poses = cylinder_side_guesses(model, sfit, spts, snrm, params.length_slack_m,
                                                  (table_normal, table_offset))
                else:
                    poses = []
                out += [Hypothesis(model.name, p, s) for p in poses
                        if lowest_height(model, p, table_normal, table_offset) > -MAX_SINK_M]
    return out
