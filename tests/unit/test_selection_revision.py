"""Second looks at the greedy selection: an accepted object against the models nobody took."""

import numpy as np

from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_planner.scene_files import TABLE_TOP_Z, Scene, SceneObject
from od_grasp_planner.transforms import make_transform, matrix_to_pose
from od_perception.cloud_preprocessing import TablePlane, voxel_downsample
from od_perception.object_models import model_clouds
from od_perception.object_selection import HypothesisScorer, Selected, _Candidate
from od_perception.perception_params import PerceptionParams
from od_perception.pose_hypotheses import Hypothesis
from od_perception.selection_revision import revise_substitutions
from od_perception.synthetic_clouds import CameraSpec, render_scene
from od_perception.visibility import RangeImage

CAT = load_catalogue()


def _scorer(scene: Scene) -> HypothesisScorer:
    cloud = render_scene(scene, CAT, CameraSpec(noise_std_m=0.0005), seed=0)
    params = PerceptionParams(visibility_slack_cells=0)
    table = TablePlane(np.array([0.0, 0.0, 1.0]), -TABLE_TOP_Z, 0)
    down = voxel_downsample(cloud.points_world, params.voxel_m)
    objects = down[table.height(down) > params.table_margin_m]
    image = RangeImage(cloud.points_world[table.height(cloud.points_world) > -0.006], cloud.camera_position,
                       params.visibility_cell_rad)
    return HypothesisScorer(objects, image, table, model_clouds(CAT, params.model_spacing_m), params)


def test_an_accepted_short_can_gives_way_to_the_unused_can_that_explains_its_place_better():
    truth = make_transform(translation=np.array([0.66, 0.02, TABLE_TOP_Z + 0.0825]))  # binggan standing
    scorer = _scorer(Scene([SceneObject("binggan", matrix_to_pose(truth))]))
    # Greedy order took wangwang (r 32 mm, 90 mm tall) for the top of binggan (r 35 mm, 165 mm).
    wrong = make_transform(translation=np.array([0.66, 0.02, TABLE_TOP_Z + 0.165 - 0.045]))
    scorer.accept("wangwang", wrong, scorer.evaluate("wangwang", wrong))
    guess = make_transform(translation=np.array([0.662, 0.019, TABLE_TOP_Z + 0.084]))
    candidate = _Candidate(Hypothesis("binggan", guess, 0), 1e4, np.zeros(0, int))
    scorer.candidates = {"wangwang": [], "binggan": [candidate]}
    assert revise_substitutions(scorer) == 1
    [sel] = scorer.accepted
    assert isinstance(sel, Selected) and sel.name == "binggan"
    assert np.linalg.norm(sel.world_from_object[:3, 3] - truth[:3, 3]) < 0.003
    # The right object stays: nothing unused explains it better.
    assert revise_substitutions(scorer) == 0 and scorer.accepted[0].name == "binggan"


def test_a_near_duplicate_pose_that_scores_better_wins():
    from od_perception.object_selection import best_this_round

    truth = make_transform(translation=np.array([0.64, -0.03, TABLE_TOP_Z + 0.103]))  # leshi standing
    scorer = _scorer(Scene([SceneObject("leshi", matrix_to_pose(truth))]))
    shifted = truth.copy()
    shifted[2, 3] += 0.0025  # within the 3 mm at which two refined poses count as one
    candidates = []
    for pose, rank in ((shifted, 2e3), (truth, 1e3)):  # the shifted one is visited first
        c = _Candidate(Hypothesis("leshi", pose, 0), rank, np.zeros(0, int))
        c.refined, c.source, c.source_claims = pose, np.zeros(0, int), 0  # refinement cached: no ICP
        candidates.append(c)
    assert scorer.evaluate("leshi", truth).score > scorer.evaluate("leshi", shifted).score
    ev, name, pose = best_this_round(scorer, {"leshi": candidates}, lazy=False)
    assert name == "leshi" and np.allclose(pose, truth)
