"""Planning deadlines (issue 13): a plan request past its deadline is answered DEADLINE_PASSED
without planning, and planning stops between its stages and between trials once it passes."""

import pytest

from od_grasp_planner.configuration_planning import ConfigurationParams
from od_grasp_planner.outcomes import ErrorCode
from od_grasp_planner.pipeline import PlannerContext, PlannerParams, plan_table
from od_grasp_planner.planning_deadline import NO_DEADLINE, CandidatesUntil, Deadline
from od_grasp_planner.robot_description import HOME_JOINTS
from od_grasp_planner.scene_files import parse_scene_text
from od_grasp_planner.sequence_planning import plan_sequence

SCENE = """dingshuji 0.62 0.0 0.05 0 0 0 1
mofang 0.62 0.0 0.11 0 0 0 1
leshi 0.70 -0.10 0.123 0 0 0 1
"""


class PassesAfter:
    """A deadline that passes after ``checks`` looks at it (to cut planning at a known step)."""

    def __init__(self, checks: int):
        self.left = checks

    def passed(self) -> bool:
        self.left -= 1
        return self.left < 0

    def cap_s(self, budget_s: float, floor_s: float = 1e-3) -> float:
        return budget_s


@pytest.fixture(scope="module")
def context():
    return PlannerContext.create(params=PlannerParams(configuration=ConfigurationParams(planning_check_budget=10_000)))


def test_a_deadline_says_how_long_is_left():
    assert not NO_DEADLINE.passed() and NO_DEADLINE.remaining_s() == float("inf")
    assert Deadline.after(-0.1).passed() and Deadline.after(-0.1).remaining_s() < 0
    soon = Deadline.after(5.0)
    assert not soon.passed() and 4.0 < soon.remaining_s() <= 5.0
    assert soon.cap_s(0.1) == 0.1 and 4.0 < soon.cap_s(60.0) <= 5.0 and Deadline.after(-1).cap_s(0.1) == 1e-3


def test_candidates_stop_at_the_deadline_but_keep_their_length():
    cut = CandidatesUntil([1, 2, 3, 4], PassesAfter(2))
    assert list(cut) == [1, 2] and cut.stopped and len(cut) == 4 and cut[3] == 4 and cut
    whole = CandidatesUntil([1, 2], NO_DEADLINE)
    assert list(enumerate(whole)) == [(0, 1), (1, 2)] and not whole.stopped


def test_a_passed_deadline_plans_nothing(context):
    scene = parse_scene_text(SCENE, context.catalogue)
    for method in ("od", "gr"):
        plan = plan_table(scene, method, HOME_JOINTS, context, deadline=Deadline.after(-1.0))
        assert plan.code == ErrorCode.DEADLINE_PASSED and not plan.success, plan.reason
        assert plan.trials == 0 and plan.reason == "deadline passed before planning"


@pytest.mark.parametrize("method, checks", [("gr", 3), ("od", 4)])
def test_planning_stops_between_trials(context, method, checks):
    """The stage checks pass, then the deadline passes before the first trial: the trial loop of
    configuration_planning ends there (through CandidatesUntil), with no trial made."""
    scene = parse_scene_text(SCENE, context.catalogue)
    plan = plan_table(scene, method, HOME_JOINTS, context, deadline=PassesAfter(checks))
    assert plan.code == ErrorCode.DEADLINE_PASSED and plan.trials == 0, plan.reason
    assert plan.reason.startswith("deadline passed after 0 trials"), plan.reason
    # One more look allowed: the first trial runs (and here succeeds), as without a deadline.
    assert plan_table(scene, method, HOME_JOINTS, context, deadline=PassesAfter(checks + 1)).success


def test_a_whole_table_plan_past_its_deadline_leaves_every_object_with_the_code(context):
    scene = parse_scene_text(SCENE, context.catalogue)
    plan = plan_sequence(scene, "od", HOME_JOINTS, context, deadline=Deadline.after(-1.0))
    assert plan.code == ErrorCode.DEADLINE_PASSED and not plan.sequence
    assert {o.object_name for o in plan.left} == set(scene.names)
    assert {o.code for o in plan.left} == {ErrorCode.DEADLINE_PASSED}
