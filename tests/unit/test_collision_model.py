"""python-fcl robot / gripper / table / object collision model (collision_model.py)."""

import numpy as np
import pytest

from od_grasp_planner.collision_model import TABLE_NAME, CollisionModel
from od_grasp_planner.kinematics import forward_kinematics, inverse_kinematics
from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_planner.robot_description import DROP_JOINTS, HOME_JOINTS, MAX_OPENING_M
from od_grasp_planner.scene_files import Scene, SceneObject


@pytest.fixture(scope="module")
def catalogue():
    return load_catalogue()


@pytest.fixture()
def model(catalogue):
    return CollisionModel(catalogue)


def _tip_pose(position, approach=(1.0, 0.0, 0.0)):
    """Tip frame at ``position`` with x = approach (horizontal) and z up."""
    x = np.asarray(approach, dtype=float)
    x /= np.linalg.norm(x)
    z = np.array([0.0, 0.0, 1.0])
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = x, np.cross(z, x), z, position
    return t


def test_home_and_drop_are_valid(model):
    assert model.is_valid(HOME_JOINTS)
    assert model.is_valid(DROP_JOINTS)
    assert not model.check(HOME_JOINTS).collides


def test_gripper_pushed_into_the_table_collides_with_it(model):
    # tip 1 cm below the table top, pointing straight down, above the table's centre
    pose = np.eye(4)
    pose[:3, :3] = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]
    pose[:3, 3] = [0.45, 0.0, 0.01]
    q = inverse_kinematics(pose)[0]
    assert not model.is_valid(q)
    report = model.check(q)
    assert report.collides
    assert any(other == TABLE_NAME for _body, other in report.pairs)


def test_object_between_the_fingers_only_collides_when_they_are_too_close(model, catalogue):
    centre = np.array([0.60, 0.0, 0.02 + 0.0825])  # binggan (radius 0.035) standing on the table
    model.set_scene(Scene([SceneObject("binggan", np.concatenate([centre, [0, 0, 0, 1]]))]))
    q = inverse_kinematics(_tip_pose(centre))[0]
    assert model.is_valid(q, opening_m=0.09)  # 1 cm clearance each side
    assert not model.is_valid(q, opening_m=0.05)  # fingers inside the can
    assert model.is_valid(q, opening_m=0.05, ignore=("binggan",))
    pairs = model.check(q, opening_m=0.05).pairs
    assert ("finger_left", "binggan") in pairs and ("finger_right", "binggan") in pairs
    # the opening survives a scene change (finger boxes rebuilt, not left fully open)
    model.set_scene(Scene([SceneObject("binggan", np.concatenate([centre, [0, 0, 0, 1]]))]))
    assert not model.is_valid(q, opening_m=0.05)
    # padding turns near misses into reported pairs
    assert not model.check(q, opening_m=0.09).collides
    assert model.check(q, opening_m=0.09, padding_m=0.02).collides


def test_unknown_obstacle_box_and_set_scene_replacement(model):
    q = HOME_JOINTS
    flange = forward_kinematics(q, tool_offset_m=0.0)[:3, 3]
    model.set_scene(Scene([], [(flange, np.array([0.02, 0.02, 0.02]))]))
    assert not model.is_valid(q)
    model.set_scene(Scene())
    assert model.is_valid(q)


def test_gripper_folded_onto_the_base_is_a_self_collision(model):
    # wrist bent so the gripper points back down at the robot's own base
    q = np.array([0.0, -0.3, 1.2, 0.0, 2.09, 0.0])
    report = model.check(q)
    assert report.collides
    assert any(b in ("base_link", "link_1", "link_2", "link_3") for _a, b in report.pairs)
    assert not model.is_valid(q)


def test_fast_and_full_checks_agree_on_random_configurations(model, catalogue):
    model.set_scene(Scene([SceneObject("leshi", np.array([0.6, 0.1, 0.123, 0, 0, 0, 1]))]))
    rng = np.random.default_rng(4)
    qs = rng.uniform([-1.5, -1.0, -1.0, -2.0, -2.0, -3.0], [1.5, 1.5, 1.2, 2.0, 2.0, 3.0], (300, 6))
    fast = np.array([model.is_valid(q, 0.08) for q in qs])
    full = np.array([not model.check(q, 0.08).collides for q in qs])
    np.testing.assert_array_equal(fast, full)
    assert 0 < fast.sum() < len(qs)
    assert model.first_invalid(qs[fast], 0.08) == -1
    assert model.first_invalid(qs[fast][:10], 0.08) == -1
    assert model.first_invalid(qs, 0.08) == int(np.argmin(fast))


def test_attached_object_moves_with_the_hand(model, catalogue):
    centre = np.array([0.60, 0.0, 0.02 + 0.0825])
    lifted = np.array([0.60, 0.0, 0.33])  # can top at 0.4125, palm top at 0.3675
    model.set_scene(Scene(
        [SceneObject("binggan", np.concatenate([centre, [0, 0, 0, 1]]))],
        [(np.array([0.60, 0.0, 0.40]), np.array([0.1, 0.1, 0.01]))],
    ))
    q_grasp = inverse_kinematics(_tip_pose(centre))[0]
    q_lift = inverse_kinematics(_tip_pose(lifted))[0]
    assert model.is_valid(q_lift, MAX_OPENING_M, ignore=("binggan",))
    model.attach("binggan", q_grasp)
    assert model.attached_name == "binggan"
    assert not model.is_valid(q_grasp, 0.07)  # the carried can still stands on the table (touching counts)...
    q_up = inverse_kinematics(_tip_pose(centre + [0.0, 0.0, 0.01]), q_ref=q_grasp)[0]
    assert model.is_valid(q_up, 0.07)  # ...is free 1 cm above it, never checked against the fingers...
    assert not model.is_valid(q_lift, 0.07)  # ...and hits the box when raised into it
    model.detach()
    assert model.is_valid(q_lift, 0.07, ignore=("binggan",))


def test_transits_keep_a_clearance_except_from_objects_already_that_close_at_their_ends(catalogue):
    m = CollisionModel(catalogue)
    angle, radius = 0.6, 0.2717  # the home tip's distance from the base axis, metres
    m.set_scene(Scene([SceneObject("mofang", np.array([radius * np.cos(angle), radius * np.sin(angle), 0.158,
                                                       0, 0, 0, 1]))]))
    near = HOME_JOINTS.copy()
    while True:  # turn joint 1 towards the cube until the next 1 mrad step would touch it
        step = near.copy()
        step[0] += 0.001
        if not m.is_valid(step):
            break
        near = step
    assert m.is_valid(near) and m.objects_near(near, MAX_OPENING_M, 0.005) == ("mofang",)
    assert m.objects_near(HOME_JOINTS, MAX_OPENING_M, 0.005) == ()
    away = HOME_JOINTS.copy()
    away[0] = -0.5
    passing, exempt = m.transit_validity_fn(HOME_JOINTS, away)
    assert exempt == () and not passing(near) and passing(HOME_JOINTS)  # 5 mm kept when passing by
    arriving, exempt = m.transit_validity_fn(away, near)
    assert exempt == ("mofang",) and arriving(near) and not arriving(step)  # contact is still refused
    touching_only = CollisionModel(m.catalogue, transit_clearance_m=0.0)
    touching_only.set_scene(m.scene)
    assert touching_only.transit_validity_fn(HOME_JOINTS, away)[0](near)
    with pytest.raises(ValueError, match="transit_clearance_m"):
        CollisionModel(m.catalogue, transit_clearance_m=0.2)


def test_batched_path_checks_decide_every_state_as_one_by_one_checks(model, catalogue):
    # validity_fn(...).first_invalid batches the forward kinematics of long paths; the first
    # invalid state must be the one the one-by-one check finds, for plain and transit checks,
    # below and above the batching threshold.
    # The one-by-one answers come from a second model, so that the first one's remembered
    # states (CollisionModel._known) do not answer for its batched checks.
    scene = Scene([SceneObject("leshi", np.array([0.6, 0.1, 0.123, 0, 0, 0, 1])),
                   SceneObject("mofang", np.array([0.55, -0.1, 0.05, 0, 0, 0, 1]))])
    model.set_scene(scene)
    reference = CollisionModel(catalogue)
    reference.set_scene(scene)
    rng = np.random.default_rng(9)
    qs = rng.uniform([-1.5, -1.0, -1.0, -2.0, -2.0, -3.0], [1.5, 1.5, 1.2, 2.0, 2.0, 3.0], (400, 6))
    plain = model.validity_fn(0.08)
    transit, _ = model.transit_validity_fn(HOME_JOINTS, DROP_JOINTS, 0.08)
    plain_ref = reference.validity_fn(0.08)
    transit_ref, _ = reference.transit_validity_fn(HOME_JOINTS, DROP_JOINTS, 0.08)
    for fn, fn_ref in ((plain, plain_ref), (transit, transit_ref)):
        one_by_one = np.array([fn_ref(q) for q in qs])
        assert 0 < one_by_one.sum() < len(qs)
        for start, length in ((0, 3), (0, 400), (17, 60), (100, 7), (200, 8)):
            window = one_by_one[start:start + length]
            expected = -1 if window.all() else int(np.argmin(window))
            assert fn.first_invalid(qs[start:start + length]) == expected
        assert fn.first_invalid(qs[one_by_one]) == -1


def test_batched_checks_carrying_a_cylinder_decide_as_one_by_one_checks(model, catalogue):
    # The prescreen of batched checks (collision_prescreen) also sees the carried object (here a
    # cylinder, against the arm and the scene's cylinder and box) and keeps FCL's answers.
    centre = np.array([0.60, 0.0, 0.02 + 0.0825])
    scene = Scene([SceneObject("binggan", np.concatenate([centre, [0, 0, 0, 1]])),
                   SceneObject("leshi", np.array([0.6, 0.15, 0.123, 0, 0, 0, 1])),
                   SceneObject("mofang", np.array([0.55, -0.15, 0.05, 0, 0, 0, 1]))])
    grasp = inverse_kinematics(_tip_pose(centre))[0]
    models = [model, CollisionModel(catalogue)]
    for m in models:
        m.set_scene(scene)
        m.attach("binggan", grasp)
    rng = np.random.default_rng(11)
    qs = grasp + rng.normal(0.0, 0.5, (300, 6))
    one_by_one = np.array([models[1].is_valid(q, 0.07) for q in qs])
    assert 0.1 < one_by_one.mean() < 0.9
    for start in range(0, 300, 30):
        window = one_by_one[start:start + 30]
        assert model.first_invalid(qs[start:start + 30], 0.07) == (-1 if window.all() else int(np.argmin(window)))
    assert model.first_invalid(qs[one_by_one], 0.07) == -1


def test_remembered_states_are_forgotten_when_the_world_or_the_hand_changes(model, catalogue):
    q = HOME_JOINTS
    flange = forward_kinematics(q, tool_offset_m=0.0)[:3, 3]
    model.set_scene(Scene())
    assert model.is_valid(q) and model.first_invalid(np.tile(q, (10, 1))) == -1
    model.set_scene(Scene([], [(flange, np.array([0.02, 0.02, 0.02]))]))
    assert not model.is_valid(q) and model.first_invalid(np.tile(q, (10, 1))) == 0
    # the same state at another opening is another question
    centre = np.array([0.60, 0.0, 0.02 + 0.0825])
    model.set_scene(Scene([SceneObject("binggan", np.concatenate([centre, [0, 0, 0, 1]]))]))
    grasp = inverse_kinematics(_tip_pose(centre))[0]
    assert model.is_valid(grasp, opening_m=0.09) and not model.is_valid(grasp, opening_m=0.05)
    # carrying the can: the state that was free (the can ignored) now pushes it into the table
    lowered = inverse_kinematics(_tip_pose(centre - [0.0, 0.0, 0.02]))[0]
    assert model.is_valid(lowered, opening_m=0.09, ignore=("binggan",))
    model.attach("binggan", grasp)
    assert not model.is_valid(lowered, opening_m=0.09, ignore=("binggan",))
