"""Online grasp candidates: database grasps moved into the world, filtered, scored.

For a scene object at world position o (metres) with world_from_object T (the canonical
representative of its symmetric poses, shape_symmetry.canonical_world_from_object), each database grasp
gives ``world_from_grasp = T @ object_from_grasp`` with approach a (its x axis), grasp tip g and
pre-grasp ``p = g - approach_distance_m * a``. A candidate is kept when (Zhao et al. 2021, their code):
- ``angle(a, (o_x, o_y, 0)) < max_bearing_angle_rad`` (1.6): roughly away from the robot base;
- ``angle(a, (0, 0, -1)) < max_downward_angle_rad`` (1.6): not from below;
- for a cylinder or elongated box whose main axis m is tilted more than ``tilt_threshold_rad``
  (0.17) from vertical: ``(p - o) . u >= 0`` with u the unit vector perpendicular to m that points
  most upward (``u ~ z - (z.m) m``): grasps from the object's lower side are dropped;
- grasp tip and pre-grasp tip are at least ``table_clearance_m`` above the table top, and no
  gripper box (palm, fingers at the grasp's opening) at the grasp or at the pre-grasp overlaps the
  planner's table box (top at z = TABLE_TOP_Z, 0.50 x 0.50 m around x = 0.65);
Not a filter here but applied before configuration planning (``closing_region_clear``): [ours]
the space between the pads must hold no other object, or the fingers would close on that one
(e.g. on the can a cube rests on). It is applied after the obstruction analysis, so that the
grasps a stacked object blocks still raise its support's row of the matrix, as in the paper.
Relative pose score (p = pre-grasp position, the authors' stored grasps being pre-grasps):
``S(P) = 1 - |p - (0, 0, 0.1)| + cos(angle(a, (o_x, o_y, 0)))``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from od_grasp_planner.grasp_database import GraspDatabase, gripper_boxes_batch
from od_grasp_planner.grasp_stability import boxes_overlap, gripper_overlaps_object
from od_grasp_planner.object_catalogue import Catalogue, ObjectModel
from od_grasp_planner.plan_types import GraspCandidate
from od_grasp_planner.robot_description import APPROACH_DISTANCE_M, FINGER_WIDTH_M, FINGERTIP_AHEAD_M
from od_grasp_planner.scene_files import TABLE_CENTRE_XY, TABLE_TOP_Z, Scene
from od_grasp_planner.shape_symmetry import canonical_world_from_object
from od_grasp_planner.transforms import invert_transform


@dataclass(frozen=True)
class CandidateParams:
    """Candidate filters and score (metres, radians)."""

    max_bearing_angle_rad: float = 1.6
    max_downward_angle_rad: float = 1.6
    tilt_threshold_rad: float = 0.17
    score_reference_m: tuple[float, float, float] = (0.0, 0.0, 0.1)
    approach_distance_m: float = APPROACH_DISTANCE_M
    table_top_z_m: float = TABLE_TOP_Z
    table_centre_xy_m: tuple[float, float] = TABLE_CENTRE_XY
    table_half_size_xy_m: tuple[float, float] = (0.25, 0.25)
    table_thickness_m: float = 0.02
    table_clearance_m: float = 0.005


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (K,) between rows of a (K, 3) and b (K, 3) or (3,); 0 when either is zero."""
    na, nb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
    denom = na * nb
    cos = np.sum(a * b, axis=-1) / np.where(denom > 0, denom, 1.0)
    return np.where(denom > 0, np.arccos(np.clip(cos, -1.0, 1.0)), 0.0)


def _hits_table(world_from_tip: np.ndarray, opening: np.ndarray, params: CandidateParams) -> np.ndarray:
    """(K,) bool: a gripper box at these tip frames overlaps the table box.

    A box whose z range meets the table slab and whose xy extent lies inside the table rectangle
    overlaps it; one crossing the rectangle's edge gets the exact separating-axis test.
    """
    half_table = np.array([*params.table_half_size_xy_m, params.table_thickness_m / 2])
    centre_table = np.array([*params.table_centre_xy_m, params.table_top_z_m - params.table_thickness_m / 2])
    rot, pos = world_from_tip[:, :3, :3], world_from_tip[:, :3, 3]
    boxes = gripper_boxes_batch(opening)
    local = np.stack([c for c, _ in boxes])[..., None]  # (3, K, 3, 1): palm, fingers
    halves = np.stack([h for _, h in boxes])[..., None]
    centres = np.matmul(rot[None], local)[..., 0] + pos[None]  # (3, K, 3) world
    reach = np.matmul(np.abs(rot)[None], halves)[..., 0]  # world half extents of each box
    in_slab = (np.abs(centres[..., 2] - centre_table[2]) <= reach[..., 2] + half_table[2])
    offset_xy = np.abs(centres[..., :2] - centre_table[:2])
    inside_xy = np.all(offset_xy + reach[..., :2] <= half_table[:2], axis=-1)
    near_xy = np.all(offset_xy <= reach[..., :2] + half_table[:2], axis=-1)
    hit = in_slab & inside_xy
    edge_b, edge_k = np.nonzero(in_slab & near_xy & ~inside_xy)
    if len(edge_k):
        n = len(edge_k)
        table = (np.broadcast_to(centre_table, (n, 3)), np.broadcast_to(np.eye(3), (n, 3, 3)),
                 np.broadcast_to(half_table, (n, 3)))
        hit[edge_b, edge_k] = boxes_overlap(*table, centres[edge_b, edge_k], rot[edge_k], halves[edge_b, edge_k, :, 0])
    return hit.any(axis=0)


def candidate_mask(model: ObjectModel, world_from_object: np.ndarray, world_from_grasp: np.ndarray,
                   opening: np.ndarray, params: CandidateParams) -> tuple[np.ndarray, np.ndarray]:
    """Filters and score for one object's grasps (module docstring).

    Args:
        model: the object.
        world_from_object: (4, 4) object pose.
        world_from_grasp: (K, 4, 4) grasp tip frames in the world.
        opening: (K,) openings, metres.
        params: filter settings.
    Returns:
        keep (K,) bool and score S(P) (K,).
    """
    o = world_from_object[:3, 3]
    a = world_from_grasp[:, :3, 0]
    grasp_pos = world_from_grasp[:, :3, 3]
    pre_pos = grasp_pos - params.approach_distance_m * a
    bearing = np.array([o[0], o[1], 0.0])
    bearing_angle = _angle(a, bearing)
    keep = bearing_angle < params.max_bearing_angle_rad
    keep &= _angle(a, np.array([0.0, 0.0, -1.0])) < params.max_downward_angle_rad
    if model.is_elongated:
        m = world_from_object[:3, :3] @ model.main_axis
        if np.arccos(min(1.0, abs(m[2]))) > params.tilt_threshold_rad:
            up = np.array([0.0, 0.0, 1.0]) - m[2] * m
            up /= np.linalg.norm(up)
            keep &= (pre_pos - o) @ up >= -1e-9
    min_z = params.table_top_z_m + params.table_clearance_m
    keep &= (grasp_pos[:, 2] >= min_z) & (pre_pos[:, 2] >= min_z)
    idx = np.flatnonzero(keep)
    if len(idx):
        world_from_pre = world_from_grasp[idx].copy()
        world_from_pre[:, :3, 3] = pre_pos[idx]
        both = np.concatenate([world_from_grasp[idx], world_from_pre])
        blocked = _hits_table(both, np.concatenate([opening[idx], opening[idx]]), params).reshape(2, -1).any(axis=0)
        keep[idx[blocked]] = False
    score = 1.0 - np.linalg.norm(pre_pos - np.asarray(params.score_reference_m), axis=1) + np.cos(bearing_angle)
    return keep, score


CLOSING_REGION_MARGIN_M = 0.002


def closing_region_blocked(world_from_grasp: np.ndarray, opening: np.ndarray, obstacles: list[tuple]) -> np.ndarray:
    """(K,) bool: the space between the finger pads overlaps an obstacle, so the fingers would
    close on it (or on both it and the target) instead of the target alone.

    The region is the box swept by the pads while closing, in the tip frame: x within
    +/- FINGERTIP_AHEAD_M (the pad length), y within +/- opening / 2, z within +/- FINGER_WIDTH_M / 2,
    each grown by CLOSING_REGION_MARGIN_M: a pad that only grazes a wider object below the target
    (a can on a wider can) stops on that one.

    Args:
        world_from_grasp: (K, 4, 4) tip frames at the grasp.
        opening: (K,) openings, metres.
        obstacles: [(shape, half_extents (3,), world_from_obstacle (4, 4))] for the other objects
            (shape "box" or "cylinder"; unknown clusters as boxes).
    """
    k = len(world_from_grasp)
    blocked = np.zeros(k, dtype=bool)
    if k == 0 or not obstacles:
        return blocked
    half = np.stack([np.full(k, FINGERTIP_AHEAD_M), np.asarray(opening) / 2.0, np.full(k, FINGER_WIDTH_M / 2.0)], 1)
    half = half + CLOSING_REGION_MARGIN_M
    for shape, half_extents, world_from_obstacle in obstacles:
        obstacle_from_grasp = invert_transform(world_from_obstacle) @ world_from_grasp
        blocked |= gripper_overlaps_object(shape, half_extents, obstacle_from_grasp[:, :3, 3],
                                           obstacle_from_grasp[:, :3, :3], half)
    return blocked


def closing_region_clear(candidates: list[GraspCandidate], scene: Scene, catalogue: Catalogue) -> np.ndarray:
    """(K,) bool: True where the pads close on the candidate's own object alone (see
    closing_region_blocked), for candidates of any scene objects."""
    clear = np.ones(len(candidates), dtype=bool)
    obstacles = _obstacles(scene, catalogue)
    for name in {c.object_name for c in candidates}:
        idx = np.array([k for k, c in enumerate(candidates) if c.object_name == name])
        grasps = np.stack([candidates[k].world_from_grasp for k in idx])
        opening = np.array([candidates[k].opening_m for k in idx])
        others = [(shape, half, t) for other, shape, half, t in obstacles if other != name]
        clear[idx] = ~closing_region_blocked(grasps, opening, others)
    return clear


def _obstacles(scene: Scene, catalogue: Catalogue) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """(name, shape, half_extents, world_from_obstacle) of every scene object and unknown box."""
    models = [(o, catalogue.get(o.name)) for o in scene.objects if o.name in catalogue]
    out = [(o.name, m.shape, np.asarray(m.half_extents), o.world_from_object) for o, m in models]
    for k, (centre, half) in enumerate(scene.unknown):
        t = np.eye(4)
        t[:3, 3] = centre
        out.append((f"unknown_{k}", "box", np.asarray(half, dtype=float), t))
    return out


def select_candidates(scene: Scene, catalogue: Catalogue, database: GraspDatabase,
                      params: CandidateParams | None = None) -> list[GraspCandidate]:
    """World-frame grasp candidates for every scene object, in scene order then database order.

    Args:
        scene: objects with world poses.
        catalogue: their models.
        database: grasps per object name.
        params: filters and score settings (default CandidateParams()).
    Returns:
        Kept candidates with ``score`` = S(P) and ``obstruction`` = 0.
    Raises:
        ValueError: a scene object missing from the catalogue or the database.
    """
    params = params or CandidateParams()
    out: list[GraspCandidate] = []
    for obj in scene.objects:
        if obj.name not in catalogue:
            raise ValueError(f"scene object {obj.name!r} is not in the catalogue ({', '.join(catalogue.names)})")
        grasps = database.for_object(obj.name)
        if len(grasps) == 0:
            continue
        model = catalogue.get(obj.name)
        world_from_object = canonical_world_from_object(model, obj.world_from_object)
        world_from_grasp = np.matmul(world_from_object, grasps.object_from_grasp)
        keep, score = candidate_mask(model, world_from_object, world_from_grasp, grasps.opening_m, params)
        kept = np.flatnonzero(keep)
        columns = (grasps.opening_m[kept].tolist(), grasps.roll_rad[kept].tolist(), grasps.quality[kept].tolist(),
                   score[kept].tolist())
        for k, opening, roll, quality, s in zip(kept.tolist(), *columns, strict=True):
            out.append(GraspCandidate(obj.name, k, world_from_grasp[k], opening, roll, quality, s, 0.0,
                                      params.approach_distance_m))
    return out
