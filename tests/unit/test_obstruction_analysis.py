"""Obstruction analysis: exact ray-primitive intersection, OD per candidate, the matrix on scenes whose
answer is known by inspection (leaning, stacking, occlusion), unknown obstacles, published scenes."""

from pathlib import Path

import numpy as np
import pytest

from od_grasp_planner import obstruction_analysis
from od_grasp_planner.candidates import select_candidates
from od_grasp_planner.core_benchmark import random_pile
from od_grasp_planner.grasp_stability import boxes_overlap
from od_grasp_planner.obstruction_analysis import RAY_DIRECTIONS, analyse_obstruction
from od_grasp_planner.order_search import plan_order
from od_grasp_planner.plan_types import GraspCandidate
from od_grasp_planner.ray_casting import (
    first_hit_box,
    first_hit_cylinder,
    points_in_box,
    points_in_cylinder,
    ray_box_hits,
    ray_cylinder_hits,
)
from od_grasp_planner.scene_files import Scene, load_scene_file
from od_grasp_planner.transforms import make_transform
from tests.conftest import scene_object

SCENES = Path(__file__).resolve().parents[2].parent / "shared" / "scenes" / "zhao2021"


_obj = scene_object


def _analyse(scene, catalogue, database):
    cands = select_candidates(scene, catalogue, database)
    return analyse_obstruction(scene, catalogue, cands)


# --- rays ---------------------------------------------------------------------------------------


def test_75_rays_on_the_axis_and_two_cones():
    assert RAY_DIRECTIONS.shape == (75, 3)
    assert np.allclose(np.linalg.norm(RAY_DIRECTIONS, axis=1), 1.0)
    angles = np.rad2deg(np.arccos(np.clip(-RAY_DIRECTIONS[:, 0], -1, 1)))
    assert np.sum(np.isclose(angles, 0.0)) == 1
    assert np.sum(np.isclose(angles, 10.0)) == 37 and np.sum(np.isclose(angles, 20.0)) == 37


def test_ray_box_known_values():
    half = np.array([0.1, 0.2, 0.3])
    hits = ray_box_hits(np.array([-1.0, 0.01, 0.02]), np.array([1.0, 0.0, 0.0]), half, normals=True)
    assert hits.hit and hits.t_enter == pytest.approx(0.9) and hits.t_exit == pytest.approx(1.1)
    assert np.allclose(hits.normal_enter, [-1, 0, 0]) and np.allclose(hits.normal_exit, [1, 0, 0])
    d = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    oblique = ray_box_hits(np.array([-0.3, -0.3, 0.0]), d, np.array([0.1, 0.1, 0.1]))
    assert oblique.t_enter == pytest.approx(0.2 * np.sqrt(2))
    assert not ray_box_hits(np.array([-1.0, 0.5, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([0.1, 0.1, 0.1])).hit
    assert not ray_box_hits(np.array([1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([0.1, 0.1, 0.1])).hit


def test_ray_cylinder_known_values():
    r, hh = 0.05, 0.1
    side = ray_cylinder_hits(np.array([-1.0, 0.03, 0.0]), np.array([1.0, 0.0, 0.0]), r, hh, normals=True)
    assert side.t_enter == pytest.approx(1.0 - 0.04) and side.t_exit == pytest.approx(1.04)
    assert np.allclose(side.normal_enter, [-0.8, 0.6, 0.0])
    cap = ray_cylinder_hits(np.array([0.01, 0.0, 1.0]), np.array([0.0, 0.0, -1.0]), r, hh, normals=True)
    assert cap.t_enter == pytest.approx(0.9) and np.allclose(cap.normal_enter, [0, 0, 1])
    corner = ray_cylinder_hits(np.array([-1.0, 0.0, 0.2]), np.array([1.0, 0.0, 0.0]), r, hh)
    assert not corner.hit
    assert not ray_cylinder_hits(np.array([0.06, 0.0, 1.0]), np.array([0.0, 0.0, -1.0]), r, hh).hit


@pytest.mark.parametrize("shape", ["box", "cylinder"])
def test_ray_hits_agree_with_point_sampling(shape):
    rng = np.random.default_rng(2)
    n = 400
    origins = rng.uniform(-0.3, 0.3, (n, 3))
    dirs = rng.normal(size=(n, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    half = np.array([0.05, 0.08, 0.11])
    if shape == "box":
        hits = ray_box_hits(origins, dirs, half)
        fast = np.maximum(first_hit_box(origins, dirs[:, :, None], np.broadcast_to(half, (n, 3)))[:, 0], 0.0)

        def inside(p):
            return points_in_box(p, half)
    else:
        hits = ray_cylinder_hits(origins, dirs, half[0], half[2])
        fast = first_hit_cylinder(origins, dirs[:, :, None], np.full(n, half[0]), np.full(n, half[2]))[:, 0]
        fast = np.maximum(fast, 0.0)

        def inside(p):
            return points_in_cylinder(p, half[0], half[2])
    t = np.linspace(0.0, 1.0, 4001)
    samples = origins[:, None, :] + t[None, :, None] * dirs[:, None, :]
    sampled = inside(samples)
    assert np.array_equal(hits.hit, np.isfinite(fast))
    for i in range(n):
        if sampled[i].any():
            first = t[np.argmax(sampled[i])]
            assert hits.hit[i] and fast[i] == pytest.approx(max(hits.t_enter[i], 0.0))
            assert first - 3e-4 <= fast[i] <= first + 1e-12
        elif hits.hit[i]:
            assert hits.t_exit[i] - max(hits.t_enter[i], 0.0) < 1e-3 or hits.t_enter[i] > 1.0


def test_fast_ray_kernels_handle_axis_parallel_rays():
    o = np.array([[0.01, 0.0, 1.0], [0.06, 0.0, 1.0], [-1.0, 0.0, 0.0]])
    d = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])[:, :, None]
    cyl = first_hit_cylinder(o, d, np.full(3, 0.05), np.full(3, 0.1))[:, 0]
    assert cyl[0] == pytest.approx(0.9) and np.isinf(cyl[1]) and cyl[2] == pytest.approx(0.95)
    box = first_hit_box(o, d, np.full((3, 3), 0.05))[:, 0]
    assert box[0] == pytest.approx(0.95) and np.isinf(box[1]) and box[2] == pytest.approx(0.95)


def test_culling_changes_no_value(catalogue, database, monkeypatch):
    scenes = [random_pile(catalogue, np.random.default_rng(seed)) for seed in range(3)]
    scenes.append(_leaning_scene()[0])
    culled = [_analyse(scene, catalogue, database) for scene in scenes]
    monkeypatch.setattr(obstruction_analysis, "_cone_reaches",
                        lambda obs, apex, approach: np.ones((len(apex), len(obs.column)), dtype=bool))
    for scene, fast in zip(scenes, culled, strict=True):
        full = _analyse(scene, catalogue, database)
        assert np.array_equal(fast.candidate_od, full.candidate_od)
        assert np.count_nonzero(full.candidate_od) > 0


def test_shared_ray_casts_do_not_change_values(catalogue, database):
    # Roll variants next to each other share one cast; shuffled, every candidate is cast alone.
    scene = random_pile(catalogue, np.random.default_rng(9))
    cands = select_candidates(scene, catalogue, database)
    perm = np.random.default_rng(1).permutation(len(cands))
    adjacent = analyse_obstruction(scene, catalogue, cands)
    shuffled = analyse_obstruction(scene, catalogue, [cands[i] for i in perm])
    assert np.allclose(adjacent.candidate_od[perm], shuffled.candidate_od, rtol=1e-6, atol=1e-9)
    assert np.allclose(adjacent.matrix, shuffled.matrix)


# --- OD on constructed candidates -------------------------------------------------------------------


def _candidate(name, position, approach=(1.0, 0.0, 0.0)):
    a = np.asarray(approach, dtype=float)
    a /= np.linalg.norm(a)
    y = np.cross([0.0, 0.0, 1.0], a)
    y = y / np.linalg.norm(y) if np.linalg.norm(y) > 1e-9 else np.array([0.0, 1.0, 0.0])
    rot = np.column_stack([a, y, np.cross(a, y)])
    return GraspCandidate(name, 0, make_transform(rot, np.asarray(position, dtype=float)), 0.08)


def test_od_is_point_zero_one_to_the_power_of_the_distance(catalogue):
    # mofang (cube, half 0.03) at x = 0.55; a grasp of leshi at x = 0.75 approaching along +x:
    # test point c = 0.75 - 0.05 + 0.03 = 0.73, the -a ray meets the cube's face x = 0.58 at d = 0.15.
    scene = Scene([_obj("leshi", np.eye(3), [0.75, 0.0, 0.123]), _obj("mofang", np.eye(3), [0.55, 0.0, 0.05])])
    cand = _candidate("leshi", [0.75, 0.0, 0.05])
    report = analyse_obstruction(scene, catalogue, [cand])
    assert report.candidate_od[0, 1] == pytest.approx(0.01 ** 0.15)
    assert report.candidate_od[0, 0] == 0.0 and report.candidate_od[0, 2] == 0.0
    assert report.totals[0] == pytest.approx(0.01 ** 0.15)
    assert report.candidates[0].obstruction == pytest.approx(0.01 ** 0.15)
    assert report.matrix[0, 1] == pytest.approx(0.01 ** 0.15) and report.matrix[1].sum() == 0.0
    assert report.no_candidates == ["mofang"]


def test_od_is_one_when_the_test_point_is_inside_and_zero_when_nothing_is_hit(catalogue):
    scene = Scene([_obj("leshi", np.eye(3), [0.75, 0.0, 0.123]), _obj("mofang", np.eye(3), [0.72, 0.0, 0.05])])
    inside = _candidate("leshi", [0.74, 0.0, 0.05])  # c = 0.72: the cube's centre
    clear = _candidate("leshi", [0.75, 0.0, 0.30])  # above everything, rays run back horizontally
    report = analyse_obstruction(scene, catalogue, [inside, clear])
    assert report.candidate_od[0, 1] == 1.0
    assert report.candidate_od[1, 1] == 0.0
    assert report.matrix[0, 1] == pytest.approx(0.5)


def test_cone_rays_find_an_obstacle_off_the_axis(catalogue):
    # A cube centred 5 cm beside the approach axis, 20 cm back: only the cones can reach it.
    scene = Scene([_obj("leshi", np.eye(3), [0.75, 0.0, 0.123]), _obj("mofang", np.eye(3), [0.53, 0.07, 0.05])])
    report = analyse_obstruction(scene, catalogue, [_candidate("leshi", [0.75, 0.0, 0.05])])
    assert 0.0 < report.candidate_od[0, 1] < 0.01 ** 0.15


def test_unknown_boxes_fill_the_extra_column(catalogue):
    scene = Scene([_obj("leshi", np.eye(3), [0.75, 0.0, 0.123])],
                  unknown=[(np.array([0.55, 0.0, 0.05]), np.array([0.03, 0.03, 0.03])),
                           (np.array([0.62, 0.0, 0.05]), np.array([0.01, 0.01, 0.01]))])
    report = analyse_obstruction(scene, catalogue, [_candidate("leshi", [0.75, 0.0, 0.05])])
    assert report.matrix.shape == (1, 2)
    assert report.candidate_od[0, 1] == pytest.approx(0.01 ** (0.73 - 0.63))  # the nearer box wins


def test_bad_input_raises_value_error(catalogue):
    scene = Scene([_obj("leshi", np.eye(3), [0.75, 0.0, 0.123])])
    with pytest.raises(ValueError, match="not in the scene"):
        analyse_obstruction(scene, catalogue, [_candidate("mofang", [0.6, 0.0, 0.05])])
    twice = Scene([scene.objects[0], scene.objects[0]])
    with pytest.raises(ValueError, match="unique"):
        analyse_obstruction(twice, catalogue, [])


# --- scenes with a known answer ----------------------------------------------------------------------


def _leaning_scene():
    """dingshuji (0.06 x 0.14 x 0.06) leaning at 35 degrees on the robot-side top edge of mofang."""
    th = np.deg2rad(35.0)
    axis = np.array([np.cos(th), 0.0, np.sin(th)])
    normal = np.array([-np.sin(th), 0.0, np.cos(th)])
    rot = np.column_stack([[0.0, -1.0, 0.0], axis, normal])
    centre = np.array([0.5746, 0.0, 0.0858]) + 0.001 * normal
    return Scene([_obj("mofang", np.eye(3), [0.65, 0.0, 0.05]), _obj("dingshuji", rot, centre)]), rot, centre


def test_box_leaning_on_a_box(catalogue, database):
    scene, rot, centre = _leaning_scene()
    assert not boxes_overlap(np.array([0.65, 0.0, 0.05]), np.eye(3), np.full(3, 0.03),
                             centre, rot, np.array([0.03, 0.07, 0.03]))
    report = _analyse(scene, catalogue, database)
    m = report.matrix
    assert m[0, 1] > m[1, 0] + 0.1  # the support is obstructed by the leaning box
    assert plan_order(m).order == [1, 0]


def test_can_standing_on_a_box(catalogue, database):
    scene = Scene([_obj("dingshuji", np.eye(3), [0.65, 0.0, 0.05]), _obj("wangwang", np.eye(3), [0.65, 0.0, 0.126])])
    report = _analyse(scene, catalogue, database)
    m = report.matrix
    assert m[0, 1] > m[1, 0] + 0.1
    assert plan_order(m).order == [1, 0]


def test_object_hidden_behind_another_along_the_line_of_sight(catalogue, database):
    scene = Scene([_obj("weiquan", np.eye(3), [0.72, 0.0, 0.0875]), _obj("mofang", np.eye(3), [0.55, 0.0, 0.05])])
    report = _analyse(scene, catalogue, database)
    m = report.matrix
    assert m[0, 1] > m[1, 0]
    assert plan_order(m).order == [1, 0]
    # The hidden can's side grasps from the robot's side at the cube's height are obstructed; those
    # well above the cube (top at z = 0.08) see past it over the cones (20 degrees).
    od = report.candidate_od[:, 1]
    frontal = np.array([c.object_name == "weiquan" and c.approach[0] > 0.95 for c in report.candidates])
    z = np.array([c.world_from_grasp[2, 3] for c in report.candidates])
    assert np.any(frontal & (z < 0.09)) and od[frontal & (z < 0.09)].min() > 0.3
    assert np.all(od[frontal & (z > 0.14)] < 0.1)


def test_report_shapes_and_invariants(catalogue, database):
    scene, _, _ = _leaning_scene()
    cands = select_candidates(scene, catalogue, database)
    report = analyse_obstruction(scene, catalogue, cands)
    n, k = 2, len(cands)
    assert report.names == scene.names
    assert report.matrix.shape == (n, n + 1) and report.candidate_od.shape == (k, n + 1)
    assert np.allclose(report.totals, report.candidate_od.sum(axis=1))
    assert np.all(np.diag(report.matrix[:, :n]) == 0.0)
    assert [c.grasp_id for c in report.candidates] == [c.grasp_id for c in cands]
    assert all(c.obstruction == pytest.approx(t) for c, t in zip(report.candidates, report.totals, strict=True))
    for i, name in enumerate(report.names):
        rows = [j for j, c in enumerate(cands) if c.object_name == name]
        assert np.allclose(report.matrix[i], report.candidate_od[rows].mean(axis=0))
    empty = analyse_obstruction(scene, catalogue, [])
    assert empty.matrix.shape == (2, 3) and not empty.matrix.any() and empty.no_candidates == scene.names


def test_published_scenes_give_finite_matrices(catalogue, database):
    if not SCENES.is_dir():
        pytest.skip(f"published scenes not found at {SCENES}")
    for path in sorted(SCENES.glob("*/*.txt"))[::5]:
        scene = load_scene_file(path, catalogue)
        report = _analyse(scene, catalogue, database)
        n = len(scene.objects)
        assert report.no_candidates == []
        assert report.matrix.shape == (n, n + 1) and np.all(np.isfinite(report.matrix))
        assert np.all((report.matrix >= 0) & (report.matrix <= 1))
        assert plan_order(report.matrix).optimal


def test_matrix_product_in_single_thread_blocks():
    rng = np.random.default_rng(0)
    small_a, small_b = rng.random((6, 1500)), rng.random((1500, 7))
    assert np.array_equal(obstruction_analysis._single_thread_product(small_a, small_b), small_a @ small_b)  # one call
    big_a, big_b = rng.random((20, 5700)), rng.random((5700, 21))
    blocked = obstruction_analysis._single_thread_product(big_a, big_b)
    assert np.allclose(blocked, big_a @ big_b, rtol=1e-14, atol=0.0)
