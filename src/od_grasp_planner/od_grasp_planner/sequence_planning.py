"""Whole-table plans: every pick of the table in planned order with every motion of it.

plan_sequence repeats the next-grasp planning call (pipeline.plan_table, OD or GR) on a predicted
table: after each planned pick the picked object is removed and nothing else is assumed to move.
For each pick, from the joints where the previous pick's carry ends (the start joints first):
- "pregrasp", "approach": the plan's collision-free path to the pre-grasp and straight approach;
- "lift": the straight lift by lift_m from the grasp (pick_motions LIFT, the object ignored);
- "carry": the straight raise to carry_height_m, then the joint path to the drop pose, with the
  object attached to the hand as grasped (pick_motions RAISE + CARRY, one trajectory);
- "return": after the last pick only, the way home from the drop pose (the loop goes from the drop
  pose straight to the next pre-grasp, as the paper's loop does).
A pick whose lift or carry cannot be planned is excluded (that grasp) and the step planned again
(at most MAX_POST_GRASP_FAILURES times in one call, then the objects left carry that failure's
code); when no feasible grasp remains the objects left are reported with the planner's code
(FALL_PREDICTED when the fall screen refused every feasible pick: each step is screened on the
predicted table of its turn, ``rejected`` collects the refusals of all steps). Per-stage
seconds are summed over the steps ("total": the whole call), per-object seconds on each PickPlan.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from od_grasp_planner.outcomes import ErrorCode
from od_grasp_planner.pick_motions import plan_after_grasp, plan_motion
from od_grasp_planner.pipeline import PlannerContext, check_inputs, plan_table
from od_grasp_planner.plan_types import STAGES, LeftObject, PickPlan, TablePlan
from od_grasp_planner.planner_interface import MotionKind, MotionRequest, MotionResult
from od_grasp_planner.planning_deadline import NO_DEADLINE, Deadline
from od_grasp_planner.scene_files import Scene

MAX_POST_GRASP_FAILURES = 6


@dataclass(frozen=True)
class SequenceParams:
    """Distances of the planned post-grasp motions (the executor's defaults), metres."""

    lift_m: float = 0.10
    carry_height_m: float = 0.40


def _motion(context: PlannerContext, request: MotionRequest) -> MotionResult:
    p = context.params
    return plan_motion(request, context.collision_model, p.configuration, p.motion)


def _post_grasp(pick: PickPlan, scene: Scene, context: PlannerContext, params: SequenceParams) -> MotionResult | None:
    """Adds "lift" and "carry" to ``pick``; None when both were planned, else the failed result."""
    p = context.params
    motions, failed = plan_after_grasp(pick.object_name, pick.motions["approach"].end, pick.candidate.opening_m,
                                       scene, context.collision_model, p.configuration, p.motion,
                                       params.lift_m, params.carry_height_m)
    if failed is None:
        pick.motions.update(motions)
    return failed


def _add(total: dict[str, float], step: dict[str, float]) -> None:
    for k in STAGES[:-1]:
        total[k] = total.get(k, 0.0) + step.get(k, 0.0)


def plan_sequence(
    scene: Scene, method: str, start_q: np.ndarray, context: PlannerContext,
    excluded_grasps: set[tuple[str, int]] | frozenset = frozenset(), params: SequenceParams | None = None,
    deadline: Deadline = NO_DEADLINE,
) -> TablePlan:
    """The whole-table plan (see the module docstring).

    Returns:
        TablePlan of the first step (matrix, order, candidates, attempts of the full table) with
        ``sequence`` (PickPlans in execution order, ``pick`` = the first), ``left`` (objects with
        no feasible grasp, with codes; DEADLINE_PASSED for those not planned before ``deadline``),
        trials summed over all steps; code NONE when at least one pick was planned, else the first
        step's code.
    Raises:
        InvalidInput: as pipeline.plan_table.
    """
    params = params or SequenceParams()
    start_q = check_inputs(scene, method, start_q, context.catalogue)
    t_start = time.perf_counter()
    excluded, predicted, q = set(excluded_grasps), scene, start_q
    result: TablePlan | None = None
    timings = dict.fromkeys(STAGES, 0.0)
    trials = unreachable = failures = 0
    while predicted.objects:
        t_object = time.perf_counter()
        step = plan_table(predicted, method, q, context, excluded_grasps=excluded, deadline=deadline)
        _add(timings, step.timings_s)
        trials, unreachable = trials + step.trials, unreachable + step.unreachable
        if result is None:
            result = step
        else:  # the fall screen's refusals of every step (pipeline.py), not only the first
            result.rejected.extend(step.rejected)
            result.fall_prediction_s += step.fall_prediction_s
        if not step.success:
            result.left = [LeftObject(n, step.code, step.reason) for n in predicted.names]
            break
        pick = step.pick
        failed = _post_grasp(pick, predicted, context, params)
        if failed is not None:
            failures += 1
            if failures > MAX_POST_GRASP_FAILURES:
                result.left = [LeftObject(n, failed.code, f"{pick.object_name}: {failed.reason}")
                               for n in predicted.names]
                break
            excluded.add((pick.object_name, pick.candidate.grasp_id))
            continue
        pick.trials, pick.unreachable = step.trials, step.unreachable
        pick.timings_s = {**step.timings_s, "total": time.perf_counter() - t_object}
        result.sequence.append(pick)
        predicted, q = predicted.without(pick.object_name), pick.motions["carry"].end
    if result is None:  # an empty table
        return plan_table(scene, method, start_q, context, excluded_grasps=excluded, deadline=deadline)
    if result.sequence:
        home = _motion(context, MotionRequest(MotionKind.HOME, q, predicted))
        if home.success and home.trajectory is not None:
            result.sequence[-1].motions["return"] = home.trajectory
        result.pick, result.success, result.code = result.sequence[0], True, ErrorCode.NONE
        names = ", ".join(p.object_name for p in result.sequence)
        result.reason = f"{len(result.sequence)} picks planned ({names}); {len(result.left)} objects left"
    result.trials, result.unreachable = trials, unreachable
    timings["total"] = time.perf_counter() - t_start
    result.timings_s = timings
    return result
