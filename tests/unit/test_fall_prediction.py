"""Fall prediction: a pick that topples its neighbour is rejected (leaning pair, stacked tower), on
ground truth and on perceived poses; off reproduces today's plans; the prediction's world is its own."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from od_grasp_planner import pipeline
from od_grasp_planner.clear_table import clear_table
from od_grasp_planner.configuration_planning import ConfigurationParams
from od_grasp_planner.fall_prediction import (
    FallOutcome,
    FallPredictor,
    PickStage,
    StageKind,
    load_fall_predictor,
)
from od_grasp_planner.fall_screening import FallScreen, pick_stages
from od_grasp_planner.in_process_planner import InProcessPlanner
from od_grasp_planner.order_search import plan_order
from od_grasp_planner.outcomes import ErrorCode
from od_grasp_planner.pipeline import PlannerContext, PlannerParams, plan_table
from od_grasp_planner.robot_description import HOME_JOINTS
from od_grasp_planner.scene_files import Scene, parse_scene_text
from od_grasp_planner.sequence_planning import plan_sequence
from od_grasp_sim.bullet_world import BulletWorld
from od_grasp_sim.execution import BulletBackend
from od_grasp_sim.fall_predictor import BulletFallPredictor, moved_farther, supported_by

# Settled in pybullet: leshi (the tall can) leans 40 degrees against weiquan; taking weiquan away
# drops it on the table.
LEANING_PAIR = """weiquan 0.599546 -4.99318e-05 0.08762 0.000369301 -0.0033638 -2.2974e-06 0.999994
leshi 0.70707 -3.07864e-05 0.115913 4.08765e-05 -0.38108 0.000457586 0.924542
"""
# The cube standing on the short can.
TOWER = """wangwang 0.62 0 0.065 0 0 0 1
mofang 0.62 0 0.14 0 0 0 1
"""


@pytest.fixture(scope="module")
def context():
    fast = ConfigurationParams(planning_check_budget=10_000)
    return PlannerContext.create(params=PlannerParams(configuration=fast))


@pytest.fixture(scope="module")
def predictor(context):
    p = BulletFallPredictor(context.catalogue)
    yield p
    p.close()


@pytest.fixture
def support_first(monkeypatch):
    """An order search that takes the support first (the order reversed), as one blind to the
    support relation would: the screen alone must then keep the load standing."""

    def reversed_order(matrix, time_limit_s=0.1):
        result = plan_order(matrix, time_limit_s=time_limit_s)
        return dataclasses.replace(result, order=list(reversed(result.order)))

    monkeypatch.setattr(pipeline, "plan_order", reversed_order)


def _settled(context, text: str) -> tuple[BulletWorld, Scene]:
    world = BulletWorld(context.catalogue)
    world.set_joint_positions(HOME_JOINTS)
    world.load_scene(parse_scene_text(text, context.catalogue))
    world.settle(max_s=1.0)
    return world, world.object_poses()


def _clear(context, text: str, screen):
    context.pick_screen = screen
    world, _ = _settled(context, text)
    try:
        return clear_table(world.object_poses, BulletBackend(world), InProcessPlanner(context), "od",
                           judge=world.object_poses)
    finally:
        context.pick_screen = None
        world.close()


@pytest.mark.parametrize(("text", "support", "load"), [(LEANING_PAIR, "weiquan", "leshi"),
                                                      (TOWER, "wangwang", "mofang")], ids=["leaning", "tower"])
def test_the_pick_that_topples_is_rejected_and_the_executed_plan_topples_nothing(
        context, predictor, support_first, text, support, load):
    unscreened = _clear(context, text, None)
    assert unscreened.plans[0].candidate.object_name == support
    assert load in unscreened.fallen  # without the screen the support goes first and the load falls

    screened = _clear(context, text, FallScreen(predictor))
    first = screened.plans[0]
    assert first.success and first.candidate.object_name == load
    assert first.rejected and all(r.object_name == support and r.fallen == (load,)
                                  and r.outcome == FallOutcome.FALL_PREDICTED for r in first.rejected)
    refused = [a for a in first.attempts if a.code == ErrorCode.FALL_PREDICTED]
    assert refused and all(a.object_name == support and load in a.reason for a in refused)
    assert screened.fallen == [] and sorted(screened.picked) == sorted([support, load])


def test_nothing_safe_left_is_a_failed_plan_naming_the_rejections(context, predictor, monkeypatch):
    """Risk-aware abort: when every feasible pick is predicted to topple something, the plan fails
    (the loop then stops with the objects left) instead of taking one of them."""
    world, scene = _settled(context, LEANING_PAIR)
    world.close()
    context.pick_screen = FallScreen(predictor)
    try:
        # Only the support's grasps are offered.
        real = pipeline.closing_region_clear
        monkeypatch.setattr(pipeline, "closing_region_clear",
                            lambda attempts, *a: [ok and c.object_name == "weiquan"
                                                  for c, ok in zip(attempts, real(attempts, *a), strict=True)])
        plan = plan_table(scene, "od", HOME_JOINTS, context)
    finally:
        context.pick_screen = None
    assert not plan.success and plan.rejected and plan.code == ErrorCode.FALL_PREDICTED
    assert "no safe grasp" in plan.reason and "leshi" in plan.reason
    assert [a.code for a in plan.attempts if a.object_name == "weiquan" and a.code != ErrorCode.NONE].count(
        ErrorCode.FALL_PREDICTED) == len(plan.rejected)


def test_a_whole_table_sequence_is_screened_step_by_step(context, predictor, support_first):
    """plan_sequence plans each step with plan_table: the support is refused at the first step, the
    load goes first, and the support is planned (and predicted safe) on the table without the load."""
    world, scene = _settled(context, LEANING_PAIR)
    world.close()
    context.pick_screen = FallScreen(predictor)
    try:
        plan = plan_sequence(scene, "od", HOME_JOINTS, context)
    finally:
        context.pick_screen = None
    assert plan.success and [p.object_name for p in plan.sequence] == ["leshi", "weiquan"]
    assert plan.rejected and all(r.object_name == "weiquan" and r.fallen == ("leshi",) for r in plan.rejected)
    assert plan.fall_prediction_s > 0 and all({"lift", "carry"} <= set(p.motions) for p in plan.sequence)


def test_prediction_on_perceived_poses(context, predictor, support_first):
    """The same verdicts on the poses perception estimates from the simulated depth camera."""
    from od_grasp_sim.depth_camera import DepthCamera
    from od_perception.pose_estimation import estimate_objects

    world, truth = _settled(context, LEANING_PAIR)
    try:
        frame = DepthCamera().capture(world.client, exclude_body_ids=(world.robot.body_id,))
        perceived = estimate_objects(frame.points_world, context.catalogue, seed=0).to_scene()
    finally:
        world.close()
    assert sorted(perceived.names) == ["leshi", "weiquan"]
    offsets = [np.linalg.norm(perceived.get(n).pose[:3] - truth.get(n).pose[:3]) for n in truth.names]
    assert 0 < max(offsets) < 0.01  # perceived, not copied: a few millimetres off
    context.pick_screen = FallScreen(predictor)
    try:
        plan = plan_table(perceived, "od", HOME_JOINTS, context)
    finally:
        context.pick_screen = None
    assert plan.rejected and {r.object_name for r in plan.rejected} == {"weiquan"}
    assert all(r.fallen == ("leshi",) for r in plan.rejected)
    assert plan.success and plan.candidate.object_name == "leshi"


def test_off_reproduces_the_unscreened_plan(context, predictor):
    world, scene = _settled(context, LEANING_PAIR + "mofang 0.55 0.12 0.05 0 0 0 1\n")
    world.close()
    bare = plan_table(scene, "od", HOME_JOINTS, context)
    context.pick_screen = FallScreen(predictor)
    try:
        context.params = dataclasses.replace(context.params, predict_falls=False)
        off = plan_table(scene, "od", HOME_JOINTS, context)
        context.params = dataclasses.replace(context.params, predict_falls=True)
        on = plan_table(scene, "od", HOME_JOINTS, context)
        gr = plan_table(scene, "gr", HOME_JOINTS, context)
    finally:
        context.pick_screen = None
    assert context.pick_screen is None
    for plan in (off, on):  # the first pick is safe: screening changes nothing about it
        assert plan.candidate.grasp_id == bare.candidate.grasp_id and plan.attempts == bare.attempts
        for motion in ("pregrasp", "approach"):
            np.testing.assert_array_equal(plan.pick.motions[motion].positions, bare.pick.motions[motion].positions)
    assert off.fall_prediction_s == 0.0 and on.fall_prediction_s > 0.0 and not on.rejected
    assert gr.fall_prediction_s == 0.0  # GR stays the paper's baseline


def test_the_prediction_world_is_its_own(context, predictor):
    world, scene = _settled(context, LEANING_PAIR)
    try:
        assert predictor.world.client != world.client
        poses = {n: world.object_pose(n) for n in world.object_names}
        q, t = world.joint_positions(), world.sim_time_s
        plan = plan_table(scene.without("leshi"), "od", HOME_JOINTS, context)
        stages = pick_stages(plan.candidate, plan.pick.motions["pregrasp"].positions,
                             plan.pick.motions["approach"].positions, scene, context.collision_model,
                             context.params.configuration, context.params.motion, FallScreen(predictor).loop)
        assert [s.kind for s in stages] == [StageKind.PREGRASP, StageKind.APPROACH, StageKind.CLOSE, StageKind.LIFT,
                                            StageKind.CARRY, StageKind.RELEASE]
        prediction = predictor.predict(scene, "weiquan", stages)
        assert prediction.falls and prediction.sim_time_s > 0
        assert world.object_names == ["weiquan", "leshi"] and world.sim_time_s == t
        for name, pose in poses.items():
            np.testing.assert_array_equal(world.object_pose(name), pose)
        np.testing.assert_array_equal(world.joint_positions(), q)
    finally:
        world.close()


def test_bad_requests_are_answered_not_raised(context, predictor):
    scene = parse_scene_text(TOWER, context.catalogue)
    path = np.vstack([HOME_JOINTS, HOME_JOINTS])
    unknown = predictor.predict(scene, "leshi", [PickStage(StageKind.PREGRASP, path)])
    assert unknown.outcome == FallOutcome.INVALID_REQUEST and "leshi" in unknown.message
    bad = predictor.predict(scene, "mofang", [PickStage(StageKind.PREGRASP, np.full((2, 6), np.nan))])
    assert bad.outcome == FallOutcome.INVALID_REQUEST
    assert predictor.predict(scene, "mofang", []).outcome == FallOutcome.INVALID_REQUEST


def test_a_predictor_is_loaded_by_name(catalogue):
    predictor = load_fall_predictor("od_grasp_sim.fall_predictor:BulletFallPredictor", catalogue)
    try:
        assert isinstance(predictor, FallPredictor)
    finally:
        predictor.close()
    for bad in ("no_colon", "od_grasp_sim.fall_predictor:Nothing", "no_such_module:X"):
        with pytest.raises(ValueError):
            load_fall_predictor(bad, catalogue)


def test_the_benchmark_names_a_risk_aware_abort_in_its_taxonomy(context, predictor, monkeypatch):
    from od_grasp_planner.failure_taxonomy import LeftReason
    from od_grasp_sim.benchmark import PlanRecorder

    world, scene = _settled(context, LEANING_PAIR)
    world.close()
    real = pipeline.closing_region_clear
    monkeypatch.setattr(pipeline, "closing_region_clear",
                        lambda attempts, *a: [ok and c.object_name == "weiquan"
                                              for c, ok in zip(attempts, real(attempts, *a), strict=True)])
    recorder = PlanRecorder(dataclasses.replace(context, pick_screen=FallScreen(predictor)))
    plan = recorder.plan_table(scene, "od", HOME_JOINTS)
    assert plan.code == ErrorCode.FALL_PREDICTED
    left = recorder.diagnose(recorder.context, "od", scene.names)
    assert [d["code"] for d in left] == [LeftReason.FALL_PREDICTED.value] * 2


# leshi (the tall can) stands on its rim tilted 25 degrees, past its 17.8 degree tipping angle,
# with nothing to lean on: it falls whatever the robot does. weiquan stands apart.
TIPPING = """weiquan 0.58 -0.1 0.0875 0 0 0 1
leshi 0.7 0.08 0.1273 -0.21644 0 0 0.9763
"""
_STILL = [PickStage(StageKind.PREGRASP, np.vstack([HOME_JOINTS, HOME_JOINTS]))]


def test_an_object_that_falls_anyway_does_not_reject_the_pick(context):
    """Only the falls the pick causes count: the can that topples with nobody touching the table
    is reported as falling anyway, and the pick of its neighbour is not predicted to drop it."""
    scene = parse_scene_text(TIPPING, context.catalogue)
    predictor = BulletFallPredictor(context.catalogue)
    blind = BulletFallPredictor(context.catalogue, dataclasses.replace(predictor.params, idle_horizon_s=0.0))
    try:
        prediction = predictor.predict(scene, "weiquan", _STILL)
        without_idle = blind.predict(scene, "weiquan", _STILL)
    finally:
        predictor.close()
        blind.close()
    assert not prediction.falls and prediction.fallen == () and prediction.falls_anyway == ("leshi",)
    assert "anyway" in prediction.message
    # Without the table left alone to compare with, the same fall is blamed on the pick.
    assert without_idle.falls and without_idle.fallen == ("leshi",) and without_idle.falls_anyway == ()


def test_a_prediction_does_not_depend_on_the_predictions_before_it(context, predictor):
    """Each prediction runs in a world of its own, so the verdicts (and the figures of a benchmark
    whose workers each make a different sequence of predictions) are a function of the request."""
    tipping = parse_scene_text(TIPPING, context.catalogue)
    tower = parse_scene_text(TOWER, context.catalogue)
    first = predictor.predict(tipping, "weiquan", _STILL)
    for name in ("mofang", "wangwang"):
        predictor.predict(tower, name, _STILL)
    again = predictor.predict(tipping, "weiquan", _STILL)
    assert (again.outcome, again.fallen, again.falls_anyway, again.disturbed_by, again.sim_time_s) == (
        first.outcome, first.fallen, first.falls_anyway, first.disturbed_by, first.sim_time_s)


def test_what_the_target_holds_up_and_how_far_it_moved(context):
    leaning = parse_scene_text(LEANING_PAIR, context.catalogue)
    assert supported_by(leaning, "weiquan", context.catalogue) == ["leshi"]
    assert supported_by(leaning, "leshi", context.catalogue) == []  # what leans holds nothing up
    assert supported_by(leaning, "mofang", context.catalogue) == []  # not on the table
    slid = Scene([leaning.get("weiquan"), dataclasses.replace(
        leaning.get("leshi"), pose=leaning.get("leshi").pose + np.array([0.015, 0.015, 0, 0, 0, 0, 0]))])
    assert moved_farther(leaning, slid, ["leshi"], 0.02) == ["leshi"]  # 21 mm
    assert moved_farther(leaning, slid, ["leshi"], 0.025) == []
    assert moved_farther(leaning, leaning.without("leshi"), ["leshi"], 0.02) == ["leshi"]  # gone
    assert moved_farther(leaning, slid, ["weiquan"], 0.0) == []


@pytest.mark.slow
def test_a_pick_that_slides_what_leans_on_its_target_is_rejected(context):
    """make bench, random-5-31: the long box (dingshuji) leans on mofang and wangwang and is out of
    reach. The second grasp of mofang slid the box 57 mm in the private world, which the authors'
    rule calls standing; in the robot's world the box dropped flat (31 mm) and fell. A pick that
    moves what its target holds up by more than 2 cm is now a predicted fall: mofang is left for
    later, wangwang goes first, and the box, then reachable, is picked."""
    from od_grasp_sim.benchmark import SceneSpec, prepare_world

    screen = FallScreen(BulletFallPredictor(context.catalogue))
    context.pick_screen = screen
    world, _scene = prepare_world(SceneSpec(5, 31), context.catalogue, seed=0)
    try:
        result = clear_table(world.object_poses, BulletBackend(world), InProcessPlanner(context), "od",
                             judge=world.object_poses)
    finally:
        context.pick_screen = None
        world.close()
        screen.predictor.close()
    assert result.fallen == [], result.message
    rejected = [r for plan in result.plans for r in plan.rejected]
    assert any(r.object_name == "mofang" and "dingshuji" in r.fallen for r in rejected)
