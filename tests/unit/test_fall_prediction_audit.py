"""The audit of the fall screen: a rejected pick executed in a copy of the robot's world (never the
world itself), compared with the copy left alone; the motion that first moved a victim."""

from __future__ import annotations

import numpy as np
import pytest

from od_grasp_planner import pipeline
from od_grasp_planner.clear_table import ClearTableParams
from od_grasp_planner.configuration_planning import ConfigurationParams
from od_grasp_planner.pipeline import PlannerContext, PlannerParams, plan_table
from od_grasp_planner.robot_description import HOME_JOINTS
from od_grasp_planner.scene_files import parse_scene_text
from od_grasp_sim.bullet_world import BulletWorld
from od_grasp_sim.fall_prediction_audit import (
    capture,
    copy_world,
    execute_in_copy,
    idle_fallen,
    idle_in_place,
    summary,
)

from .test_fall_prediction import LEANING_PAIR, TIPPING


@pytest.fixture(scope="module")
def context():
    return PlannerContext.create(params=PlannerParams(configuration=ConfigurationParams(planning_check_budget=10_000)))


def _settled(context, text):
    world = BulletWorld(context.catalogue)
    world.set_joint_positions(HOME_JOINTS)
    world.load_scene(parse_scene_text(text, context.catalogue))
    world.settle(max_s=1.0)
    return world, world.object_poses()


def test_a_copy_holds_the_same_table_in_its_own_client(context):
    world, scene = _settled(context, LEANING_PAIR)
    try:
        copy = copy_world(capture(world), context.catalogue)
        try:
            assert copy.client != world.client and copy.object_names == world.object_names
            for name in world.object_names:
                np.testing.assert_allclose(copy.object_pose(name), world.object_pose(name), atol=1e-12)
            np.testing.assert_allclose(copy.joint_positions(), world.joint_positions(), atol=1e-12)
        finally:
            copy.close()
    finally:
        world.close()


def test_the_pick_that_topples_is_true_and_the_table_that_falls_alone_is_not(context, monkeypatch):
    world, scene = _settled(context, LEANING_PAIR)
    try:
        real = pipeline.closing_region_clear  # only the support's grasps: the pick that topples the load
        monkeypatch.setattr(pipeline, "closing_region_clear",
                            lambda attempts, *a: [ok and c.object_name == "weiquan"
                                                  for c, ok in zip(attempts, real(attempts, *a), strict=True)])
        plan = plan_table(scene, "od", HOME_JOINTS, context)
        assert plan.success and plan.candidate.object_name == "weiquan"
        poses, t = {n: world.object_pose(n) for n in world.object_names}, world.sim_time_s
        executed = execute_in_copy(capture(world), context, scene, plan, ClearTableParams())
        assert executed["delivered"] and executed["fallen"] == ["leshi"] and executed["fallen_idle"] == []
        assert executed["first_motion"]["leshi"] in ("approach", "close", "lift", "carry")
        assert world.sim_time_s == t  # the robot's world did not move
        for name, pose in poses.items():
            np.testing.assert_array_equal(world.object_pose(name), pose)
    finally:
        world.close()
    with BulletWorld(context.catalogue) as bare:
        bare.set_joint_positions(HOME_JOINTS)
        scene = parse_scene_text(TIPPING, context.catalogue)
        bare.load_scene(scene)
        assert idle_fallen(capture(bare), context.catalogue, 2.0, scene, "weiquan") == ["leshi"]


def test_the_summary_counts_verdicts_and_motions():
    scenes = [{"picked": 2, "fallen": ["a"], "aborted": [], "rejections": [
        {"verdict": "true", "first_motion": {"a": "lift"}, "fallen_idle": []},
        {"verdict": "falls_anyway", "first_motion": {"b": "open"}, "fallen_idle": ["b"]},
        {"verdict": "false", "first_motion": {}, "fallen_idle": []}],
        "fell_unpredicted": [{"first_motion": "carry", "falls_anyway": False}]}]
    s = summary(scenes)
    assert s["rejections"] == {"true": 1, "falls_anyway": 1, "false": 1} and s["rejections_total"] == 3
    assert s["true_rejection_motions"] == {"lift": 1} and s["fell_unpredicted_motions"] == {"carry": 1}


def test_the_table_left_alone_in_place_is_put_back_exactly(context):
    """The idle replay in the robot's own world (saveState / restoreState) finds what falls alone
    and leaves the world as if it had not run: stepping on gives the same poses bit for bit."""
    scene = parse_scene_text(TIPPING, context.catalogue)
    worlds = []
    for _ in range(2):
        world = BulletWorld(context.catalogue)
        world.set_joint_positions(HOME_JOINTS)
        world.load_scene(scene)
        world.step(10)
        worlds.append(world)
    try:
        replayed, plain = worlds
        t = replayed.sim_time_s
        assert idle_in_place(replayed, 2.0) == ["leshi"]
        assert replayed.sim_time_s == t
        for world in worlds:
            world.step(240)
        for name in scene.names:
            np.testing.assert_array_equal(replayed.object_pose(name), plain.object_pose(name))
    finally:
        for world in worlds:
            world.close()
