"""BulletFallPredictor: a pick played in a private pybullet copy of the observed table.

The FallPredictor of od_grasp_planner.fall_prediction. It owns a BulletWorld (its own
``p.connect(p.DIRECT)`` client; never the robot's or the sim node's world) with the robot, the table
and the catalogue primitives placed at the observed (or perceived) poses, and plays a pick's
stages with the same simulator code as the robot's world: the arm tracks the joint paths with
BulletBackend's motor model (RobotModel.command_arm, time_parameterise at the stage's speed), the
fingers close with BulletBackend.close_gripper (stall, then the force-limited grasp fix), the
delivered object leaves the world at the release (BulletBackend.discard_object).

Lean, for speed (<= 50 ms per prediction; see the README's "Fall prediction"):
- a larger step (1/120 s) and few solver iterations (10) than the robot's world (1/240 s, 100);
- the physics is stepped only where something can happen: while the robot and the held object
  are farther than ``near_m`` from every other object and nothing is moving, the arm (and the
  held object with it) is teleported along the path instead. A robot point moves at most
  REACH_BOUND_M x |dq|_1 between two samples, so from a clearance d the path is skipped ahead
  by up to (d - near_m) / REACH_BOUND_M radians of joint travel before clearance is asked again;
- the table is settled first (``baseline_settle_s``, so poses a millimetre off do not count as a
  fall) and at the end only until every object is at rest (at most ``settle_s``).
The authors' fallen rule (table_changes.fallen_objects) compares the settled baseline with the end;
an object the target holds up (support_relations on the baseline) also falls when its centre moved
more than ``supported_move_m`` (|c_end - c_baseline| > 0.02 m): the copy's coarse physics cannot
tell where such an object comes to rest, only that it went.
An object that moved more than ``disturbance_m`` is attributed to the stage during which it
first did (``FallPrediction.disturbed_by``).

A fall is the pick's doing only if the table would not have produced it alone: when the pick
makes something fall, the same scene is loaded again, settled the same way and left alone (the
arm held where the pick starts) for ``idle_horizon_s``; what falls there too is reported as
``falls_anyway`` and does not reject the pick. Random drops hold piles that the generator's settle
(rest for 0.05 s) accepted while they were still tipping or creeping: on the first 20 scenes per N
of ``make bench``, 20 of 80 tables drop an object within 10 s with nobody touching them, in the
robot's world too, and every pick of such a table was rejected for it (README, "Fall
prediction"). The idle run is made once per scene and start joints (cached), and only when a
pick is predicted to make something fall.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from od_grasp_planner.fall_prediction import (
    FallOutcome,
    FallPrediction,
    PickStage,
    StageKind,
    check_motions,
)
from od_grasp_planner.object_catalogue import Catalogue
from od_grasp_planner.robot_description import FINGER_TRAVEL_M, MAX_OPENING_M
from od_grasp_planner.scene_files import Scene, is_on_table
from od_grasp_planner.support_relations import support_matrix
from od_grasp_planner.table_changes import fallen_objects
from od_grasp_planner.trajectory import time_parameterise
from od_grasp_planner.transforms import matrix_to_pose, pose_to_matrix
from od_grasp_sim.bullet_world import BulletWorld
from od_grasp_sim.execution import BackendConfig, BulletBackend

REACH_BOUND_M = 1.0  # no robot point nor held object is farther than this from the base axis


def supported_by(scene: Scene, target_name: str, catalogue: Catalogue) -> list[str]:
    """Names of the objects of ``scene`` that ``target_name`` holds up (support_relations), in
    scene order; none when the target or another object is not in the catalogue."""
    if target_name not in scene.names:
        return []
    try:
        s = support_matrix(scene, catalogue)
    except KeyError:
        return []
    row = s[scene.names.index(target_name)]
    return [name for name, held in zip(scene.names, row, strict=True) if held]


def moved_farther(before: Scene, after: Scene, names: Sequence[str], limit_m: float) -> list[str]:
    """Those of ``names`` whose centre is more than ``limit_m`` metres from where it was in
    ``before`` (an object gone from ``after`` counts)."""
    seen = {o.name: o.pose for o in after.objects}
    moved = []
    for name in names:
        if name not in before.names:
            continue
        pose = seen.get(name)
        if pose is None or np.linalg.norm(pose[:3] - before.get(name).pose[:3]) > limit_m:
            moved.append(name)
    return moved


@dataclass(frozen=True)
class FallPredictorParams:
    """Settings of the private world. Units: seconds, metres, m/s, rad/s.

    Attributes:
        time_step_s: physics step of the private world.
        solver_iterations: constraint solver iterations per step.
        near_m: closer than this to an object, the robot (or held object) is simulated.
        baseline_settle_s: settle of the observed poses before the pick, at most.
        settle_s: settle after the pick, at most (ends earlier once everything is at rest).
        rest_linear_m_s, rest_angular_rad_s: "at rest" below these speeds.
        goal_wait_s: after a simulated stage, time allowed to reach its last point.
        disturbance_m: an object that moved farther than this was disturbed.
        supported_move_m: an object that the target holds up (support_relations: it rests on or
            leans against the target) and that the pick moves farther than this is predicted
            to fall, whatever the authors' rule says of its end pose. The private world's coarse
            physics gets where such an object ends wrong by centimetres: in random-5-31 the long
            box leaning on mofang slid 57 mm and stayed up in the copy, and dropped flat (31 mm)
            in the robot's world. Objects the target does not hold up keep the authors' rule.
        idle_horizon_s: the table left alone this long after the baseline settle: what falls
            there falls whatever the pick (``falls_anyway``); the robot world's picks take
            several seconds, the predictor's stepped time is about 1.2 s per pick (median).
        backend: gripper and grasp-fix settings: the robot world's, except that the fingers count
            as stalled below 0.01 m/s for 0.05 s (with 10 solver iterations squeezing fingers
            jitter at about 0.005 m/s and never met the 0.002 m/s of the robot's world: every
            close ran into the 3 s timeout) and give up after 1 s.
    """

    time_step_s: float = 1.0 / 120.0
    solver_iterations: int = 10
    near_m: float = 0.02
    baseline_settle_s: float = 0.3
    settle_s: float = 1.0
    rest_linear_m_s: float = 0.01
    rest_angular_rad_s: float = 0.1
    goal_wait_s: float = 0.25
    disturbance_m: float = 0.005
    supported_move_m: float = 0.02
    idle_horizon_s: float = 3.0
    backend: BackendConfig = field(default_factory=lambda: BackendConfig(
        stall_velocity_m_s=0.01, stall_time_s=0.05, gripper_timeout_s=1.0))


class BulletFallPredictor:
    """FallPredictor on a private pybullet world (see the module docstring).

    Args:
        catalogue: the known objects.
        params: FallPredictorParams.
    """

    def __init__(self, catalogue: Catalogue, params: FallPredictorParams | None = None):
        self.params = params or FallPredictorParams()
        self.catalogue = catalogue
        self.world = self._new_world()
        self.backend = BulletBackend(self.world, config=self.params.backend)
        self._held: tuple[int, np.ndarray] | None = None  # (body id, tip_from_object)
        self._idle: dict[bytes, tuple[Scene, Scene]] = {}  # scene + start joints -> settled, left alone

    def close(self) -> None:
        """Disconnect the private client."""
        self.world.close()

    def _new_world(self) -> BulletWorld:
        return BulletWorld(self.catalogue, time_step=self.params.time_step_s,
                           solver_iterations=self.params.solver_iterations)

    def _fresh(self) -> None:
        """A new private world (its own client) for the next run: a prediction is then a function
        of its request alone. Reusing one world made verdicts depend on the predictions made in it
        before (on a table on the edge of toppling, random-6-5 was safe in a fresh process and
        rejected after 65 other tables), so od-bench's figures depended on which worker got which
        scene. About 8 ms on a quiet machine."""
        self.world.close()
        self.world = self._new_world()
        self.backend = BulletBackend(self.world, config=self.params.backend)
        self._held = None

    # --- the protocol ------------------------------------------------------------------------
    def predict(self, scene: Scene, target_name: str, motions: Sequence[PickStage]) -> FallPrediction:
        """Play ``motions`` picking ``target_name`` from ``scene``; see FallPredictor.predict."""
        t0 = time.perf_counter()
        problem = check_motions(scene, target_name, motions)
        if problem:
            return FallPrediction(FallOutcome.INVALID_REQUEST, message=problem, time_s=time.perf_counter() - t0)
        try:
            before = self._load(scene, motions)  # a fresh world: its clock starts at 0
        except ValueError as exc:
            return FallPrediction(FallOutcome.INVALID_REQUEST, message=str(exc), time_s=time.perf_counter() - t0)
        disturbed: dict[str, StageKind] = {}
        held = False
        for stage in motions:
            if stage.kind == StageKind.CLOSE:
                held = self._close(target_name)
            elif stage.kind == StageKind.RELEASE:
                self._release(target_name)
            elif stage.path is not None and len(stage.path):
                self._follow(np.asarray(stage.path, dtype=float), stage.speed_fraction)
            self._note_disturbed(before, target_name, stage.kind, disturbed)
        self._settle(self.params.settle_s)
        self._note_disturbed(before, target_name, motions[-1].kind, disturbed)
        after = self.world.object_poses()
        held_up = supported_by(before, target_name, self.catalogue)
        fallen = tuple(self._fallen(before, after, target_name, held_up))
        self._drop_held()
        sim_s = self.world.sim_time_s
        idle = self._idle_fallen(scene, motions, target_name, held_up) if fallen else frozenset()
        anyway = tuple(n for n in fallen if n in idle)
        fallen = tuple(n for n in fallen if n not in idle)
        if fallen:
            outcome, message = FallOutcome.FALL_PREDICTED, f"picking {target_name} makes {', '.join(fallen)} fall"
        elif not held:
            outcome, message = FallOutcome.TARGET_NOT_HELD, f"the fingers do not hold {target_name}"
        else:
            outcome, message = FallOutcome.SAFE, f"picking {target_name} leaves the others standing"
        if anyway:
            message += f" ({', '.join(anyway)} fall(s) anyway when the table is left alone)"
        return FallPrediction(outcome, fallen, {n: k for n, k in disturbed.items() if n in fallen or not fallen},
                              message, time.perf_counter() - t0, sim_s, anyway)

    def _fallen(self, before: Scene, after: Scene, target_name: str, held_up: Sequence[str]) -> list[str]:
        """The authors' rule (the target excluded), and the objects in ``held_up`` that moved
        farther than ``supported_move_m``, in scene order."""
        fallen = set(fallen_objects(before, after, exclude=target_name))
        fallen |= set(moved_farther(before, after, held_up, self.params.supported_move_m))
        return [o.name for o in before.objects if o.name in fallen]

    def _idle_fallen(self, scene: Scene, motions: Sequence[PickStage], target_name: str,
                     held_up: Sequence[str]) -> frozenset[str]:
        """Objects of ``scene`` that fall (``_fallen``, the target included in the authors' rule)
        when it is loaded and settled as for a prediction and then left alone for
        ``idle_horizon_s`` (the run cached per scene and start joints)."""
        first = next((s.path[0] for s in motions if s.path is not None and len(s.path)), np.zeros(0))
        key = np.concatenate([np.asarray([o.pose for o in scene.objects], dtype=float).ravel(),
                              np.asarray(first, dtype=float)]).tobytes() + "|".join(scene.names).encode()
        if key not in self._idle:
            before = self._load(scene, motions)
            self.world.step(int(round(self.params.idle_horizon_s / self.world.time_step)))
            if len(self._idle) >= 16:
                self._idle.clear()
            self._idle[key] = (before, self.world.object_poses())
        before, after = self._idle[key]
        fallen = set(fallen_objects(before, after)) | set(moved_farther(before, after, held_up,
                                                                         self.params.supported_move_m))
        return frozenset(fallen - {target_name})

    # --- set-up ------------------------------------------------------------------------------
    def _load(self, scene: Scene, motions: Sequence[PickStage]) -> Scene:
        """Place the scene, the arm at the first path's start, the fingers at the pre-grasp opening;
        settle; return the settled poses (the baseline of the fallen rule)."""
        self._fresh()
        self.world.load_scene(scene)
        first = next((s for s in motions if s.path is not None and len(s.path)), None)
        if first is not None:
            self.world.set_joint_positions(first.path[0])
        opening = next((s.opening_m for s in motions if s.opening_m > 0), MAX_OPENING_M)
        travel = float(np.clip((MAX_OPENING_M - opening) / 2, 0.0, FINGER_TRAVEL_M))
        self.world.robot.reset_fingers(travel, travel)
        self._settle(self.params.baseline_settle_s)
        return self.world.object_poses()

    def _settle(self, max_s: float) -> None:
        steps = max(0, int(round(max_s / self.world.time_step)))
        still_needed = max(1, int(round(0.05 / self.world.time_step)))
        still = 0
        for _ in range(steps):
            self._step()
            still = still + 1 if not self._moving() else 0
            if still >= still_needed:
                return

    # --- physics -----------------------------------------------------------------------------
    def _step(self) -> None:
        self.world.step()

    def _bodies(self) -> list[int]:
        held = self._held[0] if self._held is not None else None
        return [b for b in (self.world.object_body(n) for n in self.world.object_names) if b != held]

    def _moving(self) -> bool:
        lin_tol, ang_tol = self.params.rest_linear_m_s, self.params.rest_angular_rad_s
        for body in self._bodies():
            v, w = p.getBaseVelocity(body, physicsClientId=self.world.client)
            if np.linalg.norm(v) > lin_tol or np.linalg.norm(w) > ang_tol:
                return True
        return False

    def _clearance(self, horizon_m: float) -> float:
        """Smallest distance from the robot (and the held object) to the other objects, capped at
        ``horizon_m`` metres."""
        client, robot = self.world.client, self.world.robot.body_id
        movers = [robot] + ([self._held[0]] if self._held is not None else [])
        d = horizon_m
        for body in self._bodies():
            for mover in movers:
                for c in p.getClosestPoints(mover, body, horizon_m, physicsClientId=client):
                    d = min(d, c[8])
        return d

    def _follow(self, path: np.ndarray, speed_fraction: float) -> None:
        """Track ``path`` (m, 6) from the current joints: simulated near objects or while
        something moves, teleported elsewhere (see the module docstring)."""
        robot, dt = self.world.robot, self.world.time_step
        times, positions = time_parameterise(np.vstack([robot.joint_positions(), path]),
                                             speed_fraction=speed_fraction)
        if times[-1] <= 0:
            return
        t = np.minimum(np.arange(1, int(np.ceil(times[-1] / dt)) + 1) * dt, times[-1])
        q_des = np.stack([np.interp(t, times, positions[:, j]) for j in range(6)], axis=1)
        qd_des = np.diff(np.vstack([positions[0], q_des]), axis=0) / dt  # feed-forward, rad/s
        travel = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(q_des, axis=0)).sum(axis=1))])
        horizon = 0.15
        k, simulated = 0, False
        while k < len(t):
            if not self._moving():
                d = self._clearance(horizon)
                if d > self.params.near_m:
                    budget = (d - self.params.near_m) / REACH_BOUND_M
                    k = max(k, int(np.searchsorted(travel, travel[k] + budget, side="right")) - 1)
                    self._teleport(q_des[k])
                    simulated = False
                    k += 1
                    continue
            robot.command_arm(q_des[k], qd_des[k])
            self._step()
            simulated = True
            k += 1
        if simulated:
            robot.command_arm(q_des[-1])
            for _ in range(int(round(self.params.goal_wait_s / dt))):
                if np.abs(robot.joint_positions() - q_des[-1]).max() <= self.backend.config.goal_tolerance_rad:
                    break
                self._step()

    def _teleport(self, q: np.ndarray) -> None:
        self.world.robot.reset_joints(q)
        if self._held is not None:
            body, tip_from_object = self._held
            pose = matrix_to_pose(self.world.robot.world_from_tip() @ tip_from_object)
            p.resetBasePositionAndOrientation(body, pose[:3], pose[3:], physicsClientId=self.world.client)
            p.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0), physicsClientId=self.world.client)

    # --- gripper -----------------------------------------------------------------------------
    def _close(self, target_name: str) -> bool:
        """Close with the backend's gripper model; True when the grasp fix took the target."""
        result = self.backend.close_gripper()
        holds = (result.stalled and result.contacts == (target_name,)
                 and self.params.backend.grasp_fix_max_force_n > 0)
        if holds:
            body = self.world.object_body(target_name)
            world_from_object = pose_to_matrix(self.world.object_pose(target_name))
            self._held = (body, np.linalg.inv(self.world.robot.world_from_tip()) @ world_from_object)
        return holds

    def _release(self, target_name: str) -> None:
        if target_name in self.world.object_names and not is_on_table(self.world.object_pose(target_name)):
            self.backend.discard_object(target_name)
        self._drop_held()

    def _drop_held(self) -> None:
        self._held = None
        self.backend.release_grasp_fix()

    def _note_disturbed(self, before: Scene, target: str, kind: StageKind, disturbed: dict[str, StageKind]) -> None:
        for obj in before.objects:
            if obj.name == target or obj.name in disturbed:
                continue
            if obj.name not in self.world.object_names:
                disturbed[obj.name] = kind
                continue
            if np.linalg.norm(self.world.object_pose(obj.name)[:3] - obj.pose[:3]) > self.params.disturbance_m:
                disturbed[obj.name] = kind

