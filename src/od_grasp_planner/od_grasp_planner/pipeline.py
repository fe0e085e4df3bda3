"""The whole planning call: the OD pipeline (paper Algorithm 4) and the GR baseline (Algorithm 5).

OD: candidates from the grasp database (candidates.py) -> obstruction analysis (matrix M and
T(P) per candidate, obstruction_analysis.py; [ours] M[i][j] raised to 1 where j rests on or leans
against i, support_relations.py) -> grasp order by branch and bound minimising
J = sum_{t<s} M[o_t][o_s] (order_search.py) -> configuration planning (configuration_planning.py):
objects in the planned order, each object's candidates sorted by S(P) - T(P), best first, until
one is feasible (IK, collision-free path to the pre-grasp, straight approach). Only the first
feasible grasp is executed; the caller re-observes and plans again.

GR: no obstruction analysis and no order: all objects' candidates pooled and sorted by S(P)
alone; the first feasible one is executed.

[ours] Fall screen (OD only; GR stays the paper's baseline): with ``PlannerContext.pick_screen``
set and ``PlannerParams.predict_falls`` on, a feasible candidate is played in a physics model of
the table first (fall_prediction.py, fall_screening.py); a pick predicted to make another object
fall is not taken, the search goes on with the next candidate (then the next object in the order),
and the pick's Attempt gets code FALL_PREDICTED with the objects predicted to fall (and the stage
that first disturbed each) in its reason; ``TablePlan.rejected`` lists the same as records. When
every feasible pick is rejected the plan fails with FALL_PREDICTED (risk-aware abort: the loop
stops there). Whole-table sequences (sequence_planning) plan every step with plan_table, so each
of their picks is screened on the predicted table of its turn.

Both: candidates already tried and failed in execution (``excluded_grasps``) and candidates whose
pads would close on another object too (candidates.closing_region_clear) are not tried.

Times are wall-clock seconds per stage. No ROS here: the nodes and the benchmark call this.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from od_grasp_planner.candidates import closing_region_clear, select_candidates
from od_grasp_planner.collision_model import DEFAULT_TRANSIT_CLEARANCE_M, CollisionModel
from od_grasp_planner.configuration_planning import ConfigurationParams, plan_configuration
from od_grasp_planner.fall_prediction import FallPrediction, PickRejection
from od_grasp_planner.grasp_database import GraspDatabase
from od_grasp_planner.object_catalogue import Catalogue, load_catalogue
from od_grasp_planner.obstruction_analysis import ObstructionReport, analyse_obstruction
from od_grasp_planner.order_search import plan_order
from od_grasp_planner.outcomes import ErrorCode, InvalidInput
from od_grasp_planner.pick_motions import MotionParams
from od_grasp_planner.plan_types import GraspCandidate, PickPlan, TablePlan
from od_grasp_planner.planning_deadline import NO_DEADLINE, CandidatesUntil, Deadline
from od_grasp_planner.robot_description import JOINT_LOWER, JOINT_NAMES, JOINT_UPPER
from od_grasp_planner.scene_files import Scene
from od_grasp_planner.support_relations import support_matrix
from od_grasp_planner.trajectory import FIRST_POINT_LIMIT_TOLERANCE_RAD, Trajectory

METHODS = ("od", "gr")


@dataclass(frozen=True)
class PlannerParams:
    """Planner settings (defaults here; nodes declare them as parameters).

    Attributes:
        order_time_limit_s: branch-and-bound budget; beyond it the best order found is used
            and reported as not proven optimal.
        configuration: per-trial motion-planning settings.
        motion: timing of the planned trajectories.
        predict_falls: screen OD's feasible picks with the context's pick_screen (when it has one).
        max_fall_rejections_per_object: after this many picks of one object predicted to make
            others fall, its remaining candidates are skipped (the order moves on) [ours: a pick
            that takes a support away topples its load whatever the grasp].
    """

    order_time_limit_s: float = 0.1
    configuration: ConfigurationParams = field(default_factory=ConfigurationParams)
    motion: MotionParams = field(default_factory=MotionParams)
    predict_falls: bool = True
    max_fall_rejections_per_object: int = 2


@dataclass
class PlannerContext:
    """What a planning call needs that outlives it: catalogue, grasp database, collision model
    (its margins fixed when it is built), and optionally the pick screen (a
    fall_screening.FallScreen, injected by whoever builds the context: the planner never builds a
    physics model itself)."""

    catalogue: Catalogue
    database: GraspDatabase
    collision_model: CollisionModel
    params: PlannerParams
    pick_screen: Callable[..., FallPrediction] | None = None

    @classmethod
    def create(cls, catalogue: Catalogue | None = None, params: PlannerParams | None = None,
               object_padding_m: float = 0.0, transit_clearance_m: float = DEFAULT_TRANSIT_CLEARANCE_M,
               ) -> PlannerContext:
        catalogue = catalogue if catalogue is not None else load_catalogue()
        model = CollisionModel(catalogue, object_padding_m=object_padding_m, transit_clearance_m=transit_clearance_m)
        return cls(catalogue, GraspDatabase.load(catalogue), model, params or PlannerParams())

    def with_margins(self, object_padding_m: float, transit_clearance_m: float | None = None) -> PlannerContext:
        """This context (same catalogue, database, params) with a collision model built with these
        margins (``transit_clearance_m`` None: the current one); itself when they are unchanged."""
        model = self.collision_model
        clearance = model.transit_clearance_m if transit_clearance_m is None else transit_clearance_m
        if (object_padding_m, clearance) == (model.object_padding_m, model.transit_clearance_m):
            return self
        return replace(self, collision_model=CollisionModel(self.catalogue, object_padding_m=object_padding_m,
                                                            transit_clearance_m=clearance))


def check_inputs(scene: Scene, method: str, start_q: np.ndarray, catalogue: Catalogue) -> np.ndarray:
    """The start joints as a (6,) array, or InvalidInput with the code of what is wrong."""
    if method not in METHODS:
        raise InvalidInput(ErrorCode.INVALID_REQUEST,
                           f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    start_q = np.asarray(start_q, dtype=float)
    if start_q.shape != (6,) or not np.all(np.isfinite(start_q)):
        raise InvalidInput(ErrorCode.INVALID_START_STATE,
                           f"start joints must be 6 finite numbers, got {start_q.reshape(-1).tolist()}")
    tol = FIRST_POINT_LIMIT_TOLERANCE_RAD  # a measured start may rest against a stop
    outside = np.flatnonzero((start_q < JOINT_LOWER - tol) | (start_q > JOINT_UPPER + tol))
    if outside.size:  # these spent every trial, then answered "pre-grasp out of reach"
        j = int(outside[0])
        raise InvalidInput(ErrorCode.INVALID_START_STATE,
                           f"start joints: {JOINT_NAMES[j]} = {start_q[j]:.4f} rad is outside its limits "
                           f"[{JOINT_LOWER[j]:.4f}, {JOINT_UPPER[j]:.4f}] rad")
    for obj in scene.objects:
        if obj.name not in catalogue:
            raise InvalidInput(ErrorCode.UNKNOWN_OBJECT,
                               f"unknown object {obj.name!r}; known objects: {', '.join(catalogue.names)}")
        if not np.all(np.isfinite(obj.pose)):
            raise InvalidInput(ErrorCode.INVALID_POSE, f"object {obj.name!r} has a non-finite pose")
    return start_q


def _sorted_for_object(candidates: list[GraspCandidate], name: str, use_obstruction: bool) -> list[GraspCandidate]:
    own = [c for c in candidates if c.object_name == name]
    key = (lambda c: c.score - c.obstruction) if use_obstruction else (lambda c: c.score)
    return sorted(own, key=key, reverse=True)


def plan_table(
    scene: Scene,
    method: str,
    start_q: np.ndarray,
    context: PlannerContext,
    excluded_grasps: set[tuple[str, int]] | frozenset = frozenset(),
    deadline: Deadline = NO_DEADLINE,
) -> TablePlan:
    """Plan the next grasp for ``scene`` with ``method`` ("od" or "gr") from joints ``start_q`` (rad).

    ``excluded_grasps`` holds (object name, grasp id) pairs not to try again (e.g. grasps that
    failed in execution); they still count in the obstruction analysis. ``deadline``
    (planning_deadline.py) is checked before each stage and between trials; the order search's
    budget is capped at the time left.

    Returns:
        TablePlan: code NONE with ``pick`` (grasp, "pregrasp" and "approach" timed at
        params.motion.speed_fraction), NO_OBJECTS, NO_FEASIBLE_GRASP with the reason, or
        DEADLINE_PASSED (the stage or the number of trials it stopped at).
    Raises:
        InvalidInput (a ValueError): unknown method (INVALID_REQUEST), an object missing from the
            catalogue (UNKNOWN_OBJECT), a non-finite pose (INVALID_POSE) or start (INVALID_START_STATE).
    """
    start_q = check_inputs(scene, method, start_q, context.catalogue)
    t_start = time.perf_counter()
    plan = TablePlan(method=method, success=False, reason="", names=scene.names)
    if not scene.objects:
        plan.code, plan.reason = ErrorCode.NO_OBJECTS, "no objects on the table"
        return plan
    if deadline.passed():
        return _deadline_passed(plan, "before planning", t_start)

    t0 = time.perf_counter()
    candidates = select_candidates(scene, context.catalogue, context.database)
    plan.timings_s["candidates"] = time.perf_counter() - t0
    plan.num_candidates = len(candidates)
    if deadline.passed():
        return _deadline_passed(plan, "after the candidates", t_start)

    if method == "od":
        t0 = time.perf_counter()
        report: ObstructionReport = analyse_obstruction(scene, context.catalogue, candidates)
        candidates = report.candidates
        # Support relations raise M[i][j] to 1 where j rests on or leans against i [ours].
        n = len(scene.objects)
        plan.support = support_matrix(scene, context.catalogue)
        matrix = report.matrix.copy()
        matrix[:, :n] = np.maximum(matrix[:, :n], plan.support)
        plan.matrix = matrix
        plan.timings_s["obstruction"] = time.perf_counter() - t0
        if deadline.passed():
            return _deadline_passed(plan, "after the obstruction analysis", t_start)
        t0 = time.perf_counter()
        order = plan_order(matrix, time_limit_s=deadline.cap_s(context.params.order_time_limit_s))
        plan.timings_s["order"] = time.perf_counter() - t0
        plan.order = [scene.names[i] for i in order.order]
        plan.order_cost, plan.order_optimal = float(order.cost), bool(order.optimal)
        attempts = [c for name in plan.order for c in _sorted_for_object(candidates, name, True)]
    else:
        attempts = sorted(candidates, key=lambda c: c.score, reverse=True)
    attempts = [c for c in attempts if (c.object_name, c.grasp_id) not in excluded_grasps]
    clear = closing_region_clear(attempts, scene, context.catalogue)
    attempts = CandidatesUntil((c for c, ok in zip(attempts, clear, strict=True) if ok), deadline)
    plan.candidates = candidates
    if deadline.passed():
        return _deadline_passed(plan, "before the configuration planning", t_start)

    t0 = time.perf_counter()
    context.collision_model.set_scene(scene)
    screen = _fall_screen(scene, method, context, plan)
    result = plan_configuration(attempts, start_q, context.collision_model, context.params.configuration, screen)
    plan.timings_s["configuration"] = time.perf_counter() - t0
    plan.trials = int(result.trials)
    plan.unreachable = int(result.unreachable)
    plan.attempts = list(result.attempts)
    plan.success = bool(result.success)
    if result.success:
        speed = context.params.motion.speed_fraction
        motions = {"pregrasp": Trajectory.from_path(result.path_to_pregrasp, speed),
                   "approach": Trajectory.from_path(result.approach_path, speed)}
        plan.pick = PickPlan(result.candidate, result.q_pregrasp, result.q_grasp, motions, plan.trials,
                             plan.unreachable, {"configuration": plan.timings_s["configuration"]})
        c = result.candidate
        plan.reason = f"grasp {c.object_name} (grasp {c.grasp_id}) after {result.trials} trials"
    elif attempts.stopped:
        plan.code = ErrorCode.DEADLINE_PASSED
        plan.reason = (f"deadline passed after {result.trials} trials, none feasible "
                       f"({len(attempts)} candidates)")
    elif plan.rejected:
        plan.code = ErrorCode.FALL_PREDICTED
        plan.reason = (f"no safe grasp among {len(attempts)} candidates: {len(plan.rejected)} feasible picks "
                       f"predicted to make objects fall ({'; '.join(r.describe() for r in plan.rejected[:4])})")
    else:
        plan.code = ErrorCode.NO_FEASIBLE_GRASP
        plan.reason = f"no feasible grasp among {len(attempts)} candidates: {result.reason}"
    if plan.rejected and result.success:
        plan.reason += f"; {len(plan.rejected)} picks rejected before it (predicted falls)"
    plan.timings_s["total"] = time.perf_counter() - t_start
    return plan


def _deadline_passed(plan: TablePlan, when: str, t_start: float) -> TablePlan:
    plan.code, plan.reason = ErrorCode.DEADLINE_PASSED, f"deadline passed {when}"
    plan.timings_s["total"] = time.perf_counter() - t_start
    return plan


def _fall_screen(scene: Scene, method: str, context: PlannerContext, plan: TablePlan):
    """configuration_planning's accept_fn for this call (None: no screening): None accepts a pick,
    (FALL_PREDICTED, reason, give up the object) rejects it. Rejections are appended to
    ``plan.rejected``, prediction time to ``plan.fall_prediction_s``."""
    if method != "od" or context.pick_screen is None or not context.params.predict_falls:
        return None

    def accept_fn(candidate: GraspCandidate, path_to_pregrasp: np.ndarray, approach_path: np.ndarray):
        t0 = time.perf_counter()
        prediction = context.pick_screen(scene, candidate, path_to_pregrasp, approach_path,
                                         context.collision_model, context.params.configuration, context.params.motion)
        plan.fall_prediction_s += time.perf_counter() - t0
        if not prediction.falls:
            return None
        rejection = PickRejection(candidate.object_name, candidate.grasp_id, prediction.outcome, prediction.fallen,
                                  dict(prediction.disturbed_by))
        plan.rejected.append(rejection)
        count = sum(r.object_name == candidate.object_name for r in plan.rejected)
        give_up = count >= context.params.max_fall_rejections_per_object
        return ErrorCode.FALL_PREDICTED, f"rejected: {rejection.describe()}", give_up

    return accept_fn
