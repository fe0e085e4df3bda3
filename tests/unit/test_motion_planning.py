"""OMPL joint planning, Cartesian lines and time parameterisation (motion_planning.py)."""

import time

import numpy as np
import pytest

from od_grasp_planner.collision_model import CollisionModel
from od_grasp_planner.kinematics import forward_kinematics, inverse_kinematics
from od_grasp_planner.motion_planning import (
    CheckBudget,
    interpolate_joint_path,
    path_is_valid,
    plan_cartesian_line,
    plan_joint_path,
)
from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_planner.robot_description import HOME_JOINTS, JOINT_LOWER, JOINT_MAX_VELOCITY, JOINT_UPPER
from od_grasp_planner.scene_files import Scene
from od_grasp_planner.trajectory import time_parameterise

# A post in front of the robot that the home pose sweeps through when turning joint 1.
POST = (np.array([0.30, 0.0, 0.15]), np.array([0.04, 0.04, 0.15]))
Q_RIGHT = HOME_JOINTS + [-0.9, 0, 0, 0, 0, 0]
Q_LEFT = HOME_JOINTS + [0.9, 0, 0, 0, 0, 0]


@pytest.fixture(scope="module")
def model():
    m = CollisionModel(load_catalogue())
    m.set_scene(Scene([], [POST]))
    return m


def test_interpolation_keeps_waypoints_and_bounds_steps():
    path = np.array([np.zeros(6), [0.5, 0, 0, 0, 0, -0.2], [0.5, 0.1, 0, 0, 0, -0.2]])
    dense = interpolate_joint_path(path, 0.01)
    assert np.abs(np.diff(dense, axis=0)).max() <= 0.01 + 1e-12
    for waypoint in path:
        assert np.min(np.abs(dense - waypoint).max(axis=1)) < 1e-12
    np.testing.assert_array_equal(dense[0], path[0])
    np.testing.assert_array_equal(dense[-1], path[-1])
    with pytest.raises(ValueError):
        interpolate_joint_path(np.zeros((3, 5)), 0.01)


def test_time_parameterisation_respects_speed_limits():
    path = np.array([np.zeros(6), [1.0, 0, 0, 0, 0, 0], [1.0, 0, 0, 0, 0, 3.0]])
    times, positions = time_parameterise(path)
    t1 = 1.0 / JOINT_MAX_VELOCITY[0]
    np.testing.assert_allclose(times, [0.0, t1, t1 + 3.0 / JOINT_MAX_VELOCITY[5]])
    np.testing.assert_array_equal(positions, path)
    slow, _ = time_parameterise(path, speed_fraction=0.5)
    np.testing.assert_allclose(slow, 2 * times)
    with pytest.raises(ValueError):
        time_parameterise(path, speed_fraction=0.0)


def test_direct_segment_is_used_in_free_space():
    free = CollisionModel(load_catalogue())
    plan = plan_joint_path(Q_RIGHT, Q_LEFT, free.validity_fn())
    assert plan.success and plan.path.shape == (2, 6)
    assert "direct" in plan.reason


def test_rrtconnect_goes_around_the_post_and_every_interpolated_state_is_valid(model):
    fn = model.validity_fn()
    assert fn(Q_RIGHT) and fn(Q_LEFT)
    assert not path_is_valid(np.stack([Q_RIGHT, Q_LEFT]), fn)  # the straight sweep hits the post
    plan = plan_joint_path(Q_RIGHT, Q_LEFT, fn, CheckBudget(100_000), seed=5)
    assert plan.success, plan.reason
    assert plan.path.shape[0] >= 3
    np.testing.assert_allclose(plan.path[0], Q_RIGHT)
    np.testing.assert_allclose(plan.path[-1], Q_LEFT)
    assert np.all(plan.path >= JOINT_LOWER) and np.all(plan.path <= JOINT_UPPER)
    dense = interpolate_joint_path(plan.path, np.radians(0.5))
    assert all(fn(q) for q in dense)


def test_same_seed_gives_the_same_path(model):
    fn = model.validity_fn()
    a = plan_joint_path(Q_RIGHT, Q_LEFT, fn, seed=11)
    b = plan_joint_path(Q_RIGHT, Q_LEFT, fn, seed=11)
    assert a.success and b.success
    np.testing.assert_array_equal(a.path, b.path)


def test_failures_are_results_with_reasons(model):
    blocked = HOME_JOINTS.copy()
    blocked[0] = 0.0  # gripper inside the post
    assert not model.is_valid(blocked)
    plan = plan_joint_path(Q_RIGHT, blocked, model.validity_fn())
    assert not plan.success and "goal" in plan.reason and plan.path.shape == (0, 6)
    outside = Q_RIGHT.copy()
    outside[2] = 2.0
    plan = plan_joint_path(outside, Q_LEFT, model.validity_fn())
    assert not plan.success and "limits" in plan.reason
    walls = lambda q: abs(q[0]) > 0.5  # noqa: E731 - joint 1 may never cross zero: no path exists
    budget = CheckBudget(3000)
    plan = plan_joint_path(Q_RIGHT, Q_LEFT, walls, budget)
    assert not plan.success and "RRTConnect" in plan.reason and "3000 collision checks" in plan.reason
    assert budget.exhausted


def test_the_budget_is_counted_not_timed_so_a_slow_checker_plans_the_same_path(model):
    # The same request on a machine 'under load' (every check 0.3 ms slower) gives the same path
    # and the same number of checks: nothing in the search depends on the clock.
    fast_fn = model.validity_fn()

    def slow_fn(q):
        time.sleep(0.0003)
        return fast_fn(q)

    fast_budget, slow_budget = CheckBudget(100_000), CheckBudget(100_000)
    fast = plan_joint_path(Q_RIGHT, Q_LEFT, fast_fn, fast_budget, seed=5)
    slow = plan_joint_path(Q_RIGHT, Q_LEFT, slow_fn, slow_budget, seed=5)
    assert fast.success and slow.success
    np.testing.assert_array_equal(fast.path, slow.path)
    assert fast_budget.used == slow_budget.used > 0


def test_a_shared_budget_is_spent_across_searches_and_refuses_bad_limits(model):
    fn = model.validity_fn()
    budget = CheckBudget(100_000)
    plan_joint_path(Q_RIGHT, Q_LEFT, fn, budget, seed=5)
    first = budget.used
    plan_joint_path(Q_RIGHT, Q_LEFT, fn, budget, seed=5)
    assert budget.used == 2 * first
    with pytest.raises(ValueError, match="at least 1"):
        CheckBudget(0)


def test_a_thin_obstacle_between_coarse_checks_is_caught_by_the_fine_final_check():
    # A 0.6 degree band of joint 1 (for |joint 2| < 0.3 rad): the 1.5 degree search spacing
    # steps over it on the straight segment from 0 to 1 rad, the 0.5 degree final check does not.
    lo, hi = np.radians(1.7), np.radians(2.3)

    def band(q):
        return not (lo <= q[0] <= hi and abs(q[1]) < 0.3)

    start, goal = np.zeros(6), np.array([1.0, 0, 0, 0, 0, 0])
    coarse_only = plan_joint_path(start, goal, band, final_resolution_rad=np.radians(1.5))
    assert coarse_only.success and "direct" in coarse_only.reason
    assert not path_is_valid(coarse_only.path, band, np.radians(0.05))  # the coarse answer is wrong
    plan = plan_joint_path(start, goal, band, CheckBudget(100_000), seed=3)
    assert plan.success, plan.reason
    assert "direct" not in plan.reason
    assert path_is_valid(plan.path, band, np.radians(0.5))


def test_cartesian_line_stays_on_the_branch_and_stops_at_an_obstacle():
    start = np.eye(4)
    start[:3, 3] = [0.5, 0.0, 0.3]  # approach +x, fingertips 3.5 cm ahead of the tip
    end = start.copy()
    end[0, 3] += 0.05
    q0 = inverse_kinematics(start)[0]
    free = CollisionModel(load_catalogue())
    line = plan_cartesian_line(q0, start, end, free.validity_fn(), step_m=0.005)
    assert line.success and line.fraction == 1.0 and line.path.shape == (11, 6)
    np.testing.assert_allclose(forward_kinematics(line.path[-1]), end, atol=1e-9)
    assert np.abs(np.diff(line.path, axis=0)).max() < 0.1
    # a plate whose face is 3 cm ahead of the fingertips: touching it at 3 cm counts, 2.5 cm are reached
    blocked = CollisionModel(load_catalogue())
    blocked.set_scene(Scene([], [(np.array([0.57, 0.0, 0.3]), np.array([0.005, 0.2, 0.2]))]))
    line = plan_cartesian_line(q0, start, end, blocked.validity_fn(), step_m=0.005)
    assert not line.success and line.fraction == pytest.approx(0.5)
    assert "collision" in line.reason
    # the batched check of the whole line (validity_fn's first_invalid) stops where checking
    # segment by segment does: the same path, fraction and reason from a plain function
    fn = blocked.validity_fn()
    plain = plan_cartesian_line(q0, start, end, lambda q: fn(q), step_m=0.005)
    np.testing.assert_array_equal(plain.path, line.path)
    assert (plain.fraction, plain.reason) == (line.fraction, line.reason)


def test_segment_states_equal_interpolating_each_segment_bit_for_bit():
    from od_grasp_planner.motion_planning import _segment_states

    rng = np.random.default_rng(5)
    path = np.cumsum(rng.normal(0.0, 0.05, (30, 6)), axis=0)
    path[7] = path[6]  # a segment of zero length
    for resolution in (np.deg2rad(0.5), np.deg2rad(1.5), 0.3):
        segments = [interpolate_joint_path(path[k : k + 2], resolution) for k in range(len(path) - 1)]
        states, ends = _segment_states(path, resolution)
        assert np.array_equal(states, np.concatenate(segments))
        assert np.array_equal(ends, np.cumsum([len(s) for s in segments]))


def test_the_batched_motion_validator_checks_ompls_states_in_ompls_order():
    # _batched_motion_validator stands in for OMPL's DiscreteMotionValidator: for every motion it
    # must ask about the same states (bit for bit), in the same order, up to the same first
    # invalid one, and give the same answer; whether its inner states go one by one or in a batch.
    from ompl import base as ob

    from od_grasp_planner.motion_planning import _batched_motion_validator, joint_space_information

    asked: list[bytes] = []

    def blocked(q: np.ndarray) -> bool:  # a ball of obstacle in joint space
        return float(np.linalg.norm(q - [0.3, 0.2, 0.0, 0.5, -0.4, 0.1])) < 0.6

    def one(q: np.ndarray) -> bool:
        asked.append(np.asarray(q, dtype=float).tobytes())
        return not blocked(q)

    def many(states: np.ndarray) -> int:
        bad = [k for k, q in enumerate(states) if blocked(q)]
        k = bad[0] if bad else -1
        asked.extend(q.tobytes() for q in states[: len(states) if k < 0 else k + 1])
        return k

    batched = lambda q: one(q)  # noqa: E731
    batched.first_invalid = many

    def information(fn):
        return joint_space_information(ob, fn, np.radians(1.5))

    reference, _ = information(one)
    reference.setup()  # OMPL's own DiscreteMotionValidator
    ours = []
    for fn in (one, batched):
        si, space = information(fn)
        validator = _batched_motion_validator(ob, si, space, fn)
        si.setMotionValidator(validator)
        si.setup()
        ours.append((si, validator))
    rng = np.random.default_rng(3)
    answers = []
    for _ in range(150):
        ends = rng.uniform(-1.2, 1.2, (2, 6)) * rng.uniform(0.05, 1.0)
        runs = []
        for si in (reference, ours[0][0], ours[1][0]):
            s1, s2 = si.allocState(), si.allocState()
            for i in range(6):
                s1[i], s2[i] = float(ends[0, i]), float(ends[1, i])
            asked.clear()
            runs.append((si.checkMotion(s1, s2), list(asked)))
        assert runs[1] == runs[0] and runs[2] == runs[0]
        answers.append(runs[0][0])
    assert 0.2 < np.mean(answers) < 0.9  # free motions and blocked ones
