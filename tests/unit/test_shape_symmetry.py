"""Canonical poses modulo shape symmetry (shape_symmetry.py): one representative per physical pose,
so simulated and perceived poses of the same object give the planner the same candidates."""

import numpy as np
import pytest

from od_grasp_planner.candidates import select_candidates
from od_grasp_planner.scene_files import Scene
from od_grasp_planner.shape_symmetry import box_symmetry_rotations, canonical_world_from_object
from od_grasp_planner.transforms import make_transform, rotation_about_axis
from tests.conftest import scene_object

FLIP_X = np.diag([1.0, -1.0, -1.0])  # a cylinder's end-over-end flip


def _random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _symmetries(model, rng):
    if model.shape == "cylinder":
        turns = [rotation_about_axis([0, 0, 1], a) for a in rng.uniform(-np.pi, np.pi, 3)]
        return turns + [t @ FLIP_X for t in turns]
    return list(box_symmetry_rotations(np.asarray(model.half_extents)))


@pytest.mark.parametrize("name", ["leshi", "wangwang", "mofang", "dingshuji"])
def test_every_representative_of_a_pose_has_the_same_canonical_pose(catalogue, name):
    model = catalogue.get(name)
    rng = np.random.default_rng(1)
    for _ in range(20):
        t = make_transform(_random_rotation(rng), rng.uniform(0.4, 0.8, 3))
        canon = canonical_world_from_object(model, t)
        np.testing.assert_allclose(canon[:3, 3], t[:3, 3])
        residual = t[:3, :3].T @ canon[:3, :3]  # a symmetry of the shape
        if model.shape == "cylinder":
            assert abs(abs(residual[2, 2]) - 1.0) < 1e-9
        else:
            syms = box_symmetry_rotations(np.asarray(model.half_extents))
            assert np.min(np.abs(syms - residual).max(axis=(1, 2))) < 1e-9
        for s in _symmetries(model, rng):
            other = t.copy()
            other[:3, :3] = t[:3, :3] @ s
            np.testing.assert_allclose(canonical_world_from_object(model, other), canon, atol=1e-9)


def test_a_lying_can_seen_a_little_tilted_either_way_keeps_its_canonical_axis(catalogue):
    # The simulator's lying can has its axis a hair above or below horizontal; a sign rule on the
    # axis' z would flip the representative between the two (and with it the candidates' ids).
    model = catalogue.get("wangwang")
    lying = rotation_about_axis([0, 0, 1], 0.7) @ rotation_about_axis([1, 0, 0], np.pi / 2)
    canon = [canonical_world_from_object(model, make_transform(rotation_about_axis([0, 1, 0], tilt) @ lying,
                                                               np.array([0.6, 0.0, 0.052])))
             for tilt in (-0.003, 0.003)]
    assert np.abs(canon[0][:3, :3] - canon[1][:3, :3]).max() < 0.01


def test_flipped_representatives_give_the_same_candidates(catalogue, database):
    lying = rotation_about_axis([0, 0, 1], -0.4) @ rotation_about_axis([1, 0, 0], np.pi / 2)
    a = Scene([scene_object("wangwang", lying, [0.65, -0.05, 0.052])])
    b = Scene([scene_object("wangwang", lying @ FLIP_X @ rotation_about_axis([0, 0, 1], 1.1), [0.65, -0.05, 0.052])])
    ca, cb = select_candidates(a, catalogue, database), select_candidates(b, catalogue, database)
    assert len(ca) > 10 and [c.grasp_id for c in ca] == [c.grasp_id for c in cb]
    np.testing.assert_allclose([c.world_from_grasp for c in ca], [c.world_from_grasp for c in cb], atol=1e-9)
