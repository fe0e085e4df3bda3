"""Free-space test of a hypothesised surface against the observed cloud, seen from the camera.

The observed points are binned by viewing direction from the camera centre c (world frame): a
direction d = (p - c) / |p - c| gets tangent-plane coordinates (d . x_c / d . z_c, d . y_c / d . z_c)
in a frame whose z_c is the mean viewing direction, quantised in cells of ``cell_rad`` radians.
Each cell keeps the smallest observed range r_obs (metres). A hypothesised surface point at range
r in an observed cell is

- supported when |r - r_obs| <= tol,
- occluded (no evidence) when r > r_obs + tol: something nearer hides it,
- violating when r < r_obs' - tol, r_obs' the smallest observed range within ``slack_cells``
  cells of its own: the camera saw through the place where it should be, and around it (a real
  sensor's returns at a silhouette wander by about a pixel, lateral noise: a sample one cell past
  a seen edge is no evidence of free space). Otherwise, when r < r_obs - tol, it is occluded.

Points in cells without observations count as unobserved (neither supporting nor violating).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter


@dataclass(frozen=True)
class VisibilityCounts:
    """Counts of hypothesised surface points by free-space class."""

    supported: int
    occluded: int
    violating: int
    unobserved: int


class RangeImage:
    """Minimum observed range per viewing-direction cell (see module docstring)."""

    def __init__(self, points_world: np.ndarray, camera_position: np.ndarray, cell_rad: float, slack_cells: int = 0):
        if not cell_rad > 0:
            raise ValueError(f"range image cell size must be positive, got {cell_rad!r} rad")
        self.camera = np.asarray(camera_position, dtype=float).reshape(3)
        self.cell = float(cell_rad)
        rel = np.asarray(points_world, dtype=float) - self.camera
        z = rel.mean(axis=0) if len(rel) else np.array([0.0, 0.0, -1.0])
        z = z / np.linalg.norm(z) if np.linalg.norm(z) > 0 else np.array([0.0, 0.0, -1.0])
        helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = np.cross(z, helper)
        x /= np.linalg.norm(x)
        self.frame = np.stack([x, np.cross(z, x), z])
        ij, rng, ok = self._cells(points_world)
        ij, rng = ij[ok], rng[ok]
        if len(ij) == 0:
            self.origin = np.zeros(2, dtype=np.int64)
            self.image = np.full((1, 1), np.inf)
            self.near_image = self.image
            return
        self.origin = ij.min(axis=0)
        shape = ij.max(axis=0) - self.origin + 1
        self.image = np.full(int(shape[0] * shape[1]), np.inf)
        flat = (ij[:, 0] - self.origin[0]) * shape[1] + (ij[:, 1] - self.origin[1])
        np.minimum.at(self.image, flat, rng)
        self.image = self.image.reshape(tuple(shape))
        self.near_image = self.image if slack_cells <= 0 else minimum_filter(
            self.image, size=2 * int(slack_cells) + 1, mode="constant", cval=np.inf)

    def _cells(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        local = (np.asarray(points, dtype=float).reshape(-1, 3) - self.camera) @ self.frame.T
        rng = np.sqrt(np.einsum("ij,ij->i", local, local))
        front = local[:, 2] > 1e-6
        scale = 1.0 / (np.where(front, local[:, 2], 1.0) * self.cell)
        ij = np.floor(local[:, :2] * scale[:, None]).astype(np.int64)
        return ij, rng, front

    def _lookup(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each point's range (N,), flat cell index into the images (N,) and whether it has one (N,)."""
        ij, rng, front = self._cells(points)
        k = ij - self.origin
        h, w = self.image.shape
        inside = front & (k[:, 0] >= 0) & (k[:, 1] >= 0) & (k[:, 0] < h) & (k[:, 1] < w)
        return rng, np.where(inside, k[:, 0] * w + k[:, 1], 0), inside

    def observed_range(self, points: np.ndarray, near: bool = False) -> np.ndarray:
        """(N,) smallest observed range in each point's cell (``near``: within the slack cells
        around it; inf where nothing was observed)."""
        _, flat, inside = self._lookup(points)
        return np.where(inside, (self.near_image if near else self.image).ravel()[flat], np.inf)

    def classify(self, points: np.ndarray, tol_m: float) -> np.ndarray:
        """(N,) class per point: 0 supported, 1 occluded, 2 violating, 3 unobserved."""
        r, flat, inside = self._lookup(points)
        r_obs = np.where(inside, self.image.ravel()[flat], np.inf)
        r_near = r_obs if self.near_image is self.image else np.where(inside, self.near_image.ravel()[flat], np.inf)
        cls = np.full(len(r), 3, dtype=np.int8)
        seen = np.isfinite(r_obs)
        cls[seen & (r > r_obs + tol_m)] = 1
        cls[seen & (r < r_obs - tol_m)] = 1
        cls[seen & (r < r_near - tol_m)] = 2
        cls[seen & (np.abs(r - r_obs) <= tol_m)] = 0
        return cls

    def count(self, points: np.ndarray, tol_m: float) -> VisibilityCounts:
        """VisibilityCounts of ``points`` (world frame, metres)."""
        c = np.bincount(self.classify(points, tol_m), minlength=4)
        return VisibilityCounts(int(c[0]), int(c[1]), int(c[2]), int(c[3]))
