"""Support relations (support_relations.py) and their effect on the OD order."""

import fcl
import numpy as np

from od_grasp_planner.collision_model import CollisionModel
from od_grasp_planner.pipeline import PlannerContext, PlannerParams, plan_table
from od_grasp_planner.robot_description import HOME_JOINTS
from od_grasp_planner.scene_files import TABLE_TOP_Z, Scene
from od_grasp_planner.support_relations import (
    _collision_object,
    is_tilted,
    lowest_point_z,
    needs_support,
    support_matrix,
)
from od_grasp_planner.transforms import make_transform, rotation_about_axis
from tests.conftest import scene_object


def _obj(name, xyz, rotation=None):
    return scene_object(name, np.eye(3) if rotation is None else rotation, xyz)


def test_lowest_point_and_tilt_of_standing_lying_and_leaning_objects(catalogue):
    can = catalogue.get("binggan")  # radius 0.035, height 0.165
    standing = make_transform(translation=[0.6, 0.0, TABLE_TOP_Z + 0.0825])
    assert abs(lowest_point_z(can, standing) - TABLE_TOP_Z) < 1e-9
    lying = make_transform(rotation_about_axis(np.array([1.0, 0, 0]), np.pi / 2), [0.6, 0.0, TABLE_TOP_Z + 0.035])
    assert abs(lowest_point_z(can, lying) - TABLE_TOP_Z) < 1e-9
    assert not is_tilted(can, standing, np.deg2rad(10)) and not is_tilted(can, lying, np.deg2rad(10))
    leaning = make_transform(rotation_about_axis(np.array([1.0, 0, 0]), np.deg2rad(30)), [0.6, 0.0, 0.12])
    assert is_tilted(can, leaning, np.deg2rad(10))
    cube = catalogue.get("mofang")
    on_edge = make_transform(rotation_about_axis(np.array([0.0, 1, 0]), np.pi / 4), [0.6, 0.0, 0.07])
    assert is_tilted(cube, on_edge, np.deg2rad(10))
    assert abs(lowest_point_z(cube, on_edge) - (0.07 - 0.03 * np.sqrt(2))) < 1e-9


def test_a_stacked_cube_and_a_leaning_can_are_supported_by_what_they_touch(catalogue):
    can_top = TABLE_TOP_Z + 0.165
    scene = Scene([
        _obj("binggan", np.array([0.62, 0.0, TABLE_TOP_Z + 0.0825])),  # standing can
        _obj("mofang", np.array([0.62, 0.0, can_top + 0.03])),  # cube on top of it
        _obj("wangwang", np.array([0.62, 0.15, TABLE_TOP_Z + 0.045])),  # standing alone, 8 cm away
    ])
    s = support_matrix(scene, catalogue)
    assert s.tolist() == [[0, 1, 0], [0, 0, 0], [0, 0, 0]]  # mofang rests on binggan, nothing else
    assert needs_support(catalogue.get("mofang"), scene.get("mofang").world_from_object)
    assert not needs_support(catalogue.get("wangwang"), scene.get("wangwang").world_from_object)

    # Lifted 2 cm off its support, the cube touches nothing: no relation (it would be floating).
    floating = Scene([scene.objects[0], _obj("mofang", np.array([0.62, 0.0, can_top + 0.05]))])
    assert not support_matrix(floating, catalogue).any()


def test_in_a_tower_each_object_rests_on_the_one_below_only(catalogue, database):
    # The authors' published 4-object scene 29: the upright box, a can on it, a cube on the can.
    box = _obj("dingshuji", np.array([0.63, 0.09, TABLE_TOP_Z + 0.07]),
               rotation_about_axis(np.array([1.0, 0.0, 0.0]), np.pi / 2))  # the 0.14 m edge vertical
    can = _obj("wangwang", np.array([0.63, 0.09, TABLE_TOP_Z + 0.14 + 0.045]))
    cube = _obj("mofang", np.array([0.63, 0.09, TABLE_TOP_Z + 0.14 + 0.09 + 0.03]))
    scene = Scene([box, can, cube])
    s = support_matrix(scene, catalogue)
    assert s.tolist() == [[0, 1, 0], [0, 0, 1], [0, 0, 0]]  # box holds the can, the can holds the cube
    context = PlannerContext(catalogue, database, CollisionModel(catalogue), PlannerParams())
    assert plan_table(scene, "od", HOME_JOINTS, context).order == ["mofang", "wangwang", "dingshuji"]


def test_od_takes_a_leaning_can_before_its_support(catalogue, database):
    # binggan standing; weiquan (radius 0.023, height 0.135) leaning on it from the side, 30 degrees
    # from vertical, its lower end on the table.
    support = _obj("binggan", np.array([0.60, 0.0, TABLE_TOP_Z + 0.0825]))
    tilt = np.deg2rad(30)
    r = rotation_about_axis(np.array([1.0, 0.0, 0.0]), tilt)  # axis leans towards -y
    axis = r[:, 2]
    half, radius = 0.0675, 0.023
    # Put the lower end's rim on the table, then slide the can along -y... +y until it touches binggan.
    foot_drop = half * np.cos(tilt) + radius * np.sin(tilt)
    centre = np.array([0.60, 0.0, TABLE_TOP_Z + foot_drop])
    other = _collision_object(catalogue.get("binggan"), support.world_from_object)
    for y in np.arange(0.12, 0.0, -0.0005):
        t = make_transform(r, centre + [0.0, y, 0.0])
        mine = _collision_object(catalogue.get("weiquan"), t)
        if fcl.distance(other, mine, fcl.DistanceRequest(), fcl.DistanceResult()) < 0.002:
            break
    leaner = _obj("weiquan", t[:3, 3], r)
    assert axis[1] < 0  # the top leans over binggan
    scene = Scene([support, leaner])
    s = support_matrix(scene, catalogue)
    assert s[0, 1] == 1.0 and s[1, 0] == 0.0
    context = PlannerContext(catalogue, database, CollisionModel(catalogue), PlannerParams())
    plan = plan_table(scene, "od", HOME_JOINTS, context)
    assert plan.order[0] == "weiquan", plan.order
    assert plan.matrix[0, 1] == 1.0 and np.array_equal(plan.support, s)
