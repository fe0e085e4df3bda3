"""ICP and FPFH + RANSAC registration recover known poses of model clouds."""

import numpy as np

from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_planner.transforms import make_transform, rotation_about_axis
from od_perception.object_models import model_clouds
from od_perception.registration import global_registration, refine_pose_icp
from od_perception.symmetry import rotation_error_modulo_symmetry

CAT = load_catalogue()
CAMERA = np.array([0.25, 0.0, 0.85])


def _observed(name, pose, rng, noise=0.0005):
    """Camera-facing model samples at ``pose`` with normal noise (a partial view)."""
    pts, nrm = model_clouds(CAT)[name].visible_samples(pose, CAMERA)
    return pts + rng.normal(0.0, noise, pts.shape), nrm


def test_icp_recovers_a_perturbed_box_pose():
    rng = np.random.default_rng(0)
    truth = make_transform(rotation_about_axis(np.array([0.0, 0.0, 1.0]), 0.4), np.array([0.65, 0.02, 0.05]))
    scene, _ = _observed("dingshuji", truth, rng)
    start = make_transform(rotation_about_axis(np.array([0.3, 0.2, 1.0]), 0.4 + np.radians(6)),
                           truth[:3, 3] + np.array([0.006, -0.004, 0.003]))
    pose = refine_pose_icp(model_clouds(CAT)["dingshuji"], scene, start, CAMERA)
    assert np.linalg.norm(pose[:3, 3] - truth[:3, 3]) < 0.001
    assert rotation_error_modulo_symmetry(CAT.get("dingshuji"), pose[:3, :3], truth[:3, :3]) < 0.5


def test_icp_leaves_the_pose_when_there_is_nothing_to_register():
    start = make_transform(translation=np.array([0.6, 0.0, 0.05]))
    assert np.array_equal(refine_pose_icp(model_clouds(CAT)["mofang"], np.zeros((3, 3)), start, CAMERA), start)


def test_global_registration_finds_a_cube_without_an_initial_guess():
    import open3d as o3d

    o3d.utility.random.seed(0)
    rng = np.random.default_rng(1)
    truth = make_transform(rotation_about_axis(np.array([0.0, 0.0, 1.0]), 0.7), np.array([0.7, -0.05, 0.05]))
    scene, normals = _observed("mofang", truth, rng)
    pose = global_registration(model_clouds(CAT)["mofang"], scene, normals, CAMERA, 0.004)
    assert np.linalg.norm(pose[:3, 3] - truth[:3, 3]) < 0.003
    assert rotation_error_modulo_symmetry(CAT.get("mofang"), pose[:3, :3], truth[:3, :3]) < 3.0
