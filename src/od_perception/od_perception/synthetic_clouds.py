"""Synthetic depth clouds of primitive scenes, ray cast with open3d's RaycastingScene (no GPU).

A pinhole camera at ``eye`` (world frame, metres) looks at ``target``; pixel (u, v) of a
``width_px`` x ``height_px`` image with vertical field of view ``vfov_deg`` has the ray
d = normalise(x_c (u + 0.5 - w/2) / f + y_c (v + 0.5 - h/2) / f + z_c), f = (h / 2) / tan(vfov / 2),
where z_c is the viewing direction, x_c = normalise(z_c x up) and y_c = z_c x x_c. A hit at ray
parameter t (metres) becomes eye + (t + n) d with depth noise n ~ N(0, noise_std_m^2), seeded.
Hits beyond [min_range_m, max_range_m] are dropped. The table is the 0.40 x 0.40 x 0.02 m box of
the shared scene definition (top at z = 0.02 m). Every point carries the label of what it hit:
the index of the scene object, ``TABLE_LABEL`` or ``extra_label(k)`` for extra (unknown) meshes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import open3d as o3d

from od_grasp_planner.object_catalogue import Catalogue, ObjectModel
from od_grasp_planner.scene_files import TABLE_CENTRE_XY, TABLE_SIZE_XY, TABLE_TOP_Z, Scene, SceneObject
from od_grasp_planner.transforms import make_transform, matrix_to_pose, rotation_about_axis

TABLE_THICKNESS_M = 0.02
TABLE_LABEL = -1


def extra_label(k: int) -> int:
    """Label of the points on the k-th extra mesh."""
    return -2 - k


@dataclass(frozen=True)
class CameraSpec:
    """A pinhole depth camera (Kinect v1-like; defaults = the simulator's camera). Metres, world frame."""

    eye_m: tuple[float, float, float] = (0.25, 0.0, 0.85)
    target_m: tuple[float, float, float] = (0.65, 0.0, 0.05)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    width_px: int = 640
    height_px: int = 480
    vfov_deg: float = 43.0
    noise_std_m: float = 0.0
    min_range_m: float = 0.3
    max_range_m: float = 4.0


@dataclass
class SyntheticCloud:
    """A rendered cloud: (N, 3) world points, (N,) int labels, and the camera position (3,)."""

    points_world: np.ndarray
    labels: np.ndarray
    camera_position: np.ndarray
    n_objects: int = 0
    extra_names: list[str] = field(default_factory=list)

    def visible_point_counts(self) -> np.ndarray:
        """(n_objects,) number of points on each scene object."""
        lab = self.labels[(self.labels >= 0) & (self.labels < self.n_objects)]
        return np.bincount(lab, minlength=self.n_objects)


def camera_rays(camera: CameraSpec) -> np.ndarray:
    """(H * W, 6) rays (origin, unit direction) of ``camera``, world frame."""
    eye = np.asarray(camera.eye_m, dtype=float)
    zc = np.asarray(camera.target_m, dtype=float) - eye
    zc /= np.linalg.norm(zc)
    xc = np.cross(zc, np.asarray(camera.up, dtype=float))
    if np.linalg.norm(xc) < 1e-9:
        raise ValueError("camera 'up' must not be parallel to the viewing direction")
    xc /= np.linalg.norm(xc)
    yc = np.cross(zc, xc)
    f = (camera.height_px / 2.0) / np.tan(np.radians(camera.vfov_deg) / 2.0)
    u = (np.arange(camera.width_px) + 0.5 - camera.width_px / 2.0) / f
    v = (np.arange(camera.height_px) + 0.5 - camera.height_px / 2.0) / f
    uu, vv = np.meshgrid(u, v)
    d = uu.reshape(-1, 1) * xc + vv.reshape(-1, 1) * yc + zc
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.hstack([np.broadcast_to(eye, d.shape), d]).astype(np.float32)


def primitive_mesh(model: ObjectModel, resolution: int = 96) -> o3d.geometry.TriangleMesh:
    """Triangle mesh of ``model`` in its object frame (centre at the origin, cylinder axis z)."""
    if model.shape == "cylinder":
        return o3d.geometry.TriangleMesh.create_cylinder(model.radius, model.height, resolution=resolution, split=1)
    return box_mesh(np.zeros(3), np.asarray(model.half_extents))


def box_mesh(
    centre: np.ndarray, half_extents: np.ndarray, rotation: np.ndarray | None = None
) -> o3d.geometry.TriangleMesh:
    """World-frame box mesh with the given centre, half extents (metres) and rotation."""
    h = np.asarray(half_extents, dtype=float)
    mesh = o3d.geometry.TriangleMesh.create_box(*(2 * h))
    mesh.translate(-h)
    mesh.transform(make_transform(rotation, np.asarray(centre, dtype=float)))
    return mesh


def sphere_mesh(centre: np.ndarray, radius: float) -> o3d.geometry.TriangleMesh:
    """World-frame sphere mesh (metres)."""
    mesh = o3d.geometry.TriangleMesh.create_sphere(radius, resolution=40)
    mesh.translate(np.asarray(centre, dtype=float))
    return mesh


def table_mesh() -> o3d.geometry.TriangleMesh:
    """The table box, world frame (top surface at TABLE_TOP_Z)."""
    centre = np.array([*TABLE_CENTRE_XY, TABLE_TOP_Z - TABLE_THICKNESS_M / 2.0])
    return box_mesh(centre, np.array([TABLE_SIZE_XY[0] / 2, TABLE_SIZE_XY[1] / 2, TABLE_THICKNESS_M / 2]))


def render_scene(
    scene: Scene,
    catalogue: Catalogue,
    camera: CameraSpec | None = None,
    extra_meshes: Sequence[o3d.geometry.TriangleMesh] = (),
    include_table: bool = True,
    seed: int = 0,
) -> SyntheticCloud:
    """Ray cast ``scene`` (plus optional world-frame ``extra_meshes``) from ``camera``.

    Returns:
        SyntheticCloud with (N, 3) float64 world points (metres) and (N,) labels.
    """
    camera = camera or CameraSpec()
    rc = o3d.t.geometry.RaycastingScene()
    label_of_geometry: dict[int, int] = {}
    for i, obj in enumerate(scene.objects):
        mesh = primitive_mesh(catalogue.get(obj.name))
        mesh.transform(obj.world_from_object)
        label_of_geometry[rc.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))] = i
    for k, mesh in enumerate(extra_meshes):
        label_of_geometry[rc.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))] = extra_label(k)
    if include_table:
        label_of_geometry[rc.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(table_mesh()))] = TABLE_LABEL
    rays = camera_rays(camera)
    ans = rc.cast_rays(o3d.core.Tensor(rays))
    t_hit = ans["t_hit"].numpy().astype(float)
    geometry = ans["geometry_ids"].numpy().astype(np.int64)
    keep = np.isfinite(t_hit) & (t_hit >= camera.min_range_m) & (t_hit <= camera.max_range_m)
    t_hit, geometry, rays = t_hit[keep], geometry[keep], rays[keep].astype(float)
    if camera.noise_std_m > 0:
        t_hit = t_hit + np.random.default_rng(seed).normal(0.0, camera.noise_std_m, t_hit.shape)
    points = rays[:, :3] + t_hit[:, None] * rays[:, 3:]
    lookup = np.vectorize(label_of_geometry.get, otypes=[np.int64])
    labels = lookup(geometry) if len(geometry) else np.zeros(0, dtype=np.int64)
    return SyntheticCloud(points, labels, np.asarray(camera.eye_m, dtype=float), len(scene.objects))


def _resting_pose(model: ObjectModel, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """A stable resting rotation on the table and the centre height above the table top."""
    yaw = rotation_about_axis(np.array([0.0, 0.0, 1.0]), rng.uniform(-np.pi, np.pi))
    if model.shape == "cylinder":
        if rng.random() < 0.5:
            return yaw, model.height / 2.0
        return yaw @ rotation_about_axis(np.array([1.0, 0.0, 0.0]), np.pi / 2), model.radius
    down_axis = int(rng.integers(3))
    # tilt maps object axis `down_axis` onto the world vertical.
    tilt = [rotation_about_axis(np.array([0.0, 1.0, 0.0]), np.pi / 2),
            rotation_about_axis(np.array([1.0, 0.0, 0.0]), np.pi / 2), np.eye(3)][down_axis]
    return yaw @ tilt, model.half_extents[down_axis]


def random_table_scene(
    catalogue: Catalogue, n_objects: int, rng: np.random.Generator, spread_m: float = 0.12, gap_m: float = 0.004
) -> Scene:
    """Up to ``n_objects`` distinct catalogue objects resting on the table without overlap.

    Centres are drawn uniformly within +/- ``spread_m`` of the table centre; footprints (bounding
    circles in xy) are kept at least ``gap_m`` apart by rejection sampling.
    """
    if not 0 <= n_objects <= len(catalogue):
        raise ValueError(f"n_objects must be within 0..{len(catalogue)}, got {n_objects}")
    names = [str(n) for n in rng.permutation(catalogue.names)[:n_objects]]
    placed: list[tuple[np.ndarray, float]] = []
    objects = []
    for name in names:
        model = catalogue.get(name)
        for _ in range(500):
            rot, height = _resting_pose(model, rng)
            footprint = float(np.hypot(*(np.abs(rot[:2]) @ np.asarray(model.half_extents))))
            xy = np.array(TABLE_CENTRE_XY) + rng.uniform(-spread_m, spread_m, 2)
            if all(np.linalg.norm(xy - c) > footprint + r + gap_m for c, r in placed):
                placed.append((xy, footprint))
                pose = make_transform(rot, np.array([xy[0], xy[1], TABLE_TOP_Z + height]))
                objects.append(SceneObject(name, matrix_to_pose(pose)))
                break
    return Scene(objects)
