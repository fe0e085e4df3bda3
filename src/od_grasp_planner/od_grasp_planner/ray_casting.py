"""Exact ray intersection with primitives (box, cylinder) and point containment, vectorised.

Every primitive sits in its own frame: a box is ``|x_i| <= half_extents_i`` (centred at the
origin, edges along the axes); a cylinder is ``x^2 + y^2 <= r^2, |z| <= half_height``.
A ray is ``o + t d`` (metres, any non-zero ``d``; ``t`` is in units of ``|d|``, i.e. metres
for a unit ``d``).

Box: slab method, ``t_enter = max_i min(t1_i, t2_i)``, ``t_exit = min_i max(t1_i, t2_i)`` with
``t1,2 = (-/+ h_i - o_i) / d_i``. Cylinder: the side interval solves
``(o_x + t d_x)^2 + (o_y + t d_y)^2 = r^2`` and is intersected with the cap slab
``|o_z + t d_z| <= half_height``. The line hits when ``t_enter <= t_exit``; the (forward) ray hits
when additionally ``t_exit >= 0``. ``t_enter < 0 <= t_exit`` means the origin is inside.
Outward unit normals at the entry and exit points are returned on request.
All inputs broadcast against each other along the leading axes; the last axis has size 3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_TINY = 1e-12
_BIG = 1e30


@dataclass(frozen=True)
class RayHits:
    """Intersection of rays with one primitive each.

    Attributes:
        t_enter: (...) parameter where the line enters the solid (may be negative: origin inside).
        t_exit: (...) parameter where the line leaves the solid.
        hit: (...) bool, the forward ray (t >= 0) meets the solid.
        normal_enter: (..., 3) outward normal at the entry point, or None if not requested.
        normal_exit: (..., 3) outward normal at the exit point, or None if not requested.
    """

    t_enter: np.ndarray
    t_exit: np.ndarray
    hit: np.ndarray
    normal_enter: np.ndarray | None = None
    normal_exit: np.ndarray | None = None


def _safe_inverse(d: np.ndarray) -> np.ndarray:
    """1 / d with zeros replaced by a huge value of the right sign (slab method for parallel rays)."""
    small = np.abs(d) < _TINY
    return np.where(small, np.where(d < 0, -_BIG, _BIG), 1.0 / np.where(small, 1.0, d))


def ray_box_hits(
    origins: np.ndarray, directions: np.ndarray, half_extents: np.ndarray, normals: bool = False
) -> RayHits:
    """Rays against axis-aligned boxes centred at the origin (box frame).

    Args:
        origins: (..., 3) ray origins, metres, box frame.
        directions: (..., 3) ray directions, box frame.
        half_extents: (..., 3) box half sizes, metres.
        normals: also return the outward face normals at entry and exit.
    Returns:
        RayHits with arrays of the broadcast leading shape.
    """
    o = np.asarray(origins, dtype=float)
    inv = _safe_inverse(np.asarray(directions, dtype=float))
    h = np.asarray(half_extents, dtype=float)
    t1 = (-h - o) * inv
    t2 = (h - o) * inv
    near = np.minimum(t1, t2)
    far = np.maximum(t1, t2)
    t_enter = near.max(axis=-1)
    t_exit = far.min(axis=-1)
    hit = (t_enter <= t_exit) & (t_exit >= 0.0)
    if not normals:
        return RayHits(t_enter, t_exit, hit)
    eye = np.eye(3)
    sign = np.where(inv < 0, 1.0, -1.0)  # entering through the face the ray runs against
    i_in = near.argmax(axis=-1)
    i_out = far.argmin(axis=-1)
    n_in = eye[i_in] * np.take_along_axis(sign, i_in[..., None], axis=-1)
    n_out = -eye[i_out] * np.take_along_axis(sign, i_out[..., None], axis=-1)
    return RayHits(t_enter, t_exit, hit, n_in, n_out)


def ray_cylinder_hits(
    origins: np.ndarray, directions: np.ndarray, radius: np.ndarray, half_height: np.ndarray, normals: bool = False
) -> RayHits:
    """Rays against z-axis cylinders centred at the origin (cylinder frame).

    Args:
        origins: (..., 3) ray origins, metres, cylinder frame.
        directions: (..., 3) ray directions, cylinder frame.
        radius: (...) radii, metres.
        half_height: (...) half heights, metres.
        normals: also return outward normals (radial on the side, +/- z on a cap).
    Returns:
        RayHits with arrays of the broadcast leading shape.
    """
    o = np.asarray(origins, dtype=float)
    d = np.asarray(directions, dtype=float)
    r = np.asarray(radius, dtype=float)
    hh = np.asarray(half_height, dtype=float)
    ox, oy, oz = o[..., 0], o[..., 1], o[..., 2]
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    a = dx * dx + dy * dy
    b = ox * dx + oy * dy  # half of the usual b
    c = ox * ox + oy * oy - r * r
    disc = b * b - a * c
    parallel = a < _TINY
    root = np.sqrt(np.maximum(disc, 0.0))
    a_safe = np.where(parallel, 1.0, a)
    side_in = np.where(parallel, np.where(c <= 0.0, -_BIG, _BIG), (-b - root) / a_safe)
    side_out = np.where(parallel, np.where(c <= 0.0, _BIG, -_BIG), (-b + root) / a_safe)
    side_miss = ~parallel & (disc < 0.0)
    side_in = np.where(side_miss, _BIG, side_in)
    side_out = np.where(side_miss, -_BIG, side_out)
    inv_z = _safe_inverse(dz)
    z1 = (-hh - oz) * inv_z
    z2 = (hh - oz) * inv_z
    cap_in = np.minimum(z1, z2)
    cap_out = np.maximum(z1, z2)
    t_enter = np.maximum(side_in, cap_in)
    t_exit = np.minimum(side_out, cap_out)
    hit = (t_enter <= t_exit) & (t_exit >= 0.0)
    if not normals:
        return RayHits(t_enter, t_exit, hit)

    def normal_at(t: np.ndarray, on_side: np.ndarray, cap_sign: np.ndarray) -> np.ndarray:
        p = o + t[..., None] * d
        radial = np.stack([p[..., 0], p[..., 1], np.zeros_like(t)], axis=-1)
        radial /= np.maximum(np.linalg.norm(radial, axis=-1, keepdims=True), _TINY)
        cap = np.stack([np.zeros_like(t), np.zeros_like(t), cap_sign], axis=-1)
        return np.where(on_side[..., None], radial, cap)

    n_in = normal_at(t_enter, side_in >= cap_in, np.where(dz > 0, -1.0, 1.0))
    n_out = normal_at(t_exit, side_out <= cap_out, np.where(dz > 0, 1.0, -1.0))
    return RayHits(t_enter, t_exit, hit, n_in, n_out)


def points_in_box(points: np.ndarray, half_extents: np.ndarray) -> np.ndarray:
    """(...) bool: points (..., 3, box frame) inside or on the box of half sizes (..., 3)."""
    inside = np.abs(np.asarray(points, dtype=float)) <= np.asarray(half_extents, dtype=float)
    return inside[..., 0] & inside[..., 1] & inside[..., 2]


def points_in_cylinder(points: np.ndarray, radius: np.ndarray, half_height: np.ndarray) -> np.ndarray:
    """(...) bool: points (..., 3, cylinder frame) inside or on the z-axis cylinder."""
    p = np.asarray(points, dtype=float)
    radial = p[..., 0] ** 2 + p[..., 1] ** 2 <= np.asarray(radius, dtype=float) ** 2
    return radial & (np.abs(p[..., 2]) <= np.asarray(half_height, dtype=float))


def first_hit_box(origins: np.ndarray, directions: np.ndarray, half_extents: np.ndarray) -> np.ndarray:
    """Distance to the first hit of ray bundles on boxes (the obstruction hot path), component form.

    Args:
        origins: (P, 3) one origin per bundle, box frame, metres.
        directions: (P, 3, R) R unit directions per bundle, box frame (components along axis 1).
        half_extents: (P, 3) box half sizes, metres.
    Returns:
        (P, R) distance along the ray to the entry point in metres (negative from inside), inf
        where the ray misses. Degenerate grazing rays (in a face plane, parallel to it) count as misses.
    """
    lo = -half_extents - origins  # (P, 3): slab bounds relative to the origin
    hi = half_extents - origins
    t_enter = t_exit = None
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(3):
            inv = 1.0 / directions[:, i, :]
            t1 = lo[:, i : i + 1] * inv
            t2 = np.multiply(hi[:, i : i + 1], inv, out=inv)
            near = np.minimum(t1, t2)
            far = np.maximum(t1, t2, out=t1)
            if t_enter is None:
                t_enter, t_exit = near, far
            else:
                np.maximum(t_enter, near, out=t_enter)
                np.minimum(t_exit, far, out=t_exit)
    hit = (t_enter <= t_exit) & (t_exit >= 0.0)
    return np.where(hit, t_enter, np.inf)


def first_hit_cylinder(
    origins: np.ndarray, directions: np.ndarray, radius: np.ndarray, half_height: np.ndarray
) -> np.ndarray:
    """Distance to the first hit of ray bundles on z-axis cylinders, component form.

    The side roots use the cancellation-free pair ``q = -(b + sign(b) sqrt(b^2 - a c))``,
    ``t = q / a`` and ``t = c / q``. Works in the inputs' floating type.

    Args:
        origins: (P, 3) one origin per bundle, cylinder frame, metres.
        directions: (P, 3, R) unit directions, cylinder frame.
        radius, half_height: (P,) cylinder sizes, metres.
    Returns:
        (P, R) distance along the ray to the entry point in metres (negative from inside), inf
        where the ray misses.
    """
    ox, oy, oz = (origins[:, i : i + 1] for i in range(3))
    dx, dy, dz = directions[:, 0, :], directions[:, 1, :], directions[:, 2, :]
    c = ox * ox + oy * oy - (radius * radius)[:, None]  # (P, 1)
    a = dx * dx
    a += dy * dy
    b = ox * dx
    b += oy * dy
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        q = b * b
        q -= a * c
        np.sqrt(q, out=q)  # NaN where the line misses the infinite cylinder
        np.copysign(q, b, out=q)
        q += b
        np.negative(q, out=q)
        t1 = q / a
        t2 = np.divide(c, q, out=q)
        side_in = np.minimum(t1, t2)
        side_out = np.maximum(t1, t2, out=t1)
        parallel = a <= _TINY
        if parallel.any():  # along the axis: inside the radius -> unbounded, else a miss
            inside = np.broadcast_to(c <= 0.0, parallel.shape)[parallel]
            side_in[parallel] = np.where(inside, -np.inf, np.nan)
            side_out[parallel] = np.where(inside, np.inf, np.nan)
        inv_z = 1.0 / dz
        z1 = (-half_height[:, None] - oz) * inv_z
        z2 = np.multiply(half_height[:, None] - oz, inv_z, out=inv_z)
    np.maximum(side_in, np.minimum(z1, z2), out=side_in)
    np.minimum(side_out, np.maximum(z1, z2, out=z1), out=side_out)
    hit = (side_in <= side_out) & (side_out >= 0.0)
    return np.where(hit, side_in, np.inf)
