"""Candidate selection: the reference's angle filters, the tilted-object lower-side filter, the table
filters and the relative pose score S(P)."""

from pathlib import Path

import numpy as np
import pytest

from od_grasp_planner.candidates import (
    CandidateParams,
    _candidate_records,
    _hits_table,
    _overlaps_aligned_box,
    angle_prefilter,
    candidate_mask,
    record_fields,
    select_candidates,
)
from od_grasp_planner.grasp_stability import boxes_overlap
from od_grasp_planner.plan_types import GraspCandidate
from od_grasp_planner.robot_description import gripper_boxes
from od_grasp_planner.scene_files import Scene, SceneObject, load_scene_file
from od_grasp_planner.transforms import (
    angle_between,
    make_transform,
    quaternion_to_matrix,
    rotation_about_axis,
)
from tests.conftest import scene_object

SCENES = Path(__file__).resolve().parents[2].parent / "shared" / "scenes" / "zhao2021"
TABLE_TOP = 0.02


_obj = scene_object


def _box_points(world_from_tip, opening, n=5):
    u = np.linspace(-1, 1, n)
    grid = np.stack(np.meshgrid(u, u, u, indexing="ij"), -1).reshape(-1, 3)
    pts = [grid * half + centre for centre, half in gripper_boxes(opening)]
    return np.concatenate(pts) @ world_from_tip[:3, :3].T + world_from_tip[:3, 3]


def test_standing_can_passes_the_angle_filters_and_scores(catalogue, database):
    scene = Scene([_obj("leshi", np.eye(3), [0.65, 0.05, TABLE_TOP + 0.103])])
    cands = select_candidates(scene, catalogue, database)
    assert len(cands) > 20
    o = scene.objects[0].pose[:3]
    bearing = np.array([o[0], o[1], 0.0])
    for c in cands:
        a = c.approach
        assert angle_between(a, bearing) < 1.6
        assert angle_between(a, np.array([0.0, 0.0, -1.0])) < 1.6
        p = c.world_from_pregrasp[:3, 3]
        expected = 1 - np.linalg.norm(p - np.array([0.0, 0.0, 0.1])) + np.cos(angle_between(a, bearing))
        assert c.score == pytest.approx(expected)
        assert np.allclose(p, c.world_from_grasp[:3, 3] - 0.05 * a)
    approaches = np.array([c.approach for c in cands])
    assert np.any((np.abs(approaches[:, 2]) < 0.05) & (approaches @ bearing / np.linalg.norm(bearing) > 0.95))
    assert np.any(approaches[:, 2] < -0.99)  # top grasps
    # The database grasps that point back at the robot were all dropped.
    all_world = np.einsum("ij,kj->ki", scene.objects[0].world_from_object[:3, :3],
                          database.for_object("leshi").object_from_grasp[:, :3, 0])
    assert len(cands) < np.sum(all_world @ bearing > -1.0)


def test_no_candidate_reaches_into_the_table(catalogue, database):
    lying = rotation_about_axis(np.array([1.0, 0, 0]), np.pi / 2)
    scene = Scene([_obj("mofang", np.eye(3), [0.6, -0.05, TABLE_TOP + 0.03]),
                   _obj("weiquan", lying, [0.7, 0.05, TABLE_TOP + 0.023])])
    cands = select_candidates(scene, catalogue, database)
    assert {c.object_name for c in cands} == {"mofang", "weiquan"}
    for c in cands:
        for pose in (c.world_from_grasp, c.world_from_pregrasp):
            pts = _box_points(pose, c.opening_m)
            over_table = (np.abs(pts[:, 0] - 0.65) <= 0.25) & (np.abs(pts[:, 1]) <= 0.25)
            assert np.all(pts[over_table, 2] >= TABLE_TOP - 1e-9)
            assert pose[2, 3] >= TABLE_TOP + 0.005


def test_table_test_matches_the_separating_axis_test_near_the_edges():
    rng = np.random.default_rng(4)
    k = 400
    tips = np.tile(np.eye(4), (k, 1, 1))
    q = rng.normal(size=(k, 4))
    tips[:, :3, :3] = quaternion_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))
    tips[:, :3, 3] = np.column_stack([rng.uniform(0.3, 1.0, k), rng.uniform(-0.35, 0.35, k), rng.uniform(-0.1, 0.2, k)])
    opening = rng.uniform(0.0, 0.14, k)
    got = _hits_table(tips, opening, CandidateParams())
    expected = np.zeros(k, dtype=bool)
    for i in range(k):
        for centre, half in gripper_boxes(opening[i]):
            expected[i] |= bool(boxes_overlap(np.array([0.65, 0.0, 0.01]), np.eye(3), np.array([0.25, 0.25, 0.01]),
                                              tips[i, :3, :3] @ centre + tips[i, :3, 3], tips[i, :3, :3], half))
    assert np.array_equal(got, expected)
    assert 50 < expected.sum() < k - 50


def test_batched_mask_equals_the_reference_formulas_bit_for_bit():
    """candidate_mask (angles written out per component, the table test of the grasp and pre-grasp
    frames sharing their rotations) gives the values of angle_between and of _hits_table on the
    concatenated frames, exactly."""
    rng = np.random.default_rng(11)
    k = 3000
    tips = np.tile(np.eye(4), (k, 1, 1))
    q = rng.normal(size=(k, 4))
    tips[:, :3, :3] = quaternion_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))
    tips[:, :3, 3] = np.column_stack([rng.uniform(0.4, 0.9, k), rng.uniform(-0.3, 0.3, k), rng.uniform(0.0, 0.25, k)])
    opening = rng.uniform(0.0, 0.14, k)
    position = tips[:, :3, 3] + rng.normal(0.0, 0.03, (k, 3))
    position[:5, :2] = 0.0  # zero bearings: angle 0 by convention
    params = CandidateParams()
    keep, score = candidate_mask(tips, opening, position, [], params)
    a, bearing = tips[:, :3, 0], position * np.array([1.0, 1.0, 0.0])
    pre = tips.copy()
    pre[:, :3, 3] -= params.approach_distance_m * a
    expected = (angle_between(a, bearing) < 1.6) & (angle_between(a, np.array([0.0, 0.0, -1.0])) < 1.6)
    expected &= (tips[:, 2, 3] >= 0.025) & (pre[:, 2, 3] >= 0.025)
    expected &= ~(_hits_table(tips, opening, params) | _hits_table(pre, opening, params))
    assert np.array_equal(keep, expected) and 300 < keep.sum() < k - 300
    distance = np.linalg.norm(pre[:, :3, 3] - np.array([0.0, 0.0, 0.1]), axis=1)
    reference = 1.0 - distance + np.cos(angle_between(a, bearing))
    assert np.array_equal(score, reference)


def test_aligned_box_test_is_the_separating_axis_test():
    rng = np.random.default_rng(8)
    n = 5000
    q = rng.normal(size=(n, 4))
    rot = quaternion_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))
    rot[:200] = np.eye(3)  # aligned boxes, some exactly touching the face x = +half
    half_a, half_b = np.array([0.25, 0.25, 0.01]), rng.uniform(0.005, 0.12, (n, 3))
    offset = rng.uniform(-0.4, 0.4, (n, 3))
    offset[:100] = [[half_a[0] + h, 0.0, 0.0] for h in half_b[:100, 0]]
    expected = boxes_overlap(np.zeros((n, 3)), np.broadcast_to(np.eye(3), (n, 3, 3)), np.broadcast_to(half_a, (n, 3)),
                             offset, rot, half_b)
    assert np.array_equal(_overlaps_aligned_box(half_a, offset, rot, half_b), expected)
    assert 500 < expected.sum() < n - 500 and expected[:100].all()


def test_fast_records_equal_dataclass_records():
    pose = np.eye(4)
    fields = record_fields("mofang", 3, 0.08, 0.5, 0.9, 0.05)
    fast = _candidate_records([fields], [pose], [1.2])[0]
    assert fields["world_from_grasp"] is None and fields["score"] == 0.0  # the fields are copied, not changed
    slow = GraspCandidate("mofang", 3, pose, 0.08, 0.5, 0.9, 1.2, 0.0, 0.05)
    assert type(fast) is GraspCandidate and vars(fast).keys() == vars(slow).keys()
    assert all(vars(fast)[k] is vars(slow)[k] or vars(fast)[k] == vars(slow)[k] for k in vars(slow))
    with pytest.raises(AttributeError):
        fast.score = 0.0  # still frozen


def test_lower_side_of_a_leaning_can_is_dropped(catalogue, database):
    tilt = rotation_about_axis(np.array([0.0, 1.0, 0.0]), np.deg2rad(-45))  # top leans towards the robot
    scene = Scene([_obj("leshi", tilt, [0.65, 0.0, 0.12])])
    kept = select_candidates(scene, catalogue, database)
    everything = select_candidates(scene, catalogue, database, CandidateParams(tilt_threshold_rad=np.pi))
    axis = tilt @ np.array([0.0, 0.0, 1.0])
    up = np.array([0.0, 0.0, 1.0]) - axis[2] * axis
    up /= np.linalg.norm(up)
    o = np.array([0.65, 0.0, 0.12])
    side = np.array([(c.world_from_pregrasp[:3, 3] - o) @ up for c in everything])
    assert np.sum(side < 0) > 5
    assert len(kept) == np.sum(side >= -1e-9)
    assert all((c.world_from_pregrasp[:3, 3] - o) @ up >= -1e-9 for c in kept)


def test_upright_can_is_not_subject_to_the_lower_side_filter(catalogue, database):
    slight = rotation_about_axis(np.array([0.0, 1.0, 0.0]), 0.1)  # below the 0.17 rad threshold
    scene = Scene([_obj("leshi", slight, [0.65, 0.0, 0.125])])
    a = select_candidates(scene, catalogue, database)
    b = select_candidates(scene, catalogue, database, CandidateParams(tilt_threshold_rad=np.pi))
    assert len(a) == len(b)


def test_unknown_object_raises_value_error(catalogue, database):
    with pytest.raises(ValueError, match="teapot"):
        select_candidates(Scene([SceneObject("teapot", np.array([0.6, 0, 0.1, 0, 0, 0, 1.0]))]), catalogue, database)


def test_published_scenes_give_candidates_for_every_object(catalogue, database):
    if not SCENES.is_dir():
        pytest.skip(f"published scenes not found at {SCENES}")
    files = sorted(SCENES.glob("*/*.txt"))
    assert len(files) >= 100
    for path in files:
        scene = load_scene_file(path, catalogue)
        cands = select_candidates(scene, catalogue, database)
        names = {c.object_name for c in cands}
        assert names == set(scene.names), (path.name, set(scene.names) - names)
        assert all(np.isfinite(c.score) for c in cands)


def test_closing_region_bounding_spheres_skip_only_rows_the_exact_test_clears(catalogue, database):
    # closing_region_blocked tests only rows near an obstacle; the exact test on every row gives
    # the same answer (published-like clutter: two cans and a box a few cm apart).
    from od_grasp_planner.candidates import CLOSING_REGION_MARGIN_M, _obstacles, closing_region_blocked
    from od_grasp_planner.grasp_stability import gripper_overlaps_object
    from od_grasp_planner.robot_description import FINGER_WIDTH_M, FINGERTIP_AHEAD_M
    from od_grasp_planner.transforms import invert_transform

    scene = Scene([SceneObject("leshi", np.array([0.60, 0.00, 0.123, 0, 0, 0, 1])),
                   SceneObject("weiquan", np.array([0.66, 0.06, 0.06, 0, 0, 0, 1])),
                   SceneObject("mofang", np.array([0.60, -0.09, 0.05, 0, 0, 0, 1]))])
    candidates = select_candidates(scene, catalogue, database)
    for name in scene.names:
        rows = [c for c in candidates if c.object_name == name]
        grasps = np.stack([c.world_from_grasp for c in rows])
        opening = np.array([c.opening_m for c in rows])
        others = [(shape, half, t) for other, shape, half, t in _obstacles(scene, catalogue) if other != name]
        half = np.stack([np.full(len(rows), FINGERTIP_AHEAD_M), opening / 2.0,
                         np.full(len(rows), FINGER_WIDTH_M / 2.0)], 1) + CLOSING_REGION_MARGIN_M
        exact = np.zeros(len(rows), dtype=bool)
        for shape, half_extents, world_from_obstacle in others:
            obstacle_from_grasp = invert_transform(world_from_obstacle) @ grasps
            exact |= gripper_overlaps_object(shape, half_extents, obstacle_from_grasp[:, :3, 3],
                                             obstacle_from_grasp[:, :3, :3], half)
        np.testing.assert_array_equal(closing_region_blocked(grasps, opening, others), exact)
        assert 0 < exact.sum() < len(rows)  # some rows blocked, some clear: the test can fail


def test_angle_prefilter_keeps_every_grasp_the_mask_keeps(catalogue, database):
    rng = np.random.default_rng(4)
    params = CandidateParams()
    dropped = 0
    for name in catalogue.names:
        grasps = database.for_object(name)
        for _ in range(5):
            q = rng.normal(size=4)
            world_from_object = make_transform(quaternion_to_matrix(q / np.linalg.norm(q)),
                                               np.array([rng.uniform(0.4, 0.9), rng.uniform(-0.3, 0.3), 0.6]))
            world_from_grasp = world_from_object @ grasps.object_from_grasp
            position = np.broadcast_to(world_from_object[:3, 3], (len(grasps), 3))
            keep, _ = candidate_mask(world_from_grasp, grasps.opening_m, position, [], params)
            rows = angle_prefilter(grasps.object_from_grasp[:, :3, 0], world_from_object, params)
            assert set(np.flatnonzero(keep)) <= set(rows.tolist())
            dropped += len(grasps) - len(rows)
    assert dropped > 0
