"""estimate_objects on ray-cast synthetic clouds: known poses, occlusion, leaning, unknowns, failures."""

import dataclasses

import numpy as np
import pytest

from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_planner.scene_files import TABLE_TOP_Z, Scene, SceneObject
from od_grasp_planner.transforms import make_transform, matrix_to_pose, pose_to_matrix, rotation_about_axis
from od_perception.perception_params import PerceptionParams
from od_perception.pose_estimation import PerceptionStatus, estimate_objects
from od_perception.symmetry import rotation_error_modulo_symmetry
from od_perception.synthetic_clouds import CameraSpec, box_mesh, render_scene, sphere_mesh

CAT = load_catalogue()
X, Y, Z = np.eye(3)
NOISY = CameraSpec(noise_std_m=0.001)


def _obj(name, xy, rotation=None, z=None):
    model = CAT.get(name)
    rotation = np.eye(3) if rotation is None else rotation
    if z is None:  # resting on the table: lowest point on the top surface
        z = TABLE_TOP_Z + float(np.abs(rotation[2]) @ np.asarray(model.half_extents))
        if model.shape == "cylinder":
            c = abs(rotation[2, 2])
            z = TABLE_TOP_Z + c * model.height / 2 + model.radius * np.sqrt(1 - c * c)
    return SceneObject(name, matrix_to_pose(make_transform(rotation, np.array([xy[0], xy[1], z]))))


def _lying(yaw):
    return rotation_about_axis(Z, yaw) @ rotation_about_axis(X, np.pi / 2)


def _check(result, scene, names=None, pos_mm=5.0, rot_deg=3.0):
    found = {o.name: o for o in result.objects}
    for obj in scene.objects:
        if names is not None and obj.name not in names:
            continue
        assert obj.name in found, f"{obj.name} not identified; got {sorted(found)}, warnings {result.warnings}"
        est = found[obj.name]
        err = 1000 * np.linalg.norm(est.pose[:3] - obj.pose[:3])
        rot = rotation_error_modulo_symmetry(
            CAT.get(obj.name), pose_to_matrix(est.pose)[:3, :3], pose_to_matrix(obj.pose)[:3, :3]
        )
        assert err < pos_mm, f"{obj.name}: position error {err:.1f} mm"
        assert rot < rot_deg, f"{obj.name}: rotation error {rot:.1f} deg"
        assert 0.0 < est.fitness <= 1.0 and est.inlier_rmse_m < 0.003
        assert est.id == CAT.get(obj.name).id
    assert all(o.name in scene.names for o in result.objects), "an object that is not there was reported"


def _run(scene, extra=(), seed=0, params=None):
    cloud = render_scene(scene, CAT, NOISY, extra_meshes=extra, seed=seed)
    # The ray caster's silhouettes are exact (no lateral noise, no dropouts): no silhouette slack.
    params = dataclasses.replace(params or PerceptionParams(), visibility_slack_cells=0)
    return estimate_objects(cloud.points_world, CAT, params, seed=seed, camera_position=cloud.camera_position), cloud


def test_all_six_objects_separated_recovered_within_5mm_and_3deg():
    scene = Scene([
        _obj("wangwang", (0.55, -0.12), rotation_about_axis(Z, 0.3)),
        _obj("weiquan", (0.56, 0.0), _lying(0.4)),
        _obj("binggan", (0.55, 0.13)),
        _obj("leshi", (0.72, -0.12), _lying(1.9)),
        _obj("mofang", (0.70, 0.02), rotation_about_axis(Z, 0.5)),
        _obj("dingshuji", (0.74, 0.13), rotation_about_axis(Z, 1.1) @ rotation_about_axis(Y, np.pi / 2)),
    ])
    result, _ = _run(scene)
    assert result.warnings == []
    _check(result, scene)
    assert len(result.objects) == 6 and result.unknown == []
    # Canonical poses: cylinder axes point up.
    for o in result.objects:
        if CAT.get(o.name).shape == "cylinder":
            assert pose_to_matrix(o.pose)[2, 2] >= 0.0


def test_occluded_pair_both_identified():
    # A standing tall can in front of (nearer the camera than) the cube hides most of it.
    scene = Scene([_obj("leshi", (0.58, 0.0)), _obj("mofang", (0.66, 0.04), rotation_about_axis(Z, 0.4))])
    result, cloud = _run(scene)
    counts = cloud.visible_point_counts()
    assert counts[1] < 0.8 * counts[0]  # the cube really is partly hidden
    _check(result, scene)


def _leaning_cylinder(name, box_xy, box_name, tilt):
    """Cylinder ``name`` leaning towards +y on the top edge of a box on the table (1 mm gap)."""
    model, box = CAT.get(name), CAT.get(box_name)
    cz = TABLE_TOP_Z + model.height / 2 * np.cos(tilt) + model.radius * np.sin(tilt)
    edge_y, edge_z = box_xy[1] - box.half_extents[1], TABLE_TOP_Z + 2 * box.half_extents[2]
    # Distance from the box's top edge to the axis (through (cy, cz) along (sin, cos)) = radius + gap.
    cy = edge_y - (model.radius + 0.001 + (edge_z - cz) * np.sin(tilt)) / np.cos(tilt)
    rot = rotation_about_axis(X, -tilt)
    assert np.allclose(rot[:, 2], [0.0, np.sin(tilt), np.cos(tilt)])
    return SceneObject(name, matrix_to_pose(make_transform(rot, np.array([box_xy[0], cy, cz]))))


def test_leaning_pair_both_identified_and_posed():
    scene = Scene([
        _obj("mofang", (0.68, 0.0)),
        _leaning_cylinder("leshi", (0.68, 0.0), "mofang", np.radians(28.0)),
    ])
    result, _ = _run(scene)
    _check(result, scene)


def test_stacked_and_touching_objects():
    dz = TABLE_TOP_Z + 0.03  # dingshuji lying flat, 6 cm high
    scene = Scene([
        _obj("dingshuji", (0.62, -0.02), rotation_about_axis(Z, 0.2), z=dz),
        SceneObject("mofang", matrix_to_pose(make_transform(rotation_about_axis(Z, 0.7),
                                                           np.array([0.62, -0.02, dz + 0.06])))),
        _obj("binggan", (0.62, 0.09)),  # touches the long box's side
    ])
    result, _ = _run(scene)
    _check(result, scene)


@pytest.mark.parametrize("fallback", [False, True])
def test_unknown_objects_are_reported_as_unknown_not_as_catalogue_objects(fallback):
    """With unknown_fit_primitives off, clusters outside the catalogue are obstacle boxes (issue 18:
    on, they are fitted primitives: test_clusters_outside_the_catalogue_become_fitted_primitives)."""
    scene = Scene([_obj("wangwang", (0.55, -0.1))])
    sphere_c = np.array([0.70, 0.05, TABLE_TOP_Z + 0.045])
    odd_box_c = np.array([0.60, 0.10, TABLE_TOP_Z + 0.02])
    extra = [sphere_mesh(sphere_c, 0.045), box_mesh(odd_box_c, np.array([0.05, 0.02, 0.02]))]
    params = PerceptionParams(global_registration_fallback=fallback, global_registration_iterations=2000,
                              unknown_fit_primitives=False)
    result, _ = _run(scene, extra, params=params)
    assert [o.name for o in result.objects] == ["wangwang"]
    _check(result, scene)
    centres = np.array([u.centre for u in result.unknown])
    assert len(result.unknown) == 2
    for c in (sphere_c, odd_box_c):
        assert np.min(np.linalg.norm(centres[:, :2] - c[:2], axis=1)) < 0.02


def test_clusters_outside_the_catalogue_become_fitted_primitives():
    from od_grasp_planner.object_catalogue import load_catalogue

    scene = Scene([_obj("wangwang", (0.55, -0.1))])
    odd_box_c = np.array([0.60, 0.10, TABLE_TOP_Z + 0.02])
    result, _ = _run(scene, [box_mesh(odd_box_c, np.array([0.05, 0.02, 0.02]))],
                     params=PerceptionParams(unknown_fit_primitives=True))  # opt-in (config/perception.yaml)
    assert [o.name for o in result.objects][0] == "wangwang" and not result.unknown
    fitted = [o for o in result.objects if o.name.startswith("unknown-p")]
    assert len(fitted) == 1 and fitted[0].id == 0
    model = load_catalogue().get(fitted[0].name)
    assert model.shape == "box" and np.allclose(sorted(model.size), [0.04, 0.04, 0.10], atol=0.004)
    assert np.linalg.norm(fitted[0].pose[:3] - odd_box_c) < 0.004


@pytest.mark.parametrize("cloud, status, words", [
    (np.zeros((0, 3)), PerceptionStatus.EMPTY_CLOUD, "empty"), ([], PerceptionStatus.EMPTY_CLOUD, "empty"),
    (np.full((10, 3), np.nan), PerceptionStatus.NO_VALID_POINTS, "NaN")])
def test_empty_cloud_gives_a_warning_not_an_exception(cloud, status, words):
    result = estimate_objects(cloud, CAT)
    assert result.objects == [] and result.unknown == [] and result.status == status
    assert result.warnings and words in result.warnings[0]


def test_no_table_and_too_few_points_are_warnings():
    scene = Scene([_obj("mofang", (0.65, 0.0))])
    cloud = render_scene(scene, CAT, NOISY, include_table=False)
    result = estimate_objects(cloud.points_world, CAT, camera_position=cloud.camera_position)
    assert result.objects == [] and "no table" in result.warnings[0] and result.status == PerceptionStatus.NO_TABLE
    lenient = PerceptionParams(require_table=False)
    result = estimate_objects(cloud.points_world, CAT, lenient, camera_position=cloud.camera_position)
    assert [o.name for o in result.objects] == ["mofang"] and "nominal" in result.warnings[0]
    few = estimate_objects(np.array([[0.65, 0.0, 0.05]] * 10), CAT)
    assert "too few" in few.warnings[0] and few.status == PerceptionStatus.TOO_FEW_POINTS


def test_empty_table_gives_no_objects_and_no_warning():
    cloud = render_scene(Scene(), CAT, NOISY)
    result = estimate_objects(cloud.points_world, CAT, camera_position=cloud.camera_position)
    assert result.objects == [] and result.unknown == [] and result.warnings == []
    assert result.status == PerceptionStatus.OK  # perceived: the table is empty


def test_bad_cloud_shape_or_camera_raises_value_error():
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        estimate_objects(np.zeros((5, 4)), CAT)
    with pytest.raises(ValueError, match="camera_position"):
        estimate_objects(np.zeros((5, 3)), CAT, camera_position=[0.0, 1.0])


def test_same_seed_same_result():
    scene = Scene([_obj("weiquan", (0.6, 0.05), _lying(0.2)), _obj("mofang", (0.7, -0.05))])
    cloud = render_scene(scene, CAT, NOISY, seed=3)
    a = estimate_objects(cloud.points_world, CAT, seed=5, camera_position=cloud.camera_position)
    b = estimate_objects(cloud.points_world, CAT, seed=5, camera_position=cloud.camera_position)
    assert [o.name for o in a.objects] == [o.name for o in b.objects]
    diff = max(np.abs(x.pose - y.pose).max() for x, y in zip(a.objects, b.objects, strict=True))
    assert diff < 1e-6, diff


def test_can_standing_on_a_can_is_not_taken_for_the_long_can():
    # binggan (r 35 mm, 165 mm) on wangwang (r 32 mm, 90 mm): together about as wide as leshi
    # (r 33 mm, 206 mm), which stands elsewhere.
    top_z = TABLE_TOP_Z + CAT.get("wangwang").height + CAT.get("binggan").height / 2
    scene = Scene([
        _obj("wangwang", (0.60, 0.05)),
        _obj("binggan", (0.60, 0.05), z=top_z),
        _obj("leshi", (0.72, -0.08)),
        _obj("dingshuji", (0.56, -0.10), rotation_about_axis(Z, 0.3)),
    ])
    result, _ = _run(scene)
    _check(result, scene)


def test_a_stack_of_two_cans_is_not_taken_for_the_long_can_when_that_is_gone():
    # wangwang (r 32 mm, 90 mm) standing on binggan (r 35 mm, 165 mm), leshi (r 33 mm, 206 mm) not on
    # the table (picked before): the greedy selection let leshi explain most of the stack and left
    # the rest unknown; the split revision replaces it by the two cans.
    top_z = TABLE_TOP_Z + CAT.get("binggan").height + CAT.get("wangwang").height / 2
    scene = Scene([
        _obj("binggan", (0.70, -0.12)),
        _obj("wangwang", (0.70, -0.12), rotation_about_axis(Z, 0.4), z=top_z),
        _obj("dingshuji", (0.56, -0.10), rotation_about_axis(Z, 0.3)),
    ])
    result, _ = _run(scene)
    assert sorted(o.name for o in result.objects) == ["binggan", "dingshuji", "wangwang"] and not result.unknown
    _check(result, scene, names={"wangwang", "dingshuji"})
    _check(result, scene, names={"binggan"}, pos_mm=10.0)  # only its side is seen: height less certain


_RUN_IN_A_NEW_PROCESS = """
import sys
import numpy as np
from tests.unit.test_pose_estimation import _obj, _run, _lying, Scene, PerceptionParams
scene = Scene([_obj("leshi", (0.62, 0.06)), _obj("mofang", (0.70, -0.05)), _obj("wangwang", (0.56, -0.1), _lying(0.5)),
               _obj("dingshuji", (0.74, 0.1)), _obj("binggan", (0.60, 0.14)), _obj("weiquan", (0.52, 0.0))])
result, _ = _run(scene, params=PerceptionParams(worker_threads=int(sys.argv[1])))
print(" ".join(o.name for o in result.objects), np.concatenate([o.pose for o in result.objects]).tobytes().hex())
"""


def test_equal_inputs_give_bit_identical_poses_in_separate_processes_with_any_number_of_threads():
    # open3d's ICP reduces over correspondences in parallel (TBB): with more than one open3d thread
    # the refined poses differed in their last bits from one process to the next. Perception's own
    # threads (worker_threads: ranking, refinement, range images on a pool) must not change a bit.
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    runs = [subprocess.run([sys.executable, "-c", _RUN_IN_A_NEW_PROCESS, str(threads)], capture_output=True,
                           text=True, cwd=root, check=True).stdout.strip().splitlines()[-1] for threads in (2, 2, 1)]
    assert len(runs[0].split()) == 7, runs[0]  # six names and the poses
    assert runs[0] == runs[1] == runs[2]


def test_a_noiseless_cloud_keeps_the_crease_between_a_cube_and_the_long_box_it_stands_on():
    """On a noiseless cloud the noise-tuned normals (24 neighbours, variation 0.08) smooth over the
    creases between touching objects: with the simulator's ideal camera the cube standing on the end
    of the lying long box was guessed inside the box and the real cube left unknown (od-perception-eval
    seed 0, scene 14, these poses). The table's measured noise selects the low-noise settings (12
    neighbours, 0.05) for such a cloud; a noisy one keeps the noise-tuned ones."""
    pytest.importorskip("pybullet")
    from od_grasp_sim.bullet_world import BulletWorld
    from od_grasp_sim.sim_config import load_sim_config
    from od_perception.pose_estimation import _for_noise

    scene = Scene([SceneObject(name, np.array(pose)) for name, pose in (
        ("dingshuji", [0.58313, -0.0503, 0.04999, -4e-05, -0.0001, -0.15239, 0.98832]),
        ("wangwang", [0.53977, -0.08802, 0.13093, -0.24, 0.06511, 0.96776, 0.04001]),
        ("mofang", [0.61001, 3e-05, 0.10998, -8e-05, 0.00024, 0.96583, -0.25917]),
        ("leshi", [0.75001, 0.11001, 0.12299, -2e-05, -1e-05, 0.25898, 0.96588]),
        ("weiquan", [0.56916, 0.05033, 0.08749, 2e-05, -0.0, 0.51779, 0.85551]),
        ("binggan", [0.71926, -0.06107, 0.09977, 0.83334, 0.36093, 0.20657, 0.36416]))])
    world = BulletWorld(CAT, gui=False, seed=0, with_robot=False)
    try:
        world.load_scene(scene)
        frame = load_sim_config().make_camera(model="ideal").capture(world.client)
    finally:
        world.close()
    params = PerceptionParams()
    result = estimate_objects(np.asarray(frame.points_world, dtype=float), CAT, params,
                              camera_position=frame.world_from_camera[:3, 3])
    assert sorted(o.name for o in result.objects) == sorted(scene.names) and not result.unknown
    _check(result, scene, names={"mofang", "dingshuji"})
    assert _for_noise(params, 0.0003).normal_neighbours == params.low_noise_normal_neighbours
    assert _for_noise(params, 0.0015) is params
