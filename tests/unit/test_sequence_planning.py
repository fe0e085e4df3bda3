"""Whole-table plans (sequence_planning.py) and the motions of a pick (pick_motions.py)."""

from pathlib import Path

import numpy as np
import pytest

from od_grasp_planner.in_process_planner import InProcessPlanner
from od_grasp_planner.outcomes import ErrorCode, InvalidInput
from od_grasp_planner.pipeline import PlannerContext
from od_grasp_planner.planner_interface import MotionKind, MotionRequest
from od_grasp_planner.robot_description import HOME_JOINTS, MAX_OPENING_M
from od_grasp_planner.scene_files import Scene, SceneObject, load_scene_file
from od_grasp_planner.sequence_planning import plan_sequence

SCENES = Path(__file__).resolve().parents[3] / "shared" / "scenes" / "zhao2021"


@pytest.fixture(scope="module")
def context():
    return PlannerContext.create()


def _published(n: int, index: int, context) -> Scene:
    path = SCENES / str(n) / f"{index}.txt"
    if not path.exists():
        pytest.skip(f"published scenes not available ({path})")
    return load_scene_file(path, context.catalogue)


def _steps(plan):
    for pick in plan.sequence:
        for name, trajectory in pick.motions.items():
            yield pick.object_name, name, trajectory


def test_a_whole_table_plan_is_continuous_and_names_every_motion(context):
    scene = _published(3, 1, context)
    plan = plan_sequence(scene, "od", HOME_JOINTS, context)
    assert plan.code == ErrorCode.NONE and not plan.left, plan.reason
    assert sorted(p.object_name for p in plan.sequence) == sorted(scene.names)
    assert plan.pick is plan.sequence[0] and plan.order[0] == plan.sequence[0].object_name
    for k, pick in enumerate(plan.sequence):
        expected = ["pregrasp", "approach", "lift", "carry"] + (["return"] if k == len(plan.sequence) - 1 else [])
        assert list(pick.motions) == expected
        assert pick.trials >= 1 and pick.timings_s["total"] > 0
    q = HOME_JOINTS
    for name, motion, trajectory in _steps(plan):
        assert np.abs(trajectory.start - q).max() < 1e-6, (name, motion)  # starts where the previous one ends
        q = trajectory.end
    np.testing.assert_allclose(q, HOME_JOINTS, atol=1e-9)
    assert plan.timings_s["total"] >= sum(p.timings_s["total"] for p in plan.sequence) - 1e-6


def test_gr_plans_its_ranking_order_the_same_way(context):
    scene = _published(3, 2, context)
    plan = plan_sequence(scene, "gr", HOME_JOINTS, context)
    assert plan.code == ErrorCode.NONE and not plan.order  # GR has no order, only its ranking
    assert len(plan.sequence) + len(plan.left) == len(scene.objects)


def test_objects_left_carry_a_code(context):
    # A can 1.2 m away: no grasp reaches it; the other object is still planned.
    scene = Scene([SceneObject("leshi", np.array([0.65, 0.0, 0.123, 0, 0, 0, 1.0])),
                   SceneObject("binggan", np.array([1.20, 0.0, 0.1025, 0, 0, 0, 1.0]))])
    plan = plan_sequence(scene, "od", HOME_JOINTS, context)
    assert [p.object_name for p in plan.sequence] == ["leshi"]
    assert [(o.object_name, o.code) for o in plan.left] == [("binggan", ErrorCode.NO_FEASIBLE_GRASP)]
    empty = plan_sequence(Scene(), "od", HOME_JOINTS, context)
    assert empty.code == ErrorCode.NO_OBJECTS and not empty.sequence
    with pytest.raises(InvalidInput) as refused:
        plan_sequence(scene, "od", HOME_JOINTS[:4], context)
    assert refused.value.code == ErrorCode.INVALID_START_STATE


def test_motion_requests_are_planned_or_refused_with_codes(context):
    planner = InProcessPlanner(context)
    scene = Scene([SceneObject("leshi", np.array([0.65, 0.0, 0.123, 0, 0, 0, 1.0]))])
    home = planner.plan_motion(MotionRequest(MotionKind.HOME, HOME_JOINTS - 0.2, scene))
    assert home.success and np.allclose(home.trajectory.end, HOME_JOINTS)
    assert home.trajectory.speed_fraction == context.params.motion.speed_fraction
    up = planner.plan_motion(MotionRequest(MotionKind.LIFT, HOME_JOINTS, scene, distance_m=0.05))
    assert up.success and up.fraction == pytest.approx(1.0)
    for request, code in (
            (MotionRequest(MotionKind.HOME, HOME_JOINTS[:5], scene), ErrorCode.INVALID_START_STATE),
            (MotionRequest(MotionKind.HOME, HOME_JOINTS,
                           Scene([SceneObject("teapot", np.array([0.6, 0, 0.1, 0, 0, 0, 1.0]))])),
             ErrorCode.UNKNOWN_OBJECT),
            (MotionRequest(MotionKind.CARRY, HOME_JOINTS, scene, held_object="mofang"), ErrorCode.INVALID_REQUEST),
            (MotionRequest(MotionKind.LIFT, HOME_JOINTS, scene, opening_m=2 * MAX_OPENING_M),
             ErrorCode.INVALID_REQUEST)):
        with pytest.raises(InvalidInput) as refused:
            planner.plan_motion(request)
        assert refused.value.code == code


@pytest.mark.slow
def test_a_whole_table_plan_executed_open_loop_clears_a_still_table(context):
    """Each planned step, executed as planned in the simulator without re-observing or replanning,
    starts where the arm is, runs without a tracking error, and disturbs no other object."""
    from od_grasp_planner.table_changes import fallen_objects
    from od_grasp_sim.benchmark import SceneSpec, prepare_world
    from od_grasp_sim.execution import BulletBackend

    path = SCENES / "3" / "1.txt"
    if not path.exists():
        pytest.skip("published scenes not available")
    world, scene = prepare_world(SceneSpec(3, 1, path), context.catalogue, seed=0)
    try:
        plan = plan_sequence(scene, "od", HOME_JOINTS, context)
        backend = BulletBackend(world)
        for pick in plan.sequence:
            before = world.object_poses()
            assert backend.open_gripper(min(MAX_OPENING_M, pick.candidate.opening_m + 0.01)).success
            for name, trajectory in pick.motions.items():
                if name == "lift":
                    assert backend.close_gripper().stalled
                assert np.abs(trajectory.start - backend.joint_positions()).max() < 0.02, name
                step = backend.execute_trajectory(trajectory)
                assert step.success, (pick.object_name, name, step.reason)
                if name == "carry":
                    backend.open_gripper(MAX_OPENING_M)
            after = world.object_poses()
            assert pick.object_name not in after.names, f"{pick.object_name} was not delivered"
            assert fallen_objects(before, after, exclude=pick.object_name) == []
    finally:
        world.close()
    assert not after.objects
