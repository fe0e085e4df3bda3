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

Fitted objects are named ``unknown-p<k>-<shape>-<size>mm`` (object_catalogue primitive names),
k = 1, 2, ... in the order found (merges first, then clusters in DBSCAN label order).
Deterministic: DBSCAN and the fit draw nothing at random.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from od_grasp_planner.object_catalogue import ObjectModel
from od_perception.cloud_preprocessing import TablePlane, cluster_points
from od_perception.object_selection import HypothesisScorer, Selected
from od_perception.perception_params import PerceptionParams
from od_perception.primitive_fitting import PrimitiveFit, PrimitiveFitParams, fit_primitive
from od_perception.residual_explanation import unexplained_mask

MERGE_SIZE_DIFFERENCE_M = 0.008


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


def _merge(points: np.ndarray, clusters: list[np.ndarray], scorer: HypothesisScorer, table: TablePlane,
           catalogue, fit_params: PrimitiveFitParams, fits: list[PrimitiveFit]) -> list[np.ndarray]:
    """The merge revision (module docstring, 1); returns the clusters not merged."""
    eps = scorer.params.unknown_cluster_eps_m
    trees = [cKDTree(c) for c in clusters]
    for sel in list(scorer.accepted):
        own = points[_explained_by(points, scorer, sel)]
        if len(own) == 0 or not clusters:
            continue
        touching = [k for k, tree in enumerate(trees)
                    if np.isfinite(tree.query(own, k=1, distance_upper_bound=eps)[0]).any()]
        if not touching:
            continue
        fit = fit_primitive(np.concatenate([own, *(clusters[k] for k in touching)]), table.normal, table.offset,
                            replace(fit_params, retry_on_all_points=False))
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


def fit_unknown(points: np.ndarray, scorer: HypothesisScorer, table: TablePlane, params: PerceptionParams,
                catalogue) -> tuple[list[PrimitiveFit], list[ObstacleBox]]:
    """Fitted primitives and obstacle boxes for the points the accepted objects leave (module
    docstring); withdraws merged catalogue objects from ``scorer.accepted``."""
    rest = points[unexplained_mask(points, scorer)]
    if len(rest) < params.unknown_min_points:
        return [], []
    labels = cluster_points(rest, params.unknown_cluster_eps_m, 5)
    clusters = [rest[labels == k] for k in range(int(labels.max()) + 1 if len(labels) else 0)]
    clusters = [c for c in clusters if len(c) >= params.unknown_min_points]
    fit_params = PrimitiveFitParams(min_points=params.unknown_min_points)
    fits: list[PrimitiveFit] = []
    if params.unknown_fit_primitives:
        clusters = _merge(points, clusters, scorer, table, catalogue, fit_params, fits)
    boxes = []
    for cluster in clusters:
        fit = fit_primitive(cluster, table.normal, table.offset, fit_params) if params.unknown_fit_primitives else None
        if fit is not None:
            fits.append(fit)
            continue
        lo, hi = cluster.min(axis=0), cluster.max(axis=0)
        if params.unknown_extend_to_table:
            lo[2] = min(lo[2], -table.offset / table.normal[2])
        boxes.append(ObstacleBox((lo + hi) / 2.0, (hi - lo) / 2.0, len(cluster)))
    return fits, boxes
