"""Selection rules: one instance per catalogue object, evidence needed by elongated objects."""

import numpy as np
import pytest

from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_planner.scene_files import TABLE_TOP_Z, Scene, SceneObject
from od_grasp_planner.transforms import make_transform, matrix_to_pose
from od_perception.cloud_preprocessing import TablePlane
from od_perception.object_models import model_clouds
from od_perception.object_selection import HypothesisScorer
from od_perception.perception_params import PerceptionParams
from od_perception.pose_estimation import estimate_objects
from od_perception.synthetic_clouds import CameraSpec, box_mesh, render_scene
from od_perception.visibility import RangeImage

CAT = load_catalogue()


def test_a_second_identical_cube_is_unknown_not_a_second_instance():
    cube = SceneObject("mofang", matrix_to_pose(make_transform(translation=np.array([0.58, -0.08, 0.05]))))
    twin = box_mesh(np.array([0.72, 0.08, TABLE_TOP_Z + 0.03]), np.full(3, 0.03))
    cloud = render_scene(Scene([cube]), CAT, CameraSpec(noise_std_m=0.001), extra_meshes=[twin])
    exact = PerceptionParams(visibility_slack_cells=0, unknown_fit_primitives=True)  # exact silhouettes; fitting on
    result = estimate_objects(cloud.points_world, CAT, exact, camera_position=cloud.camera_position)
    assert [o.name for o in result.objects][0] == "mofang"
    # issue 18: the twin is not a second mofang but a fitted primitive of its size (an object to pick)
    assert len(result.objects) == 2 and result.objects[1].name.startswith("unknown-p1-box-")
    assert np.allclose(sorted(CAT.get(result.objects[1].name).size), [0.06] * 3, atol=0.004)
    assert np.linalg.norm(result.objects[1].pose[:3] - [0.72, 0.08, TABLE_TOP_Z + 0.03]) < 0.004
    off = estimate_objects(cloud.points_world, CAT, PerceptionParams(visibility_slack_cells=0,
                           unknown_fit_primitives=False), camera_position=cloud.camera_position)
    assert [o.name for o in off.objects] == ["mofang"] and len(off.unknown) == 1


def test_elongated_objects_need_more_inliers():
    params = PerceptionParams()
    scorer = HypothesisScorer(np.zeros((0, 3)), RangeImage(np.zeros((0, 3)), np.zeros(3) + 1, 0.003),
                              TablePlane(np.array([0.0, 0.0, 1.0]), -0.02, 0), model_clouds(CAT), params)
    assert scorer.min_inliers("mofang") == params.min_inliers  # a cube is pinned by any face
    face = 0.06 * 0.06 / params.voxel_m**2  # dingshuji's smallest face in voxels
    assert scorer.min_inliers("dingshuji") == pytest.approx(params.min_elongated_face_fraction * face)
    cap = np.pi * 0.023**2 / params.voxel_m**2
    assert scorer.min_inliers("weiquan") == pytest.approx(params.min_elongated_face_fraction * cap)
