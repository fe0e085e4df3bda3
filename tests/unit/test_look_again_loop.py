"""The clear-table loop looks again before it stops with objects left (issue 18, clear_table's
``look_again``), and plans on that look when it shows another table."""

import numpy as np

from od_grasp_planner.clear_table import clear_table
from od_grasp_planner.outcomes import ErrorCode
from od_grasp_planner.plan_types import GraspCandidate, PickPlan, TablePlan
from od_grasp_planner.planner_interface import MotionResult
from od_grasp_planner.robot_interface import GripperResult, StepResult
from od_grasp_planner.scene_files import Scene, SceneObject


class TableWorld:
    """The physical table of a scripted run: what is on it, and the robot that empties it (every
    motion succeeds; closing the gripper takes the object the last plan chose off the table)."""

    def __init__(self, scene: Scene) -> None:
        self.scene, self.target = scene, None

    def joint_positions(self):
        return np.zeros(6)

    def execute_trajectory(self, trajectory):
        return StepResult(True)

    def open_gripper(self, width_m):
        return GripperResult(True, width_m=width_m)

    def close_gripper(self, max_effort_n=0.0):
        self.scene = self.scene.without(self.target)
        return GripperResult(True, width_m=0.05, stalled=True)


class ReachPlanner:
    """Plans the first perceived object it can reach (every other one: no feasible grasp, as an
    object beyond the arm's reach would be); each motion is planned as nothing to do."""

    def __init__(self, world: TableWorld, unreachable: set[str]) -> None:
        self.world, self.unreachable, self.tables = world, unreachable, []

    def plan_table(self, scene, method, start_q, excluded_grasps=frozenset()):
        self.tables.append(sorted(scene.names))
        for name in scene.names:
            if name not in self.unreachable:
                self.world.target = name
                pick = PickPlan(GraspCandidate(name, 0, np.eye(4), opening_m=0.05), np.zeros(6), np.zeros(6))
                return TablePlan(method, True, f"grasp {name}", scene.names, pick=pick, trials=1)
        return TablePlan(method, False, "no feasible grasp", scene.names, code=ErrorCode.NO_FEASIBLE_GRASP)

    def plan_motion(self, request):
        return MotionResult(ErrorCode.NONE)


def _obj(name, x, y):
    return SceneObject(name, np.array([x, y, 0.07, 0, 0, 0, 1.0]))


TRUTH = Scene([_obj("leshi", 0.62, 0.0), _obj("mofang", 0.69, 0.0), _obj("wangwang", 0.60, 0.14)])
HIDDEN = "mofang"  # behind leshi as the first camera sees it


def _first_camera(world):
    return lambda: world.scene.without(HIDDEN)  # what one camera sees: never the hidden cube


def test_without_a_look_the_loop_stops_with_the_hidden_object_left():
    world = TableWorld(TRUTH)
    run = clear_table(_first_camera(world), world, ReachPlanner(world, {"leshi"}), "od")
    assert run.code == ErrorCode.NO_FEASIBLE_GRASP and run.picked == ["wangwang"] and run.aborted == ["leshi"]
    assert sorted(world.scene.names) == ["leshi", "mofang"]


def test_a_look_showing_another_table_is_planned_on_and_the_hidden_object_picked():
    world, looks = TableWorld(TRUTH), []

    def look_again():
        looks.append(sorted(world.scene.names))
        return world.scene  # every camera: the hidden cube too

    planner = ReachPlanner(world, {"leshi"})
    run = clear_table(_first_camera(world), world, planner, "od", look_again=look_again)
    assert run.picked == ["wangwang", "mofang"] and run.aborted == ["leshi"], run.message
    # The second look shows the table the loop planned on: no planning call on it.
    assert looks == [["leshi", "mofang"], ["leshi"]]
    assert planner.tables == [["leshi", "wangwang"], ["leshi"], ["leshi", "mofang"], ["leshi"]]
    assert run.code == ErrorCode.NO_FEASIBLE_GRASP and world.scene.names == ["leshi"]


def test_no_look_to_be_had_stops_the_loop_as_before():
    world = TableWorld(TRUTH)
    run = clear_table(_first_camera(world), world, ReachPlanner(world, {"leshi"}), "od", look_again=lambda: None)
    assert run.picked == ["wangwang"] and run.aborted == ["leshi"]


def test_a_cleared_table_is_not_looked_at_again():
    world = TableWorld(TRUTH)

    def look_again():
        raise AssertionError("nothing was left: no look")

    run = clear_table(lambda: world.scene, world, ReachPlanner(world, set()), "od", look_again=look_again)
    assert run.success and sorted(run.picked) == ["leshi", "mofang", "wangwang"]
