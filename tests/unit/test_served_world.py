"""The world sim_node serves (served_world.ServedWorld), without ROS: resets, one motion at a time,
cancel stopping a motion where the arm is."""

import threading

import numpy as np

from od_grasp_planner import robot_description as rd
from od_grasp_planner.outcomes import RobotCode
from od_grasp_planner.scene_files import Scene, SceneObject
from od_grasp_planner.trajectory import Trajectory
from od_grasp_sim.reset_requests import ResetPlan
from od_grasp_sim.served_world import MotionCancelled, ServedWorld


def _clock():
    return object()  # a distinct stamp per call


def test_a_reset_gives_a_fresh_settled_world_and_a_drop_replays_its_seed(catalogue):
    served = ServedWorld(catalogue, seed=0)
    try:
        first = served.world
        scene = Scene([SceneObject("leshi", np.array([0.65, 0.0, 0.06, 0.0, 0.0, 0.0, 1.0]))])
        settled = served.apply_reset(ResetPlan(0, 0, scene), world_seed=0)
        assert served.world is not first and settled.names == ["leshi"]
        a = served.apply_reset(ResetPlan(3, 5, None), world_seed=0)
        b = served.apply_reset(ResetPlan(3, 5, None), world_seed=0)
        assert a.names == b.names and np.allclose([o.pose for o in a.objects], [o.pose for o in b.objects])
        assert np.allclose(served.arm_positions, rd.HOME_JOINTS) and served.gripper_width_m > 0.1
    finally:
        served.close()


def test_a_second_motion_is_refused_busy_and_a_cancel_stops_the_arm(catalogue):
    served = ServedWorld(catalogue, seed=0)
    try:
        served.motion_lock.acquire()
        out, code, _, finished = served.run_motion(lambda: 1, lambda: None, 1e6, _clock)
        assert (out, code) == (None, RobotCode.BUSY) and finished is not None
        served.motion_lock.release()
        goal = np.asarray(rd.HOME_JOINTS) + np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
        trajectory = Trajectory(np.array([0.0, 2.0]), np.stack([rd.HOME_JOINTS, goal]))
        steps = [0]

        def hook() -> None:
            steps[0] += 1
            if steps[0] == 50:
                raise MotionCancelled

        out, code, error, _ = served.run_motion(lambda: served.backend.execute_trajectory(trajectory), hook, 1e6,
                                                _clock)
        assert (out, code, error) == (None, RobotCode.CANCELLED, "cancelled") and steps[0] == 50
        assert 0.0 < served.arm_positions[0] - rd.HOME_JOINTS[0] < 0.5  # stopped on the way
        assert served.arm_positions == served.world.robot.joint_positions().tolist()  # read when it stopped
        assert served.motion_lock.acquire(blocking=False)  # released after the motion
        served.motion_lock.release()
        seen = []
        thread = threading.Thread(target=lambda: seen.append(served.run_motion(lambda: "done", lambda: None, 1e6,
                                                                               _clock)))
        thread.start()
        thread.join(10.0)
        assert seen[0][:3] == ("done", RobotCode.NONE, "")
    finally:
        served.close()


def test_the_served_world_is_built_from_the_sim_config(catalogue):
    """sim_node passes config/sim.yaml: its physics, backend limits and drop parameters are used."""
    from dataclasses import replace

    from od_grasp_sim.sim_config import SimConfig

    base = SimConfig()
    fast = replace(base.drop, rest_check_s=None, keep_region=None, max_attempts=1)
    config = replace(base, world=replace(base.world, solver_iterations=50),
                     backend=replace(base.backend, finger_force_n=20.0), drop=fast)
    served = ServedWorld(catalogue, seed=0, config=config)
    other = ServedWorld(catalogue, seed=0, config=replace(config, drop=replace(fast, offset_cm_max=0)))
    try:
        assert served.backend.config.finger_force_n == 20.0
        a, b = served.drop(2, seed=0), other.drop(2, seed=0)
        assert a.names == b.names
        assert not np.allclose([o.pose for o in a.objects], [o.pose for o in b.objects], atol=1e-4)
    finally:
        served.close()
        other.close()
