"""Grasp configuration planning (Zhao et al. 2021, Algorithm 3) and the executor's other motions.

Candidates are tried in the given order. A candidate whose pre-grasp has no IK solution is skipped
at once [ours: closed-form IK decides it in ~0.1 ms; the authors' MoveIt calls counted it as a
trial]; every other candidate tried is one motion-planning trial:
1. IK of the pre-grasp tip pose (world_from_pregrasp), all solutions sorted by joint distance to the
   start; solutions in collision (gripper at the candidate's opening + opening_margin_m) are skipped;
2. for each remaining solution, the straight approach (APPROACH_DISTANCE_M along the tip x axis) by
   plan_cartesian_line, checked over its whole length against everything, the target included (the
   fingers are opened around it by construction; zero padding). The trial needs
   fraction >= approach_min_fraction (0.7 as in the reference); the reached part is returned and
   the fraction reported;
3. [ours] from the approach's end, a straight lift of the tip by lift_check_m (the executor lifts
   0.10 m after closing) must be kinematically feasible (IK along the line, within the joint
   limits) for at least lift_min_fraction of it: a grasp the arm can close but not lift from (the
   wrist at its reach limit, typically a steep grasp at the table's far side) would leave the hand
   stuck at the object. Collisions are not checked here: the executor's lift ignores what the
   hand touches, and moving straight up cannot push into the table or the objects below;
4. a joint path from the start to that pre-grasp (straight segment first, else RRTConnect sharing
   the trial's planning_check_budget of collision checks) [ours: keeping the collision model's transit clearance, 5 mm,
   from the objects it does not already come that close to at the pre-grasp; when no such path is
   found within the budget, one that only avoids contact].
The first candidate passing all four is the result. Units: metres, radians, seconds.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from od_grasp_planner.collision_model import STATIC_NAMES, CollisionModel
from od_grasp_planner.kinematics import forward_kinematics, inverse_kinematics
from od_grasp_planner.motion_planning import (
    DEFAULT_CHECK_BUDGET,
    DEFAULT_RESOLUTION_RAD,
    CartesianPath,
    CheckBudget,
    MotionPlan,
    plan_cartesian_line,
    plan_joint_path,
)
from od_grasp_planner.outcomes import ErrorCode
from od_grasp_planner.plan_types import Attempt, GraspCandidate
from od_grasp_planner.robot_description import MAX_OPENING_M

_EMPTY = np.zeros((0, 6))


OUT_OF_REACH = "pre-grasp out of reach (no IK solution within the joint limits)"


@dataclass
class ConfigurationParams:
    """Settings of grasp configuration planning.

    Attributes:
        planning_check_budget: collision checks the joint paths of one trial may spend
            (motion_planning.CheckBudget; the reference gave MoveIt 1 s per trial: 20 000 checks
            is about 1 s of RRTConnect here, counted so that a plan does not depend on the load).
        approach_min_fraction: least feasible share of the straight approach (reference: 0.7).
        seed: OMPL seed; trial k uses seed + k, so runs repeat exactly.
        max_trials: stop after this many trials in one call (0 = try every candidate).
        max_trials_per_object: at most this many trials per object (0 = no limit). Ours, not the
            paper's: an object whose best few candidates all fail is rarely reachable by the
            rest, and the order moves on to the next object instead of trying them all.
        opening_margin_m: added to a candidate's opening while moving and approaching (match the
            executor's pre-grasp opening; clear_table opens opening_m + 0.01).
        approach_step_m: tip spacing along straight lines, metres.
        resolution_rad: collision-check spacing along joint motions, radians.
        lift_check_m: straight lift checked from the grasp (0 = no check), metres.
        lift_min_fraction: least feasible share of that lift (the executor gives up below 0.5).
    """

    planning_check_budget: int = DEFAULT_CHECK_BUDGET
    approach_min_fraction: float = 0.7
    seed: int = 0
    max_trials: int = 0
    max_trials_per_object: int = 8
    opening_margin_m: float = 0.01
    approach_step_m: float = 0.005
    resolution_rad: float = DEFAULT_RESOLUTION_RAD
    lift_check_m: float = 0.10
    lift_min_fraction: float = 0.5


@dataclass
class ConfigurationResult:
    """Outcome of plan_configuration.

    ``attempts`` holds one Attempt (object, grasp id, code, reason) per candidate looked at; ``trials`` counts
    the motion-planning trials among them, ``unreachable`` the candidates skipped because their
    pre-grasp has no IK solution (no trial is spent on those, and they do not use up an object's
    max_trials_per_object).
    """

    success: bool
    code: ErrorCode = ErrorCode.NO_FEASIBLE_GRASP
    candidate: GraspCandidate | None = None
    candidate_index: int = -1
    q_pregrasp: np.ndarray = field(default_factory=lambda: np.zeros(0))
    q_grasp: np.ndarray = field(default_factory=lambda: np.zeros(0))
    path_to_pregrasp: np.ndarray = field(default_factory=lambda: _EMPTY.copy())
    approach_path: np.ndarray = field(default_factory=lambda: _EMPTY.copy())
    approach_fraction: float = 0.0
    trials: int = 0
    unreachable: int = 0
    reason: str = ""
    time_s: float = 0.0
    attempts: list[Attempt] = field(default_factory=list)


def _opening(candidate: GraspCandidate, params: ConfigurationParams) -> float:
    return min(MAX_OPENING_M, candidate.opening_m + params.opening_margin_m)


def _try_candidate(
    candidate: GraspCandidate, solutions: np.ndarray, start_q: np.ndarray, model: CollisionModel,
    params: ConfigurationParams, seed: int,
) -> tuple[np.ndarray | None, CartesianPath | None, MotionPlan | None, ErrorCode, str]:
    """One trial from the pre-grasp's IK ``solutions`` (k >= 1, 6): (q_pregrasp, approach, path,
    NONE, "") on success, else (None, None, None, the last solution's code, reason)."""
    budget = CheckBudget(params.planning_check_budget)
    is_valid_fn = model.validity_fn(_opening(candidate, params))
    pregrasp = candidate.world_from_pregrasp
    reasons = []
    code = ErrorCode.NO_FEASIBLE_GRASP
    for q_pre in solutions:
        if not is_valid_fn(q_pre):
            reasons.append("pre-grasp in collision")
            code = ErrorCode.COLLISION
            continue
        approach = plan_cartesian_line(
            q_pre, pregrasp, candidate.world_from_grasp, is_valid_fn, params.approach_step_m,
            resolution_rad=params.resolution_rad,
        )
        if approach.fraction < params.approach_min_fraction:
            reasons.append(f"approach {approach.fraction:.0%} feasible ({approach.reason})")
            code = ErrorCode.MOTION_BLOCKED
            continue
        if params.lift_check_m > 0:
            lift = _reachable_lift(approach.path[-1], params)
            if lift.fraction < params.lift_min_fraction:
                reasons.append(f"lift {lift.fraction:.0%} feasible ({lift.reason})")
                code = ErrorCode.MOTION_BLOCKED
                continue
        if budget.exhausted:
            reasons.append(f"trial budget of {budget.limit} collision checks spent")
            code = ErrorCode.NO_PATH
            break
        motion = _transit(start_q, q_pre, model, _opening(candidate, params), (), budget, seed, params)
        if motion.success:
            return q_pre, approach, motion, ErrorCode.NONE, ""
        reasons.append(f"no path to the pre-grasp ({motion.reason})")
        code = ErrorCode.NO_PATH
    summary = "; ".join(f"{n}x {r}" if n > 1 else r for r, n in _count(reasons))
    return None, None, None, code, f"{len(solutions)} IK solutions: {summary}"


def _transit(
    q_from: np.ndarray, q_to: np.ndarray, model: CollisionModel, opening_m: float, ignore: tuple[str, ...],
    budget: CheckBudget, seed: int, params: ConfigurationParams,
) -> MotionPlan:
    """Joint path keeping the model's transit clearance (CollisionModel.transit_validity_fn); when
    none is found and checks are left in ``budget``, a path that only avoids contact (the reason
    says so)."""
    fn, _exempt = model.transit_validity_fn(q_from, q_to, opening_m, ignore)
    plan = plan_joint_path(q_from, q_to, fn, budget, seed, params.resolution_rad)
    if plan.success or model.transit_clearance_m <= 0 or budget.exhausted:
        return plan
    exact = plan_joint_path(q_from, q_to, model.validity_fn(opening_m, ignore), budget, seed, params.resolution_rad)
    if exact.success:
        return MotionPlan(True, exact.path, f"{exact.reason}, touching-only check (no path keeps "
                          f"{1000 * model.transit_clearance_m:.0f} mm: {plan.reason})", exact.planning_time_s)
    return exact


def _reachable_lift(q_grasp: np.ndarray, params: ConfigurationParams) -> CartesianPath:
    """The straight lift by params.lift_check_m from q_grasp, checked for IK continuity only."""
    start = forward_kinematics(np.asarray(q_grasp, dtype=float))
    end = start.copy()
    end[2, 3] += params.lift_check_m
    return plan_cartesian_line(q_grasp, start, end, _always_valid, params.approach_step_m,
                               resolution_rad=params.resolution_rad)


def _always_valid(_q: np.ndarray) -> bool:
    return True


_always_valid.first_invalid = lambda _states: -1  # a whole path at once (motion_planning.first_invalid_state)


def _count(reasons: list[str]) -> list[tuple[str, int]]:
    seen: dict[str, int] = {}
    for r in reasons:
        seen[r] = seen.get(r, 0) + 1
    return list(seen.items())


def plan_configuration(
    candidates: list[GraspCandidate],
    start_q: np.ndarray,
    collision_model: CollisionModel,
    params: ConfigurationParams | None = None,
    accept_fn: Callable[[GraspCandidate, np.ndarray, np.ndarray], tuple[ErrorCode, str, bool] | None] | None = None,
) -> ConfigurationResult:
    """Try grasp candidates in order until one has IK, a collision-free path and a straight approach.

    Args:
        candidates: grasp candidates, already in the order to try (world-frame tip poses).
        start_q: (6,) current joint angles, radians.
        collision_model: CollisionModel with the current scene set.
        params: ConfigurationParams (defaults if None).
        accept_fn: optional last check of a feasible candidate, called as
            ``accept_fn(candidate, path_to_pregrasp, approach_path)`` -> None to accept it, or
            (code, reason, give_up) to reject it (recorded as its Attempt; the trial is spent and
            the search goes on with the next candidate; with ``give_up`` the object's remaining
            candidates are skipped too). pipeline.py passes the fall screen (FALL_PREDICTED).
    Returns:
        ConfigurationResult; on success path_to_pregrasp (m, 6) starts at start_q and ends at
        q_pregrasp, approach_path (k, 6) runs from q_pregrasp to q_grasp. Never None.
    """
    params = params or ConfigurationParams()
    t0 = time.perf_counter()
    start = np.asarray(start_q, dtype=float)
    if start.shape != (6,) or not np.all(np.isfinite(start)):
        raise ValueError(f"start_q must be 6 finite joint values, got shape {start.shape}")
    result = ConfigurationResult(False)
    if not candidates:
        result.reason = "no grasp candidates"
        return result
    per_object: dict[str, int] = {}
    given_up: set[str] = set()
    for index, candidate in enumerate(candidates):
        if candidate.object_name in given_up:
            continue
        if params.max_trials and result.trials >= params.max_trials:
            result.reason = f"trial limit of {params.max_trials} reached"
            break
        count = per_object.get(candidate.object_name, 0)
        if params.max_trials_per_object and count >= params.max_trials_per_object:
            continue
        solutions = inverse_kinematics(candidate.world_from_pregrasp, q_ref=start)
        if len(solutions) == 0:
            # Closed-form IK settles reachability in ~0.1 ms: not a motion-planning trial.
            result.unreachable += 1
            result.attempts.append(Attempt(candidate.object_name, candidate.grasp_id, ErrorCode.OUT_OF_REACH,
                                           OUT_OF_REACH))
            continue
        per_object[candidate.object_name] = count + 1
        result.trials += 1
        q_pre, approach, motion, code, reason = _try_candidate(candidate, solutions, start, collision_model, params,
                                                               params.seed + index)
        result.attempts.append(Attempt(candidate.object_name, candidate.grasp_id, code, reason or "feasible"))
        if q_pre is None:
            continue
        rejection = accept_fn(candidate, motion.path, approach.path) if accept_fn is not None else None
        if rejection is not None:
            code, why, give_up = rejection
            result.attempts[-1] = Attempt(candidate.object_name, candidate.grasp_id, code, why)
            if give_up:
                given_up.add(candidate.object_name)
            continue
        result.success, result.code, result.candidate, result.candidate_index = True, ErrorCode.NONE, candidate, index
        result.q_pregrasp, result.q_grasp = q_pre, approach.path[-1]
        result.path_to_pregrasp, result.approach_path = motion.path, approach.path
        result.approach_fraction = approach.fraction
        result.reason = f"feasible after {result.trials} trials ({motion.reason}, approach {approach.fraction:.0%})"
        break
    else:
        result.reason = f"none of {result.trials} trials was feasible"
        if result.unreachable:
            result.reason += f" ({result.unreachable} candidates out of reach)"
    if not result.success and result.attempts:
        result.reason += f"; last: {result.attempts[-1].reason}"
    result.time_s = time.perf_counter() - t0
    return result


def plan_retreat(
    q_grasp: np.ndarray,
    collision_model: CollisionModel,
    object_name: str | None = None,
    lift_m: float = 0.10,
    params: ConfigurationParams | None = None,
    opening_m: float | None = None,
) -> CartesianPath:
    """Straight vertical lift of the tip by ``lift_m`` metres from ``q_grasp`` (6,), same orientation.

    The grasped object ``object_name`` is ignored (it moves with the hand; it rests on the table at
    the start). The fingers are modelled at ``opening_m`` (default: the object's largest extent,
    an upper bound of the closed width, or fully open without an object).
    Returns:
        CartesianPath from q_grasp; ``success`` when the full lift is feasible, else the feasible
        part with its fraction and reason.
    """
    params = params or ConfigurationParams()
    if opening_m is None:
        opening_m = MAX_OPENING_M
        if object_name is not None and object_name in collision_model.environment_names:
            model = collision_model.catalogue.get(object_name)
            opening_m = min(MAX_OPENING_M, 2.0 * max(model.half_extents))
    ignore = (object_name,) if object_name else ()
    start = forward_kinematics(np.asarray(q_grasp, dtype=float))
    end = start.copy()
    end[2, 3] += lift_m
    return plan_cartesian_line(
        q_grasp, start, end, collision_model.validity_fn(opening_m, ignore), params.approach_step_m,
        resolution_rad=params.resolution_rad,
    )


def plan_to_joints(
    q_from: np.ndarray,
    q_goal: np.ndarray,
    collision_model: CollisionModel,
    params: ConfigurationParams | None = None,
    opening_m: float = MAX_OPENING_M,
    ignore: tuple[str, ...] = (),
) -> MotionPlan:
    """Collision-free joint path between two configurations (carry to DROP_JOINTS, return HOME_JOINTS).

    When the start touches scene objects (e.g. fingers still at an object after a failed grasp),
    those objects (never the table or floor) are ignored so the arm can leave; the reason says so.
    """
    params = params or ConfigurationParams()
    report = collision_model.check(q_from, opening_m, ignore)
    env = set(collision_model.environment_names) - set(STATIC_NAMES)
    touching = tuple(sorted({b for _a, b in report.pairs if b in env}))
    plan = _transit(q_from, q_goal, collision_model, opening_m, ignore + touching,
                    CheckBudget(params.planning_check_budget), params.seed, params)
    if touching:
        return MotionPlan(plan.success, plan.path, f"{plan.reason} (start touches {', '.join(touching)}: ignored)",
                          plan.planning_time_s)
    return plan
