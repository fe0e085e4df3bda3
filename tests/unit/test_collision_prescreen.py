"""Separating-axis prescreen (collision_prescreen.py): it may only ever prove pairs apart that FCL
finds apart, and for two boxes it decides every pair FCL finds clearly apart."""

import fcl
import numpy as np

from od_grasp_planner.collision_prescreen import (
    SEPARATION_MARGIN_M,
    FixedBody,
    PairSet,
    Shape,
    overlapping,
    separated,
    world_extents,
)
from od_grasp_planner.transforms import quaternion_to_matrix


def _random_bodies(rng, n, cylinders: bool):
    q = rng.normal(size=(n, 4))
    rot = quaternion_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))
    centre = rng.uniform(-0.12, 0.12, (n, 3))
    half = rng.uniform(0.005, 0.08, (n, 3))
    radius = np.zeros(n)
    if cylinders:
        is_cyl = rng.random(n) < 0.5
        radius[is_cyl] = half[is_cyl, 0]
        half[is_cyl, :2] = 0.0
    return rot, centre, half, radius


def _fcl_object(rot, centre, half, radius):
    geometry = fcl.Cylinder(radius, 2.0 * half[2]) if radius > 0 else fcl.Box(*(2.0 * half).tolist())
    return fcl.CollisionObject(geometry, fcl.Transform(rot, centre))


def _decide(rng, n, cylinders):
    a = _random_bodies(rng, n, cylinders)
    b = _random_bodies(rng, n, cylinders)
    apart = separated(*a, *b)
    aabb_apart = ~overlapping(a[1], world_extents(a[0], a[2], a[3]), b[1], world_extents(b[0], b[2], b[3]))
    objects = [(_fcl_object(*(v[k] for v in a)), _fcl_object(*(v[k] for v in b))) for k in range(n)]
    hits = np.array([fcl.collide(oa, ob, fcl.CollisionRequest(), fcl.CollisionResult()) > 0 for oa, ob in objects])
    return apart, aabb_apart, hits, objects


def test_pairs_shown_apart_never_touch_in_fcl():
    apart, aabb_apart, hits, _ = _decide(np.random.default_rng(1), 3000, cylinders=True)
    assert 0.2 < hits.mean() < 0.8  # a mix of touching and free pairs near each other
    assert not np.any(apart & hits) and not np.any(aabb_apart & hits)
    assert apart.sum() > 0.8 * (~hits).sum()  # most free pairs are decided


def test_two_boxes_clearly_apart_are_always_shown_apart():
    apart, _, hits, objects = _decide(np.random.default_rng(2), 2000, cylinders=False)
    assert not np.any(apart & hits)
    distance = np.array([fcl.distance(oa, ob, fcl.DistanceRequest(), fcl.DistanceResult()) for oa, ob in objects])
    clearly = ~hits & (distance > 1e-4)
    assert clearly.sum() > 300 and np.all(apart[clearly])


def test_the_margin_keeps_grazing_pairs_undecided():
    eye = np.eye(3)[None]
    half = np.array([[0.05, 0.05, 0.05]])
    for gap, expected in ((2 * SEPARATION_MARGIN_M, True), (0.5 * SEPARATION_MARGIN_M, False), (-1e-4, False)):
        centre_b = np.array([[0.1 + gap, 0.0, 0.0]])
        assert separated(eye, np.zeros((1, 3)), half, np.zeros(1), eye, centre_b, half, np.zeros(1))[0] == expected
        # a cylinder standing beside the box, its side that far from the box's face
        centre_c = np.array([[0.05 + 0.03 + gap, 0.0, 0.0]])
        assert separated(eye, np.zeros((1, 3)), half, np.zeros(1), eye, centre_c, np.array([[0.0, 0.0, 0.05]]),
                         np.array([0.03]))[0] == expected


def test_a_pair_set_frees_only_states_whose_every_pair_is_apart():
    robot = [Shape.box([0.05, 0.02, 0.02]), Shape.cylinder(0.03, 0.1)]
    fixed = [FixedBody(np.eye(3), np.array([0.0, 0.0, -0.05]), Shape.box([1.0, 1.0, 0.05]))]  # top at z = 0
    pairs = PairSet(robot, [(0, 1)], fixed)
    eye = np.broadcast_to(np.eye(3), (4, 2, 3, 3))
    translations = np.array([
        [[0.0, 0.0, 0.1], [0.3, 0.0, 0.2]],  # both above the slab, far apart: free
        [[0.0, 0.0, 0.01], [0.3, 0.0, 0.2]],  # the box's bottom 1 cm below the top: not shown free
        [[0.0, 0.0, 0.1], [0.05, 0.0, 0.1]],  # box and cylinder overlap: not shown free
        [[0.0, 0.0, 0.1], [0.081 + 2 * SEPARATION_MARGIN_M, 0.0, 0.1]],  # 1 mm apart side by side: free
    ])
    np.testing.assert_array_equal(pairs.shown_free(eye, translations), [True, False, False, True])
