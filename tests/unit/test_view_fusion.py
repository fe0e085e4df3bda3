"""A second view fused with the first: a hidden object found, determinism, bad views, the trigger rule."""

import dataclasses

import numpy as np
import pytest

from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_planner.scene_files import TABLE_TOP_Z, Scene, SceneObject
from od_perception.perception_params import PerceptionParams
from od_perception.pose_estimation import PerceivedObject, PerceptionResult, UnknownCluster, estimate_objects
from od_perception.second_view import second_view_reasons
from od_perception.synthetic_clouds import CameraSpec, render_scene
from od_perception.view_fusion import CameraView
from od_perception.view_visibility import ViewVisibility
from od_perception.visibility import RangeImage

CAT = load_catalogue()
# The ray caster's silhouettes are exact (no lateral noise, no dropouts): no silhouette slack.
PARAMS = dataclasses.replace(PerceptionParams(), visibility_slack_cells=0)
FIRST = CameraSpec(noise_std_m=0.001)  # the default camera: above the robot, looking along +x
SECOND = dataclasses.replace(FIRST, eye_m=(0.65, -0.6, 0.75))  # sim.yaml's second_camera: the table's side


def _standing(name, x, y):
    return SceneObject(name, np.array([x, y, TABLE_TOP_Z + CAT.get(name).half_extents[2], 0, 0, 0, 1.0]))


# The cube stands right behind the tall can as the first camera sees it: not one of its points is
# in the first view; the second camera, at the side, sees both.
SCENE = Scene([_standing("leshi", 0.62, 0.0), _standing("mofang", 0.69, 0.0), _standing("wangwang", 0.60, 0.14)])


@pytest.fixture(scope="module")
def clouds():
    return render_scene(SCENE, CAT, FIRST, seed=1), render_scene(SCENE, CAT, SECOND, seed=2)


@pytest.fixture(scope="module")
def single(clouds):
    first, _ = clouds
    return estimate_objects(first.points_world, CAT, PARAMS, camera_position=first.camera_position)


def _second(cloud, **kw):
    return CameraView(kw.pop("points", cloud.points_world), cloud.camera_position, None, name="view 2", **kw)


def _fused(clouds, **kw):
    first, second = clouds
    return estimate_objects(first.points_world, CAT, PARAMS, camera_position=first.camera_position,
                            extra_views=[_second(second, **kw)])


def _near_truth(result, name, tol_mm=5.0):
    truth = next(o for o in SCENE.objects if o.name == name)
    found = [o for o in result.objects if o.name == name]
    return bool(found) and 1000 * np.linalg.norm(found[0].pose[:3] - truth.pose[:3]) < tol_mm


def test_the_cube_is_hidden_from_the_first_camera_and_seen_by_the_second(clouds):
    first, second = clouds
    assert first.visible_point_counts()[1] == 0
    assert second.visible_point_counts()[1] > 1000


def test_the_second_view_finds_the_object_hidden_in_the_first(clouds, single):
    assert not any(o.name == "mofang" for o in single.objects)
    assert _near_truth(single, "leshi") and _near_truth(single, "wangwang")
    fused = _fused(clouds)
    assert fused.warnings == []
    assert sorted(o.name for o in fused.objects) == ["leshi", "mofang", "wangwang"]
    assert all(_near_truth(fused, name) for name in ("leshi", "mofang", "wangwang"))


def test_fusion_is_deterministic(clouds):
    a, b = _fused(clouds), _fused(clouds)
    assert [o.name for o in a.objects] == [o.name for o in b.objects]
    for x, y in zip(a.objects, b.objects, strict=True):
        assert np.array_equal(x.pose, y.pose) and x.fitness == y.fitness


def test_a_cloud_given_in_its_camera_frame_is_moved_to_world_by_its_pose(clouds):
    _, second = clouds
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    world_from_cloud = np.eye(4)
    world_from_cloud[:3, :3] = q * np.sign(np.linalg.det(q))
    world_from_cloud[:3, 3] = second.camera_position
    local = (second.points_world - world_from_cloud[:3, 3]) @ world_from_cloud[:3, :3]
    fused = _fused(clouds, points=local, world_from_cloud=world_from_cloud)
    assert all(_near_truth(fused, name) for name in ("leshi", "mofang", "wangwang"))


@pytest.mark.parametrize("case, expected", [
    ("empty", "view 'view 2' dropped: empty cloud"),
    ("nan", "view 'view 2' dropped: no valid points"),
    ("stale", "view 'view 2' dropped: stale camera pose"),
    ("not rigid", "view 'view 2' dropped: world_from_cloud is not a rigid transform"),
    ("bad shape", "view 'view 2' dropped: points must be an (N, 3) array"),
])
def test_a_bad_second_view_is_dropped_with_a_warning_and_the_first_answers(clouds, single, case, expected):
    _, second = clouds
    kw = {"empty": {"points": np.zeros((0, 3))},
          "nan": {"points": np.full_like(second.points_world, np.nan)},
          "stale": {"pose_age_s": 5.0},
          "not rigid": {"world_from_cloud": np.diag([2.0, 1.0, 1.0, 1.0])},
          "bad shape": {"points": np.zeros((10, 2))}}[case]
    result = _fused(clouds, **kw)
    assert len(result.warnings) == 1 and result.warnings[0].startswith(expected), result.warnings
    assert [o.name for o in result.objects] == [o.name for o in single.objects]
    for x, y in zip(result.objects, single.objects, strict=True):
        assert np.array_equal(x.pose, y.pose)


def test_a_bad_first_view_leaves_the_result_to_the_second(clouds):
    _, second = clouds
    result = estimate_objects(np.full((100, 3), np.nan), CAT, PARAMS, extra_views=[_second(second)])
    assert result.warnings[0].startswith("view 'view 1' dropped: no valid points")
    assert _near_truth(result, "mofang") and _near_truth(result, "leshi")


def test_both_views_bad_give_the_first_views_status(clouds):
    result = estimate_objects(np.zeros((0, 3)), CAT, PARAMS, extra_views=[_second(clouds[1], pose_age_s=9.0)])
    assert result.objects == [] and result.status.name == "EMPTY_CLOUD" and len(result.warnings) == 2


def test_one_view_visibility_is_the_range_images_own():
    rng = np.random.default_rng(3)
    seen = rng.uniform([0.5, -0.2, 0.02], [0.8, 0.2, 0.2], (2000, 3))
    camera = np.array([0.25, 0.0, 0.85])
    image = RangeImage(seen, camera, 0.003)
    samples = seen[:500] + rng.normal(0, 0.01, (500, 3))
    normals = np.tile([0.0, 0.0, 1.0], (500, 1))
    assert np.array_equal(ViewVisibility([image]).classify(samples, normals, 0.006), image.classify(samples, 0.006))


def test_two_views_a_sample_one_camera_saw_through_is_free_space():
    yy, zz = np.meshgrid(np.linspace(-0.1, 0.1, 60), np.linspace(0.0, 0.2, 60))
    wall = np.column_stack([np.full(yy.size, 0.8), yy.ravel(), zz.ravel()])
    a = RangeImage(wall, np.array([0.25, 0.0, 0.1]), 0.02)  # sees the wall behind the sample
    b = RangeImage(np.zeros((0, 3)), np.array([0.6, -0.6, 0.1]), 0.02)  # saw nothing
    sample, normal = np.array([[0.6, 0.0, 0.1]]), np.array([[-0.7, -0.7, 0.0]])  # faces both cameras
    views = ViewVisibility([a, b])
    assert views.classify(sample, normal, 0.006)[0] == 2
    assert ViewVisibility([b]).classify(sample, normal, 0.006)[0] == 3


def _perceived(name, xyz):
    return PerceivedObject(name, CAT.get(name).id, np.array([*xyz, 0, 0, 0, 1.0]), 1.0, 0.001)


def test_trigger_rule_names_what_may_hide_an_object():
    on_table = _perceived("mofang", (0.6, 0.0, TABLE_TOP_Z + 0.03))
    assert second_view_reasons(PerceptionResult([on_table]), CAT) == []
    stacked = _perceived("wangwang", (0.6, 0.0, TABLE_TOP_Z + 0.06 + 0.045))
    assert second_view_reasons(PerceptionResult([on_table, stacked]), CAT) == []
    floating = second_view_reasons(PerceptionResult([stacked]), CAT)
    assert len(floating) == 1 and "nothing visible below" in floating[0]
    cluster = UnknownCluster(np.array([0.7, 0.1, 0.05]), np.array([0.02, 0.02, 0.03]), 80)
    assert "unexplained" in second_view_reasons(PerceptionResult([on_table], [cluster]), CAT)[0]
    assert second_view_reasons(PerceptionResult([on_table]), CAT, objects_left=True) == [
        "the loop is about to stop with objects left"]


def test_more_views_than_can_be_fused_is_an_error(clouds):
    first, second = clouds
    with pytest.raises(ValueError, match="at most 3 views"):
        estimate_objects(first.points_world, CAT, PARAMS, extra_views=[_second(second)] * 3)


_FUSE_IN_A_NEW_PROCESS = """
import dataclasses, sys
import numpy as np
from od_perception.pose_estimation import estimate_objects
from od_perception.synthetic_clouds import render_scene
from tests.unit.test_view_fusion import CAT, FIRST, PARAMS, SCENE, SECOND, CameraView
first, second = render_scene(SCENE, CAT, FIRST, seed=1), render_scene(SCENE, CAT, SECOND, seed=2)
params = dataclasses.replace(PARAMS, worker_threads=int(sys.argv[1]))
result = estimate_objects(first.points_world, CAT, params, camera_position=first.camera_position,
                          extra_views=[CameraView(second.points_world, second.camera_position, name="view 2")])
print(" ".join(o.name for o in result.objects), np.concatenate([o.pose for o in result.objects]).tobytes().hex())
"""


def test_fused_poses_are_bit_identical_in_separate_processes_with_any_number_of_threads():
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    runs = [subprocess.run([sys.executable, "-c", _FUSE_IN_A_NEW_PROCESS, str(threads)], capture_output=True,
                           text=True, cwd=root, check=True).stdout.strip().splitlines()[-1] for threads in (2, 1)]
    assert len(runs[0].split()) == 4, runs[0]  # three names and the poses
    assert runs[0] == runs[1]
