"""The motions of a pick after the grasp, and the recovery motions, planned on a given scene.

plan_motion(request, model, configuration, motion) answers a planner_interface.MotionRequest:
- HOME / CARRY: configuration_planning.plan_to_joints from the start to HOME_JOINTS / to the drop
  pose with joint 6 where it is (drop_joints), keeping the transit clearance; objects the start
  touches are left out (the hand may still be at an object after a failed grasp).
- LIFT: the tip straight up by distance_m (plan_retreat, the held object ignored); when that is
  blocked, the same line ignoring what the hand touches at the start too (moving away along +z
  cannot push into those); refused below LIFT_MIN_FRACTION of the line.
- RAISE: the tip straight up to the height distance_m (as far as reachable), the held object
  attached, ignoring what the hand and the held object touch at the start; nothing to do when the
  tip is already that high.
- BACK_OUT: the tip straight back along its approach axis (tip -x) by distance_m, ignoring what
  the hand touches now (the hand came in along this line); refused below BACK_OUT_MIN_FRACTION.
The held object (RAISE, CARRY) is attached at ``attach_q`` with its pose in the request's scene.
plan_after_grasp(...) plans a pick's "lift" and "carry" (raise + carry) from its grasp: the one place
both whole-table sequences (sequence_planning) and the fall screen (fall_screening) get them.
Every path is timed by trajectory.time_parameterise: at MotionParams.speed_fraction, RAISE and
CARRY (an object in hand) at carry_speed_fraction. Units: metres, radians, seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from od_grasp_planner.collision_model import CollisionModel
from od_grasp_planner.configuration_planning import ConfigurationParams, plan_retreat, plan_to_joints
from od_grasp_planner.kinematics import forward_kinematics
from od_grasp_planner.motion_planning import CartesianPath, plan_cartesian_line
from od_grasp_planner.outcomes import ErrorCode, InvalidInput
from od_grasp_planner.planner_interface import MotionKind, MotionRequest, MotionResult
from od_grasp_planner.robot_description import DROP_JOINTS, HOME_JOINTS, JOINT_LOWER, JOINT_UPPER, MAX_OPENING_M
from od_grasp_planner.scene_files import Scene
from od_grasp_planner.trajectory import Trajectory, concatenate

LIFT_MIN_FRACTION = 0.5
BACK_OUT_MIN_FRACTION = 0.25
JOINT_LIMIT_SLACK_RAD = 0.05


@dataclass(frozen=True)
class MotionParams:
    """Timing of planned motions: fractions of the joint speed limits (0..1].

    Attributes:
        speed_fraction: every motion without an object in hand (and the lift).
        carry_speed_fraction: the raise and the carry (gentler, so the object stays in the hand).
    """

    speed_fraction: float = 0.5
    carry_speed_fraction: float = 0.2


def drop_joints(q_now: np.ndarray) -> np.ndarray:
    """DROP_JOINTS with joint 6 left where it is: the drop does not care how the hand is turned
    about its axis, and a carry that spins the wrist (often by pi, grasps being rolled by pi)
    swings the held object off its axis and can shake it out of the fingers."""
    q = DROP_JOINTS.copy()
    q[5] = float(np.asarray(q_now, dtype=float)[5])
    return q


def check_request(request: MotionRequest, known_names) -> None:
    """Raise InvalidInput (with its code) for a request that cannot be planned."""
    if not isinstance(request.kind, MotionKind):
        raise InvalidInput(ErrorCode.INVALID_REQUEST, f"unknown motion kind {request.kind!r}")
    for what, q in (("start joints", request.start_q), ("attach joints", request.attach_q)):
        if q is None:
            continue
        q = np.asarray(q, dtype=float)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise InvalidInput(ErrorCode.INVALID_START_STATE, f"{what} must be 6 finite numbers (radians), "
                               f"got {q.reshape(-1).tolist()}")
        if np.any(q < JOINT_LOWER - JOINT_LIMIT_SLACK_RAD) or np.any(q > JOINT_UPPER + JOINT_LIMIT_SLACK_RAD):
            raise InvalidInput(ErrorCode.INVALID_START_STATE, f"{what} are outside the joint limits")
    for obj in request.scene.objects:
        if obj.name not in known_names:
            raise InvalidInput(ErrorCode.UNKNOWN_OBJECT, f"unknown object {obj.name!r}")
        if not np.all(np.isfinite(obj.pose)):
            raise InvalidInput(ErrorCode.INVALID_POSE, f"object {obj.name!r} has a non-finite pose")
    if request.kind in (MotionKind.RAISE, MotionKind.CARRY) and request.held_object:
        if request.held_object not in request.scene.names:
            raise InvalidInput(ErrorCode.INVALID_REQUEST, f"held object {request.held_object!r} is not in the scene")
    if not (np.isfinite(request.opening_m) and 0.0 <= request.opening_m <= MAX_OPENING_M + 1e-9):
        raise InvalidInput(ErrorCode.INVALID_REQUEST, f"opening must be within 0..{MAX_OPENING_M} m")
    if not np.isfinite(request.distance_m):
        raise InvalidInput(ErrorCode.INVALID_REQUEST, "distance must be finite")


def plan_motion(
    request: MotionRequest, model: CollisionModel, configuration: ConfigurationParams, motion: MotionParams,
) -> MotionResult:
    """Plan ``request`` (see the module docstring) with ``model`` (its scene is replaced).

    Raises:
        InvalidInput: a malformed request (see check_request).
    """
    check_request(request, model.catalogue)  # a Catalogue: primitive names are known too
    q = np.asarray(request.start_q, dtype=float)
    model.set_scene(request.scene)
    if request.kind in (MotionKind.RAISE, MotionKind.CARRY) and request.held_object:
        model.attach(request.held_object, q if request.attach_q is None else np.asarray(request.attach_q, float))
    try:
        return _PLANNERS[request.kind](request, q, model, configuration, motion)
    finally:
        model.detach()


def _timed(path: np.ndarray | None, speed_fraction: float, fraction: float = 1.0) -> MotionResult:
    if path is None or len(path) == 0:
        return MotionResult(ErrorCode.NONE, "", None, fraction)
    return MotionResult(ErrorCode.NONE, "", Trajectory.from_path(path, speed_fraction), fraction)


def _to_joints(goal, speed_of):
    def plan(request, q, model, configuration, motion) -> MotionResult:
        result = plan_to_joints(q, goal(q), model, configuration, opening_m=request.opening_m)
        if not result.success:
            return MotionResult(ErrorCode.NO_PATH, f"no path ({result.reason})", None, 0.0)
        return _timed(result.path, speed_of(motion))
    return plan


def unblocked_line(model: CollisionModel, q: np.ndarray, offset_m: np.ndarray, ignore: tuple[str, ...] = (),
                   ) -> CartesianPath:
    """The straight tip line from q by ``offset_m`` (world, metres), same orientation, checked
    against everything except ``ignore`` and what the hand touches at q (leaving them)."""
    touching = tuple({b for _, b in model.check(q).pairs} | set(ignore))
    start = forward_kinematics(q)
    end = start.copy()
    end[:3, 3] += offset_m
    return plan_cartesian_line(q, start, end, model.validity_fn(MAX_OPENING_M, touching))


def _lift(request, q, model, configuration, motion) -> MotionResult:
    name = request.held_object
    retreat = plan_retreat(q, model, name or None, lift_m=request.distance_m, params=configuration)
    if not retreat.success:
        unblocked = unblocked_line(model, q, np.array([0.0, 0.0, request.distance_m]), (name,) if name else ())
        retreat = unblocked if unblocked.fraction > retreat.fraction else retreat
    if retreat.fraction < LIFT_MIN_FRACTION:
        return MotionResult(ErrorCode.MOTION_BLOCKED, f"lift blocked after {retreat.fraction:.0%}: {retreat.reason}",
                            None, retreat.fraction)
    return _timed(retreat.path, motion.speed_fraction, retreat.fraction)


def _raise(request, q, model, configuration, motion) -> MotionResult:
    """Straight up to the carry height, as far as the line is free (the carry starts where it
    ends). What the hand or the held object touches at the start is left along the line (straight
    up, away from it). Without that, a held object touching a neighbour blocked the raise at its
    first step, and the carry swept the neighbour along at the lift height (random-5-13: the held
    can dragged a tall box standing against it 14 cm sideways, and it toppled). Refusing a raise
    blocked by something else was tried: on the published 3-object scenes GR then failed 4 grasps
    it had delivered (each carried from where the raise stopped) and let 2 more objects fall."""
    start = forward_kinematics(q)
    if start[2, 3] >= request.distance_m:
        return MotionResult(ErrorCode.NONE, "already at the height", None)
    end = start.copy()
    end[2, 3] = request.distance_m
    touching = tuple({b for _, b in model.check(q, request.opening_m).pairs})
    up = plan_cartesian_line(q, start, end, model.validity_fn(request.opening_m, touching))
    return _timed(up.path, motion.carry_speed_fraction, up.fraction)


def _back_out(request, q, model, configuration, motion) -> MotionResult:
    back = unblocked_line(model, q, -request.distance_m * forward_kinematics(q)[:3, 0])
    if back.fraction < BACK_OUT_MIN_FRACTION:
        return MotionResult(ErrorCode.MOTION_BLOCKED, f"back-out blocked after {back.fraction:.0%}: {back.reason}",
                            None, back.fraction)
    return _timed(back.path, motion.speed_fraction, back.fraction)


def plan_after_grasp(
    name: str, q_grasp: np.ndarray, opening_m: float, scene: Scene, model: CollisionModel,
    configuration: ConfigurationParams, motion: MotionParams, lift_m: float, carry_height_m: float,
) -> tuple[dict[str, Trajectory], MotionResult | None]:
    """The motions of picking ``name`` after closing at ``q_grasp`` (rad) on ``scene``: "lift" (LIFT by
    ``lift_m``) and "carry" (RAISE to ``carry_height_m`` then CARRY to the drop pose, one trajectory,
    the object attached at ``q_grasp`` held at ``opening_m``).

    Returns:
        (motions planned, None) when both were planned, else (the motions planned before the
        failure, the failed MotionResult).
    """
    motions: dict[str, Trajectory] = {}
    lift = plan_motion(MotionRequest(MotionKind.LIFT, q_grasp, scene, name, distance_m=lift_m), model,
                       configuration, motion)
    if not lift.success:
        return motions, lift
    if lift.trajectory is not None:
        motions["lift"] = lift.trajectory
    held = {"held_object": name, "attach_q": q_grasp, "opening_m": min(MAX_OPENING_M, opening_m)}
    q = lift.trajectory.end if lift.trajectory is not None else q_grasp
    up = plan_motion(MotionRequest(MotionKind.RAISE, q, scene, distance_m=carry_height_m, **held), model,
                     configuration, motion)
    if not up.success:
        return motions, up
    q = up.trajectory.end if up.trajectory is not None else q
    carry = plan_motion(MotionRequest(MotionKind.CARRY, q, scene, **held), model, configuration, motion)
    if not carry.success:
        return motions, carry
    motions["carry"] = carry.trajectory if up.trajectory is None else concatenate(up.trajectory, carry.trajectory)
    return motions, None


_PLANNERS = {
    MotionKind.HOME: _to_joints(lambda q: HOME_JOINTS, lambda m: m.speed_fraction),
    MotionKind.CARRY: _to_joints(drop_joints, lambda m: m.carry_speed_fraction),
    MotionKind.LIFT: _lift,
    MotionKind.RAISE: _raise,
    MotionKind.BACK_OUT: _back_out,
}
