"""Rigid registration with open3d's legacy pipelines: point-to-plane ICP and FPFH + RANSAC.

ICP (scene to model): the source is the observed points near a hypothesis, the target the model
samples visible from the camera at the current pose, with their normals. Each stage minimises
sum_i rho((T s_i - m_i) . n_i) over correspondences closer than ``max_distance_m`` with Tukey's
biweight rho (scale k, metres), so points of touching neighbours have no pull. The returned
transform T maps the scene onto the posed model; the refined pose is world_from_object =
T^-1 world_from_object_initial. Stages run in turn, re-selecting the visible samples; the default
is one stage (1.5 cm gate, Tukey scale 6 mm, 12 iterations), enough from the shape-aware guesses.

Global registration (``global_registration``): FPFH features (radius 5 voxels) of model and
scene, RANSAC over feature correspondences (3 per sample, edge-length and distance checkers),
then the same ICP. Used for leftover clusters when ``global_registration_fallback`` is on.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from od_perception.object_models import ModelCloud

reg = o3d.pipelines.registration


@dataclass(frozen=True)
class IcpStage:
    """One ICP stage: correspondence gate and Tukey scale in metres, iteration cap."""

    max_distance_m: float
    tukey_k_m: float
    iterations: int


DEFAULT_STAGES = (IcpStage(0.015, 0.006, 12),)
_MODEL_FEATURES: dict[tuple, tuple[o3d.geometry.PointCloud, reg.Feature]] = {}  # models never change


def _cloud(points: np.ndarray, normals: np.ndarray | None = None) -> o3d.geometry.PointCloud:
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(points, dtype=float)))
    if normals is not None:
        cloud.normals = o3d.utility.Vector3dVector(np.ascontiguousarray(normals, dtype=float))
    return cloud


def refine_pose_icp(
    model: ModelCloud,
    scene_points: np.ndarray,
    world_from_object: np.ndarray,
    viewpoint: np.ndarray,
    stages: Sequence[IcpStage] | None = None,
) -> np.ndarray:
    """Point-to-plane ICP of ``scene_points`` ((N, 3) world, metres) onto the visible model
    (``stages`` default: DEFAULT_STAGES).

    Returns:
        Refined 4x4 world_from_object (the input pose when there is too little to register).
    """
    pose = np.array(world_from_object, dtype=float)
    if len(scene_points) < 6:
        return pose
    source = _cloud(scene_points)
    for stage in DEFAULT_STAGES if stages is None else stages:
        pts, nrm = model.visible_samples(pose, viewpoint)
        if len(pts) < 6:
            break
        estimation = reg.TransformationEstimationPointToPlane(reg.TukeyLoss(k=stage.tukey_k_m))
        criteria = reg.ICPConvergenceCriteria(relative_fitness=1e-6, relative_rmse=1e-6, max_iteration=stage.iterations)
        result = reg.registration_icp(source, _cloud(pts, nrm), stage.max_distance_m, np.eye(4), estimation, criteria)
        if len(result.correspondence_set) < 6:
            break
        pose = np.linalg.inv(np.asarray(result.transformation)) @ pose
    return pose


def _fpfh(cloud: o3d.geometry.PointCloud, voxel_m: float) -> reg.Feature:
    if not cloud.has_normals():
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.5 * voxel_m, max_nn=30))
    return reg.compute_fpfh_feature(cloud, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * voxel_m, max_nn=100))


def global_registration(
    model: ModelCloud,
    scene_points: np.ndarray,
    scene_normals: np.ndarray,
    viewpoint: np.ndarray,
    voxel_m: float,
    max_iterations: int = 20000,
) -> np.ndarray:
    """FPFH + RANSAC initial world_from_object of ``model`` in ``scene_points``, refined by ICP.

    Seed open3d (o3d.utility.random.seed) for a repeatable result. The model side uses all
    surface samples, so any visible part can match.
    """
    if len(scene_points) < 10:
        return np.eye(4)
    key = (model.model.name, model.model.half_extents, model.spacing_m, float(voxel_m))
    if key not in _MODEL_FEATURES:
        cloud = _cloud(model.points, model.normals)
        _MODEL_FEATURES[key] = (cloud, _fpfh(cloud, voxel_m))
    model_cloud, model_features = _MODEL_FEATURES[key]
    scene_cloud = _cloud(scene_points, scene_normals)
    distance = 1.5 * voxel_m
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        result = reg.registration_ransac_based_on_feature_matching(
            model_cloud,
            scene_cloud,
            model_features,
            _fpfh(scene_cloud, voxel_m),
            True,
            distance,
            reg.TransformationEstimationPointToPoint(False),
            3,
            [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(distance)],
            reg.RANSACConvergenceCriteria(max_iterations, 0.999),
        )
    return refine_pose_icp(model, scene_points, np.asarray(result.transformation), viewpoint)
