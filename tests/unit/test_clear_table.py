"""The clear-table loop: the fallen-object rule, and whole runs in the pybullet world."""

import numpy as np
import pytest

from od_grasp_planner.clear_table import ClearTableParams, clear_table, judge_grasp
from od_grasp_planner.in_process_planner import InProcessPlanner
from od_grasp_planner.outcomes import ErrorCode
from od_grasp_planner.pipeline import PlannerContext
from od_grasp_planner.scene_files import Scene, SceneObject
from od_grasp_planner.table_changes import fallen_objects, relabelled, with_hidden


def _scene(**poses):
    return Scene([SceneObject(n, np.array([*p, 0, 0, 0, 1.0])) for n, p in poses.items()])


def test_fallen_rule():
    before = _scene(leshi=(0.65, 0.0, 0.123), mofang=(0.60, 0.05, 0.05), binggan=(0.70, -0.05, 0.1025),
                    wangwang=(0.62, 0.10, 0.065), weiquan=(0.7, 0.0, 0.0875))
    after = _scene(
        leshi=(0.65, 0.0, 0.123),  # the one picked: never fallen
        mofang=(0.60, 0.05, 0.035),  # dropped 1.5 cm
        binggan=(0.70, -0.05 + 0.11, 0.1025),  # moved 11 cm in y
        wangwang=(0.63, 0.105, 0.065),  # nudged 1 cm: not fallen
    )  # weiquan vanished from the table: fallen
    assert sorted(fallen_objects(before, after, exclude="leshi")) == ["binggan", "mofang", "weiquan"]
    left = _scene(wangwang=(0.81, 0.10, 0.065))
    assert fallen_objects(_scene(wangwang=(0.79, 0.10, 0.065)), left) == ["wangwang"]


def test_an_object_seen_under_another_name_where_it_was_is_not_fallen():
    """Soak goal 72 (2026-12-16): perception called the long box mofang for one observation, then
    dingshuji again; the run reported mofang fallen, an object never on the table."""
    before = _scene(binggan=(0.65, 0.0, 0.1025), mofang=(0.60, 0.08, 0.03))
    after = _scene(dingshuji=(0.62, 0.07, 0.03))  # binggan picked; the same box, its right name
    assert relabelled(before, after, exclude="binggan") == {"mofang": "dingshuji"}
    assert fallen_objects(before, after, exclude="binggan") == []
    far = _scene(dingshuji=(0.60, 0.15, 0.03))  # 7 cm away: another object, and mofang is gone
    assert fallen_objects(before, far, exclude="binggan") == ["mofang"]
    off = _scene(dingshuji=(0.60, 0.08, -0.3))  # under the table: 33 cm lower, no match
    assert fallen_objects(before, off, exclude="binggan") == ["mofang"]
    both = _scene(mofang=(0.60, 0.08, 0.03), dingshuji=(0.62, 0.07, 0.03))  # names seen before never match
    assert relabelled(before, both, exclude="binggan") == {}


def test_unknown_method_is_refused_before_anything_moves(catalogue):
    class NoRobot:
        def __getattr__(self, name):
            raise AssertionError("the robot must not be touched")

    with pytest.raises(ValueError, match="unknown method"):
        clear_table(lambda: Scene(), NoRobot(), None, "random")


@pytest.fixture(scope="module")
def context():
    return PlannerContext.create()


@pytest.fixture(scope="module")
def planner(context):
    return InProcessPlanner(context)


@pytest.mark.slow
def test_od_clears_a_three_object_table_in_simulation(context, planner):
    from od_grasp_sim.benchmark import SceneSpec, prepare_world
    from od_grasp_sim.execution import BulletBackend

    world, scene = prepare_world(SceneSpec(3, 2), context.catalogue, seed=0)
    stages = []
    try:
        result = clear_table(world.object_poses, BulletBackend(world), planner, "od",
                             feedback=lambda stage, *rest: stages.append(stage))
        remaining = world.object_poses()
    finally:
        world.close()
    assert result.success, result.message
    assert sorted(result.picked) == sorted(scene.names) and not result.fallen
    assert not remaining.objects
    assert result.trials >= len(scene.objects)
    assert {"plan", "pregrasp", "approach", "close", "lift", "verify", "carry", "release"} <= set(stages)


def test_cancel_stops_before_the_next_cycle(context, planner):
    from od_grasp_sim.benchmark import SceneSpec, prepare_world
    from od_grasp_sim.execution import BulletBackend

    world, scene = prepare_world(SceneSpec(3, 1), context.catalogue, seed=0)
    try:
        result = clear_table(world.object_poses, BulletBackend(world), planner, "od", ClearTableParams(),
                             should_cancel=lambda: True)
    finally:
        world.close()
    assert not result.success and result.code == ErrorCode.CANCELLED and not result.picked


def test_a_cancel_during_a_motion_sends_no_further_command(context, planner):
    """Soak (fifth shift): a cancel during a pick was followed by the way home (open, home, lift,
    back out), each command sent and given up on at once while the stopped motion ended, and
    sim_node refused them as busy (72 times in 29 cancels); the cancelled pick also counted as a
    failed grasp. Now the loop sends nothing after the cancelled motion and ends CANCELLED."""
    from od_grasp_planner.robot_interface import RobotCode, StepResult
    from od_grasp_sim.benchmark import SceneSpec, prepare_world
    from od_grasp_sim.execution import BulletBackend

    class CancelledOnApproach(BulletBackend):
        def __init__(self, world):
            super().__init__(world)
            self.cancelled, self.after_cancel, self.motions = False, [], 0

        def execute_trajectory(self, trajectory):
            if self.cancelled:
                self.after_cancel.append("trajectory")
            self.motions += 1
            if self.motions == 2:  # pre-grasp, then the approach: cancelled as it starts
                self.cancelled = True
                return StepResult(False, "cancelled", 0.0, RobotCode.CANCELLED)
            return super().execute_trajectory(trajectory)

        def open_gripper(self, width_m):
            if self.cancelled:
                self.after_cancel.append("open")
            return super().open_gripper(width_m)

        def close_gripper(self, max_effort_n=0.0):
            if self.cancelled:
                self.after_cancel.append("close")
            return super().close_gripper(max_effort_n)

    world, _scene = prepare_world(SceneSpec(3, 2), context.catalogue, seed=0)
    try:
        backend = CancelledOnApproach(world)
        result = clear_table(world.object_poses, backend, planner, "od", ClearTableParams(),
                             should_cancel=lambda: backend.cancelled)
    finally:
        world.close()
    assert result.code == ErrorCode.CANCELLED and not result.picked, result.message
    assert backend.after_cancel == [] and result.failed_grasps == 0


@pytest.mark.slow
def test_the_raise_goes_up_beside_a_neighbour_the_held_object_touches(context, planner):
    """make bench, random-5-13: tall binggan stands against wangwang. The raise of the held
    wangwang was blocked at its first step (binggan touching it), silently skipped, and the carry
    dragged binggan 14 cm sideways at the lift height: it toppled. The raise now leaves what it
    touches at the start and goes straight up; binggan stands."""
    from od_grasp_sim.benchmark import SceneSpec, prepare_world
    from od_grasp_sim.execution import BulletBackend

    world, scene = prepare_world(SceneSpec(5, 13), context.catalogue, seed=0)
    try:
        result = clear_table(world.object_poses, BulletBackend(world), planner, "od", ClearTableParams(max_cycles=1))
        after = world.object_poses()
    finally:
        world.close()
    assert result.picked == ["wangwang"], result.message
    assert fallen_objects(scene, after, exclude="wangwang") == []


@pytest.mark.slow
def test_fallen_objects_are_judged_on_the_judge_observer(context, planner):
    """A perception-like observer misses an object once, right after the first pick: judged on
    that observer it counts as fallen; judged on ground truth it does not, and it is still picked."""
    from od_grasp_sim.benchmark import SceneSpec, prepare_world
    from od_grasp_sim.execution import BulletBackend

    def run(with_judge: bool):
        world, scene = prepare_world(SceneSpec(3, 2), context.catalogue, seed=0)
        calls = {"n": 0, "missed": None}

        def flaky():
            calls["n"] += 1
            truth = world.object_poses()
            if calls["n"] == 4 and truth.objects:  # the observation that closes the first cycle
                calls["missed"] = truth.objects[0].name
                return truth.without(calls["missed"])
            return truth

        try:
            result = clear_table(flaky, BulletBackend(world), planner, "od",
                                 judge=world.object_poses if with_judge else None)
        finally:
            world.close()
        return result, calls["missed"], scene

    judged, missed, scene = run(with_judge=True)
    assert missed is not None
    assert judged.success and not judged.fallen and sorted(judged.picked) == sorted(scene.names)
    naive, missed_again, _ = run(with_judge=False)
    assert missed_again == missed and naive.fallen == [missed]


# A random drop of ours (od-bench seed 0, N = 3, scene 33): binggan ended up standing on leshi.
STACKED = """leshi 0.629992 0.0400008 0.12299 -3.79422e-05 -6.23764e-06 0.965931 0.258801
dingshuji 0.709998 0.05 0.0899892 0.499993 0.499992 0.500007 0.500009
binggan 0.619713 0.00953315 0.308449 0.0019384 -0.00252281 0.382729 0.923855
"""


@pytest.mark.slow
def test_gr_removes_the_support_first_and_topples_the_can_od_does_not(context, planner, tmp_path):
    from pathlib import Path

    from od_grasp_sim.benchmark import SceneSpec, prepare_world
    from od_grasp_sim.execution import BulletBackend

    path = Path(tmp_path) / "stacked.txt"
    path.write_text(STACKED)
    first_cycle = ClearTableParams(max_cycles=1)
    outcome = {}
    for method in ("gr", "od"):
        world, scene = prepare_world(SceneSpec(3, 1, path), context.catalogue, seed=0)
        assert scene.get("binggan").pose[2] > 0.25  # still standing on leshi after settling
        try:
            outcome[method] = clear_table(world.object_poses, BulletBackend(world), planner, method, first_cycle)
        finally:
            world.close()
    assert outcome["gr"].picked == ["leshi"] and outcome["gr"].fallen == ["binggan"]
    assert outcome["od"].picked == ["binggan"] and outcome["od"].fallen == []


@pytest.mark.slow
def test_same_seed_same_results(context):
    from od_grasp_sim.benchmark import SceneSpec, run_scene

    first, second = (run_scene(SceneSpec(3, 5), "od", context, seed=7) for _ in range(2))
    keys = ("initial_scene", "picked_names", "fallen_names", "aborted_names", "trials", "failed_grasps")
    assert {k: first[k] for k in keys} == {k: second[k] for k in keys}


def test_with_hidden_keeps_what_the_arm_hides_at_its_last_pose():
    before = _scene(leshi=(0.65, 0.0, 0.123), mofang=(0.60, 0.05, 0.05), binggan=(0.70, -0.05, 0.1025))
    before.unknown.append((np.array([0.7, 0.1, 0.05]), np.array([0.02, 0.02, 0.03])))
    now = _scene(mofang=(0.61, 0.05, 0.05))
    merged = with_hidden(now, before, leave_out="leshi")
    assert merged.names == ["mofang", "binggan"] and len(merged.unknown) == 1
    np.testing.assert_allclose(merged.get("mofang").pose[:3], [0.61, 0.05, 0.05])  # seen now: now's pose


@pytest.mark.slow
def test_the_carry_avoids_an_object_the_raised_arm_hides_from_the_camera(context, planner):
    """Scene random-4-7: right after wangwang is lifted, the camera cannot see binggan behind the
    arm (as the perception run found). Planned without it, the carry swept it off the table."""
    from od_grasp_sim.benchmark import SceneSpec, prepare_world
    from od_grasp_sim.execution import BulletBackend

    world, _ = prepare_world(SceneSpec(4, 7), context.catalogue, seed=0)
    stage = {"now": ""}

    def occluded():
        truth = world.object_poses()
        return truth.without("binggan") if stage["now"] == "verify" and "binggan" in truth.names else truth

    def feedback(name_of_stage, *rest):
        stage["now"] = name_of_stage

    try:
        result = clear_table(occluded, BulletBackend(world), planner, "od", feedback=feedback,
                             judge=world.object_poses)
    finally:
        world.close()
    assert result.success and not result.fallen, (result.message, result.fallen)


def test_the_carry_ends_at_the_drop_pose_without_spinning_the_wrist():
    from od_grasp_planner.pick_motions import drop_joints
    from od_grasp_planner.robot_description import DROP_JOINTS

    q = np.array([-0.12, -0.03, 0.8, 0.0, -0.77, 3.14])
    np.testing.assert_array_equal(drop_joints(q)[:5], DROP_JOINTS[:5])
    assert drop_joints(q)[5] == 3.14


def test_one_grasp_verdict_decides_by_code():
    assert judge_grasp(True, 0.10, 0.16, 0.10, 0.5).code == ErrorCode.NONE
    assert judge_grasp(True, 0.10, 0.14, 0.10, 0.5).code == ErrorCode.GRASP_SLIPPED  # rose 4 of 10 cm
    assert judge_grasp(False, 0.10, 0.16, 0.10, 0.5).code == ErrorCode.GRASP_EMPTY
    assert judge_grasp(True, 0.10, None, 0.10, 0.5).code == ErrorCode.NONE  # not seen any more: in the hand


def test_the_loop_plans_nothing_itself():
    """clear_table (and what it imports) loads no collision model, motion or configuration planner."""
    import subprocess
    import sys

    code = ("import sys, od_grasp_planner.clear_table; "
            "bad = [m for m in ('collision_model', 'motion_planning', 'configuration_planning', 'pipeline') "
            "if 'od_grasp_planner.' + m in sys.modules]; print(bad); sys.exit(1 if bad else 0)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.slow
def test_on_change_executes_the_sequence_and_replans_after_a_disturbed_object(context):
    """replan = on_change: one whole-table plan clears a still table; an object pushed 3 cm after
    the first delivery departs from the prediction, and the loop plans again on what it sees."""
    from pathlib import Path

    import pybullet as pb

    from od_grasp_sim.benchmark import SceneSpec, prepare_world
    from od_grasp_sim.execution import BulletBackend

    path = Path(__file__).resolve().parents[3] / "shared" / "scenes" / "zhao2021" / "3" / "1.txt"
    if not path.exists():
        pytest.skip("published scenes not available")
    params = ClearTableParams(replan="on_change")

    def run(disturb: bool):
        world, scene = prepare_world(SceneSpec(3, 1, path), context.catalogue, seed=0)
        pushed = {}

        def feedback(stage, name, picked, *rest):
            if disturb and stage == "release" and not pushed:
                other = next(o for o in world.object_poses().objects if o.name != name)
                body = world.object_body(other.name)
                position, orientation = pb.getBasePositionAndOrientation(body, physicsClientId=world.client)
                pb.resetBasePositionAndOrientation(body, (position[0] + 0.03, *position[1:]), orientation,
                                                   physicsClientId=world.client)
                pushed[other.name] = np.array(position) + [0.03, 0, 0]

        try:
            result = clear_table(world.object_poses, BulletBackend(world), InProcessPlanner(context), "od", params,
                                 feedback=feedback)
        finally:
            world.close()
        return result, scene, pushed

    still, scene, _ = run(disturb=False)
    assert still.success and sorted(still.picked) == sorted(scene.names)
    assert still.planning_calls == 1 and len(still.plans[0].sequence) == len(scene.names)
    disturbed, _, pushed = run(disturb=True)
    assert disturbed.planning_calls == 2, disturbed.message
    (name, _where), = pushed.items()
    assert name in disturbed.plans[1].names and len(disturbed.plans[1].names) == 2  # planned on the table seen


def test_an_unknown_replan_mode_is_refused():
    with pytest.raises(ValueError, match="replan"):
        clear_table(lambda: Scene(), None, None, "od", ClearTableParams(replan="sometimes"))
