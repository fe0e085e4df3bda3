"""An implausible observation is re-observed before it is believed (issue 13: one all-NaN cloud
made the loop report "table cleared: 0 picked" with 3 objects on the table)."""


import numpy as np

from od_grasp_planner.observation_plausibility import PlausibleObserver, judge_observation
from od_grasp_planner.scene_files import Scene, SceneObject


def _scene(*names):
    return Scene([SceneObject(n, np.array([0.65, 0.05 * k, 0.07, 0, 0, 0, 1.0])) for k, n in enumerate(names)])


def test_verdicts():
    three = _scene("leshi", "mofang", "binggan")
    assert not judge_observation(_scene(), three).plausible
    assert not judge_observation(_scene(), None).plausible  # an empty first look is checked again
    assert judge_observation(_scene(), _scene("leshi"), {"leshi"}).plausible  # the last one was picked
    assert judge_observation(_scene("mofang", "binggan"), three, {"leshi"}).plausible
    verdict = judge_observation(_scene("binggan"), three, {"leshi"})
    assert not verdict.plausible and verdict.reason == "mofang vanished without being picked"
    assert judge_observation(three, None).plausible
    assert judge_observation(_scene("binggan"), three, {"leshi"}, arm_in_view=True).plausible  # the arm hides mofang
    assert not judge_observation(_scene(), three, arm_in_view=True).plausible


def test_an_observation_that_could_not_be_perceived_is_never_plausible():
    three = _scene("leshi", "mofang", "binggan")
    for arm_in_view in (False, True):
        verdict = judge_observation(_scene(), _scene(), arm_in_view=arm_in_view, problem="NO_TABLE")
        assert not verdict.plausible and "NO_TABLE" in verdict.reason
    assert judge_observation(_scene(), _scene(), problem="").plausible  # perceived and empty: an empty table
    assert not judge_observation(three, three, problem="NO_VALID_POINTS").plausible


def test_a_bad_cloud_is_re_observed_and_not_taken_for_an_empty_table():
    """One cloud perception could not perceive (status NO_TABLE, no objects) after a table of one
    object: re-observed (the one-object rule alone would have believed the empty table)."""
    one = _scene("leshi")
    feed = iter([(one, ""), (_scene(), "NO_TABLE: no table"), (one, "")])
    problem = [""]

    def observe():
        scene, problem[0] = next(feed)
        return scene

    observer = PlausibleObserver(observe, renew=lambda: None, problem=lambda: problem[0])
    assert observer().names == ["leshi"]
    assert observer().names == ["leshi"] and observer.reobservations == 1


def test_a_camera_that_stays_blind_keeps_the_last_observation_with_the_arm_clear():
    one = _scene("leshi")
    calls = []

    def observe():
        calls.append(1)
        return one if len(calls) == 1 else _scene()

    status = lambda: "" if len(calls) == 1 else "NO_VALID_POINTS"  # noqa: E731
    observer = PlausibleObserver(observe, max_reobservations=2, problem=status)
    observer()
    assert observer().names == ["leshi"] and len(calls) == 4  # not believed empty after the bound either
    observer.note_stage("lift", "leshi")  # the arm over the table: nothing seen is returned as before
    assert observer().names == [] and observer.last.names == ["leshi"]


def test_a_bad_observation_is_re_observed_and_the_next_one_believed():
    three = _scene("leshi", "mofang", "binggan")
    feed = iter([three, _scene(), three])
    renewed = []
    observer = PlausibleObserver(lambda: next(feed), renew=lambda: renewed.append(1))
    assert observer().names == three.names
    assert observer().names == three.names  # the empty one was not believed
    assert observer.reobservations == 1 and renewed == [1]


def test_a_persistent_observation_is_believed_after_the_bound():
    three = _scene("leshi", "mofang", "binggan")
    calls = []

    def observe():
        calls.append(1)
        return three if len(calls) == 1 else _scene("leshi")

    observer = PlausibleObserver(observe, max_reobservations=2)
    observer()
    assert observer().names == ["leshi"]  # two fell for real: believed after 2 re-observations
    assert len(calls) == 4 and observer.reobservations == 2


def test_the_clear_table_loop_does_not_believe_one_empty_observation(catalogue):
    """Through the core loop: the first observation shows 2 objects, the next one (as from an all-NaN
    cloud) none; the loop must not report the table cleared."""
    from od_grasp_planner.clear_table import clear_table
    from od_grasp_planner.outcomes import ErrorCode
    from od_grasp_planner.plan_types import TablePlan

    two = _scene("leshi", "mofang")
    feed = iter([two, _scene()] + [two] * 50)
    plans = []

    class Planner:  # stops the run at its first planning call, recording what it was asked to plan
        def plan_table(self, scene, method, start_q, excluded_grasps=()):
            plans.append(scene.names)
            return TablePlan(method, False, "test: stop here", scene.names, code=ErrorCode.NO_FEASIBLE_GRASP)

    class Backend:
        def joint_positions(self):
            return np.zeros(6)

    observer = PlausibleObserver(lambda: next(feed))
    observer()  # the goal's first look (2 objects), then the empty one is the loop's first observation
    result = clear_table(observer, Backend(), Planner(), "od")
    assert not result.success and plans == [["leshi", "mofang"]], (result.message, plans)

