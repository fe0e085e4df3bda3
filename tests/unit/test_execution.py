"""BulletBackend: trajectory following and its failure reasons, gripper stall, a physical grasp-and-lift,
and the fallen-object rule."""

from __future__ import annotations

import time

import numpy as np
import pytest

from od_grasp_planner import robot_description as rd
from od_grasp_planner.kinematics import inverse_kinematics
from od_grasp_planner.outcomes import RobotCode
from od_grasp_planner.robot_interface import RobotBackend
from od_grasp_planner.scene_files import Scene, SceneObject
from od_grasp_planner.table_changes import fallen_objects
from od_grasp_planner.trajectory import Trajectory
from od_grasp_sim.bullet_world import BulletWorld
from od_grasp_sim.execution import BulletBackend

UPRIGHT = [0.0, 0.0, 0.0, 1.0]


def _tip(x: float, y: float, z: float) -> np.ndarray:
    """Horizontal grasp pointing along world +x, fingers closing along world y."""
    t = np.eye(4)
    t[:3, 3] = [x, y, z]
    return t


def _ik(world: BulletWorld, world_from_tip: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    solutions = inverse_kinematics(world_from_tip, q_ref=q_ref)
    assert len(solutions), "test pose must be reachable"
    return solutions[0]


def _follow(backend: BulletBackend, times, positions):
    return backend.execute_trajectory(Trajectory(times, positions))


def _line(world, start, end, q_start, duration_s=1.0, n=20):
    """Joint trajectory for a straight tip motion from ``start`` to ``end`` (xyz, metres)."""
    qs, q = [], q_start
    for s in np.linspace(0.0, 1.0, n)[1:]:
        q = _ik(world, _tip(*(np.asarray(start) * (1 - s) + np.asarray(end) * s)), q)
        qs.append(q)
    return np.linspace(0.0, duration_s, n)[1:], np.array(qs)


def test_bullet_backend_is_a_robot_backend(world):
    backend = BulletBackend(world)
    assert isinstance(backend, RobotBackend)
    np.testing.assert_allclose(backend.joint_positions(), rd.HOME_JOINTS, atol=1e-9)


@pytest.mark.parametrize("name", ["binggan", "weiquan"])
def test_grasp_lifts_a_standing_cylinder(world, catalogue, name):
    model = catalogue.get(name)
    zc = 0.02 + model.height / 2
    world.add_object(name, [0.6, 0.0, zc, *UPRIGHT])
    world.settle()
    backend = BulletBackend(world)
    q_pre = _ik(world, _tip(0.55, 0.0, zc), rd.HOME_JOINTS)
    world.set_joint_positions(q_pre)
    opened = backend.open_gripper()
    assert opened.success and not opened.stalled
    approach = _follow(backend, *_line(world, (0.55, 0, zc), (0.6, 0, zc), q_pre))
    assert approach.success, approach.reason
    closed = backend.close_gripper()
    assert closed.success and closed.stalled and closed.width_m == pytest.approx(2 * model.radius, abs=0.003)
    assert closed.contacts == (name,)
    blocked = backend.open_gripper(0.02)  # narrower than the object: the fingers stop on it
    assert not blocked.success and blocked.reason.startswith("blocked") and blocked.stalled
    z_before = world.object_pose(name)[2]
    lift = _follow(backend, *_line(world, (0.6, 0, zc), (0.6, 0, zc + 0.06), backend.joint_positions()))
    assert lift.success, lift.reason
    world.step(120)  # hold for half a second: a slipping grasp would show
    assert world.object_pose(name)[2] - z_before == pytest.approx(0.06, abs=0.005)
    backend.discard_object(name)
    assert world.object_poses().names == []


def test_lifting_an_open_hand_leaves_the_object(world):
    world.add_object("binggan", [0.6, 0.0, 0.1025, *UPRIGHT])
    backend = BulletBackend(world)
    q_grasp = _ik(world, _tip(0.6, 0.0, 0.1025), rd.HOME_JOINTS)
    world.set_joint_positions(q_grasp)
    world.settle()
    z_before = world.object_pose("binggan")[2]
    assert _follow(backend, *_line(world, (0.6, 0, 0.1025), (0.6, 0, 0.1625), q_grasp)).success
    assert world.object_pose("binggan")[2] - z_before < 0.005


def test_closing_on_nothing_closes_fully(world):
    backend = BulletBackend(world)
    result = backend.close_gripper(max_effort_n=20.0)
    assert result.success and not result.stalled and result.width_m < 0.002 and result.contacts == ()
    opened = backend.open_gripper(0.1)
    assert opened.success and not opened.stalled and opened.width_m == pytest.approx(0.1, abs=1e-3)
    with pytest.raises(ValueError, match="gripper width"):
        backend.open_gripper(0.2)
    with pytest.raises(ValueError, match="max_effort_n"):
        backend.close_gripper(-1.0)


def test_trajectory_reaches_its_goal_within_the_time(world):
    backend = BulletBackend(world)
    goal = rd.HOME_JOINTS + np.array([0.5, 0.2, -0.2, 0.3, 0.2, -0.4])
    result = _follow(backend, np.array([1.0]), goal[None])  # t0 > 0: start from where the arm is
    assert result.success, result.reason
    np.testing.assert_allclose(result.final_joints, goal, atol=0.01)
    assert result.duration_s == pytest.approx(1.0, abs=0.3)
    assert result.max_tracking_error_rad < 0.05


def test_time_scale_paces_the_simulation(world):
    backend = BulletBackend(world, time_scale=0.5)  # half real time: 0.4 s simulated >= 0.2 s wall
    start = time.perf_counter()
    assert _follow(backend, np.array([0.4]), (rd.HOME_JOINTS + 0.05)[None]).success
    assert time.perf_counter() - start >= 0.2
    with pytest.raises(ValueError, match="time_scale"):
        BulletBackend(world, time_scale=-1.0)


def test_trajectory_rejections_carry_reasons(world):
    backend = BulletBackend(world)
    q = backend.joint_positions()
    far = q - 0.3
    assert _follow(backend, [0.0, 1.0], [far, far]).code == RobotCode.START_MISMATCH
    fast = q.copy()
    fast[0] += 2.0
    slow_down = _follow(backend, [0.0, 0.1], [q, fast])
    assert slow_down.code == RobotCode.VELOCITY_LIMITS and slow_down.reason.startswith("velocity_limits")
    beyond = q.copy()
    beyond[2] = 1.5
    with pytest.raises(ValueError, match="above the upper limit"):  # the Trajectory type refuses it
        _follow(backend, [0.0, 2.0], [q, beyond])
    np.testing.assert_allclose(backend.joint_positions(), q, atol=1e-3)  # nothing moved


def test_malformed_trajectories_raise(world):
    backend = BulletBackend(world)
    q = backend.joint_positions()
    with pytest.raises(ValueError, match="shape"):
        _follow(backend, [0.0, 1.0], [q])
    with pytest.raises(ValueError, match="increase strictly"):
        _follow(backend, [0.0, 0.0], [q, q + 0.1])
    with pytest.raises(ValueError, match="increase strictly"):
        _follow(backend, [0.0, 1.0, 0.5], [q, q + 0.1, q + 0.2])
    assert _follow(backend, [0.0, 0.0, 0.5], [q, q, q - 0.1]).success  # a repeated point is dropped
    with pytest.raises(ValueError, match="finite"):
        _follow(backend, [0.0, np.nan], [q, q])


def test_blocked_motion_fails_with_contacts(world):
    backend = BulletBackend(world)
    q_above = _ik(world, _tip(0.6, 0.0, 0.1), rd.HOME_JOINTS)
    world.set_joint_positions(q_above)
    down = _ik(world, _tip(0.6, 0.0, -0.1), q_above)  # the hand would end 12 cm into the table
    result = _follow(backend, [0.0, 1.0], [q_above, down])
    assert not result.success
    assert result.code in (RobotCode.TRACKING_ERROR, RobotCode.GOAL_NOT_REACHED)
    assert "table" in result.contacts


def test_arm_blocked_by_the_floor_names_it(world):
    backend = BulletBackend(world)
    q = backend.joint_positions()
    # Shoulder forward and elbow down: link 4 would sink below the floor (z = 0).
    goal = np.array([-0.379, 1.272, 0.716, 2.453, 1.901, -0.26])
    result = _follow(backend, [0.0, 2.0], [q, goal])
    assert not result.success and "floor" in result.contacts


def _scene(**poses) -> Scene:
    return Scene([SceneObject(n, np.array([*xyz, *UPRIGHT], dtype=float)) for n, xyz in poses.items()])


def test_fallen_rules():
    before = _scene(a=(0.6, 0.0, 0.05), b=(0.7, 0.1, 0.05), c=(0.65, -0.1, 0.10), d=(0.55, 0.0, 0.05),
                    e=(0.75, 0.0, 0.05), picked=(0.65, 0.0, 0.05))
    after = _scene(a=(0.605, 0.005, 0.049),  # small shift: stays
                   b=(0.7, 0.16, 0.05),  # left the region (|y| > 0.15)
                   c=(0.65, -0.1, 0.085),  # dropped 1.5 cm
                   d=(0.55, 0.0, 0.05),  # unchanged
                   picked=(0.3, 0.3, 0.3))  # the picked one never counts; e vanished
    assert fallen_objects(before, after, exclude="picked") == ["b", "c", "e"]


def test_fallen_shift_and_region_edges():
    before = _scene(a=(0.6, 0.0, 0.05), b=(0.6, 0.0, 0.05), c=(0.45, 0.0, 0.05))
    after = _scene(a=(0.71, 0.0, 0.05), b=(0.69, 0.0, 0.05), c=(0.45, 0.0, 0.05))
    # a moved 0.11 m in x; b 0.09 m (and stays in the region); c was outside the region already.
    assert fallen_objects(before, after, exclude="none") == ["a"]
