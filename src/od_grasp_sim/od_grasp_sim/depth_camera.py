"""Kinect-v1-like depth camera rendered by pybullet's TinyRenderer: depth image and world point cloud.

Pinhole model in the optical frame ``camera_optical`` (x right, y down, z forward along the view):
a pixel (u, v) (column, row; pixel centres at integer indices) with metric depth z back-projects to
x = (u - cx) z / fx, y = (v - cy) z / fy, with fx = fy = (H / 2) / tan(fov_v / 2), cx = W / 2,
cy = H / 2 - 1: TinyRenderer samples each pixel at its integer screen corner, not its centre, and
stores rows bottom-up, so the optical axis meets the image at (W / 2, H / 2 - 1) rather than at
((W - 1) / 2, (H - 1) / 2) (measured: with the centre convention perceived objects sat 0.7 mm off
in both image directions, half a pixel at 0.75 m; with this one 0.0 mm across and 0.2 mm along
the image rows). pybullet's depth buffer d in [0, 1] becomes metric depth
z = far near / (far - (far - near) d) (near, far in metres). Pixels beyond ``max_range_m``, nearer
than ``min_range_m`` or showing background are invalid (0 in the depth image, no point).

``model``: ``kinect_v1`` (default) applies the Kinect v1 error model of depth_noise (projector
shadows, grazing-angle and edge dropouts, flying pixels, axial noise growing with range, 1/8-pixel
disparity quantisation, lateral noise) with the camera's seeded generator, so a camera built with
the same seed gives the same sequence of frames; ``ideal`` returns the rendered depth as it is.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from od_grasp_sim.depth_noise import CAMERA_MODELS, KinectV1Params, apply_kinect_v1


@dataclass(frozen=True)
class CameraParams:
    """Camera parameters (metres, degrees, pixels). Default: above-front of the table, seeing all of it."""

    width: int = 640
    height: int = 480
    fov_vertical_deg: float = 43.0  # horizontal follows from the aspect ratio (about 55 degrees at 4:3)
    min_range_m: float = 0.5
    max_range_m: float = 4.0
    eye: tuple[float, float, float] = (0.25, 0.0, 0.85)  # world frame
    target: tuple[float, float, float] = (0.65, 0.0, 0.05)  # world frame point on the optical axis
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)  # world direction that appears "up" in the image
    model: str = "kinect_v1"  # one of depth_noise.CAMERA_MODELS: kinect_v1 (noisy) or ideal
    exclude_robot: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        problems = []
        if self.width < 8 or self.height < 8:
            problems.append(f"image must be at least 8 x 8 pixels, got {self.width} x {self.height}")
        if not 1.0 < self.fov_vertical_deg < 170.0:
            problems.append(f"fov_vertical_deg must be in (1, 170), got {self.fov_vertical_deg}")
        if not 0 < self.min_range_m < self.max_range_m:
            problems.append(f"need 0 < min_range_m < max_range_m, got {self.min_range_m}, {self.max_range_m}")
        if np.linalg.norm(np.subtract(self.target, self.eye)) < 1e-6:
            problems.append("eye and target must differ")
        if self.model not in CAMERA_MODELS:
            problems.append(f"model must be one of {', '.join(CAMERA_MODELS)}, got {self.model!r}")
        if problems:
            raise ValueError("invalid camera parameters: " + "; ".join(problems))


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (u = column, v = row)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def matrix(self) -> np.ndarray:
        """3x3 camera matrix K."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])


@dataclass(frozen=True)
class CameraFrame:
    """One capture.

    Attributes:
        points_world: (N, 3) float32 valid points, metres, world frame.
        point_body_ids: (N,) int32 pybullet body id seen at each point.
        depth: (H, W) float32 metric depth along the optical axis, metres, 0 where invalid.
        segmentation: (H, W) int32 body id per pixel as rendered, before the error model (-1 background).
        intrinsics: pinhole intrinsics.
        world_from_camera: 4x4 pose of the optical frame (x right, y down, z forward).
    """

    points_world: np.ndarray
    point_body_ids: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray
    intrinsics: Intrinsics
    world_from_camera: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class RenderedImage:
    """Ideal depth (H, W) metres, validity (H, W) and segmentation (H, W) body ids of one render."""

    depth: np.ndarray
    valid: np.ndarray
    segmentation: np.ndarray


def look_at(eye, target, up) -> np.ndarray:
    """4x4 world_from_camera optical frame (z towards target, x right, y down) at ``eye``."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("camera 'up' must not be parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    t = np.eye(4)
    t[:3, :3] = np.column_stack([x, y, z])
    t[:3, 3] = eye
    return t


class DepthCamera:
    """A simulated depth camera; ``capture(client)`` renders one frame from a pybullet client."""

    def __init__(self, params: CameraParams = CameraParams(), noise: KinectV1Params | None = None):
        self.params = params
        self.noise = noise if noise is not None else KinectV1Params()
        self.rng = np.random.default_rng(params.seed)
        self.world_from_camera = look_at(params.eye, params.target, params.up)
        f = (params.height / 2) / np.tan(np.deg2rad(params.fov_vertical_deg) / 2)
        self.intrinsics = Intrinsics(params.width, params.height, f, f, params.width / 2, params.height / 2 - 1)
        self._view = p.computeViewMatrix(params.eye, params.target, params.up)
        # The GL near plane sits a little before min_range so that range clipping is ours, not the renderer's.
        self._near, self._far = 0.5 * params.min_range_m, params.max_range_m * 1.01
        self._projection = p.computeProjectionMatrixFOV(
            params.fov_vertical_deg, params.width / params.height, self._near, self._far
        )
        u, v = np.meshgrid(np.arange(params.width), np.arange(params.height))
        self._rays = np.stack([(u - self.intrinsics.cx) / f, (v - self.intrinsics.cy) / f], axis=-1)

    @property
    def projector_position_m(self) -> np.ndarray:
        """(3,) world position of the Kinect's IR projector: ``baseline_m`` along the optical +x axis
        (depth_noise; also given for the ideal model, where nothing is shadowed)."""
        return self.world_from_camera[:3, 3] + self.noise.baseline_m * self.world_from_camera[:3, 0]

    def capture_world(self, world) -> CameraFrame:
        """``capture`` of a BulletWorld, leaving out the robot's pixels when ``params.exclude_robot``."""
        robot = getattr(world, "robot", None)
        exclude = (robot.body_id,) if self.params.exclude_robot and robot is not None else ()
        return self.capture(world.client, exclude)

    def capture(self, client: int, exclude_body_ids: tuple[int, ...] = ()) -> CameraFrame:
        """Render depth and segmentation and back-project valid pixels to world points.

        Args:
            client: pybullet physics client id.
            exclude_body_ids: bodies whose pixels are dropped (e.g. the robot; ``capture_world``
                passes it when ``params.exclude_robot``).
        Returns:
            A CameraFrame (see its attributes for shapes, units and frames).
        """
        return self.measure(self.render(client, exclude_body_ids))

    def render(self, client: int, exclude_body_ids: tuple[int, ...] = ()) -> RenderedImage:
        """The ideal depth and segmentation of the world now (the only pybullet call of a capture:
        a caller that locks the simulation can run ``measure`` after releasing it)."""
        prm = self.params
        _, _, _, depth_buffer, seg = p.getCameraImage(
            prm.width,
            prm.height,
            self._view,
            self._projection,
            renderer=p.ER_TINY_RENDERER,
            physicsClientId=client,
        )
        d = np.asarray(depth_buffer, dtype=np.float64).reshape(prm.height, prm.width)
        seg = np.asarray(seg, dtype=np.int32).reshape(prm.height, prm.width)
        z = self._far * self._near / (self._far - (self._far - self._near) * d)
        valid = (seg >= 0) & (z >= prm.min_range_m) & (z <= prm.max_range_m)
        if exclude_body_ids:
            valid &= ~np.isin(seg, np.asarray(exclude_body_ids, dtype=np.int32))
        return RenderedImage(z, valid, seg)

    def measure(self, image: RenderedImage) -> CameraFrame:
        """The camera model's measurement of a rendered image, back-projected to world points."""
        z, valid, seg = image.depth, image.valid, image.segmentation
        seen = seg
        if self.params.model == "kinect_v1":
            measured = apply_kinect_v1(z, valid, self._rays, self.intrinsics.fx, self.noise, self.rng)
            z, valid, seen = measured.depth, measured.valid, seg.reshape(-1)[measured.source_index]
        depth = np.where(valid, z, 0.0).astype(np.float32)
        zv = z[valid]
        points_cam = np.column_stack([self._rays[valid] * zv[:, None], zv])
        r, t = self.world_from_camera[:3, :3], self.world_from_camera[:3, 3]
        points_world = (points_cam @ r.T + t).astype(np.float32)
        return CameraFrame(points_world, seen[valid], depth, seg, self.intrinsics, self.world_from_camera.copy())
