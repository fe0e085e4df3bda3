"""Point-cloud preprocessing: workspace crop, voxel downsampling, table plane, normals, segments.

All points are (N, 3) float64 arrays in the world frame, metres.

- Crop: keep x in [x_min, x_max], |y| <= y_half, z in [z_min, z_max].
- Voxel downsampling (open3d): one point (the mean) per occupied cube of ``voxel_m``.
- Table: RANSAC plane n . p + d = 0 (open3d segment_plane) over the points below
  ``table_search_height_m``; accepted when |n_z| >= cos(max_tilt) and it has enough inliers.
  Points higher than ``table_margin_m`` above the plane are kept as object points.
- Normals and surface variation from the k nearest neighbours: the covariance C of the
  neighbourhood has eigenvalues l0 <= l1 <= l2; the normal is the eigenvector of l0, oriented
  towards the viewpoint, and the surface variation is l0 / (l0 + l1 + l2) (0 on a plane, 1/3 at most).
- Smooth segments (region growing as connected components): neighbours closer than ``radius``
  whose normals differ by less than ``max_angle`` are joined; points whose surface variation
  exceeds ``max_variation`` (edges, creases between touching objects) join nothing (label -1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class Workspace:
    """Axis-aligned crop box, world frame, metres."""

    x_min: float = 0.40
    x_max: float = 0.90
    y_half: float = 0.25
    z_min: float = -0.01
    z_max: float = 0.50


@dataclass(frozen=True)
class TablePlane:
    """Plane n . p + d = 0 with unit normal n pointing up; ``n_inliers`` points support it."""

    normal: np.ndarray
    offset: float
    n_inliers: int

    def height(self, points: np.ndarray) -> np.ndarray:
        """(N,) signed height of (N, 3) points above the plane, metres."""
        return points @ self.normal + self.offset

    def inlier_rms(self, points: np.ndarray, distance_m: float) -> float:
        """RMS distance (metres) to the plane of the ``points`` within ``distance_m`` of it (0 if none):
        the sensor's noise on a flat surface, after whatever averaging ``points`` went through."""
        h = self.height(points)
        h = h[np.abs(h) <= distance_m]
        return float(np.sqrt(np.mean(h * h))) if len(h) else 0.0


def as_points(points: object, drop_non_finite: bool = True) -> np.ndarray:
    """(N, 3) float64 ``points`` (non-finite rows dropped unless told not to); ValueError for another shape."""
    arr = np.asarray(points, dtype=float)
    if arr.size == 0:
        return np.zeros((0, 3))
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"points must be an (N, 3) array, got shape {arr.shape}")
    return arr[np.all(np.isfinite(arr), axis=1)] if drop_non_finite else arr


def crop_to_workspace(points: np.ndarray, workspace: Workspace) -> np.ndarray:
    """The points inside ``workspace`` (rows with NaN or inf fail every comparison and are dropped)."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    keep = (x >= workspace.x_min) & (x <= workspace.x_max) & (np.abs(y) <= workspace.y_half)
    return points[keep & (z >= workspace.z_min) & (z <= workspace.z_max)]


def voxel_downsample(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """Mean point per occupied voxel of edge ``voxel_m`` metres (open3d)."""
    if len(points) == 0 or voxel_m <= 0:
        return points
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    return np.asarray(cloud.voxel_down_sample(voxel_m).points)


def fit_table_plane(
    points: np.ndarray,
    nominal_top_z: float,
    search_height_m: float,
    distance_m: float,
    min_inliers: int,
    max_tilt_deg: float,
    iterations: int = 200,
) -> TablePlane | None:
    """RANSAC table plane among points within ``search_height_m`` of ``nominal_top_z``, or None.

    open3d's RANSAC draws from its global generator: seed it (o3d.utility.random.seed) first.
    """
    near = points[np.abs(points[:, 2] - nominal_top_z) <= search_height_m]
    if len(near) < max(min_inliers, 3):
        return None
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(near))
    model, inliers = cloud.segment_plane(distance_m, 3, iterations)
    normal = np.asarray(model[:3], dtype=float)
    scale = np.linalg.norm(normal)
    if scale == 0 or len(inliers) < min_inliers:
        return None
    normal, offset = normal / scale, float(model[3]) / scale
    if normal[2] < 0:
        normal, offset = -normal, -offset
    if normal[2] < np.cos(np.radians(max_tilt_deg)):
        return None
    return TablePlane(normal, offset, len(inliers))


def nearest_neighbours(points: np.ndarray, k: int, threads: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Distances and indices (N, min(k, N)) of each point's k nearest points (itself first), the
    queries on ``threads`` threads (each point's answer is the same for any number)."""
    return cKDTree(points).query(points, k=min(k, len(points)), workers=max(int(threads), 1))


def estimate_normals(
    points: np.ndarray, viewpoint: np.ndarray, k: int, neighbours: tuple[np.ndarray, np.ndarray] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Normals (N, 3) oriented towards ``viewpoint`` and surface variation (N,) from k neighbours
    (``neighbours``: a nearest_neighbours result with at least k columns, to share one search)."""
    n = len(points)
    if n < 3:
        return np.tile([0.0, 0.0, 1.0], (n, 1)), np.zeros(n)
    idx = (neighbours if neighbours is not None else nearest_neighbours(points, k))[1][:, :k]
    nbr = points[idx]
    centred = nbr - nbr.mean(axis=1, keepdims=True)
    cov = np.matmul(np.transpose(centred, (0, 2, 1)), centred) / idx.shape[1]
    evals, evecs = np.linalg.eigh(cov)
    normals = evecs[:, :, 0]
    flip = np.einsum("ij,ij->i", normals, np.asarray(viewpoint, dtype=float) - points) < 0
    normals[flip] *= -1.0
    variation = evals[:, 0] / np.maximum(evals.sum(axis=1), 1e-18)
    return normals, variation


def cluster_points(points: np.ndarray, eps_m: float, min_points: int) -> np.ndarray:
    """(N,) DBSCAN labels (open3d; -1 = noise)."""
    if len(points) == 0:
        return np.zeros(0, dtype=int)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    return np.asarray(cloud.cluster_dbscan(eps_m, min_points, print_progress=False), dtype=int)


def smooth_segments(
    points: np.ndarray,
    normals: np.ndarray,
    variation: np.ndarray,
    radius_m: float,
    max_angle_deg: float,
    max_variation: float,
    k: int = 8,
    min_size: int = 1,
    neighbours: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """(N,) segment labels 0.. (largest first) of smooth connected surface patches; -1 = none.

    ``neighbours``: a nearest_neighbours result with at least k + 1 columns (shares one search).
    """
    n = len(points)
    if n < 2:
        return np.full(n, -1, dtype=int)
    dist, idx = neighbours if neighbours is not None else nearest_neighbours(points, k + 1)
    dist, idx = dist[:, :k + 1], idx[:, :k + 1]
    rows = np.repeat(np.arange(n), idx.shape[1])
    cols = idx.ravel()
    ok = (dist.ravel() <= radius_m) & (cols != rows)
    rows, cols = rows[ok], cols[ok]
    smooth = variation <= max_variation
    cos_ok = np.einsum("ij,ij->i", normals[rows], normals[cols]) >= np.cos(np.radians(max_angle_deg))
    keep = cos_ok & smooth[rows] & smooth[cols]
    graph = coo_matrix((np.ones(int(keep.sum())), (rows[keep], cols[keep])), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    comp = np.where(smooth, comp, -1)
    ids, counts = np.unique(comp[comp >= 0], return_counts=True)
    order = np.argsort(-counts, kind="stable")
    kept = ids[order][counts[order] >= min_size]
    mapping = np.full(int(comp.max()) + 2, -1, dtype=int)
    mapping[kept] = np.arange(len(kept))
    return mapping[comp]  # comp == -1 maps to the last entry, which stays -1
