"""Why an object was left on the table: the planning stages recomputed for it. [ours]

A diagnostic, not part of the planning call: from the scene, the start joints and the excluded
grasps of the loop's last (failed) planning call, ``diagnose_object`` recomputes with the public
stage functions how many of the object's grasps survive each step, in the planner's order:

    database      grasps of the object in the grasp database
    direction     candidates kept by the paper's filters (approach away from the base, not from
                  below, not from a tilted object's lower side)
    table         ... and clear of the table (tip and pre-grasp above it, no gripper box in it)
    pad_rule      ... whose pads close on the object alone (candidates.closing_region_clear)
    not_excluded  ... not failed in execution before (the loop's excluded grasps)
    ik_pregrasp   ... with an IK solution at the pre-grasp (the others are the IK-skipped)
    trials        ... of those, the first max_trials_per_object in the planner's order (OD:
                  S(P) - T(P), GR: S(P)): the motion-planning trials
and, beside the funnel (diagnostic counts over the ``not_excluded`` candidates, not filters of
the planner): ``free_at_grasp`` / ``free_at_pregrasp`` (the gripper boxes at the candidate's
opening + the planner's margin overlap no other object there) and ``ik_grasp`` (IK at the grasp).
Each trial is recomputed as configuration planning runs it (IK solutions, pre-grasp collision,
approach >= 70 %, lift >= 50 %, then a joint path, contact-only, in the trial's time) and
classified by the furthest step any of its IK solutions reached: ``trial_pregrasp_collision``,
``trial_approach``, ``trial_lift``, ``trial_path``, ``trial_feasible``. Beyond the trial budget
the remaining candidates with pre-grasp IK are checked the same way until one is feasible
(``feasible_beyond_budget``, 0 or 1).

The reason code (``LeftReason``) is the first stage that leaves nothing, else the furthest trial
step; ``feasible_on_recheck`` when the recomputation finds a feasible trial (RRTConnect seeds
differ from the planner's), ``trial_budget`` when only candidates beyond the budget are feasible.
``dense`` repeats the funnel on a grasp database sampled 8x denser (grasp_database.denser_params)
and says whether any of its grasps is feasible (``dense_reaches``): an object left with
``dense_reaches`` False has no grasp the arm reaches even on the dense grid (physics of the arm,
not the planner's sampling). Units: metres, radians, seconds.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from od_grasp_planner.candidates import CandidateParams, closing_region_clear, select_candidates
from od_grasp_planner.configuration_planning import ConfigurationParams
from od_grasp_planner.grasp_database import GraspDatabase, denser_params, gripper_boxes_batch
from od_grasp_planner.grasp_stability import gripper_overlaps_object
from od_grasp_planner.kinematics import forward_kinematics, inverse_kinematics
from od_grasp_planner.motion_planning import CheckBudget, plan_cartesian_line, plan_joint_path
from od_grasp_planner.obstruction_analysis import analyse_obstruction
from od_grasp_planner.pipeline import PlannerContext
from od_grasp_planner.plan_types import GraspCandidate
from od_grasp_planner.robot_description import MAX_OPENING_M
from od_grasp_planner.scene_files import Scene
from od_grasp_planner.transforms import invert_transform


class LeftReason(str, Enum):
    """Why an object was left (the value is what runs.jsonl records)."""

    NO_DATABASE_GRASPS = "no_database_grasps"
    DIRECTION = "direction_filters"
    TABLE = "table_clearance"
    PAD_RULE = "pad_rule"
    EXCLUDED = "failed_in_execution"
    NO_IK = "no_pregrasp_ik"
    PREGRASP_COLLISION = "pregrasp_in_collision"
    APPROACH = "approach_blocked"
    LIFT = "lift_infeasible"
    PATH = "no_path"
    BUDGET = "trial_budget"
    FEASIBLE = "feasible_on_recheck"
    LOOP_STOPPED = "loop_stopped"
    FALL_PREDICTED = "fall_predicted"  # the loop stopped: every feasible pick was predicted to topple another object


# Trial steps, furthest last.
_STEPS = ("no_ik", "pregrasp_collision", "approach", "lift", "path", "feasible")
_STEP_CODES = {"pregrasp_collision": LeftReason.PREGRASP_COLLISION, "approach": LeftReason.APPROACH,
               "lift": LeftReason.LIFT, "path": LeftReason.PATH}
FUNNEL = ("database", "direction", "table", "pad_rule", "not_excluded", "ik_pregrasp", "trials")


@dataclass
class ObjectDiagnosis:
    """The stages of one left object (see the module docstring); ``counts`` keyed as documented."""

    name: str
    code: LeftReason
    counts: dict[str, int] = field(default_factory=dict)
    dense: dict[str, int] = field(default_factory=dict)
    dense_reaches: bool | None = None

    def to_json(self) -> dict:
        return {"name": self.name, "code": self.code.value, "counts": dict(self.counts), "dense": dict(self.dense),
                "dense_reaches": self.dense_reaches}


_DENSE: dict[tuple, GraspDatabase] = {}


def dense_database(context: PlannerContext, cache_dir=None) -> GraspDatabase:
    """The context's grasp database sampled 8x denser (built once per process, cached on disk in
    ``cache_dir``, default grasp_database.default_cache_dir())."""
    key = (tuple(context.catalogue.names), context.database.params, str(cache_dir))
    if key not in _DENSE:
        _DENSE[key] = GraspDatabase.load(context.catalogue, denser_params(context.database.params), cache_dir)
    return _DENSE[key]


def _gripper_free(candidates: list[GraspCandidate], scene: Scene, context: PlannerContext, margin_m: float,
                  pregrasp: bool) -> np.ndarray:
    """(K,) bool: the gripper boxes at each candidate's grasp (or pre-grasp) overlap no other object."""
    free = np.ones(len(candidates), dtype=bool)
    if not candidates:
        return free
    tips = np.stack([c.world_from_pregrasp if pregrasp else c.world_from_grasp for c in candidates])
    opening = np.minimum(MAX_OPENING_M, np.array([c.opening_m for c in candidates]) + margin_m)
    name = candidates[0].object_name
    for obj in scene.objects:
        if obj.name == name:
            continue
        model = context.catalogue.get(obj.name)
        obstacle_from_tip = invert_transform(obj.world_from_object) @ tips
        rot, pos = obstacle_from_tip[:, :3, :3], obstacle_from_tip[:, :3, 3]
        for local_c, half in gripper_boxes_batch(opening):
            centres = np.einsum("kij,kj->ki", rot, local_c) + pos
            free &= ~gripper_overlaps_object(model.shape, np.asarray(model.half_extents), centres, rot, half)
    return free


def trial_step(candidate: GraspCandidate, start_q: np.ndarray, context: PlannerContext, seed: int = 0,
               plan_path: bool = True) -> str:
    """The furthest step (``_STEPS``) one motion-planning trial of ``candidate`` reaches, recomputed
    as configuration planning runs it (the collision model must hold the scene). Without
    ``plan_path`` a trial that passes the lift check stops there and reports "path"."""
    cfg: ConfigurationParams = context.params.configuration
    valid = context.collision_model.validity_fn(min(MAX_OPENING_M, candidate.opening_m + cfg.opening_margin_m))
    best = 0
    for q_pre in inverse_kinematics(candidate.world_from_pregrasp, q_ref=start_q):
        if not valid(q_pre):
            best = max(best, 1)
            continue
        approach = plan_cartesian_line(q_pre, candidate.world_from_pregrasp, candidate.world_from_grasp, valid,
                                       cfg.approach_step_m, resolution_rad=cfg.resolution_rad)
        if approach.fraction < cfg.approach_min_fraction:
            best = max(best, 2)
            continue
        start = forward_kinematics(approach.path[-1])
        end = start.copy()
        end[2, 3] += cfg.lift_check_m
        lift = plan_cartesian_line(approach.path[-1], start, end, lambda _q: True, cfg.approach_step_m,
                                   resolution_rad=cfg.resolution_rad)
        if cfg.lift_check_m > 0 and lift.fraction < cfg.lift_min_fraction:
            best = max(best, 3)
            continue
        if not plan_path:
            return "path"
        path = plan_joint_path(start_q, q_pre, valid, CheckBudget(cfg.planning_check_budget), seed, cfg.resolution_rad)
        if path.success:
            return "feasible"
        best = 4
    return _STEPS[best]


def _ordered(name: str, scene: Scene, context: PlannerContext, database: GraspDatabase, method: str,
             params: CandidateParams | None = None) -> list[GraspCandidate]:
    """The object's candidates in the planner's order (OD: S - T, GR: S)."""
    candidates = [c for c in select_candidates(scene, context.catalogue, database, params) if c.object_name == name]
    if method == "od" and candidates:
        candidates = analyse_obstruction(scene, context.catalogue, candidates).candidates
        return sorted(candidates, key=lambda c: c.score - c.obstruction, reverse=True)
    return sorted(candidates, key=lambda c: c.score, reverse=True)


MAX_PATH_CHECKS = 12


def _first_feasible(candidates: list[GraspCandidate], start_q: np.ndarray, context: PlannerContext) -> int:
    """1 when a candidate's trial is feasible (checked in order, stopping at the first), else 0;
    joint paths are planned for at most MAX_PATH_CHECKS candidates (each up to the trial's time)."""
    paths_left = MAX_PATH_CHECKS
    for k, candidate in enumerate(candidates):
        step = trial_step(candidate, start_q, context, seed=k, plan_path=paths_left > 0)
        if step == "feasible":
            return 1
        paths_left -= step == "path"
    return 0


def _with_ik(candidates: list[GraspCandidate], start_q: np.ndarray, pregrasp: bool = True) -> list[GraspCandidate]:
    return [c for c in candidates
            if len(inverse_kinematics(c.world_from_pregrasp if pregrasp else c.world_from_grasp, q_ref=start_q))]


def diagnose_object(name: str, scene: Scene, start_q: np.ndarray, context: PlannerContext, method: str = "od",
                    excluded: set[tuple[str, int]] | frozenset = frozenset(), dense: bool = True,
                    dense_db: GraspDatabase | None = None) -> ObjectDiagnosis:
    """The stage counts and reason code for object ``name`` of ``scene`` (module docstring).

    Args:
        name: a scene object.
        scene: the scene of the planning call that failed (world frame).
        start_q: (6,) the joints it planned from, radians.
        context: the planner context (its collision model's scene is replaced).
        method: "od" or "gr" (the order of the trials).
        excluded: (object, grasp id) pairs the loop excluded after failed executions.
        dense: also run the funnel on the 8x denser database.
        dense_db: that database (default: dense_database(context)).
    """
    start_q = np.asarray(start_q, dtype=float)
    cfg = context.params.configuration
    no_table = dataclasses.replace(CandidateParams(), table_top_z_m=-1e3, table_centre_xy_m=(1e3, 1e3))
    counts = {"database": len(context.database.for_object(name))}
    counts["direction"] = len(_ordered(name, scene, context, context.database, "gr", no_table))
    ordered = _ordered(name, scene, context, context.database, method)
    counts["table"] = len(ordered)
    ordered = [c for c, ok in zip(ordered, closing_region_clear(ordered, scene, context.catalogue), strict=True) if ok]
    counts["pad_rule"] = len(ordered)
    ordered = [c for c in ordered if (c.object_name, c.grasp_id) not in excluded]
    counts["not_excluded"] = len(ordered)
    counts["free_at_grasp"] = int(_gripper_free(ordered, scene, context, cfg.opening_margin_m, False).sum())
    counts["free_at_pregrasp"] = int(_gripper_free(ordered, scene, context, cfg.opening_margin_m, True).sum())
    counts["ik_grasp"] = len(_with_ik(ordered, start_q, pregrasp=False))
    reachable = _with_ik(ordered, start_q)
    counts["ik_pregrasp"] = len(reachable)
    budget = cfg.max_trials_per_object or len(reachable)
    trials, rest = reachable[:budget], reachable[budget:]
    counts["trials"] = len(trials)
    context.collision_model.set_scene(scene)
    steps = [trial_step(c, start_q, context, seed=cfg.seed + k) for k, c in enumerate(trials)]
    for step in _STEPS[1:]:
        counts[f"trial_{step}"] = steps.count(step)
    counts["feasible_beyond_budget"] = 0 if "feasible" in steps else _first_feasible(rest, start_q, context)
    diagnosis = ObjectDiagnosis(name, _code(counts, steps), counts)
    if dense:
        database = dense_db if dense_db is not None else dense_database(context)
        diagnosis.dense, diagnosis.dense_reaches = _dense_funnel(name, scene, start_q, context, method, database)
    return diagnosis


def _code(counts: dict[str, int], steps: list[str]) -> LeftReason:
    for key, code in (("database", LeftReason.NO_DATABASE_GRASPS), ("direction", LeftReason.DIRECTION),
                      ("table", LeftReason.TABLE), ("pad_rule", LeftReason.PAD_RULE),
                      ("not_excluded", LeftReason.EXCLUDED), ("ik_pregrasp", LeftReason.NO_IK)):
        if counts[key] == 0:
            return code
    if "feasible" in steps:
        return LeftReason.FEASIBLE
    if counts["feasible_beyond_budget"]:
        return LeftReason.BUDGET
    return _STEP_CODES[max(steps, key=_STEPS.index)]


def _dense_funnel(name: str, scene: Scene, start_q: np.ndarray, context: PlannerContext, method: str,
                  database: GraspDatabase) -> tuple[dict[str, int], bool]:
    ordered = _ordered(name, scene, context, database, method)
    counts = {"database": len(database.for_object(name)), "table": len(ordered)}
    ordered = [c for c, ok in zip(ordered, closing_region_clear(ordered, scene, context.catalogue), strict=True) if ok]
    counts["pad_rule"] = len(ordered)
    reachable = _with_ik(ordered, start_q)
    counts["ik_pregrasp"] = len(reachable)
    context.collision_model.set_scene(scene)
    reaches = bool(_first_feasible(reachable, start_q, context))
    return counts, reaches


def diagnose_left(scene: Scene, start_q: np.ndarray, context: PlannerContext, method: str = "od",
                  excluded: set[tuple[str, int]] | frozenset = frozenset(), dense: bool = True,
                  dense_db: GraspDatabase | None = None) -> list[ObjectDiagnosis]:
    """diagnose_object for every object of ``scene`` (the objects a failed planning call left)."""
    return [diagnose_object(o.name, scene, start_q, context, method, excluded, dense, dense_db)
            for o in scene.objects]
