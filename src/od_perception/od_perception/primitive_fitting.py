"""A box or a cylinder fitted to a cluster that no catalogue model explains ([ours], issue 18).

The fitted primitive becomes an object the planner can grasp (object_catalogue primitive names:
its grasps are generated for that shape and size). Units: metres, radians; world frame, the table
plane given by its unit normal n and offset d (height above the table h(p) = n . p + d).

Assumption: the object stands upright on the table, or on something below it: its axis (a
cylinder's) or one edge (a box's) is along n, as a depth camera above the table sees the top face
and the sides that face it. Let q_i be the cluster's points projected on the table plane, in an
orthonormal basis (u, v) of it, and h_i their heights.

- Top: h_max = quantile_0.99(h_i); h_top = median(h_i : h_i >= h_max - ``top_band_m``); the
  top face's noise s = 1.4826 median(h_i - h_top : h_i >= h_top) (above the top only noise lies);
  the top face T = {i : |h_i - h_top| <= max(``min_band_m``, 2.5 s)} (it needs ``min_top_points``
  points, else T = all points): the sides' points next to the top edge stay out of it.
- Base: 0 (on the table) when quantile_0.02(h_i) < ``base_on_table_m`` (its foot is seen near the
  table), else that quantile (it rests on something). Height H = h_top - base.
- Footprint, from the top face's points q_i (i in T), which sample it about uniformly:
  - Box: edge direction t of the minimum-area rectangle of T's 2-D convex hull (rotating calipers:
    one candidate per hull edge direction, the rectangle of the hull's extents along it and its
    normal); edge lengths from the second moments of a uniform rectangle,
    a = sqrt(12 var(q . t)), b = sqrt(12 var(q . t_perp)); centre = mean(q) (noise of std s adds
    only 6 s^2 / a to a: 0.3 mm for s = 1.5 mm, a = 45 mm).
  - Cylinder: centre c = mean(q), radius r = sqrt(2 mean |q - c|^2) (a uniform disc).
  - Which fits: in ``angle_bins`` sectors about c, the outline R(theta) = quantile_0.95 of |q - c|;
    a uniform shape's 0.95 radial quantile in a narrow sector lies at sqrt(0.95) of its outline,
    so the predictions are sqrt(0.95) r (circle) and sqrt(0.95) min(a / 2 |cos p|, b / 2 |sin p|)
    (rectangle, p the sector angle from t). The misfit E = median over sectors of
    |R / R_predicted - 1|; the shape with the smaller E wins (a square's outline is up to
    sqrt 2 - 1 = 41 % off its inscribed circle, a disc's up to 29 % off its square).
- Sizes are rounded to whole millimetres (at least 1 mm): the planner caches grasps by that size.
- Pose: box centre at the rectangle's centre and height base + H / 2, x along t, z = n;
  cylinder centre at c and base + H / 2, axis z = n.

- Coverage: the footprint is cut into ``coverage_cell_m`` squares (about 1.5 voxels of the
  downsampled cloud); the share of the squares whose centre lies inside the footprint that hold a
  top-face point must reach ``min_coverage``: a box drawn around two neighbours of one height has
  an empty gap between them.
- Containment: the share of all the cluster's points inside the fitted primitive grown by
  ``contain_tolerance_m`` must reach ``min_contained`` (a lying or tilted object's sides stick out
  of its top face's footprint); otherwise, with ``retry_on_all_points``, the footprint is fitted
  again on all the points (T = all) and checked the same way.

``fit_primitive`` returns None when the fit is not an object to grasp: it fails containment, fewer than ``min_points``
points, H < ``min_height_m``, a best misfit E above ``max_misfit`` (an irregular cluster, e.g. two
merged objects), or no dimension the 2F-140 can close on (every edge, or the diameter, above
``max_grasp_width_m``). Deterministic: no random draws.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from od_grasp_planner.object_catalogue import primitive_name
from od_grasp_planner.transforms import matrix_to_quaternion, pose_to_matrix

_FILL_TOLERANCE = 1e-9


@dataclass(frozen=True)
class PrimitiveFitParams:
    """Limits of the fit (metres, unitless fill ratios)."""

    min_points: int = 40
    min_top_points: int = 20
    top_band_m: float = 0.005
    min_band_m: float = 0.001
    min_height_m: float = 0.01
    base_on_table_m: float = 0.02
    angle_bins: int = 24
    max_misfit: float = 0.15
    max_grasp_width_m: float = 0.13  # 140 mm opening less the database's clearance
    contain_tolerance_m: float = 0.005
    min_contained: float = 0.9
    coverage_cell_m: float = 0.006
    min_coverage: float = 0.9
    retry_on_all_points: bool = True


@dataclass(frozen=True)
class PrimitiveFit:
    """A fitted primitive: shape, size in whole mm (box: x, y, z edges; cylinder: diameter, height),
    world pose [x, y, z, qx, qy, qz, qw], misfit E of the chosen shape and of the other one."""

    shape: str
    size_mm: tuple[int, ...]
    pose: np.ndarray
    misfit: float
    other_misfit: float
    n_points: int
    contained: float = 1.0
    coverage: float = 1.0

    def name(self, tag: str) -> str:
        """Its primitive name (object_catalogue) with this tag."""
        return primitive_name(tag, self.shape, self.size_mm)


def _plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ref = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = ref - np.dot(ref, normal) * normal
    u /= np.linalg.norm(u)
    return u, np.cross(normal, u)


def min_area_rectangle(hull_points: np.ndarray) -> tuple[np.ndarray, float, float, np.ndarray]:
    """Minimum-area rectangle of a convex polygon (K, 2) (vertices in order): unit edge direction t,
    lengths along t and its normal (metres), centre (2,)."""
    edges = np.roll(hull_points, -1, axis=0) - hull_points
    lengths = np.linalg.norm(edges, axis=1)
    t = edges[lengths > 0] / lengths[lengths > 0, None]  # (E, 2) candidate directions
    normal = np.column_stack([-t[:, 1], t[:, 0]])
    along, across = hull_points @ t.T, hull_points @ normal.T  # (K, E)
    extent_t = along.max(axis=0) - along.min(axis=0)
    extent_n = across.max(axis=0) - across.min(axis=0)
    best = int(np.argmin(extent_t * extent_n))
    mid_t = (along[:, best].max() + along[:, best].min()) / 2
    mid_n = (across[:, best].max() + across[:, best].min()) / 2
    return t[best], float(extent_t[best]), float(extent_n[best]), mid_t * t[best] + mid_n * normal[best]


def circle_fit(points: np.ndarray) -> np.ndarray:
    """Centre (2,) of the algebraic (Kasa) least-squares circle through points (K, 2), K >= 3."""
    a = np.column_stack([points, np.ones(len(points))])
    b = -np.sum(points**2, axis=1)
    (d, e, _f), *_ = np.linalg.lstsq(a, b, rcond=None)
    return -0.5 * np.array([d, e])


def _quaternion_from_axes(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    y = np.cross(z, x)
    return matrix_to_quaternion(np.column_stack([x, y, z]))


def _misfit(q: np.ndarray, centre: np.ndarray, predicted, bins: int) -> float:
    """Median relative outline misfit (module docstring) of points q (K, 2) about centre (2,);
    ``predicted(angle (B,)) -> (B,)`` the outline's predicted 0.95 radial quantile."""
    d = q - centre
    rho, angle = np.linalg.norm(d, axis=1), np.arctan2(d[:, 1], d[:, 0])
    sector = np.minimum(((angle + np.pi) / (2 * np.pi) * bins).astype(int), bins - 1)
    order = np.lexsort((rho, sector))
    counts = np.bincount(sector, minlength=bins)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    full = np.flatnonzero(counts >= 5)
    if len(full) < bins // 2:
        return np.inf
    observed = rho[order][starts[full] + np.floor(0.95 * (counts[full] - 1)).astype(int)]
    mid_angle = (full + 0.5) / bins * 2 * np.pi - np.pi
    return float(np.median(np.abs(observed / np.maximum(predicted(mid_angle), 1e-9) - 1.0)))


def fit_primitive(points: np.ndarray, table_normal: np.ndarray, table_offset: float,
                  params: PrimitiveFitParams | None = None) -> PrimitiveFit | None:
    """Fit a box or a cylinder to a cluster (module docstring). points: (M, 3) world, metres."""
    params = params or PrimitiveFitParams()
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) < max(3, params.min_points):
        return None
    n = np.asarray(table_normal, dtype=float) / np.linalg.norm(table_normal)
    h = points @ n + float(table_offset)
    top = float(np.median(h[h >= float(np.quantile(h, 0.99)) - params.top_band_m]))
    noise = 1.4826 * float(np.median(h[h >= top] - top))
    top_face = np.abs(h - top) <= max(params.min_band_m, 2.5 * noise)
    if int(top_face.sum()) < params.min_top_points:
        top_face = np.ones(len(h), dtype=bool)
    low = float(np.quantile(h, 0.02))
    base = 0.0 if low < params.base_on_table_m else low
    height = top - base
    if not height >= params.min_height_m:
        return None
    u, v = _plane_basis(n)
    faces = (top_face, np.ones(len(h), dtype=bool)) if params.retry_on_all_points else (top_face,)
    for face in faces:
        fit = _fit_footprint(points, face, n, u, v, base, height, float(table_offset), params)
        if fit is not None and fit.contained >= params.min_contained and fit.coverage >= params.min_coverage:
            return fit
        if face.all():
            break
    return None


def _contained(points: np.ndarray, fit: PrimitiveFit, tolerance_m: float) -> float:
    t = pose_to_matrix(fit.pose)
    local = (points - t[:3, 3]) @ t[:3, :3]
    size = np.asarray(fit.size_mm, dtype=float) / 1000.0
    if fit.shape == "box":
        inside = np.all(np.abs(local) <= size / 2 + tolerance_m, axis=1)
    else:
        inside = (np.hypot(local[:, 0], local[:, 1]) <= size[0] / 2 + tolerance_m) & \
                 (np.abs(local[:, 2]) <= size[1] / 2 + tolerance_m)
    return float(inside.mean())


def _fit_footprint(points: np.ndarray, face: np.ndarray, n: np.ndarray, u: np.ndarray, v: np.ndarray, base: float,
                   height: float, table_offset: float, params: PrimitiveFitParams) -> PrimitiveFit | None:
    q = np.column_stack([points[face] @ u, points[face] @ v])
    try:
        hull = ConvexHull(q)
    except (QhullError, ValueError):
        return None
    t, _, _, _ = min_area_rectangle(q[hull.vertices])
    t_perp = np.array([-t[1], t[0]])
    along, across = q @ t, q @ t_perp
    a, b = float(np.sqrt(12.0 * along.var())), float(np.sqrt(12.0 * across.var()))
    centre = q.mean(axis=0)
    r = float(np.sqrt(2.0 * np.mean(np.sum((q - centre) ** 2, axis=1))))
    gain = np.sqrt(0.95)
    t_angle = float(np.arctan2(t[1], t[0]))

    def rectangle(angle: np.ndarray) -> np.ndarray:
        p = angle - t_angle
        with np.errstate(divide="ignore"):
            return gain * np.minimum(a / 2 / np.abs(np.cos(p)), b / 2 / np.abs(np.sin(p)))

    box_misfit = _misfit(q, centre, rectangle, params.angle_bins)
    cyl_misfit = _misfit(q, centre, lambda angle: np.full(len(angle), gain * r), params.angle_bins)
    is_box = box_misfit <= cyl_misfit
    misfit, other = (box_misfit, cyl_misfit) if is_box else (cyl_misfit, box_misfit)
    if not misfit <= params.max_misfit:
        return None
    if is_box:
        size = (a, b, height)
        if min(a, b) > params.max_grasp_width_m and height > params.max_grasp_width_m:
            return None
        x_axis = t[0] * u + t[1] * v
    else:
        size = (2.0 * r, height)
        if 2.0 * r > params.max_grasp_width_m and height > params.max_grasp_width_m:
            return None
        x_axis = u
    # p = c_u u + c_v v + g n has height g + d: g = centre height - d.
    position = centre[0] * u + centre[1] * v + (base + height / 2.0 - table_offset) * n
    size_mm = tuple(max(1, int(round(s * 1000.0))) for s in size)
    pose = np.array([*position, *_quaternion_from_axes(x_axis, n)])
    fit = PrimitiveFit("box" if is_box else "cylinder", size_mm, pose, float(misfit), float(other), len(points))
    local = np.column_stack([(q - centre) @ t, (q - centre) @ t_perp]) if is_box else q - centre
    coverage = _coverage(local, (a, b) if is_box else (2 * r,), params.coverage_cell_m)
    return dataclasses.replace(fit, contained=_contained(points, fit, params.contain_tolerance_m), coverage=coverage)


def _coverage(local: np.ndarray, footprint: tuple[float, ...], cell_m: float) -> float:
    """Share of the footprint's cells (rectangle a x b, or disc of diameter d, centred at 0) holding
    a point of ``local`` (K, 2)."""
    half = max(footprint) / 2
    count = max(1, int(np.ceil(2 * half / cell_m)))
    ticks = (np.arange(count) + 0.5) * cell_m - count * cell_m / 2
    cx, cy = np.meshgrid(ticks, ticks, indexing="ij")
    if len(footprint) == 2:
        inside = (np.abs(cx) <= footprint[0] / 2) & (np.abs(cy) <= footprint[1] / 2)
    else:
        inside = np.hypot(cx, cy) <= half
    if not inside.any():
        return 0.0
    index = np.floor((local + count * cell_m / 2) / cell_m).astype(int)
    ok = np.all((index >= 0) & (index < count), axis=1)
    occupied = np.zeros((count, count), dtype=bool)
    occupied[index[ok, 0], index[ok, 1]] = True
    return float(occupied[inside].mean())
