"""The simulated robot and table that sim_node serves: one BulletWorld at a time, its BulletBackend,
a cache of the robot's state and the two locks that order every call.

Concurrency: every pybullet call is made under ``sim_lock`` (re-entrant); one motion or reset at a
time holds ``motion_lock`` (taken without blocking: a second one is refused, not queued). Each
scene gets a fresh world: pybullet's results depend on the world's history (removed bodies,
contact caches), so only a fresh world makes a seed replay exactly what the headless benchmark
(od_grasp_sim.benchmark.prepare_world) does. No ROS here: the node converts messages and calls in.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from od_grasp_planner import robot_description as rd
from od_grasp_planner.object_catalogue import Catalogue
from od_grasp_planner.outcomes import RobotCode
from od_grasp_planner.scene_files import Scene
from od_grasp_sim.bullet_world import BulletWorld
from od_grasp_sim.execution import BulletBackend
from od_grasp_sim.reset_requests import ResetPlan
from od_grasp_sim.scene_generation import generate_scene
from od_grasp_sim.sim_config import SimConfig


@functools.cache
def _libc():
    name = ctypes.util.find_library("c")
    return ctypes.CDLL(name) if name else None


def release_freed_memory() -> None:
    """Hand the heap that a closed world freed back to the system (glibc ``malloc_trim``; a no-op
    elsewhere). Without it sim_node's RSS grew about 0.12 MiB per reset with Kinect renders (the
    allocator keeps freed pages), with it 0.015 MiB (100 resets, one process, 2026-12-16)."""
    libc = _libc()
    if libc is not None and hasattr(libc, "malloc_trim"):
        libc.malloc_trim(0)


SETTLE_MAX_S = 2.0  # simulated seconds a loaded scene may take to come to rest
FAST_TIME_SCALE = 1000.0  # from this time_scale on, the physics steps as fast as the CPU allows
# The state cache is refreshed after a physics step at most this often (wall clock) during a motion,
# and always when the motion ends: /joint_states goes out at 50 Hz, while an unpaced world steps
# every 1-2 ms, and reading the state costs some 3 % of a step.
STATE_PERIOD_S = 0.005


class MotionCancelled(Exception):
    """Raised from the step hook to stop the running motion (its goal was cancelled)."""


class _SteppedWorld:
    """The BulletWorld with a hook after every physics step (state cache, feedback, cancel)."""

    def __init__(self, world: BulletWorld, after_step: Callable[[], None]):
        self._world, self._after_step = world, after_step

    def step(self, n: int = 1) -> None:
        self._world.step(n)
        self._after_step()

    def __getattr__(self, name: str):
        return getattr(self._world, name)


class ServedWorld:
    """The world, its backend and the state cache (see the module docstring).

    Args:
        catalogue: the objects.
        seed: seed of the first world's random generator.
        gui: open the pybullet GUI (needs a display).
        config: physics (``world``: time step, solver iterations), the backend's gripper and
            trajectory limits (``backend``) and the random drops (``drop``); its ``world.seed``
            and ``world.gui`` are not used (``seed`` and ``gui`` are). Default: the defaults,
            which config/sim.yaml repeats.
    """

    def __init__(self, catalogue: Catalogue, seed: int, gui: bool = False, config: SimConfig | None = None):
        self.catalogue, self.gui = catalogue, gui
        self.config = config if config is not None else SimConfig()
        self.sim_lock = threading.RLock()  # every pybullet call
        self.motion_lock = threading.Lock()  # one motion (or reset) at a time
        self._step_hook: Callable[[], None] | None = None  # set while a motion runs
        self._state_read_at = 0.0  # time.monotonic() of the last state read
        self.world: BulletWorld | None = None
        self.backend: BulletBackend | None = None
        self.fresh_world(seed)

    # --- state ----------------------------------------------------------------------------------
    def _read_state(self) -> tuple[np.ndarray, np.ndarray]:
        r = self.world.robot
        return (np.concatenate([r.joint_positions(), r.finger_positions()]),
                np.concatenate([r.joint_velocities(), r.finger_velocities()]))

    def _refresh_state(self) -> None:
        self.state = self._read_state()
        self._state_read_at = time.monotonic()

    def _after_step(self) -> None:
        if time.monotonic() - self._state_read_at >= STATE_PERIOD_S:
            self._refresh_state()
        if self._step_hook is not None:
            self._step_hook()

    @property
    def arm_positions(self) -> list[float]:
        """The arm's 6 joint positions (rad): at the end of the last motion, during one at most
        STATE_PERIOD_S old."""
        return self.state[0][:6].tolist()

    @property
    def gripper_width_m(self) -> float:
        """The opening between the fingers (m), as fresh as arm_positions."""
        return float(rd.MAX_OPENING_M - self.state[0][6:].sum())

    # --- worlds and resets ----------------------------------------------------------------------
    def fresh_world(self, seed: int) -> None:
        """A new, empty world with the robot at home (the old one is closed)."""
        with self.sim_lock:
            if self.world is not None:
                self.world.close()
                release_freed_memory()
            physics = self.config.world
            self.world = BulletWorld(self.catalogue, gui=self.gui, time_step=physics.time_step_s, seed=seed,
                                     solver_iterations=physics.solver_iterations)
            self.world.set_joint_positions(rd.HOME_JOINTS)
            self.backend = BulletBackend(_SteppedWorld(self.world, self._after_step), config=self.config.backend)
            self._refresh_state()

    def drop(self, num_objects: int, seed: int) -> Scene:
        """A fresh world with ``num_objects`` dropped as od-bench drops scene index 0 of ``seed``
        (scene rng [seed, num_objects, 0], drop parameters ``config.drop``: with the defaults, the
        zhao2021 generator's); returns the generated scene."""
        with self.sim_lock:
            self.fresh_world(seed)
            return generate_scene(self.world, num_objects, np.random.default_rng([seed, num_objects, 0]),
                                  self.config.drop)

    def apply_reset(self, plan: ResetPlan, world_seed: int) -> Scene:
        """A fresh world with what ``plan`` asks for, settled (a given scene in a world seeded with
        ``world_seed``); returns the objects on the table. The caller holds ``motion_lock``."""
        with self.sim_lock:
            if plan.scene is None:
                self.drop(plan.num_objects, plan.seed)
            else:
                self.fresh_world(world_seed)
                self.world.load_scene(plan.scene)
                self.world.settle(max_s=SETTLE_MAX_S)
            return self.world.object_poses()

    # --- motions --------------------------------------------------------------------------------
    def run_motion(self, motion: Callable[[], Any], hook: Callable[[], None], time_scale: float,
                   now: Callable[[], Any]) -> tuple[Any, RobotCode, str, Any]:
        """Run ``motion()`` (a backend call) with the locks held, calling ``hook`` after every
        physics step (it raises MotionCancelled to stop the motion where the arm is).

        Args:
            time_scale: simulated seconds per wall-clock second (>= FAST_TIME_SCALE: unpaced).
            now: the clock whose reading ``finished`` is, taken under the simulation lock when the
                world stopped changing for this motion (an observation stamped at or after it was
                captured after the motion).
        Returns:
            (motion's result or None, code, error message, finished): BUSY when another motion
            holds the world, CANCELLED, INVALID_GOAL for a ValueError of the backend.
        """
        if not self.motion_lock.acquire(blocking=False):
            return None, RobotCode.BUSY, "busy: another motion is executing", now()
        try:
            self.backend.time_scale = 1.0 / time_scale if time_scale < FAST_TIME_SCALE else 0.0
            with self.sim_lock:
                self._step_hook = hook
                try:
                    out, code, error = motion(), RobotCode.NONE, ""
                except MotionCancelled:
                    robot = self.world.robot
                    robot.command_arm(self.world.joint_positions())
                    robot.command_fingers(robot.finger_positions(), 30.0, 0.05)
                    out, code, error = None, RobotCode.CANCELLED, "cancelled"
                except ValueError as exc:
                    out, code, error = None, RobotCode.INVALID_GOAL, str(exc)
                finally:
                    self._step_hook = None
                    self._refresh_state()  # where the motion left the robot, exactly
                    finished = now()
            return out, code, error, finished
        finally:
            self.motion_lock.release()

    def close(self) -> None:
        with self.sim_lock:
            self.world.close()
