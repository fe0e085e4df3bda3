"""Several depth views of one table fused into one world-frame cloud (no ROS).

A view is a cloud (N, 3) in its own frame with the 4x4 pose ``world_from_cloud`` of that frame
(None: the points are already in ``world``), the camera centre and optionally the structured-light
projector centre (world frame, metres), and the age of the camera pose at the cloud's stamp
(seconds; 0 for a fixed, calibrated camera) and the offset of its cloud's stamp from the first
view's (seconds). Each view is

1. checked: a pose that is not a finite rigid transform (|R^T R - I| > 1e-6, det R < 0), a
   non-finite camera or projector centre, a pose older than ``max_camera_pose_age_s`` (it would
   put the points in the wrong place) or a cloud more than ``max_view_offset_s`` from the first
   view's (the table may have changed) drops that view with a warning naming it;
2. transformed into ``world``: p_world = R p + t;
3. admitted as a single cloud is (cloud_admission: empty, all NaN, too few points in the
   workspace, too large): a view that fails is dropped with a warning naming it and the reason.

When the first view fails and another is admitted, the result comes from the others (with the
warnings); when none is admitted, the first view's status and every warning.

Fusion: the admitted workspace points of all views are concatenated and voxel-downsampled with
edge ``voxel_m`` (one mean point per occupied voxel, open3d), so a surface both cameras saw is not
counted twice by the scores. Each fused point keeps the view that contributed most of its voxel's
points (ties: the first such view), and its normal is oriented towards that view's camera (both
cameras that see a surface see its outside, so any contributing view is right). With one view the
fused cloud is that view's downsampled cloud, as before fusion existed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import open3d as o3d

from od_perception.cloud_admission import AdmittedCloud, PerceptionStatus, admit_cloud
from od_perception.cloud_preprocessing import voxel_downsample
from od_perception.perception_params import PerceptionParams

_RIGID_TOLERANCE = 1e-6
MAX_VIEWS = 3  # each view's share of a voxel travels in one colour channel (downsampled)


@dataclass(frozen=True)
class CameraView:
    """One depth view (module docstring): points (N, 3) in the cloud's frame, metres."""

    points: np.ndarray
    camera_position_m: np.ndarray
    projector_position_m: np.ndarray | None = None
    world_from_cloud: np.ndarray | None = None
    pose_age_s: float = 0.0
    name: str = "camera"
    stamp_offset_s: float = 0.0


@dataclass(frozen=True)
class AdmittedView:
    """A view that passed the checks: its admitted cloud (world frame) and its centres."""

    name: str
    cloud: AdmittedCloud
    camera_position_m: np.ndarray
    projector_position_m: np.ndarray | None


@dataclass
class FusedViews:
    """The admitted views (in input order), the status and the warnings of the admission."""

    views: list[AdmittedView] = field(default_factory=list)
    status: PerceptionStatus = PerceptionStatus.OK
    warnings: list[str] = field(default_factory=list)

    def downsampled(self, voxel_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Fused workspace points (M, 3) and the camera centre (M, 3) each one's normal faces."""
        if len(self.views) == 1:
            v = self.views[0]
            down = voxel_downsample(v.cloud.workspace, voxel_m)
            return down, np.broadcast_to(v.camera_position_m, down.shape)
        points = np.concatenate([v.cloud.workspace for v in self.views])
        counts = [len(v.cloud.workspace) for v in self.views]
        owner = np.repeat(np.arange(len(self.views)), counts)
        colours = np.zeros((len(points), 3))
        colours[:, 0] = owner == 0  # one-hot of the first three views; averaged per voxel by open3d
        colours[:, 1] = owner == 1
        colours[:, 2] = owner == 2
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        cloud.colors = o3d.utility.Vector3dVector(colours)
        down = cloud.voxel_down_sample(voxel_m)
        share = np.asarray(down.colors)
        cameras = np.stack([v.camera_position_m for v in self.views])
        return np.asarray(down.points), cameras[np.argmax(share[:, :len(self.views)], axis=1)]


def _pose_problem(view: CameraView, max_age_s: float, max_offset_s: float) -> str | None:
    camera = np.asarray(view.camera_position_m, dtype=float)
    if camera.shape != (3,) or not np.all(np.isfinite(camera)):
        return f"camera position is not three finite numbers: {view.camera_position_m!r}"
    if view.projector_position_m is not None:
        projector = np.asarray(view.projector_position_m, dtype=float)
        if projector.shape != (3,) or not np.all(np.isfinite(projector)):
            return f"projector position is not three finite numbers: {view.projector_position_m!r}"
    if not np.isfinite(view.pose_age_s) or view.pose_age_s < 0:
        return f"camera pose age must be a non-negative number of seconds, got {view.pose_age_s!r}"
    if view.pose_age_s > max_age_s:
        return f"stale camera pose: {view.pose_age_s:.2f} s older than the cloud (limit {max_age_s} s)"
    if not abs(view.stamp_offset_s) <= max_offset_s:
        return (f"stale cloud: taken {view.stamp_offset_s:+.2f} s from the first view's "
                f"(limit {max_offset_s} s; the table may have changed)")
    if view.world_from_cloud is not None:
        t = np.asarray(view.world_from_cloud, dtype=float)
        if t.shape != (4, 4) or not np.all(np.isfinite(t)):
            return "world_from_cloud is not a finite 4x4 matrix"
        r = t[:3, :3]
        if (np.abs(r.T @ r - np.eye(3)).max() > _RIGID_TOLERANCE or np.linalg.det(r) < 0
                or np.abs(t[3] - [0, 0, 0, 1]).max() > 0):
            return "world_from_cloud is not a rigid transform"
    return None


def _in_world(view: CameraView) -> np.ndarray:
    points = np.asarray(view.points)
    if view.world_from_cloud is None or points.size == 0 or points.ndim != 2 or points.shape[1] != 3:
        return points
    t = np.asarray(view.world_from_cloud, dtype=float)
    return points @ t[:3, :3].T + t[:3, 3]


def admit_views(views: Sequence[CameraView], params: PerceptionParams) -> FusedViews:
    """Check, transform and admit every view (module docstring).

    Raises:
        ValueError: more than MAX_VIEWS views, or the first view's points are not an (N, 3) array
            (as for a single cloud); a later view of the wrong shape is dropped with a warning instead.
    """
    if len(views) > MAX_VIEWS:
        raise ValueError(f"at most {MAX_VIEWS} views can be fused, got {len(views)}")
    out = FusedViews()
    first_status = None
    for k, view in enumerate(views):
        problem = _pose_problem(view, params.max_camera_pose_age_s, params.max_view_offset_s)
        if problem is not None:
            out.warnings.append(f"view {view.name!r} dropped: {problem}")
            first_status = first_status or PerceptionStatus.NO_VALID_POINTS
            continue
        try:
            admitted = admit_cloud(_in_world(view), params)
        except ValueError as exc:
            if k == 0:
                raise
            out.warnings.append(f"view {view.name!r} dropped: {exc}")
            continue
        if admitted.status != PerceptionStatus.OK:
            if len(views) > 1:
                out.warnings.append(f"view {view.name!r} dropped: {'; '.join(admitted.warnings)}")
            else:
                out.warnings += admitted.warnings
            first_status = first_status or admitted.status
            continue
        out.warnings += [f"view {view.name!r}: {w}" for w in admitted.warnings] if len(views) > 1 \
            else admitted.warnings
        projector = None if view.projector_position_m is None else np.asarray(view.projector_position_m, dtype=float)
        out.views.append(AdmittedView(view.name, admitted, np.asarray(view.camera_position_m, dtype=float), projector))
    if not out.views:
        out.status = first_status or PerceptionStatus.EMPTY_CLOUD
    return out
