"""Plans and motion requests to and from their messages (GraspPlan, PickStep, PlanMotion).

Plain functions on bare messages (no node). Trajectories travel as timed JointTrajectories and
come back as validated Trajectory objects with the plan's speed_fraction; nothing is re-timed.
Outcome codes travel as the interfaces' error-code constants (outcomes.ErrorCode numbers).
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from trajectory_msgs.msg import JointTrajectory

from od_grasp_planner import robot_description as rd
from od_grasp_planner.outcomes import ErrorCode, InvalidInput
from od_grasp_planner.plan_types import PICK_MOTIONS, STAGES, Attempt, GraspCandidate, LeftObject, PickPlan, TablePlan
from od_grasp_planner.planner_interface import MotionKind, MotionRequest, MotionResult
from od_grasp_planner.ros.msg_conversions import (
    WORLD_FRAME,
    msg_to_pose,
    msg_to_scene,
    msg_to_trajectory,
    pose_to_msg,
    scene_to_msg,
    trajectory_to_msg,
)
from od_grasp_planner.transforms import matrix_to_pose, pose_to_matrix
from od_interfaces_py.msg import GraspConfig, GraspPlan, PickStep
from od_interfaces_py.srv import PlanMotion

UNKNOWN_COLUMN = "unknown"
# PickPlan.motions names -> PickStep fields ("return" is a Python keyword)
STEP_FIELDS = {name: "return_home" if name == "return" else name for name in PICK_MOTIONS}


def _trajectory(trajectory) -> JointTrajectory:
    return JointTrajectory() if trajectory is None else trajectory_to_msg(trajectory)


def _from_msg(msg: JointTrajectory, speed_fraction: float):
    return msg_to_trajectory(msg, speed_fraction) if msg.points else None


def candidate_to_msg(candidate: GraspCandidate, q_pregrasp=None, q_grasp=None) -> GraspConfig:
    """GraspConfig from a GraspCandidate and its joint solutions (radians, may be None)."""
    return GraspConfig(
        object_name=candidate.object_name, grasp_id=int(candidate.grasp_id),
        tip_pose=pose_to_msg(matrix_to_pose(candidate.world_from_grasp)),
        pregrasp_pose=pose_to_msg(matrix_to_pose(candidate.world_from_pregrasp)),
        roll=float(candidate.roll_rad), opening=float(candidate.opening_m), score=float(candidate.score),
        obstruction=float(candidate.obstruction), approach_distance=float(candidate.approach_distance_m),
        joint_names=list(rd.JOINT_NAMES),
        joint_goal=[] if q_pregrasp is None else np.asarray(q_pregrasp, dtype=float).tolist(),
        grasp_joints=[] if q_grasp is None else np.asarray(q_grasp, dtype=float).tolist(),
    )


def msg_to_candidate(g: GraspConfig) -> GraspCandidate:
    return GraspCandidate(
        g.object_name, int(g.grasp_id), pose_to_matrix(msg_to_pose(g.tip_pose, "grasp tip pose")),
        float(g.opening), roll_rad=float(g.roll), score=float(g.score), obstruction=float(g.obstruction),
        approach_distance_m=float(g.approach_distance))


def pick_to_step(pick: PickPlan) -> PickStep:
    step = PickStep(object_name=pick.object_name, grasp=candidate_to_msg(pick.candidate, pick.q_pregrasp, pick.q_grasp),
                    trials=int(pick.trials), planning_time=float(pick.timings_s.get("total", 0.0)))
    for name, attr in STEP_FIELDS.items():
        setattr(step, attr, _trajectory(pick.motions.get(name)))
    return step


def step_to_pick(step: PickStep, speed_fraction: float) -> PickPlan:
    motions = {}
    for name, attr in STEP_FIELDS.items():
        trajectory = _from_msg(getattr(step, attr), speed_fraction)
        if trajectory is not None:
            motions[name] = trajectory
    g = step.grasp
    return PickPlan(msg_to_candidate(g), np.asarray(g.joint_goal, dtype=float), np.asarray(g.grasp_joints, dtype=float),
                    motions, int(step.trials), timings_s={"total": float(step.planning_time)})


def plan_to_msg(plan: TablePlan, stamp: Time | None = None) -> GraspPlan:
    """GraspPlan from a TablePlan.

    The obstruction matrix has one row per planned object and columns = the objects then
    "unknown"; the first pick's trajectories go into pregrasp_trajectory / approach_trajectory as
    the planner timed them, a whole-table plan's picks into ``sequence``.
    """
    msg = GraspPlan(method=str(plan.method), success=bool(plan.success), message=str(plan.reason or ""),
                    error_code=int(plan.code), speed_fraction=float(plan.speed_fraction))
    msg.header.frame_id = WORLD_FRAME
    if stamp is not None:
        msg.header.stamp = stamp
    names = list(plan.names or [])
    msg.order = list(plan.order or [])
    msg.order_cost = float(plan.order_cost) if plan.order_cost is not None and math.isfinite(plan.order_cost) else 0.0
    msg.order_optimal = bool(plan.order_optimal)
    if plan.matrix is not None:
        m = np.asarray(plan.matrix, dtype=float)
        msg.obstruction.row_names = names
        msg.obstruction.column_names = names + [UNKNOWN_COLUMN] if m.shape[1] == len(names) + 1 else names
        msg.obstruction.values = m.reshape(-1).tolist()
    msg.trials = int(plan.trials)
    msg.attempt_objects = [a.object_name for a in plan.attempts]
    msg.attempt_grasp_ids = [int(a.grasp_id) for a in plan.attempts]
    msg.attempt_codes = [int(a.code) for a in plan.attempts]
    msg.attempt_results = [a.reason for a in plan.attempts]
    msg.num_candidates = int(plan.num_candidates)
    for key in STAGES:
        setattr(msg.timings, key, float((plan.timings_s or {}).get(key, 0.0)))
    if plan.pick is not None:
        msg.grasps.append(candidate_to_msg(plan.pick.candidate, plan.pick.q_pregrasp, plan.pick.q_grasp))
        msg.pregrasp_trajectory = _trajectory(plan.pick.motions.get("pregrasp"))
        msg.approach_trajectory = _trajectory(plan.pick.motions.get("approach"))
    msg.sequence = [pick_to_step(p) for p in plan.sequence]
    msg.unreachable_objects = [o.object_name for o in plan.left]
    msg.unreachable_codes = [int(o.code) for o in plan.left]
    msg.unreachable_reasons = [o.reason for o in plan.left]
    return msg


def obstruction_from_msg(msg: GraspPlan) -> tuple[list[str], list[str], np.ndarray]:
    """(row names, column names, matrix rows x cols) from a GraspPlan's obstruction matrix."""
    rows, cols = list(msg.obstruction.row_names), list(msg.obstruction.column_names)
    values = np.asarray(msg.obstruction.values, dtype=float)
    if values.size != len(rows) * len(cols):
        raise ValueError(f"obstruction matrix has {values.size} values for {len(rows)} x {len(cols)}")
    return rows, cols, values.reshape(len(rows), len(cols))


def msg_to_plan(msg: GraspPlan) -> TablePlan:
    """TablePlan from a GraspPlan: the first grasp with its timed trajectories becomes ``pick``."""
    rows, _, matrix = obstruction_from_msg(msg)
    speed = float(msg.speed_fraction) if 0 < msg.speed_fraction <= 1 else 1.0
    attempts = [Attempt(o, int(g), ErrorCode(int(c)), r) for o, g, c, r in
                zip(msg.attempt_objects, msg.attempt_grasp_ids, msg.attempt_codes, msg.attempt_results, strict=True)]
    plan = TablePlan(method=msg.method, success=bool(msg.success), reason=msg.message, names=rows,
                     code=ErrorCode(int(msg.error_code)), matrix=matrix if rows else None, order=list(msg.order),
                     order_cost=float(msg.order_cost), order_optimal=bool(msg.order_optimal),
                     trials=int(msg.trials), num_candidates=int(msg.num_candidates), attempts=attempts,
                     timings_s={k: float(getattr(msg.timings, k)) for k in STAGES}, speed_fraction=speed)
    plan.unreachable = sum(1 for a in attempts if a.code == ErrorCode.OUT_OF_REACH)
    if msg.grasps:
        g = msg.grasps[0]
        motions = {name: t for name, t in (("pregrasp", _from_msg(msg.pregrasp_trajectory, speed)),
                                           ("approach", _from_msg(msg.approach_trajectory, speed))) if t is not None}
        plan.pick = PickPlan(msg_to_candidate(g), np.asarray(g.joint_goal, dtype=float),
                             np.asarray(g.grasp_joints, dtype=float), motions, plan.trials, plan.unreachable)
    plan.sequence = [step_to_pick(s, speed) for s in msg.sequence]
    plan.left = [LeftObject(o, ErrorCode(int(c)), r) for o, c, r in
                 zip(msg.unreachable_objects, msg.unreachable_codes, msg.unreachable_reasons, strict=True)]
    return plan


def motion_request_to_msg(request: MotionRequest) -> PlanMotion.Request:
    return PlanMotion.Request(
        kind=int(request.kind), start_joints=np.asarray(request.start_q, dtype=float).tolist(),
        objects=scene_to_msg(request.scene), held_object=request.held_object,
        attach_joints=[] if request.attach_q is None else np.asarray(request.attach_q, dtype=float).tolist(),
        opening=float(request.opening_m), distance=float(request.distance_m))


def msg_to_motion_request(msg: PlanMotion.Request, catalogue=None) -> MotionRequest:
    """MotionRequest from a PlanMotion request (InvalidInput with its code when malformed)."""
    try:
        kind = MotionKind(int(msg.kind))
    except ValueError:
        raise InvalidInput(ErrorCode.INVALID_REQUEST, f"unknown motion kind {msg.kind}") from None
    attach_q = np.asarray(msg.attach_joints, dtype=float) if len(msg.attach_joints) else None
    return MotionRequest(kind, np.asarray(msg.start_joints, dtype=float), msg_to_scene(msg.objects, catalogue),
                         msg.held_object, attach_q, float(msg.opening), float(msg.distance))


def motion_result_to_msg(result: MotionResult, response: PlanMotion.Response) -> PlanMotion.Response:
    response.success, response.error_code, response.message = result.success, int(result.code), result.reason
    response.fraction = float(result.fraction)
    if result.trajectory is not None:
        response.speed_fraction = float(result.trajectory.speed_fraction)
        response.trajectory = trajectory_to_msg(result.trajectory)
    return response


def msg_to_motion_result(response: PlanMotion.Response) -> MotionResult:
    return MotionResult(ErrorCode(int(response.error_code)), response.message,
                        _from_msg(response.trajectory, float(response.speed_fraction)), float(response.fraction))
