"""Object ids and poses from a depth point cloud: the perception pipeline (no ROS).

points (N, 3), world frame, metres
 -> crop to the workspace box, voxel downsample (cloud_preprocessing)
 -> RANSAC table plane; object points = points more than table_margin_m above it; the RMS of the
    table inliers about the plane measures the sensor's noise: below low_noise_table_rms_m the
    low-noise normal and segment settings are used (a noiseless camera keeps the creases between
    touching objects with fewer neighbours; a noisy one needs more)
 -> normals and surface variation (k neighbours), smooth segments (region growing)
 -> per segment: plane and cylinder fits (segment_fits) -> shape-aware initial poses (pose_hypotheses)
 -> greedy selection with point-to-plane ICP, inlier / free-space scores and one instance per
    catalogue object (object_selection); clusters that merge touching objects are explained by
    several models in turn
 -> each accepted object is re-scored against all the others; one that conflicts with later ones
    is selected again among its own and the unused models' guesses, pairs of cans of nearly
    equal radius get a model swap check, an object next to unexplained points a split check, and
    every object a comparison with the unused models' guesses near it (selection_revision)
 -> what is left unexplained is segmented again (surfaces merged with an accepted object's come
    apart), up to twice; optionally (global_registration_fallback) FPFH + RANSAC registration of
    the unused models to each leftover cluster (residual_explanation)
 -> still unexplained points: DBSCAN clusters of at least unknown_min_points -> each fitted as an
    upright box or cylinder (primitive_fitting, with ``unknown_fit_primitives``) and reported as an
    object with a primitive name (``unknown-p<k>-box-<x>x<y>x<z>mm``, id 0: the planner grasps it);
    a cluster the fit refuses (irregular, too flat, too wide for the gripper, a pile: a ledge below its
    top or its points off the fitted surface) -> an unknown box;
    a catalogue object that is part of a larger unknown one is replaced by its fit (unknown_objects)
 -> poses canonicalised modulo symmetry (symmetry.canonical_transform).

Bad input (cloud_admission): an empty cloud, one with no finite point, too few points in the
workspace, more than ``max_cloud_points`` points, or no table give an empty result with a status
(PerceptionStatus, not OK: "nothing could be seen", not "an empty table") and a warning naming
the problem; a cloud with more than ``max_workspace_points`` points in the workspace is thinned
(every k-th point) first, with a warning. A cloud of the wrong shape raises ValueError.

Deterministic: open3d's RANSAC is seeded, and open3d runs on one thread (its ICP sums over
correspondences with TBB parallel reductions, whose order, and so the last bits of every refined
pose, changed from run to run with more threads; OMP_NUM_THREADS does not reach TBB). On an idle
2-core machine this costs about 2x (0.36 s against 0.15-0.17 s median per 6-object scene); in the
benchmark's two workers the cores are taken anyway.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import open3d as o3d

from od_grasp_planner.object_catalogue import Catalogue
from od_grasp_planner.scene_files import Scene, SceneObject
from od_grasp_planner.transforms import matrix_to_pose, pose_to_matrix
from od_perception.cloud_admission import PerceptionStatus
from od_perception.cloud_preprocessing import (
    TablePlane,
    estimate_normals,
    fit_table_plane,
    nearest_neighbours,
    smooth_segments,
)
from od_perception.object_models import model_clouds
from od_perception.object_selection import HypothesisScorer, Selected, select_objects
from od_perception.parallel_work import ordered_map
from od_perception.perception_params import PerceptionParams
from od_perception.pose_hypotheses import generate_hypotheses
from od_perception.residual_explanation import explain_residual, register_leftover_clusters
from od_perception.selection_revision import (
    revise_conflicts,
    revise_confusable_pairs,
    revise_splits,
    revise_substitutions,
)
from od_perception.symmetry import canonical_transform
from od_perception.unknown_objects import fit_unknown
from od_perception.view_fusion import AdmittedView, CameraView, admit_views
from od_perception.view_visibility import ViewVisibility
from od_perception.visibility import RangeImage

_RESIDUAL_PASSES = 2  # re-segmentations of the unexplained points
_SEGMENT_NEIGHBOURS = 8  # neighbours region growing may join

__all__ = ["PerceivedObject", "PerceptionParams", "PerceptionResult", "PerceptionStatus", "UnknownCluster",
           "estimate_objects"]



@dataclass(frozen=True)
class PerceivedObject:
    """A recognised catalogue object: world pose [x, y, z, qx, qy, qz, qw] (canonical modulo
    symmetry), fitness (supported share of the camera-facing model surface) and inlier RMSE (m).
    A fitted primitive (a cluster no catalogue model explains): a primitive name, id 0, fitness
    1 - the fit's outline misfit, inlier RMSE 0 (not measured), n_inliers its cluster's points."""

    name: str
    id: int
    pose: np.ndarray
    fitness: float
    inlier_rmse_m: float
    n_inliers: int = 0


@dataclass(frozen=True)
class UnknownCluster:
    """Unrecognised points: world axis-aligned box (centre (3,), half extents (3,), metres)."""

    centre: np.ndarray
    half_extents: np.ndarray
    n_points: int


@dataclass
class PerceptionResult:
    """Objects, unknown clusters, status (OK: the cloud was perceived, even if it shows no object;
    otherwise why it could not be: PerceptionStatus), warnings (empty when all went well) and wall
    time (s)."""

    objects: list[PerceivedObject] = field(default_factory=list)
    unknown: list[UnknownCluster] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    time_s: float = 0.0
    status: PerceptionStatus = PerceptionStatus.OK

    def to_scene(self) -> Scene:
        """Scene with the recognised objects and the unknown clusters as boxes."""
        return Scene(
            [SceneObject(o.name, np.array(o.pose)) for o in self.objects],
            [(np.array(u.centre), np.array(u.half_extents)) for u in self.unknown],
        )


def _for_noise(params: PerceptionParams, table_rms_m: float) -> PerceptionParams:
    """``params``, with the low-noise normal and segment settings when the table's inliers lie
    closer than ``low_noise_table_rms_m`` (RMS, metres) to their plane (config/perception.yaml)."""
    if table_rms_m >= params.low_noise_table_rms_m:
        return params
    return dataclasses.replace(params, normal_neighbours=params.low_noise_normal_neighbours,
                               segment_max_variation=params.low_noise_segment_max_variation)


def _range_image_work(view: AdmittedView, table: TablePlane, params: PerceptionParams) -> list:
    """The two jobs building a view's camera and projector range images (the latter None without
    a projector) from its points above the table top."""
    points = view.cloud.view
    above = points[table.height(points) > -params.table_margin_m]
    projector = view.projector_position_m
    return [lambda: RangeImage(above, view.camera_position_m, params.visibility_cell_rad,
                               params.visibility_slack_cells),
            lambda: None if projector is None else RangeImage(above, projector, params.visibility_cell_rad)]


def estimate_objects(
    points_world: np.ndarray,
    catalogue: Catalogue,
    params: PerceptionParams | None = None,
    seed: int = 0,
    camera_position: np.ndarray | None = None,
    projector_position: np.ndarray | None = None,
    extra_views: Sequence[CameraView] = (),
) -> PerceptionResult:
    """Recognise catalogue objects in a depth cloud.

    Args:
        points_world: (N, 3) points, world frame, metres (non-finite rows are dropped).
        catalogue: the known objects (each appears at most once).
        params: PerceptionParams (defaults = config/perception.yaml).
        seed: seeds open3d's RANSAC, so equal inputs give equal results.
        camera_position: (3,) camera centre, world frame (default params.camera_position_m).
        projector_position: (3,) structured-light projector centre, world frame (default
            params.projector_position_m): where its light is blocked no return is expected.
        extra_views: more views of the same table (view_fusion.CameraView: a second camera), fused
            with this one in the world frame before segmentation; a bad view is dropped with a
            warning and the result comes from the others.
    Returns:
        PerceptionResult; objects in acceptance order (best explained first).
    Raises:
        ValueError: ``points_world`` is not an (N, 3) array, or ``camera_position`` is not a 3-vector.
    """
    start = time.perf_counter()
    params = params or PerceptionParams()
    camera = np.asarray(camera_position if camera_position is not None else params.camera_position_m, dtype=float)
    projector = np.asarray(projector_position if projector_position is not None else params.projector_position_m,
                           dtype=float)
    for name, value in (("camera_position", camera), ("projector_position", projector)):
        if value.shape != (3,) or not np.all(np.isfinite(value)):
            raise ValueError(f"{name} must be three finite numbers (world frame, metres), got {value!r}")
    o3d.utility.random.seed(int(seed))
    o3d.utility.set_max_threads(1)  # process-wide; see the module docstring (determinism)
    result = PerceptionResult()

    def finish(warning: str | None = None) -> PerceptionResult:
        if warning:
            result.warnings.append(warning)
        result.time_s = time.perf_counter() - start
        return result

    fused = admit_views([CameraView(points_world, camera, projector, name="view 1")] + list(extra_views), params)
    result.warnings += fused.warnings
    if fused.status != PerceptionStatus.OK:
        result.status = fused.status
        return finish()
    down, viewpoints = fused.downsampled(params.voxel_m)
    table = fit_table_plane(down, params.table_top_z_m, params.table_search_height_m, params.table_distance_m,
                            params.table_min_inliers, params.table_max_tilt_deg)
    if table is None:
        if params.require_table:
            result.status = PerceptionStatus.NO_TABLE
            return finish("no table: no horizontal plane near the table height")
        result.warnings.append("no table plane found: using the nominal table height")
        table = TablePlane(np.array([0.0, 0.0, 1.0]), -params.table_top_z_m, 0)
    params = _for_noise(params, table.inlier_rms(down, params.table_distance_m) if table.n_inliers else np.inf)
    is_object = table.height(down) > params.table_margin_m
    objects = down[is_object]
    if len(objects) < params.min_inliers:
        return finish()
    neighbours = nearest_neighbours(objects, max(params.normal_neighbours, _SEGMENT_NEIGHBOURS + 1),
                                    params.worker_threads)
    normals, variation = estimate_normals(objects, viewpoints[is_object], params.normal_neighbours, neighbours)
    segments = smooth_segments(objects, normals, variation, params.segment_radius_m, params.segment_max_angle_deg,
                               params.segment_max_variation, _SEGMENT_NEIGHBOURS, neighbours=neighbours)
    # Free space is judged against everything each camera saw above the table top (also outside the
    # workspace crop, within a wider box: the admitted view); what lies lower (the floor) cannot hide
    # an object on it. The range images and the guesses are independent: on threads (parallel_work).
    work = [lambda: generate_hypotheses(objects, normals, segments, catalogue, table.normal, table.offset, params,
                                        np.random.default_rng(seed))]
    for view in fused.views:
        work += _range_image_work(view, table, params)
    hypotheses, *images = ordered_map(lambda job: job(), work, params.worker_threads)
    views = ViewVisibility(images[0::2], images[1::2])
    scorer = HypothesisScorer(objects, views.cameras[0], table, model_clouds(catalogue, params.model_spacing_m),
                              params, views.projectors[0], views)
    select_objects(scorer, hypotheses)
    for _ in range(_RESIDUAL_PASSES):
        if not explain_residual(objects, normals, scorer, catalogue, seed):
            break
    if (revise_conflicts(scorer) + revise_confusable_pairs(scorer) + revise_splits(objects, scorer)
            + revise_substitutions(scorer)):
        explain_residual(objects, normals, scorer, catalogue, seed)
    if params.global_registration_fallback:
        register_leftover_clusters(objects, normals, scorer, catalogue)
    fits, boxes = fit_unknown(objects, normals, scorer, table, params, catalogue)  # may withdraw merged objects
    selected: list[Selected] = scorer.accepted
    for sel in selected:
        model = catalogue.get(sel.name)
        pose = matrix_to_pose(canonical_transform(model, sel.world_from_object))
        ev = sel.evaluation
        result.objects.append(PerceivedObject(model.name, model.id, pose, ev.fitness, ev.inlier_rmse_m, ev.n_inliers))
    for k, fit in enumerate(fits, start=1):
        name = fit.name(f"p{k}")
        pose = matrix_to_pose(canonical_transform(catalogue.get(name), pose_to_matrix(fit.pose)))
        result.objects.append(PerceivedObject(name, 0, pose, 1.0 - fit.misfit, 0.0, fit.n_points))
    result.unknown = [UnknownCluster(b.centre, b.half_extents, b.n_points) for b in boxes]
    return finish()
