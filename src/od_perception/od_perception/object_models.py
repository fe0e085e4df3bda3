"""Model clouds and analytic surface distances of the catalogue's primitive objects.

Each catalogue object (cylinder: radius r, height h, axis = object z; box: half extents e) is
sampled once on its surface at a spacing of about ``spacing_m`` metres, with outward unit normals,
in the object frame (origin = primitive centre). The unsigned distance of a point p (object frame,
metres) to the surface is exact:

- cylinder: with rho = |p_xy|, d_r = rho - r, d_z = |p_z| - h/2: outside, sqrt(max(d_r,0)^2 + max(d_z,0)^2);
  inside, min(-d_r, -d_z);
- box: with q = |p| - e: outside, |max(q, 0)|; inside, -max(q).

``visible_samples`` keeps the samples whose normal faces a viewpoint (n . (c - p) > 0); both
primitives are convex, so that is the self-unoccluded surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from od_grasp_planner.object_catalogue import Catalogue, ObjectModel


@dataclass(frozen=True)
class ModelCloud:
    """Surface samples of one catalogue object.

    Attributes:
        model: the catalogue entry.
        points: (M, 3) surface points, object frame, metres.
        normals: (M, 3) outward unit normals, object frame.
        spacing_m: approximate sample spacing, metres.
    """

    model: ObjectModel
    points: np.ndarray
    normals: np.ndarray
    spacing_m: float

    def distance(self, points_object: np.ndarray) -> np.ndarray:
        """(N,) unsigned distance in metres of (N, 3) object-frame points to the model surface."""
        return np.abs(signed_distance(self.model, points_object))

    def visible_samples(
        self, world_from_object: np.ndarray, viewpoint: np.ndarray, stride: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        """World-frame samples (K, 3) and normals (K, 3) facing ``viewpoint`` ((3,) world, metres;
        or (V, 3) viewpoints: the samples facing any of them); ``stride`` > 1 takes every stride-th
        sample only."""
        rot, t = world_from_object[:3, :3], world_from_object[:3, 3]
        pts = self.points[::stride] @ rot.T + t
        nrm = self.normals[::stride] @ rot.T
        viewpoint = np.asarray(viewpoint, dtype=float)
        if viewpoint.ndim == 1:
            facing = np.einsum("ij,ij->i", nrm, viewpoint - pts) > 0.0
        else:
            facing = np.any([np.einsum("ij,ij->i", nrm, v - pts) > 0.0 for v in viewpoint], axis=0)
        return pts[facing], nrm[facing]


def signed_distance(model: ObjectModel, points_object: np.ndarray) -> np.ndarray:
    """(N,) signed distance (metres, negative inside) of (N, 3) object-frame points to the primitive."""
    p = np.asarray(points_object, dtype=float).reshape(-1, 3)
    if model.shape == "cylinder":
        d = (np.hypot(p[:, 0], p[:, 1]) - model.radius, np.abs(p[:, 2]) - model.height / 2.0)
    else:
        half = model.half_extents
        d = tuple(np.abs(p[:, i]) - half[i] for i in range(3))
    # Column by column (as np.linalg.norm and np.max sum and compare them, without the stacking).
    positive = [np.maximum(c, 0.0) for c in d]
    squares = positive[0] * positive[0]
    for c in positive[1:]:
        squares += c * c
    largest = d[0]
    for c in d[1:]:
        largest = np.maximum(largest, c)
    return np.sqrt(squares) + np.minimum(largest, 0.0)


def _grid(length: float, spacing: float) -> np.ndarray:
    n = max(int(np.ceil(length / spacing)), 1)
    return (np.arange(n) + 0.5) / n * length - length / 2.0


def _sample_box(half: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    pts, nrm = [], []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        gu, gv = np.meshgrid(_grid(2 * half[u], spacing), _grid(2 * half[v], spacing), indexing="ij")
        for sign in (-1.0, 1.0):
            face = np.zeros((gu.size, 3))
            face[:, u], face[:, v], face[:, axis] = gu.ravel(), gv.ravel(), sign * half[axis]
            n = np.zeros_like(face)
            n[:, axis] = sign
            pts.append(face)
            nrm.append(n)
    return np.concatenate(pts), np.concatenate(nrm)


def _sample_cylinder(radius: float, height: float, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    n_around = max(int(np.ceil(2 * np.pi * radius / spacing)), 8)
    phi = (np.arange(n_around) + 0.5) / n_around * 2 * np.pi
    zz = _grid(height, spacing)
    pp, zg = np.meshgrid(phi, zz, indexing="ij")
    side = np.stack([radius * np.cos(pp.ravel()), radius * np.sin(pp.ravel()), zg.ravel()], axis=1)
    side_n = np.stack([np.cos(pp.ravel()), np.sin(pp.ravel()), np.zeros(pp.size)], axis=1)
    # Caps: concentric rings at the same spacing.
    rings = [np.zeros((1, 2))]
    for k in range(1, int(np.floor(radius / spacing)) + 1):
        rho = min(k * spacing, radius - 0.25 * spacing)
        m = max(int(np.ceil(2 * np.pi * rho / spacing)), 6)
        a = (np.arange(m) + 0.5 * (k % 2)) / m * 2 * np.pi
        rings.append(np.stack([rho * np.cos(a), rho * np.sin(a)], axis=1))
    disc = np.concatenate(rings)
    caps, caps_n = [], []
    for sign in (-1.0, 1.0):
        caps.append(np.column_stack([disc, np.full(len(disc), sign * height / 2.0)]))
        caps_n.append(np.tile([0.0, 0.0, sign], (len(disc), 1)))
    return np.concatenate([side, *caps]), np.concatenate([side_n, *caps_n])


def sample_model(model: ObjectModel, spacing_m: float = 0.004) -> ModelCloud:
    """Surface samples of ``model`` at about ``spacing_m`` metres (ValueError if not positive)."""
    if not spacing_m > 0:
        raise ValueError(f"sample spacing must be positive, got {spacing_m!r} m")
    if model.shape == "cylinder":
        pts, nrm = _sample_cylinder(model.radius, model.height, spacing_m)
    else:
        pts, nrm = _sample_box(np.asarray(model.half_extents), spacing_m)
    return ModelCloud(model, pts, nrm, float(spacing_m))


_CACHE: dict[tuple, dict[str, ModelCloud]] = {}


def model_clouds(catalogue: Catalogue, spacing_m: float = 0.004) -> dict[str, ModelCloud]:
    """ModelCloud per catalogue name, cached per (catalogue contents, spacing)."""
    key = (tuple(sorted((m.name, m.shape, m.half_extents) for m in catalogue)), float(spacing_m))
    if key not in _CACHE:
        _CACHE[key] = {m.name: sample_model(m, spacing_m) for m in catalogue}
    return _CACHE[key]
