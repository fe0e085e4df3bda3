"""Robot backends: follow joint trajectories, drive the gripper, report objects; the pybullet one.

Trajectories are od_grasp_planner.trajectory.Trajectory (validated once, when built: times (K,)
seconds from start, positions (K, 6) radians); the BulletBackend interpolates them linearly at
the physics step and tracks them with force-limited POSITION_CONTROL (feed-forward segment
velocity, per-joint speed limit). If the first point is later than t = 0, the arm moves there from
its current position first (ROS semantics).

Gripper: each finger is position-controlled towards fully closed with a force limit (default 30 N)
and a speed limit; closing ends when both fingers have not moved (|v| < stall velocity) for the
stall time. The fingers keep squeezing afterwards (a friction grasp).

Grasp fix (as the authors' Gazebo "grasp fix"): when the fingers stall with both pads on one
object, a fixed constraint between the tool tip and that object is added, with its force limited
to ``grasp_fix_max_force_n`` (default 20 N: twenty times the objects' weight, about what the pads'
friction holds), so an object held down by others is not torn out. Opening the gripper removes
it. Success is still decided by physics: the caller lifts and checks that the object rose.
An object released away from the table (at the drop pose) is removed from the world: it stands
for the bin, and keeps a dropped object from rolling about the floor for the rest of the run.
``grasp_fix_max_force_n = 0`` turns it off (pure friction grasp).

This is the in-process implementation of ``od_grasp_planner.clear_table.RobotBackend``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from od_grasp_planner import robot_description as rd
from od_grasp_planner.outcomes import RobotCode
from od_grasp_planner.robot_interface import GripperResult
from od_grasp_planner.scene_files import is_on_table
from od_grasp_planner.trajectory import Trajectory
from od_grasp_sim.bullet_world import BulletWorld

_CONTACT_DISTANCE_M = 0.001


@dataclass(frozen=True)
class ExecutionResult:
    """Outcome of a trajectory.

    Attributes:
        success: the arm reached the final point within the goal tolerance.
        reason: "" on success, else a sentence saying why (the code decides).
        final_joints: (6,) joint angles at the end, radians.
        max_tracking_error_rad: largest |q - q_desired| seen while following.
        duration_s: simulated time spent, seconds.
        contacts: names of objects (and "table", "floor") touched by any robot link during the motion.
        code: RobotCode: NONE, START_MISMATCH, VELOCITY_LIMITS, TRACKING_ERROR or GOAL_NOT_REACHED.
    """

    success: bool
    reason: str
    final_joints: np.ndarray = field(repr=False)
    max_tracking_error_rad: float = 0.0
    duration_s: float = 0.0
    contacts: tuple[str, ...] = ()
    code: RobotCode = RobotCode.NONE


@dataclass(frozen=True)
class BackendConfig:
    """BulletBackend parameters (N, m/s, rad, s)."""

    finger_force_n: float = 30.0
    finger_speed_m_s: float = 0.05
    gripper_timeout_s: float = 3.0
    stall_velocity_m_s: float = 0.002
    stall_time_s: float = 0.1
    closed_width_m: float = 0.003  # below this opening the gripper closed on nothing
    start_tolerance_rad: float = 0.05
    goal_tolerance_rad: float = 0.01
    max_tracking_error_rad: float = 0.25
    goal_timeout_s: float = 1.0
    velocity_margin: float = 1.05  # allowed ratio over the URDF maximum joint speed
    grasp_fix_max_force_n: float = 20.0  # force limit of the grasp-fix constraint (0 = friction only)


class BulletBackend:
    """RobotBackend on a BulletWorld, in process.

    Args:
        world: a BulletWorld with the robot loaded.
        time_scale: wall-clock seconds per simulated second (0 = as fast as possible, 1 = real time).
        config: controller and gripper parameters.
    """

    def __init__(self, world: BulletWorld, time_scale: float = 0.0, config: BackendConfig = BackendConfig()):
        if world.robot is None:
            raise ValueError("BulletBackend needs a BulletWorld created with with_robot=True")
        if time_scale < 0:
            raise ValueError(f"time_scale must be >= 0, got {time_scale}")
        self.world = world
        self.robot = world.robot
        self.time_scale = float(time_scale)
        self.config = config
        self._grasp_fix: int | None = None
        self._grasp_fix_object: str | None = None

    # --- time --------------------------------------------------------------------------------
    def _step(self) -> None:
        start = time.perf_counter()
        self.world.step()
        if self.time_scale > 0:
            remaining = self.time_scale * self.world.time_step - (time.perf_counter() - start)
            if remaining > 0:
                time.sleep(remaining)

    # --- arm ---------------------------------------------------------------------------------
    def joint_positions(self) -> np.ndarray:
        """(6,) current arm joint angles, radians."""
        return self.robot.joint_positions()

    def execute_trajectory(self, trajectory: Trajectory) -> ExecutionResult:
        """Follow a validated joint trajectory (times from now); see the module docstring.

        Joint limits, finiteness and increasing times were checked when the Trajectory was built;
        here: where it starts (within start_tolerance_rad of the arm, or later than t = 0: then
        from where the arm is, as a ROS controller does) and its speed (within velocity_margin of
        the joint speed limits).
        Returns:
            ExecutionResult (failures carry a code and a reason; the arm then holds where it is).
        """
        if not isinstance(trajectory, Trajectory):
            raise TypeError(f"execute_trajectory takes a Trajectory, got {type(trajectory).__name__}")
        q_now = self.joint_positions()
        if trajectory.times_s[0] > 0:
            trajectory = Trajectory(np.concatenate([[0.0], trajectory.times_s]),
                                    np.vstack([q_now, trajectory.positions]), trajectory.speed_fraction)
        elif np.abs(trajectory.positions[0] - q_now).max() > self.config.start_tolerance_rad:
            return self._fail(RobotCode.START_MISMATCH, "the first point is not the current joint position", q_now)
        if trajectory.max_speed_ratio() > self.config.velocity_margin:
            return self._fail(RobotCode.VELOCITY_LIMITS, "a segment is faster than the joint speed limits", q_now)
        return self._follow(trajectory.times_s, trajectory.positions)

    def _follow(self, times: np.ndarray, positions: np.ndarray) -> ExecutionResult:
        dt, cfg = self.world.time_step, self.config
        n_steps = int(np.ceil(times[-1] / dt))
        slopes = np.diff(positions, axis=0) / np.diff(times)[:, None] if len(times) > 1 else np.zeros((1, 6))
        contacts: set[str] = set()
        worst = 0.0
        for k in range(1, n_steps + 1):
            t = min(k * dt, times[-1])
            seg = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(slopes) - 1))
            q_des = positions[seg] + slopes[seg] * (t - times[seg])
            self.robot.command_arm(q_des, slopes[seg] if t < times[-1] else np.zeros(6))
            self._step()
            error = float(np.abs(self.joint_positions() - q_des).max())
            worst = max(worst, error)
            if k % 4 == 0:
                contacts |= self._robot_contacts()
            if error > cfg.max_tracking_error_rad:
                self.robot.command_arm(self.joint_positions())
                contacts |= self._robot_contacts()
                against = f" (touching {', '.join(sorted(contacts))})" if contacts else " (blocked?)"
                return self._fail(
                    RobotCode.TRACKING_ERROR, f"the arm lagged {error:.3f} rad behind the trajectory{against}",
                    self.joint_positions(), worst, k * dt, contacts,
                )
        goal = positions[-1]
        self.robot.command_arm(goal)
        extra = 0
        while np.abs(self.joint_positions() - goal).max() > cfg.goal_tolerance_rad and extra * dt < cfg.goal_timeout_s:
            self._step()
            extra += 1
        contacts |= self._robot_contacts()
        q = self.joint_positions()
        duration = (n_steps + extra) * dt
        if np.abs(q - goal).max() > cfg.goal_tolerance_rad:
            return self._fail(RobotCode.GOAL_NOT_REACHED, f"{np.abs(q - goal).max():.3f} rad from the final point",
                              q, worst, duration, contacts)
        return ExecutionResult(True, "", q, worst, duration, tuple(sorted(contacts)))

    def _fail(
        self, code: RobotCode, reason: str, q: np.ndarray, worst: float = 0.0, duration: float = 0.0, contacts=()
    ) -> ExecutionResult:
        return ExecutionResult(False, f"{code.name.lower()}: {reason}", np.asarray(q), worst, duration,
                               tuple(sorted(contacts)), code)

    def _robot_contacts(self) -> set[str]:
        names = {body: name for name, body in ((n, self.world.object_body(n)) for n in self.world.object_names)}
        names[self.world.table_id] = "table"
        names[self.world.floor_id] = "floor"
        found = set()
        for c in p.getContactPoints(bodyA=self.robot.body_id, physicsClientId=self.world.client):
            # Bullet keeps contact points up to its breaking threshold (about 2 cm) apart; only
            # points at (or within 1 mm of) touching count as contact.
            if c[2] in names and c[8] <= _CONTACT_DISTANCE_M:
                found.add(names[c[2]])
        return found

    # --- gripper -----------------------------------------------------------------------------
    def open_gripper(self, width_m: float = rd.MAX_OPENING_M) -> GripperResult:
        """Open (or set) the pads ``width_m`` metres apart, symmetric about the tip frame.

        Raises:
            ValueError: width outside [0, MAX_OPENING_M].
        """
        if not 0.0 <= width_m <= rd.MAX_OPENING_M + 1e-9:
            raise ValueError(f"gripper width must be within [0, {rd.MAX_OPENING_M}] m, got {width_m}")
        held = self._grasp_fix_object
        self._release_grasp_fix()
        target = (rd.MAX_OPENING_M - width_m) / 2
        result = self._drive_fingers(np.array([target, target]), self.config.finger_force_n)
        if held is not None and held in self.world.object_names and not is_on_table(self.world.object_pose(held)):
            # Released away from the table (the drop pose): it goes into the bin, out of the world.
            self.world.remove_object(held)
        if result.success and result.stalled:
            return GripperResult(False, "blocked: the fingers stopped before the requested opening",
                                 result.width_m, True, RobotCode.BLOCKED, result.contacts)
        return result

    def close_gripper(self, max_effort_n: float = 0.0) -> GripperResult:
        """Close until both fingers stall; ``stalled`` means they stopped on an object.

        Args:
            max_effort_n: finger force limit, newtons (0 = the configured ``finger_force_n``).
        """
        if max_effort_n < 0:
            raise ValueError(f"max_effort_n must be >= 0 newtons, got {max_effort_n}")
        force = max_effort_n or self.config.finger_force_n
        result = self._drive_fingers(np.full(2, rd.FINGER_TRAVEL_M), force)
        if result.stalled and len(result.contacts) == 1 and self.config.grasp_fix_max_force_n > 0:
            self._add_grasp_fix(result.contacts[0])
        return result

    def _add_grasp_fix(self, name: str) -> None:
        """Fix object ``name`` to the tool tip where it is now (force-limited constraint)."""
        client, body = self.world.client, self.world.object_body(name)
        link = p.getLinkState(self.robot.body_id, self.robot.tool_tip_link, physicsClientId=client)
        obj_pos, obj_orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
        inv_pos, inv_orn = p.invertTransform(link[0], link[1])
        rel_pos, rel_orn = p.multiplyTransforms(inv_pos, inv_orn, obj_pos, obj_orn)
        self._grasp_fix = p.createConstraint(
            self.robot.body_id, self.robot.tool_tip_link, body, -1, p.JOINT_FIXED, (0, 0, 0),
            parentFramePosition=rel_pos, childFramePosition=(0, 0, 0), parentFrameOrientation=rel_orn,
            physicsClientId=client,
        )
        p.changeConstraint(self._grasp_fix, maxForce=self.config.grasp_fix_max_force_n, physicsClientId=client)
        self._grasp_fix_object = name

    def release_grasp_fix(self) -> None:
        """Remove the grasp fix, if any, leaving the fingers as they are."""
        self._release_grasp_fix()

    def _release_grasp_fix(self) -> None:
        if self._grasp_fix is not None:
            p.removeConstraint(self._grasp_fix, physicsClientId=self.world.client)
            self._grasp_fix = None
        self._grasp_fix_object = None

    def _drive_fingers(self, targets: np.ndarray, force_n: float) -> GripperResult:
        cfg, dt = self.config, self.world.time_step
        self.robot.command_fingers(targets, force_n, cfg.finger_speed_m_s)
        still_needed = max(1, int(round(cfg.stall_time_s / dt)))
        still, steps, done = 0, 0, False
        while steps * dt < cfg.gripper_timeout_s and not done:
            self._step()
            steps += 1
            reached = np.abs(self.robot.finger_positions() - targets).max() < 5e-4
            stopped = np.abs(self.robot.finger_velocities()).max() < cfg.stall_velocity_m_s
            still = still + 1 if stopped else 0
            done = (reached and stopped) or (still >= still_needed and steps * dt > 2 * cfg.stall_time_s)
        width = self.robot.opening_m()
        if np.all(targets >= rd.FINGER_TRAVEL_M):  # closing: "reached" = closed on nothing
            reached = width <= cfg.closed_width_m
        else:
            reached = bool(np.abs(self.robot.finger_positions() - targets).max() < 1e-3)
        touching = self._objects_in_both_fingers()
        if not done:
            reason = f"timeout: the fingers were still moving after {cfg.gripper_timeout_s:.1f} s"
            return GripperResult(False, reason, width, not reached, RobotCode.TIMEOUT, touching)
        return GripperResult(True, "", width, not reached, RobotCode.NONE, touching)

    def _objects_in_both_fingers(self) -> tuple[str, ...]:
        links = self.robot.finger_links
        return tuple(
            n for n in self.world.object_names
            if set(self.robot.touching(self.world.object_body(n), links)) == set(links)
        )

    def discard_object(self, name: str) -> None:
        """Remove object ``name`` from the world (stands in for carrying and releasing it)."""
        self._release_grasp_fix()
        self.world.remove_object(name)
