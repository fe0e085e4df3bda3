"""Second chances for what the first greedy selection leaves unexplained.

- ``explain_residual``: the object points neither claimed by nor within ``explained_distance_m``
  of an accepted object are segmented again (a surface that region growing merged with an
  accepted object's is now on its own) and new guesses for the unused models go through the same
  greedy selection (object_selection).
- ``register_leftover_clusters``: DBSCAN clusters of the remaining points (at least
  ``unknown_min_points``) are registered against every unused model by FPFH + RANSAC and ICP
  (registration.global_registration); the best acceptable (cluster, model) pair that also
  explains at least 80 % of its cluster's points is accepted, and so on while any is. A cluster
  that no model explains stays for the unknown boxes.
"""

from __future__ import annotations

import numpy as np

from od_grasp_planner.object_catalogue import Catalogue
from od_perception.cloud_preprocessing import cluster_points, estimate_normals, smooth_segments
from od_perception.object_selection import HypothesisScorer, select_objects
from od_perception.pose_hypotheses import generate_hypotheses
from od_perception.registration import global_registration

_MIN_COVERAGE = 0.8  # share of a leftover cluster's points a registered model must explain


def unexplained_mask(points: np.ndarray, scorer: HypothesisScorer) -> np.ndarray:
    """(N,) mask of the object points neither claimed by nor near any accepted object."""
    free = ~scorer.claimed
    for sel in scorer.accepted:
        t = sel.world_from_object
        d = scorer.models[sel.name].distance((points - t[:3, 3]) @ t[:3, :3])
        free &= d > scorer.params.explained_distance_m
    return free


def _unused(catalogue: Catalogue, scorer: HypothesisScorer) -> Catalogue:
    used = {s.name for s in scorer.accepted}
    return Catalogue([m for m in catalogue if m.name not in used])


def explain_residual(
    points: np.ndarray, normals: np.ndarray, scorer: HypothesisScorer, catalogue: Catalogue, seed: int
) -> bool:
    """Re-segment the unexplained points and select among the unused models; True if any was added."""
    params = scorer.params
    free = unexplained_mask(points, scorer)
    remaining = _unused(catalogue, scorer)
    if free.sum() < params.min_inliers or len(remaining) == 0:
        return False
    pts, nrm = points[free], normals[free]
    _, variation = estimate_normals(pts, scorer.camera, params.normal_neighbours)
    segments = smooth_segments(pts, nrm, variation, params.segment_radius_m, params.segment_max_angle_deg,
                               params.segment_max_variation)
    table = scorer.table
    hypotheses = generate_hypotheses(pts, nrm, segments, remaining, table.normal, table.offset, params,
                                     np.random.default_rng(seed + 1))
    before = len(scorer.accepted)
    select_objects(scorer, hypotheses)
    return len(scorer.accepted) > before


def register_leftover_clusters(
    points: np.ndarray, normals: np.ndarray, scorer: HypothesisScorer, catalogue: Catalogue
) -> int:
    """Global registration of unused models to leftover clusters; returns how many were accepted."""
    params = scorer.params
    added = 0
    while True:
        remaining = _unused(catalogue, scorer)
        free = np.flatnonzero(unexplained_mask(points, scorer))
        if len(remaining) == 0 or len(free) < params.unknown_min_points:
            return added
        labels = cluster_points(points[free], params.unknown_cluster_eps_m, 5)
        best = None
        for label in range(int(labels.max()) + 1 if len(labels) else 0):
            idx = free[labels == label]
            if len(idx) < params.unknown_min_points:
                continue
            for model in remaining:
                pose = global_registration(scorer.models[model.name], points[idx], normals[idx], scorer.camera,
                                           params.voxel_m, params.global_registration_iterations)
                ev = scorer.evaluate(model.name, pose)
                t = pose
                d = scorer.models[model.name].distance((points[idx] - t[:3, 3]) @ t[:3, :3])
                coverage = float(np.mean(d < params.inlier_distance_m))
                if (scorer.is_acceptable(ev, model.name) and coverage >= _MIN_COVERAGE
                        and (best is None or ev.score > best[0].score)):
                    best = (ev, model.name, pose)
        if best is None:
            return added
        scorer.accept(best[1], best[2], best[0])
        added += 1
