"""Clusters no catalogue model explains: fitted primitives to pick, or obstacle boxes ([ours], issue 18).

After selection (pose_estimation), the still unexplained object points are clustered (DBSCAN,
``unknown_cluster_eps_m``, clusters of at least ``unknown_min_points``). Then:

1. Merge revision: an accepted catalogue object that a cluster touches (a cluster point within
   ``unknown_cluster_eps_m`` of a point the object explains, i.e. within ``explained_distance_m`` of
   its model) may be a part of one larger object outside the catalogue (a 75 mm cube explained in
   part by the 60 mm one, a 170 mm can by the 135 mm one). The object's explained points and every
   cluster touching it are fitted together (primitive_fitting); when the fit holds
   (primitive_fitting's limits, containment and coverage included, the footprint from the top face
   only: a pile below a correctly identified object is not one object with it) and differs from
   the catalogue model (other shape, or a size more than ``MERGE_SIZE_DIFFERENCE_M`` off: box
   edges compared sorted) in its footprint, not only in its height (the same footprint and top with
   more height below is the object and what supports it: a can on a pile), the catalogue object
   is withdrawn and the fit is reported instead. A catalogue object beside a
   separate unknown one keeps its id: their union fails the fit's containment or gives the
   model's own size.
2. Each remaining cluster is fitted alone; a fit becomes an object, a refusal an obstacle box
   (world axis-aligned, reaching down to the table with ``unknown_extend_to_table``).

A fit (in 1 or 2) is refused when its points hold a ledge (``has_ledge``): an upward-facing
surface below the fit's top. One upright object shows upward faces only at its top; a pile of
objects (a can on a box, a cube on a can) also shows the top of the lower one, and fitted as one
primitive it would be grasped as one object.

Fitted objects are named ``unknown-p<k>-<shape>-<size>mm`` (object_catalogue primitive names),
k = 1, 2, ... in the order found (merges first, then clusters in DBSCAN label order).
Deterministic: DBSCAN and the fit draw nothing at random.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from od_grasp_planner.object_catalogue import ObjectModel
from od_grasp_planner.transforms import pose_to_matrix
from od_perception.cloud_preprocessing import TablePlane, cluster_points
from od_perception.object_models import signed_distance
from od_perception.object_selection import HypothesisScorer, Selected
from od_perception.perception_params import PerceptionParams
from od_perception.primitive_fitting import PrimitiveFit, PrimitiveFitParams, fit_primitive
from od_perception.residual_explanation import unexplained_mask

MERGE_SIZE_DIFFERENCE_M = 0.008
LEDGE_ANGLE_DEG = 25.0  # a normal this close to the table normal faces up
LEDGE_BELOW_TOP_M = 0.015  # upward-facing points this far below a fit's top are a ledge (the top face's
LEDGE_ABOVE_BASE_M = 0.01  # noise band and rounded rim stay above it) unless this close to its base
LEDGE_MIN_POINTS = 15  # a ledge of fewer points is noise
MIN_SURFACE_SHARE = 0.7  # of a fit's points within inlier_distance_m of its surface (one object: 0.76-0.99 on the
# test primitives of 32 issue-18 tables; a can tower fitted as one box: 0.60)


@dataclass(frozen=True)
class ObstacleBox:
    """Unexplained points no primitive fits: world axis-aligned box (centre, half extents, metres)."""

    centre: np.ndarray
    half_extents: np.ndarray
    n_points: int


def differs_from_model(fit: PrimitiveFit, model: ObjectModel) -> bool:
    """True when the fit is another shape than ``model`` or a size more than MERGE_SIZE_DIFFERENCE_M off."""
    if fit.shape != model.shape:
        return True
    size = np.asarray(fit.size_mm, dtype=float) / 1000.0
    if fit.shape == "box":
        return bool(np.max(np.abs(np.sort(size) - np.sort(model.size))) > MERGE_SIZE_DIFFERENCE_M)
    return bool(max(abs(size[0] - 2 * model.radius), abs(size[1] - model.height)) > MERGE_SIZE_DIFFERENCE_M)


def same_footprint(fit: PrimitiveFit, model: ObjectModel, world_from_object: np.ndarray, normal: np.ndarray) -> bool:
    """True when the fit has the model's shape and, with the model upright (its axis or an edge
    within 15 degrees of the table normal), its footprint within MERGE_SIZE_DIFFERENCE_M."""
    if fit.shape != model.shape:
        return False
    along = np.abs(world_from_object[:3, :3].T @ normal)  # |cos| of each object axis to the normal
    up = int(np.argmax(along)) if model.shape == "box" else 2
    if along[up] < np.cos(np.deg2rad(15.0)):
        return False
    fit_footprint = np.sort(np.asarray(fit.size_mm[:-1], dtype=float) / 1000.0)
    if model.shape == "cylinder":
        return bool(abs(fit_footprint[0] - 2 * model.radius) <= MERGE_SIZE_DIFFERENCE_M)
    footprint = np.sort([model.size[j] for j in range(3) if j != up])
    return bool(np.max(np.abs(fit_footprint - footprint)) <= MERGE_SIZE_DIFFERENCE_M)


def _explained_by(points: np.ndarray, scorer: HypothesisScorer, sel: Selected) -> np.ndarray:
    t = sel.world_from_object
    return scorer.models[sel.name].distance((points - t[:3, 3]) @ t[:3, :3]) <= scorer.params.explained_distance_m


def has_ledge(points: np.ndarray, normals: np.ndarray, fit: PrimitiveFit, table: TablePlane) -> bool:
    """True when the points hold an upward-facing surface below the fitted primitive's top: at least
    ``LEDGE_MIN_POINTS`` points whose normals are within ``LEDGE_ANGLE_DEG`` of the table normal n,
    more than ``LEDGE_BELOW_TOP_M`` below the top and more than ``LEDGE_ABOVE_BASE_M`` above the
    base (heights h = n . p + d). An upright box or can shows upward faces only at its top; a pile
    also shows the top of what carries the upper object (a box under a can, a can under a cube)."""
    t = pose_to_matrix(fit.pose)
    height = float(fit.size_mm[-1]) / 1000.0
    centre_h = float(t[:3, 3] @ table.normal + table.offset)
    top, base = centre_h + height / 2.0, centre_h - height / 2.0
    h = table.height(points)
    up = normals @ table.normal > np.cos(np.radians(LEDGE_ANGLE_DEG))
    ledge = up & (h < top - LEDGE_BELOW_TOP_M) & (h > base + LEDGE_ABOVE_BASE_M)
    return int(ledge.sum()) >= LEDGE_MIN_POINTS


def surface_share(points: np.ndarray, fit: PrimitiveFit, catalogue, tolerance_m: float) -> float:
    """Share of ``points`` within ``tolerance_m`` of the fitted primitive's surface (exact distance,
    object_models.signed_distance)."""
    t = pose_to_matrix(fit.pose)
    model = catalogue.get(fit.name("fit"))
    return float(np.mean(np.abs(signed_distance(model, (points - t[:3, 3]) @ t[:3, :3])) < tolerance_m))


def _fit_one_object(points: np.ndarray, normals: np.ndarray, table: TablePlane, fit_params: PrimitiveFitParams,
                    catalogue, tolerance_m: float) -> PrimitiveFit | None:
    """fit_primitive, refused (None) for a pile: a ledge (has_ledge), or fewer than
    ``MIN_SURFACE_SHARE`` of the points on the fitted surface (surface_share)."""
    fit = fit_primitive(points, table.normal, table.offset, fit_params)
    if fit is None or has_ledge(points, normals, fit, table):
        return None
    return fit if surface_share(points, fit, catalogue, tolerance_m) >= MIN_SURFACE_SHARE else None


def _merge(points: np.ndarray, normals: np.ndarray, clusters: list[np.ndarray], scorer: HypothesisScorer,
           table: TablePlane, catalogue, fit_params: PrimitiveFitParams, fits: list[PrimitiveFit]) -> list[np.ndarray]:
    """The merge revision (module docstring, 1); ``clusters`` are index arrays into ``points``;
    returns the clusters not merged."""
    eps = scorer.params.unknown_cluster_eps_m
    trees = [cKDTree(points[c]) for c in clusters]
    for sel in list(scorer.accepted):
        own = np.flatnonzero(_explained_by(points, scorer, sel))
        if len(own) == 0 or not clusters:
            continue
        touching = [k for k, tree in enumerate(trees)
                    if np.isfinite(tree.query(points[own], k=1, distance_upper_bound=eps)[0]).any()]
        if not touching:
            continue
        union = np.concatenate([own, *(clusters[k] for k in touching)])
        fit = _fit_one_object(points[union], normals[union], table, replace(fit_params, retry_on_all_points=False),
                              catalogue, scorer.params.inlier_distance_m)
        model = catalogue.get(sel.name)
        if fit is None or not differs_from_model(fit, model) or \
                same_footprint(fit, model, sel.world_from_object, table.normal):
            continue
        scorer.accepted.remove(sel)
        fits.append(fit)
        clusters = [c for k, c in enumerate(clusters) if k not in touching]
        trees = [t for k, t in enumerate(trees) if k not in touching]
    scorer.recompute_claims()
    return clusters


def fit_unknown(points: np.ndarray, normals: np.ndarray, scorer: HypothesisScorer, table: TablePlane,
                params: PerceptionParams, catalogue) -> tuple[list[PrimitiveFit], list[ObstacleBox]]:
    """Fitted primitives and obstacle boxes for the points the accepted objects leave (module
    docstring; ``normals``: the points' unit normals); withdraws merged catalogue objects from
    ``scorer.accepted``."""
    rest = np.flatnonzero(unexplained_mask(points, scorer))
    if len(rest) < params.unknown_min_points:
        return [], []
    labels = cluster_points(points[rest], params.unknown_cluster_eps_m, 5)
    clusters = [rest[labels == k] for k in range(int(labels.max()) + 1 if len(labels) else 0)]
    clusters = [c for c in clusters if len(c) >= params.unknown_min_points]
    fit_params = PrimitiveFitParams(min_points=params.unknown_min_points)
    fits: list[PrimitiveFit] = []
    if params.unknown_fit_primitives:
        clusters = _merge(points, normals, clusters, scorer, table, catalogue, fit_params, fits)
    boxes = []
    for cluster in clusters:
        fit = (_fit_one_object(points[cluster], normals[cluster], table, fit_params, catalogue,
                               params.inlier_distance_m) if params.unknown_fit_primitives else None)
        if fit is not None:
            fits.append(fit)
            continue
        lo, hi = points[cluster].min(axis=0), points[cluster].max(axis=0)
        if params.unknown_extend_to_table:
            lo[2] = min(lo[2], -table.offset / table.normal[2])
        boxes.append(ObstacleBox((lo + hi) / 2.0, (hi - lo) / 2.0, len(cluster)))
    return fits, boxes
