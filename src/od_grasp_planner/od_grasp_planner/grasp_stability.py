"""Grasp hypothesis checks: exact gripper-box overlap tests and the parallel-gripper stability metric.

Overlap tests (all exact, vectorised over hypotheses; touching counts as overlap):
- box vs box: separating-axis theorem over the 15 axes (3 + 3 face normals, 9 edge cross
  products; near-parallel edge pairs are covered by the face axes).
- box vs z-axis cylinder (cylinder frame): the box is clipped to the cap slab ``|z| <= h/2``;
  the clipped polytope's vertices are the box vertices inside the slab and the box-edge /
  cap-plane crossings. Its xy projection Q is convex, and the solids overlap iff
  ``dist(0, Q) <= r``. That distance is ``max_u min_{q in Q} u.q`` over unit u, attained at a
  vertex direction ``q / |q|`` or at the normal of a projected edge; the projected edges run along
  the box axes' xy parts or along the cap-plane traces ``z x n_face``, so the maximum over those 6
  normals (both signs) and the vertex directions is the exact distance.

Stability metric (our design, after Zhao et al. 2021): a grid of ``nx x nz`` parallel segments
joins corresponding points of the two pads (pad plane = the tip frame's x-z plane, segments along
the closing axis y, from finger 2 at ``y = -w/2`` to finger 1 at ``y = +w/2``). Each segment is
intersected with the object: ``d2 = t_enter`` is the gap from pad 2, ``d1 = w - t_exit`` the gap
from pad 1, ``n2, n1`` the outward surface normals there. Closing brings each pad onto its
nearest points: the contact sets are ``S_k = {s : d_k(s) <= min_s d_k + tol}``. With ``y`` the
closing direction,

    B = 1 - |min d1 - min d2| / (min d1 + min d2)        (equal depth: the object is not pushed)
    N = (mean_{S1} |n1.y| + mean_{S2} |n2.y|) / 2        (normals parallel to the segments)
    A = |S1 & S2| / |S1 | S2|                             (opposed contacts: no torque about the pads)
    C = min(1, |S1 & S2| * cell_area / min_contact_area)  (enough opposed contact area)
    quality = B * N * A * C in [0, 1]

and 0 when a pad has no contact or the object sticks out of the space between the pads. A box
face held square scores 1; a cylinder held across its axis about 0.95; a box held across a
diagonal or with skewed faces has disjoint contact sets (A = 0).
"""

from __future__ import annotations

import numpy as np

from od_grasp_planner.ray_casting import ray_box_hits, ray_cylinder_hits

_EPS = 1e-9
_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)  # (8, 3)
# Box edges as vertex index pairs: vertices differing in exactly one sign.
_EDGES = np.array([(i, j) for i in range(8) for j in range(i + 1, 8) if np.sum(_SIGNS[i] != _SIGNS[j]) == 1])


def boxes_overlap(
    centre_a: np.ndarray,
    axes_a: np.ndarray,
    half_a: np.ndarray,
    centre_b: np.ndarray,
    axes_b: np.ndarray,
    half_b: np.ndarray,
) -> np.ndarray:
    """Exact oriented-box overlap (separating axis theorem), vectorised.

    Args:
        centre_a, centre_b: (..., 3) box centres in a common frame, metres.
        axes_a, axes_b: (..., 3, 3) rotations whose columns are the box axes in that frame.
        half_a, half_b: (..., 3) half sizes, metres.
    Returns:
        (...) bool, True when the boxes overlap or touch.
    """
    axes_a = np.asarray(axes_a, dtype=float)
    axes_b = np.asarray(axes_b, dtype=float)
    ha = np.asarray(half_a, dtype=float)
    hb = np.asarray(half_b, dtype=float)
    r = np.einsum("...ki,...kj->...ij", axes_a, axes_b)  # b's axes in a's frame
    t = np.einsum("...ki,...k->...i", axes_a, np.asarray(centre_b, dtype=float) - np.asarray(centre_a, dtype=float))
    abs_r = np.abs(r) + _EPS
    sep = np.any(np.abs(t) > ha + np.einsum("...ij,...j->...i", abs_r, hb), axis=-1)
    t_b = np.einsum("...ji,...j->...i", r, t)
    sep |= np.any(np.abs(t_b) > hb + np.einsum("...ji,...j->...i", abs_r, ha), axis=-1)
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            ra = ha[..., i1] * abs_r[..., i2, j] + ha[..., i2] * abs_r[..., i1, j]
            rb = hb[..., j1] * abs_r[..., i, j2] + hb[..., j2] * abs_r[..., i, j1]
            dist = np.abs(t[..., i2] * r[..., i1, j] - t[..., i1] * r[..., i2, j])
            sep |= dist > ra + rb
    return ~sep


def box_overlaps_cylinder(
    centre: np.ndarray, axes: np.ndarray, half: np.ndarray, radius: float, half_height: float
) -> np.ndarray:
    """Exact overlap of oriented boxes with one z-axis cylinder at the origin (cylinder frame).

    Args:
        centre: (N, 3) box centres, metres, cylinder frame.
        axes: (N, 3, 3) box rotations (columns = box axes).
        half: (N, 3) box half sizes, metres.
        radius, half_height: the cylinder, metres.
    Returns:
        (N,) bool, True when box and cylinder overlap or touch.
    """
    centre = np.asarray(centre, dtype=float)
    axes = np.asarray(axes, dtype=float)
    half = np.asarray(half, dtype=float)
    verts = centre[:, None, :] + np.einsum("nij,nvj->nvi", axes, _SIGNS * half[:, None, :])  # (N, 8, 3)
    in_slab = np.abs(verts[..., 2]) <= half_height
    p0, p1 = verts[:, _EDGES[:, 0]], verts[:, _EDGES[:, 1]]  # (N, 12, 3)
    crossings, crossing_ok = [], []
    for plane in (-half_height, half_height):
        dz = p1[..., 2] - p0[..., 2]
        s = (plane - p0[..., 2]) / np.where(np.abs(dz) < _EPS, 1.0, dz)
        crossing_ok.append((np.abs(dz) >= _EPS) & (s >= 0.0) & (s <= 1.0))
        crossings.append(p0 + s[..., None] * (p1 - p0))
    points = np.concatenate([verts] + crossings, axis=1)[..., :2]  # (N, 32, 2)
    valid = np.concatenate([in_slab] + crossing_ok, axis=1)  # (N, 32)
    norms = np.linalg.norm(points, axis=-1)
    point_inside = np.any(valid & (norms <= radius), axis=1)
    vertex_dirs = points / np.maximum(norms, _EPS)[..., None]
    axes_xy = np.swapaxes(axes[:, :2, :], 1, 2)  # (N, 3, 2): xy of each box axis (= face normal)
    perp = np.stack([-axes_xy[..., 1], axes_xy[..., 0]], axis=-1)
    edge_dirs = np.concatenate([axes_xy, perp], axis=1)
    edge_dirs = edge_dirs / np.maximum(np.linalg.norm(edge_dirs, axis=-1, keepdims=True), _EPS)
    dirs = np.concatenate([vertex_dirs, edge_dirs, -edge_dirs], axis=1)  # (N, 44, 2)
    proj = np.einsum("nuk,nqk->nuq", dirs, points)
    proj = np.where(valid[:, None, :], proj, np.inf)
    dist = np.max(np.min(proj, axis=2), axis=1)
    any_valid = np.any(valid, axis=1)
    return any_valid & (point_inside | (dist <= radius))


def gripper_overlaps_object(
    shape: str, half_extents: np.ndarray, box_centres: np.ndarray, box_axes: np.ndarray, box_halves: np.ndarray
) -> np.ndarray:
    """(N,) bool: gripper boxes (object frame) overlapping a box or cylinder object at the origin."""
    half_extents = np.asarray(half_extents, dtype=float)
    if shape == "box":
        n = len(box_centres)
        eye = np.broadcast_to(np.eye(3), (n, 3, 3))
        halves = np.broadcast_to(half_extents, (n, 3))
        return boxes_overlap(np.zeros((n, 3)), eye, halves, box_centres, box_axes, box_halves)
    if shape == "cylinder":
        return box_overlaps_cylinder(box_centres, box_axes, box_halves, float(half_extents[0]), float(half_extents[2]))
    raise ValueError(f"unsupported shape {shape!r}; expected 'box' or 'cylinder'")


def grasp_quality(
    shape: str,
    half_extents: np.ndarray,
    object_from_grasp: np.ndarray,
    opening_m: np.ndarray,
    pad_half_length_m: float,
    pad_half_width_m: float,
    pad_samples: tuple[int, int] = (15, 7),
    contact_tolerance_m: float = 0.002,
    min_contact_area_m2: float = 1.5e-4,
) -> np.ndarray:
    """Stability metric (module docstring) for K grasp hypotheses on one object.

    Args:
        shape, half_extents: the object primitive (object frame; cylinder: r, r, h/2).
        object_from_grasp: (K, 4, 4) tip frames (x approach, y closing) in the object frame.
        opening_m: (K,) distance between the pads, metres.
        pad_half_length_m: pad half size along the approach (tip x), metres.
        pad_half_width_m: pad half size along tip z, metres.
        pad_samples: segments per pad along x and z.
        contact_tolerance_m: compliance defining the contact sets, metres.
        min_contact_area_m2: opposed contact area giving C = 1, square metres.
    Returns:
        (K,) quality in [0, 1].
    """
    t = np.asarray(object_from_grasp, dtype=float)
    w = np.asarray(opening_m, dtype=float)
    nx, nz = pad_samples
    gx, gz = np.meshgrid(np.linspace(-pad_half_length_m, pad_half_length_m, nx),
                         np.linspace(-pad_half_width_m, pad_half_width_m, nz), indexing="ij")
    pad = np.stack([gx.ravel(), np.zeros(nx * nz), gz.ravel()], axis=-1)  # (S, 3) tip frame, y = 0
    start = pad[None, :, :] - 0.5 * w[:, None, None] * np.array([0.0, 1.0, 0.0])  # finger 2 pad
    origins = np.einsum("kij,ksj->ksi", t[:, :3, :3], start) + t[:, None, :3, 3]
    y_axis = t[:, :3, 1]
    directions = np.broadcast_to(y_axis[:, None, :], origins.shape)
    h = np.asarray(half_extents, dtype=float)
    if shape == "box":
        hits = ray_box_hits(origins, directions, h, normals=True)
    elif shape == "cylinder":
        hits = ray_cylinder_hits(origins, directions, h[0], h[2], normals=True)
    else:
        raise ValueError(f"unsupported shape {shape!r}; expected 'box' or 'cylinder'")
    hit = hits.hit & (hits.t_enter >= 0.0) & (hits.t_exit <= w[:, None])
    poking_out = np.any(hits.hit & ((hits.t_enter < 0.0) | (hits.t_exit > w[:, None])), axis=1)
    d2 = np.where(hit, hits.t_enter, np.inf)
    d1 = np.where(hit, w[:, None] - hits.t_exit, np.inf)
    m1, m2 = d1.min(axis=1), d2.min(axis=1)
    ok = np.isfinite(m1) & np.isfinite(m2) & ~poking_out
    m1f, m2f = np.where(ok, m1, 0.0), np.where(ok, m2, 0.0)
    s1 = hit & (d1 <= m1f[:, None] + contact_tolerance_m)
    s2 = hit & (d2 <= m2f[:, None] + contact_tolerance_m)
    balance = 1.0 - np.abs(m1f - m2f) / np.maximum(m1f + m2f, _EPS)
    balance = np.where(m1f + m2f <= _EPS, 1.0, balance)
    cos1 = np.abs(np.einsum("ksi,ki->ks", hits.normal_exit, y_axis))
    cos2 = np.abs(np.einsum("ksi,ki->ks", hits.normal_enter, y_axis))
    n1 = np.maximum(s1.sum(axis=1), 1)
    n2 = np.maximum(s2.sum(axis=1), 1)
    normal_term = 0.5 * ((cos1 * s1).sum(axis=1) / n1 + (cos2 * s2).sum(axis=1) / n2)
    common = (s1 & s2).sum(axis=1)
    union = np.maximum((s1 | s2).sum(axis=1), 1)
    opposed = common / union
    cell_area = (2 * pad_half_length_m) * (2 * pad_half_width_m) / (nx * nz)
    area_term = np.minimum(1.0, common * cell_area / min_contact_area_m2)
    quality = balance * normal_term * opposed * area_term
    return np.where(ok, np.clip(quality, 0.0, 1.0), 0.0)
