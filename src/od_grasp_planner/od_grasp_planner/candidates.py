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

import weakref
from dataclasses import dataclass

import numpy as np

from od_grasp_planner.grasp_database import GraspDatabase, GraspSet, gripper_boxes_batch
from od_grasp_planner.grasp_stability import gripper_overlaps_object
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


def _hits_table(world_from_tip: np.ndarray, opening: np.ndarray, params: CandidateParams) -> np.ndarray:
    """(K,) bool: a gripper box at these tip frames overlaps the table box (see _frames_hit_table)."""
    local = np.stack([c for c, _ in gripper_boxes_batch(opening)])
    return _frames_hit_table(world_from_tip[:, :3, :3], world_from_tip[None, :, :3, 3], local, params)[0]


_BOX_HALVES = np.stack([h[0] for _, h in gripper_boxes_batch(np.zeros(1))])  # (3, 3): the same for every opening
_LOCAL_BOXES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _local_box_centres(grasps: GraspSet) -> np.ndarray:
    """(3, K, 3) centres of the palm, finger and tip boxes in each grasp's tip frame at its opening
    (gripper_boxes_batch), computed once per grasp set (the database's sets do not change)."""
    local = _LOCAL_BOXES.get(grasps)
    if local is None:
        local = np.stack([c for c, _ in gripper_boxes_batch(grasps.opening_m)])
        local.flags.writeable = False
        _LOCAL_BOXES[grasps] = local
    return local


def _frames_hit_table(rot: np.ndarray, pos: np.ndarray, local: np.ndarray, params: CandidateParams) -> np.ndarray:
    """(F, K) bool: a gripper box at tip frame (rot[k], pos[f, k]) overlaps the table box.

    Args:
        rot: (K, 3, 3) tip rotations, shared by the F positions of a grasp (grasp, pre-grasp).
        pos: (F, K, 3) tip positions, metres.
        local: (3, K, 3) box centres in the tip frame (palm, fingers, tip; _local_box_centres).
        params: the table box.

    A box whose z range meets the table slab and whose xy extent lies inside the table rectangle
    overlaps it; one crossing the rectangle's edge gets the exact separating-axis test. The box
    centres (R c + p) and world half extents (|R| h) are summed column by column over all
    boxes and tip frames at once (no per-frame 3 x 3 products), heights first.
    """
    half_table = np.array([*params.table_half_size_xy_m, params.table_thickness_m / 2])
    centre_table = np.array([*params.table_centre_xy_m, params.table_top_z_m - params.table_thickness_m / 2])
    halves = _BOX_HALVES
    # Heights first: most boxes are above the table slab, and only those in it need the rest.
    offset_z = rot[None, :, 2, 0] * local[:, :, 0]  # (3, K): the same for every position of a grasp
    reach_z = np.abs(rot[None, :, 2, 0]) * halves[:, None, 0]
    centre_z = pos[None, :, :, 2] + offset_z[:, None, :]  # (3, F, K)
    for j in (1, 2):
        centre_z += (rot[None, :, 2, j] * local[:, :, j])[:, None, :]
        reach_z += np.abs(rot[None, :, 2, j]) * halves[:, None, j]
    hit = np.zeros(centre_z.shape, dtype=bool)
    slab_b, slab_f, slab_k = np.nonzero(np.abs(centre_z - centre_table[2]) <= reach_z[:, None, :] + half_table[2])
    if len(slab_k) == 0:
        return hit.any(axis=0)
    r, c = rot[slab_k, :2], local[slab_b, slab_k]  # (S, 2, 3), (S, 3)
    h = halves[slab_b]
    centre_xy = pos[slab_f, slab_k, :2] + r[:, :, 0] * c[:, 0:1]  # (S, 2) world
    reach_xy = np.abs(r[:, :, 0]) * h[:, 0:1]
    for j in (1, 2):
        centre_xy += r[:, :, j] * c[:, j : j + 1]
        reach_xy += np.abs(r[:, :, j]) * h[:, j : j + 1]
    offset = np.abs(centre_xy - centre_table[:2])
    inside = (offset[:, 0] + reach_xy[:, 0] <= half_table[0]) & (offset[:, 1] + reach_xy[:, 1] <= half_table[1])
    near = (offset[:, 0] <= reach_xy[:, 0] + half_table[0]) & (offset[:, 1] <= reach_xy[:, 1] + half_table[1])
    hit[slab_b, slab_f, slab_k] = inside
    edge = np.flatnonzero(near & ~inside)
    if len(edge):
        eb, ef, ek = slab_b[edge], slab_f[edge], slab_k[edge]
        centre = np.column_stack([centre_xy[edge], centre_z[eb, ef, ek]])
        hit[eb, ef, ek] = _overlaps_aligned_box(half_table, centre - centre_table, rot[ek], halves[eb])
    return hit.any(axis=0)


_I1, _I2 = np.repeat([1, 2, 0], 3), np.repeat([2, 0, 1], 3)  # the 9 edge-pair axes a_i x b_j
_J, _J1, _J2 = np.tile([0, 1, 2], 3), np.tile([1, 2, 0], 3), np.tile([2, 0, 1], 3)
_I = np.repeat([0, 1, 2], 3)


def _overlaps_aligned_box(half_a: np.ndarray, offset: np.ndarray, axes_b: np.ndarray, half_b: np.ndarray) -> np.ndarray:
    """grasp_stability.boxes_overlap for one world-aligned box A (half sizes (3,))
    against n oriented boxes B at ``offset`` = centre_b - centre_a (n, 3) with rotations
    axes_b (n, 3, 3) and half sizes (n, 3): the same separating-axis test and terms with A's axes
    the identity (B's axes in A's frame are axes_b itself), the nine edge axes in one step."""
    r, t = axes_b, offset
    abs_r = np.abs(r) + 1e-9
    sep = np.any(np.abs(t) > half_a + np.sum(abs_r * half_b[:, None, :], axis=2), axis=1)
    t_b = np.sum(r * t[:, :, None], axis=1)
    sep |= np.any(np.abs(t_b) > half_b + np.sum(abs_r * half_a[None, :, None], axis=1), axis=1)
    ra = half_a[_I1] * abs_r[:, _I2, _J] + half_a[_I2] * abs_r[:, _I1, _J]  # (n, 9)
    rb = half_b[:, _J1] * abs_r[:, _I, _J2] + half_b[:, _J2] * abs_r[:, _I, _J1]
    dist = np.abs(t[:, _I2] * r[:, _I1, _J] - t[:, _I1] * r[:, _I2, _J])
    sep |= np.any(dist > ra + rb, axis=1)
    return ~sep


def candidate_mask(world_from_grasp: np.ndarray, opening: np.ndarray, object_position: np.ndarray,
                   lower_side_tests: list[tuple[slice, np.ndarray, np.ndarray]],
                   params: CandidateParams, local_boxes: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Filters and score for the grasps of several objects at once (module docstring).

    Args:
        world_from_grasp: (K, 4, 4) grasp tip frames in the world.
        opening: (K,) openings, metres.
        object_position: (K, 3) world position o of each grasp's object, metres.
        lower_side_tests: (rows, o (3,), u (3,)) per tilted elongated object: its grasps' rows and
            the unit vector u perpendicular to its main axis that points most upward.
        params: filter settings.
        local_boxes: (3, K, 3) gripper box centres in the tip frames (_local_box_centres), or
            None to compute them from ``opening``.
    Returns:
        keep (K,) bool and score S(P) (K,).

    The angles are transforms.angle_between's, written out per component (the same products and
    sums in the same order, so the same values): the bearing b = (o_x, o_y, 0) and -z.
    """
    a = world_from_grasp[:, :3, 0]
    grasp_pos = world_from_grasp[:, :3, 3]
    pre_pos = grasp_pos - params.approach_distance_m * a
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    norm_a = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    o0, o1 = object_position[:, 0], object_position[:, 1]
    denom = norm_a * np.sqrt(o0 * o0 + o1 * o1)
    positive = denom > 0
    cos = np.clip((a0 * o0 + a1 * o1) / np.where(positive, denom, 1.0), -1.0, 1.0)
    bearing_angle = np.where(positive, np.arccos(cos), 0.0)
    keep = bearing_angle < params.max_bearing_angle_rad
    positive = norm_a > 0
    down = np.where(positive, np.arccos(np.clip(-a2 / np.where(positive, norm_a, 1.0), -1.0, 1.0)), 0.0)
    keep &= down < params.max_downward_angle_rad
    for rows, o, up in lower_side_tests:
        keep[rows] &= (pre_pos[rows] - o) @ up >= -1e-9
    min_z = params.table_top_z_m + params.table_clearance_m
    keep &= (grasp_pos[:, 2] >= min_z) & (pre_pos[:, 2] >= min_z)
    idx = np.flatnonzero(keep)
    if len(idx):
        if local_boxes is None:
            local_boxes = np.stack([c for c, _ in gripper_boxes_batch(opening)])
        pos = np.stack([grasp_pos[idx], pre_pos[idx]])  # (2, n, 3): at the grasp and at the pre-grasp
        blocked = _frames_hit_table(world_from_grasp[idx, :3, :3], pos, local_boxes[:, idx], params).any(axis=0)
        keep[idx[blocked]] = False
    reference = params.score_reference_m
    d0, d1, d2 = pre_pos[:, 0] - reference[0], pre_pos[:, 1] - reference[1], pre_pos[:, 2] - reference[2]
    score = 1.0 - np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) + np.cos(bearing_angle)
    return keep, score


def _lower_side_up(model: ObjectModel, world_from_object: np.ndarray, params: CandidateParams) -> np.ndarray | None:
    """u for the lower-side filter (module docstring), or None when the filter does not apply."""
    if not model.is_elongated:
        return None
    m = world_from_object[:3, :3] @ model.main_axis
    if np.arccos(min(1.0, abs(m[2]))) <= params.tilt_threshold_rad:
        return None
    up = np.array([0.0, 0.0, 1.0]) - m[2] * m
    up /= np.linalg.norm(up)
    return up


def record_fields(name: str, grasp_id: int, opening_m: float, roll_rad: float, quality: float,
                  approach_distance_m: float) -> dict:
    """A GraspCandidate's fields that do not depend on the object's pose (``world_from_grasp``
    None and ``score`` 0 until _candidate_records fills them in; obstruction 0)."""
    return {"object_name": name, "grasp_id": grasp_id, "world_from_grasp": None, "opening_m": opening_m,
            "roll_rad": roll_rad, "quality": quality, "score": 0.0, "obstruction": 0.0,
            "approach_distance_m": approach_distance_m}


_RECORD_FIELDS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _set_record_fields(grasps: GraspSet, name: str, approach_distance_m: float) -> list[dict]:
    """record_fields of every grasp of a set, built once per (set, object name, approach distance)."""
    per_set = _RECORD_FIELDS.setdefault(grasps, {})
    fields = per_set.get((name, approach_distance_m))
    if fields is None:
        fields = [record_fields(name, k, w, r, q, approach_distance_m) for k, (w, r, q) in
                  enumerate(zip(grasps.opening_m.tolist(), grasps.roll_rad.tolist(), grasps.quality.tolist(),
                                strict=True))]
        per_set[(name, approach_distance_m)] = fields
    return fields


def _candidate_records(fields: list[dict], world_from_grasp: list[np.ndarray],
                       score: list[float]) -> list[GraspCandidate]:
    """GraspCandidate records from record_fields (copied, never changed) with their pose and score,
    built without the frozen dataclass's __init__ (one object.__setattr__ per field, ~3 us a
    record, was the largest cost of candidate selection); GraspCandidate has no __post_init__ to
    skip, so the records equal GraspCandidate(...)'s."""
    new, set_attr, cls = object.__new__, object.__setattr__, GraspCandidate
    out = []
    append = out.append
    for template, pose, s in zip(fields, world_from_grasp, score, strict=True):
        values = template.copy()
        values["world_from_grasp"] = pose
        values["score"] = s
        record = new(cls)
        set_attr(record, "__dict__", values)
        append(record)
    return out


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
    # Bounding spheres first: a region (centred on the tip) whose centre is farther from the
    # obstacle's centre than the two half-diagonals cannot overlap it, so only the near rows
    # get the exact (costly: ~0.1 ms a row for a cylinder) test; the result is the same.
    centres = world_from_grasp[:, :3, 3]
    region_radius = np.linalg.norm(half, axis=1)
    for shape, half_extents, world_from_obstacle in obstacles:
        reach = region_radius + float(np.linalg.norm(half_extents)) + 1e-9
        near = np.flatnonzero(np.linalg.norm(centres - world_from_obstacle[:3, 3], axis=1) <= reach)
        if len(near) == 0:
            continue
        obstacle_from_grasp = invert_transform(world_from_obstacle) @ world_from_grasp[near]
        blocked[near] |= gripper_overlaps_object(shape, half_extents, obstacle_from_grasp[:, :3, 3],
                                                 obstacle_from_grasp[:, :3, :3], half[near])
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


_LOCAL_APPROACH: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_PREFILTER_MARGIN = 1e-9  # cosines; the exact angles differ from the object-frame ones by ~1e-15


def _local_approach(grasps: GraspSet) -> np.ndarray:
    """(K, 3) approach axes of the grasps in the object frame (contiguous), once per grasp set."""
    local = _LOCAL_APPROACH.get(grasps)
    if local is None:
        local = np.ascontiguousarray(grasps.object_from_grasp[:, :3, 0])
        local.flags.writeable = False
        _LOCAL_APPROACH[grasps] = local
    return local


def angle_prefilter(approach_local: np.ndarray, world_from_object: np.ndarray, params: CandidateParams) -> np.ndarray:
    """Indices of the grasps that may pass the two angle filters of candidate_mask, from their
    object-frame approaches (K, 3) without moving them into the world: with R = the object's
    rotation and a_w = R a, ``a_w . b / |b| = a . (R^T b) / |b|`` (b = (o_x, o_y, 0)) and
    ``-a_w . z = a . (-R^T z)``; angle < theta <=> cos(angle) > cos(theta) for theta in [0, pi].
    Kept with _PREFILTER_MARGIN to spare: a superset of the grasps candidate_mask keeps, which
    then decides on each exactly (so the candidates are the same)."""
    rot = world_from_object[:3, :3]
    keep = np.ones(len(approach_local), dtype=bool)
    bearing = np.array([world_from_object[0, 3], world_from_object[1, 3], 0.0])
    norm = float(np.linalg.norm(bearing))
    if norm > 0 and params.max_bearing_angle_rad < np.pi:
        keep &= approach_local @ (rot.T @ bearing / norm) > np.cos(params.max_bearing_angle_rad) - _PREFILTER_MARGIN
    if params.max_downward_angle_rad < np.pi:
        keep &= approach_local @ -rot[2] > np.cos(params.max_downward_angle_rad) - _PREFILTER_MARGIN
    return np.flatnonzero(keep)


def select_candidates(scene: Scene, catalogue: Catalogue, database: GraspDatabase,
                      params: CandidateParams | None = None) -> list[GraspCandidate]:
    """World-frame grasp candidates for every scene object, in scene order then database order.

    The grasps that may pass the angle filters (angle_prefilter, about a third) of all objects
    are moved into the world into one (K, 4, 4) array (one matrix product per object) and
    filtered and scored in one batch (candidate_mask).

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
    sets, poses = [], []
    for obj in scene.objects:
        if obj.name not in catalogue:
            raise ValueError(f"scene object {obj.name!r} is not in the catalogue ({', '.join(catalogue.names)})")
        grasps = database.for_object(obj.name)
        if len(grasps):
            model = catalogue.get(obj.name)
            sets.append((obj.name, model, grasps))
            poses.append(canonical_world_from_object(model, obj.world_from_object))
    if not sets:
        return []
    rows_of = [angle_prefilter(_local_approach(g), pose, params) for (_, _, g), pose in zip(sets, poses, strict=True)]
    counts = [len(r) for r in rows_of]
    starts = np.concatenate([[0], np.cumsum(counts)]).tolist()
    world_from_grasp = np.empty((starts[-1], 4, 4))
    object_position = np.empty((starts[-1], 3))
    lower_side_tests = []
    for k, ((_name, model, grasps), world_from_object, idx) in enumerate(zip(sets, poses, rows_of, strict=True)):
        rows = slice(starts[k], starts[k + 1])
        np.matmul(world_from_object, grasps.object_from_grasp[idx], out=world_from_grasp[rows])
        object_position[rows] = world_from_object[:3, 3]
        up = _lower_side_up(model, world_from_object, params)
        if up is not None:
            lower_side_tests.append((rows, world_from_object[:3, 3], up))
    opening = np.concatenate([g.opening_m[idx] for (_, _, g), idx in zip(sets, rows_of, strict=True)])
    local_boxes = np.concatenate([_local_box_centres(g)[:, idx] for (_, _, g), idx in zip(sets, rows_of, strict=True)],
                                 axis=1)
    keep, score = candidate_mask(world_from_grasp, opening, object_position, lower_side_tests, params, local_boxes)
    kept = np.flatnonzero(keep)
    bounds = np.searchsorted(kept, starts).tolist()  # kept rows of set k: kept[bounds[k]:bounds[k + 1]]
    fields = []
    for k, ((name, _, grasps), idx) in enumerate(zip(sets, rows_of, strict=True)):
        grasp_ids = idx[kept[bounds[k] : bounds[k + 1]] - starts[k]].tolist()
        fields += map(_set_record_fields(grasps, name, params.approach_distance_m).__getitem__, grasp_ids)
    return _candidate_records(fields, list(world_from_grasp[kept]), score[kept].tolist())
