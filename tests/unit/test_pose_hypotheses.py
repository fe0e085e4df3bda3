"""Shape-aware guesses: a guess near the true pose exists for can sides and box faces."""

import numpy as np

from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_planner.transforms import make_transform, rotation_about_axis
from od_perception.object_models import model_clouds
from od_perception.perception_params import PerceptionParams
from od_perception.pose_hypotheses import generate_hypotheses, lowest_height
from od_perception.symmetry import rotation_error_modulo_symmetry

CAT = load_catalogue()
CAMERA = np.array([0.25, 0.0, 0.85])
UP, TABLE_OFFSET = np.array([0.0, 0.0, 1.0]), -0.02


def _guesses_for(name, truth, segments_of):
    pts, nrm = model_clouds(CAT)[name].visible_samples(truth, CAMERA)
    keep = pts[:, 2] > 0.026  # the table hides nothing here, but its margin is cut away
    pts, nrm = pts[keep], nrm[keep]
    labels = segments_of(nrm)
    return generate_hypotheses(pts, nrm, labels, CAT, UP, TABLE_OFFSET, PerceptionParams(), np.random.default_rng(0))


def _face_labels(nrm):
    """One segment per face direction (what region growing gives for a box)."""
    keys = np.round(nrm, 1)
    _, labels, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    order = np.argsort(-counts)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return rank[labels.ravel()]


def _closest(hyps, name, truth):
    model = CAT.get(name)
    errs = [(np.linalg.norm(h.world_from_object[:3, 3] - truth[:3, 3]),
             rotation_error_modulo_symmetry(model, h.world_from_object[:3, :3], truth[:3, :3]))
            for h in hyps if h.name == name]
    return min(errs)


def test_standing_can_side_gives_a_guess_at_the_truth():
    truth = make_transform(translation=np.array([0.62, 0.03, 0.02 + 0.103]))
    hyps = _guesses_for("leshi", truth, lambda n: np.where(np.abs(n[:, 2]) < 0.5, 0, 1))
    pos, rot = _closest(hyps, "leshi", truth)
    assert pos < 0.004 and rot < 3.0


def test_box_faces_give_a_guess_at_the_truth_and_nothing_sinks_into_the_table():
    truth = make_transform(rotation_about_axis(UP, 0.5), np.array([0.66, -0.04, 0.05]))
    hyps = _guesses_for("dingshuji", truth, _face_labels)
    pos, rot = _closest(hyps, "dingshuji", truth)
    assert pos < 0.004 and rot < 3.0
    for h in hyps:
        assert lowest_height(CAT.get(h.name), h.world_from_object, UP, TABLE_OFFSET) > -0.0101


def test_a_coaxial_stack_of_two_cans_in_one_segment_gives_a_guess_for_each():
    # weiquan (r 23 mm) standing on wangwang (r 32 mm): region growing joins their sides.
    lower = make_transform(translation=np.array([0.70, 0.02, 0.02 + 0.045]))
    upper = make_transform(translation=np.array([0.70, 0.02, 0.02 + 0.09 + 0.0675]))
    clouds = model_clouds(CAT)
    parts = [clouds[n].visible_samples(t, CAMERA) for n, t in (("wangwang", lower), ("weiquan", upper))]
    pts, nrm = np.vstack([p for p, _ in parts]), np.vstack([n for _, n in parts])
    side = np.abs(nrm[:, 2]) < 0.5
    pts, nrm = pts[side] + np.random.default_rng(0).normal(0, 0.0005, (side.sum(), 3)), nrm[side]
    hyps = generate_hypotheses(pts, nrm, np.zeros(len(pts), dtype=int), CAT, UP, TABLE_OFFSET, PerceptionParams(),
                               np.random.default_rng(0))
    for name, truth in (("wangwang", lower), ("weiquan", upper)):
        pos, rot = _closest(hyps, name, truth)
        assert pos < 0.006 and rot < 3.0, name


def test_a_can_top_partly_hidden_gives_a_guess_at_the_truth():
    truth = make_transform(translation=np.array([0.72, 0.05, 0.02 + 0.045]))  # wangwang standing
    pts, nrm = model_clouds(CAT)["wangwang"].visible_samples(truth, CAMERA)
    top = (nrm[:, 2] > 0.9) & (pts[:, 0] > 0.725)  # the nearer 37 mm of the 64 mm cap hidden
    hyps = generate_hypotheses(pts[top], nrm[top], np.zeros(int(top.sum()), dtype=int), CAT, UP, TABLE_OFFSET,
                               PerceptionParams(), np.random.default_rng(0))
    pos, _ = _closest(hyps, "wangwang", truth)
    assert pos < 0.006
