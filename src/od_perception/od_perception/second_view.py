"""When to look again from a second viewpoint: what in an observation may hide an object.

A first view's PerceptionResult asks for a second view (``second_view_reasons``) when

- a cluster is left unexplained: an unknown box, or a fitted primitive (a cluster no catalogue
  model explains may be a known object seen on too few points, or several objects);
- a support relation has nothing visible below: an object whose lowest point is more than
  ``floating_height_m`` above the table plane z = ``table_top_z_m`` while no other perceived object
  (or unknown box) could carry it: none whose top is within ``support_reach_m`` below that lowest
  point or higher, with centres closer horizontally than the sum of their bounding radii
  (|half extents|, metres);
- the caller says the loop is about to stop with objects left (``objects_left``: the planner found
  no feasible grasp while the table is not clear).

The reasons are sentences (empty: nothing suggests a hidden object). Geometry in the world frame,
metres; no ROS.

``perceive_views`` applies a policy: ``off`` (the first view only), ``always`` (every view fused,
view_fusion), ``on_doubt`` (the first view, then all views fused when it leaves a reason above).
The node and the evaluations use it, so they run the same code.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from od_grasp_planner.object_catalogue import Catalogue, is_primitive_name
from od_grasp_planner.transforms import pose_to_matrix
from od_perception.perception_params import PerceptionParams
from od_perception.pose_estimation import PerceptionResult, estimate_objects
from od_perception.pose_hypotheses import lowest_height
from od_perception.view_fusion import CameraView

FLOATING_HEIGHT_M = 0.01
SUPPORT_REACH_M = 0.02
POLICIES = ("off", "always", "on_doubt")
_UP = np.array([0.0, 0.0, 1.0])


def _extents(result, catalogue: Catalogue, table_z: float) -> list[tuple[str, np.ndarray, float, float, float]]:
    """(label, centre (3,), bounding radius, lowest and highest height above the table) per
    perceived object and unknown box."""
    out = []
    for obj in result.objects:
        model = catalogue.get(obj.name)
        pose = pose_to_matrix(obj.pose)
        low = lowest_height(model, pose, _UP, -table_z)
        centre_h = float(pose[2, 3]) - table_z
        out.append((obj.name, pose[:3, 3], float(np.linalg.norm(model.half_extents)), low, 2.0 * centre_h - low))
    for k, box in enumerate(result.unknown, start=1):
        c, h = np.asarray(box.centre, dtype=float), np.asarray(box.half_extents, dtype=float)
        out.append((f"unknown box {k}", c, float(np.linalg.norm(h)), c[2] - h[2] - table_z, c[2] + h[2] - table_z))
    return out


def second_view_reasons(result, catalogue: Catalogue, params: PerceptionParams | None = None,
                        objects_left: bool = False, floating_height_m: float = FLOATING_HEIGHT_M,
                        support_reach_m: float = SUPPORT_REACH_M) -> list[str]:
    """Why a second view should be fused with the first (module docstring); [] when none.

    Args:
        result: the first view's PerceptionResult (objects, unknown boxes).
        catalogue: models of the perceived names (fitted primitives included).
        params: for ``table_top_z_m`` (default PerceptionParams()).
        objects_left: the loop is about to stop with objects on the table.
    """
    table_z = (params or PerceptionParams()).table_top_z_m
    reasons = []
    if result.unknown:
        reasons.append(f"{len(result.unknown)} unexplained cluster(s)")
    fitted = [o.name for o in result.objects if is_primitive_name(o.name)]
    if fitted:
        reasons.append(f"{len(fitted)} cluster(s) explained by no catalogue model ({', '.join(fitted)})")
    items = _extents(result, catalogue, table_z)
    for i, (name, centre, radius, low, _) in enumerate(items):
        if low <= floating_height_m:
            continue
        carried = any(j != i and top >= low - support_reach_m and other_low < low
                      and np.hypot(*(c[:2] - centre[:2])) < radius + r
                      for j, (_, c, r, other_low, top) in enumerate(items))
        if not carried:
            reasons.append(f"{name} rests {1000 * low:.0f} mm above the table with nothing visible below it")
    if objects_left:
        reasons.append("the loop is about to stop with objects left")
    return reasons


def perceive_views(points_world: np.ndarray, catalogue: Catalogue, params: PerceptionParams, seed: int,
                   camera_position: np.ndarray | None, views: Sequence[CameraView], policy: str,
                   objects_left: bool = False) -> tuple[PerceptionResult, list[str], float]:
    """estimate_objects on the first view, with ``views`` fused per ``policy`` (module docstring).

    Returns:
        The result (time_s: of both runs when on_doubt fused after the first), the reasons
        on_doubt found in the first view (it fused when there were also ``views``; empty for the
        other policies) and the process CPU time of all of it (s).
    Raises:
        ValueError: an unknown policy (or what estimate_objects raises).
    """
    if policy not in POLICIES:
        raise ValueError(f"second-view policy must be one of {', '.join(POLICIES)}, got {policy!r}")
    cpu = time.process_time()
    if policy == "always" and views:
        result = estimate_objects(points_world, catalogue, params, seed=seed, camera_position=camera_position,
                                  extra_views=views)
        return result, [], time.process_time() - cpu
    result = estimate_objects(points_world, catalogue, params, seed=seed, camera_position=camera_position)
    reasons = second_view_reasons(result, catalogue, params, objects_left) if policy == "on_doubt" else []
    if reasons and views:
        first_time = result.time_s
        result = estimate_objects(points_world, catalogue, params, seed=seed, camera_position=camera_position,
                                  extra_views=views)
        result.time_s += first_time
    return result, reasons, time.process_time() - cpu
