"""The fall screen's wrong predictions, measured against execution in a copy of the robot's world.

The clear-table loop runs with the screen on (OD, as ``od-bench`` does). Every pick the screen
rejects (a predicted fall) is executed in a private copy of the robot's world at that moment (a
new BulletWorld, its own pybullet client: the same objects, poses and velocities, the same joints
and fingers; the robot world's 1/240 s and 100 solver iterations; the loop's own pick stages,
clear_table._Run.pick, with an unscreened planner on its own collision model), and the same copy
is also left alone for as long as that pick took (the idle copy). A rejection is then:

    true         something falls when the pick is executed and not when the table is left alone
    falls_anyway what the pick topples also falls with nobody touching the table (a pile that
                 was still moving: no choice of pick prevents that fall)
    false        nothing falls when the pick is executed (a false positive)

Every pick the screen let through and that made something fall (a false negative: the executed
picks were all predicted safe) is traced to the motion that first moved the victim by more than
``DISTURBANCE_M``: the loop's stages as its feedback announces them (open, pregrasp, approach,
close, lift, verify, carry = raise + carry, release, home), from ground-truth poses taken at
each announcement; the robot's world is also left alone for ``IDLE_HORIZON_S`` at the start of
every cycle, in place (``p.saveState`` before, ``p.restoreState`` after: the same bodies and the
same contact points, so the loop goes on exactly as without it), and a victim that falls there
too ``falls_anyway``. A copy built from poses is not enough for that: a pile can stand on the
contact state Bullet carries from step to step and fall when rebuilt from its poses alone
(README, Method notes: the random drops).

    python -m od_grasp_sim.fall_prediction_audit --objects 5 6 --scenes 20 --seed 0 --json audit.json

Units: metres, seconds. It lives in od_grasp_sim because it needs the robot's world.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p

from od_grasp_planner.clear_table import ClearTableParams, _Run, clear_table
from od_grasp_planner.collision_model import CollisionModel
from od_grasp_planner.fall_screening import FallScreen
from od_grasp_planner.in_process_planner import InProcessPlanner
from od_grasp_planner.pipeline import PlannerContext
from od_grasp_planner.plan_types import PickPlan, TablePlan
from od_grasp_planner.scene_files import Scene, SceneObject
from od_grasp_planner.table_changes import fallen_objects
from od_grasp_planner.trajectory import Trajectory
from od_grasp_sim.benchmark import SceneSpec, make_observer, prepare_world
from od_grasp_sim.bullet_world import BulletWorld
from od_grasp_sim.execution import BulletBackend
from od_grasp_sim.fall_predictor import BulletFallPredictor, FallPredictorParams

DISTURBANCE_M = 0.005  # a victim "moved" once it is this far from where the cycle found it
IDLE_HORIZON_S = 10.0  # each cycle's table left alone this long (a pick takes 5-9 s of simulated time)


@dataclass(frozen=True)
class WorldState:
    """What a copy of a BulletWorld needs: joints (rad), finger travel (m), and per object its
    pose and linear / angular velocity (m/s, rad/s). Nothing may be held (planning time)."""

    joints: np.ndarray
    fingers: np.ndarray
    objects: tuple[tuple[str, np.ndarray, np.ndarray, np.ndarray], ...]
    time_step_s: float
    solver_iterations: int = 100


def capture(world: BulletWorld) -> WorldState:
    objects = []
    for name in world.object_names:
        v, w = p.getBaseVelocity(world.object_body(name), physicsClientId=world.client)
        objects.append((name, world.object_pose(name), np.array(v), np.array(w)))
    return WorldState(world.joint_positions(), world.robot.finger_positions(), tuple(objects), world.time_step)


def copy_world(state: WorldState, catalogue) -> BulletWorld:
    """A new BulletWorld (its own client) in ``state``."""
    world = BulletWorld(catalogue, time_step=state.time_step_s, solver_iterations=state.solver_iterations)
    world.set_joint_positions(state.joints)
    world.robot.reset_fingers(float(state.fingers[0]), float(state.fingers[1]))
    world.load_scene(Scene([SceneObject(name, pose) for name, pose, _v, _w in state.objects]))
    for name, _pose, v, w in state.objects:
        p.resetBaseVelocity(world.object_body(name), v.tolist(), w.tolist(), physicsClientId=world.client)
    return world


class StageTracker:
    """The loop's feedback: ground-truth poses at every stage announcement, per cycle, so that a
    fall found after the cycle can be traced to the motion that first moved its victim."""

    def __init__(self, world: BulletWorld, idle_horizon_s: float = 0.0):
        self.world, self.idle_horizon_s = world, idle_horizon_s
        self.marks: dict[int, list[tuple[str, Scene]]] = {}
        self.started: set[int] = set()  # cycles whose first "plan" announcement was seen
        self.idle: dict[int, list[str]] = {}  # per cycle: what falls with the table left alone from its start
        self.targets: dict[int, str] = {}

    def __call__(self, stage, name, picked, cycle, message, code) -> None:
        if stage == "plan" and cycle not in self.started:
            self.started.add(cycle)
            if self.idle_horizon_s > 0:
                self.idle[cycle] = idle_in_place(self.world, self.idle_horizon_s)
        if name and stage != "home":
            self.targets.setdefault(cycle, name)
        marks = self.marks.setdefault(cycle, [])
        if stage == "pregrasp" and marks and marks[-1][0] == "plan":
            stage = "open"  # the first "pregrasp" announcement comes before the hand opens
        marks.append((stage, self.world.object_poses()))

    def first_motion(self, cycle: int, victim: str, end: Scene) -> str:
        """The stage during which ``victim`` first moved more than DISTURBANCE_M in ``cycle``
        (``end``: the table after the cycle)."""
        marks = self.marks.get(cycle, [])
        if not marks or victim not in marks[0][1].names:
            return "unknown"
        start = marks[0][1].get(victim).pose[:3]
        for (stage, _), (_, later) in zip(marks, [*marks[1:], ("end", end)], strict=True):
            if victim not in later.names or np.linalg.norm(later.get(victim).pose[:3] - start) > DISTURBANCE_M:
                return stage
        return "after the cycle"


def idle_fallen(state: WorldState, catalogue, duration_s: float, before: Scene, exclude: str) -> list[str]:
    """Objects that fall in a copy of ``state`` left alone for ``duration_s`` (arm held)."""
    world = copy_world(state, catalogue)
    try:
        world.step(int(round(duration_s / world.time_step)))
        return fallen_objects(before, world.object_poses(), exclude=exclude)
    finally:
        world.close()


def idle_in_place(world: BulletWorld, duration_s: float, exclude: str = "") -> list[str]:
    """Objects that fall when ``world`` is left alone for ``duration_s`` (arm held), judged from its
    poses now; the world is then put back exactly as it was (saveState / restoreState in its own
    client, contacts included; its clock too). Nothing may be held (no grasp constraint)."""
    before, t0 = world.object_poses(), world.sim_time_s
    state = p.saveState(physicsClientId=world.client)
    try:
        world.step(int(round(duration_s / world.time_step)))
        return fallen_objects(before, world.object_poses(), exclude=exclude)
    finally:
        p.restoreState(stateId=state, physicsClientId=world.client)
        p.removeState(state, physicsClientId=world.client)
        world.sim_time_s = t0


def execute_in_copy(state: WorldState, context: PlannerContext, scene: Scene, plan: TablePlan,
                    loop: ClearTableParams) -> dict:
    """Execute ``plan``'s pick (the loop's stages, then home after a failed one) in a copy of
    ``state``; the fallen rule against ``scene`` (the table the pick was planned on), and the
    same for the copy left idle as long."""
    world = copy_world(state, context.catalogue)
    try:
        before, t0 = world.object_poses(), world.sim_time_s
        tracker = StageTracker(world)
        run = _Run(world.object_poses, BulletBackend(world), InProcessPlanner(context), "od", loop, tracker, None)
        tracker("plan", "", 0, 0, "", 0)
        outcome = run.pick(before, plan)
        if not outcome.success:
            run.go_home(plan.candidate.object_name, before)
        after = world.object_poses()
        name = plan.candidate.object_name
        fallen = fallen_objects(scene, after, exclude=name)
        duration = world.sim_time_s - t0
        motions = {v: tracker.first_motion(0, v, after) for v in fallen}
    finally:
        world.close()
    idle = idle_fallen(state, context.catalogue, duration, scene, name) if fallen else []
    return {"delivered": outcome.success, "fallen": fallen, "fallen_idle": idle, "duration_s": duration,
            "first_motion": motions}


class AuditScreen:
    """A FallScreen whose rejections are each executed in a copy of the robot's world."""

    def __init__(self, screen: FallScreen, world: BulletWorld, context: PlannerContext, loop: ClearTableParams,
                 others: dict[str, FallScreen] | None = None):
        self.screen, self.world, self.loop, self.others = screen, world, loop, others or {}
        # The copy plans its lift, carry and home on a collision model of its own: the screened
        # planning call's model must keep its scene.
        self.context = dataclasses.replace(context, pick_screen=None, collision_model=CollisionModel(
            context.catalogue, object_padding_m=context.collision_model.object_padding_m,
            transit_clearance_m=context.collision_model.transit_clearance_m))
        self.rejections: list[dict] = []

    def __call__(self, scene, candidate, path_to_pregrasp, approach_path, model, configuration, motion):
        prediction = self.screen(scene, candidate, path_to_pregrasp, approach_path, model, configuration, motion)
        if prediction.falls:
            speed = motion.speed_fraction
            motions = {"pregrasp": Trajectory.from_path(path_to_pregrasp, speed),
                       "approach": Trajectory.from_path(approach_path, speed)}
            plan = TablePlan("od", True, "audit", scene.names,
                             pick=PickPlan(candidate, path_to_pregrasp[-1], approach_path[-1], motions))
            executed = execute_in_copy(capture(self.world), self.context, scene, plan, self.loop)
            others = {label: list(other(scene, candidate, path_to_pregrasp, approach_path, self.context.collision_model,
                                        configuration, motion).fallen) for label, other in self.others.items()}
            self.rejections.append({"target": candidate.object_name, "grasp": candidate.grasp_id,
                                    "predicted": list(prediction.fallen), "other_settings": others,
                                    "predicted_stage": {n: k.name.lower() for n, k in prediction.disturbed_by.items()},
                                    **executed, "verdict": _verdict(executed)})
        return prediction


def _verdict(executed: dict) -> str:
    caused = [n for n in executed["fallen"] if n not in executed["fallen_idle"]]
    if caused:
        return "true"
    return "falls_anyway" if executed["fallen"] else "false"


def audit_scene(spec: SceneSpec, context: PlannerContext, screen: FallScreen, seed: int, observe: str,
                others: dict[str, FallScreen] | None = None) -> dict:
    """Clear one table with the screen on, auditing every rejection and every fall (``others``:
    more predictor settings asked about each rejected pick, by label)."""
    loop = ClearTableParams()
    world, _scene = prepare_world(spec, context.catalogue, seed)
    try:
        audit = AuditScreen(screen, world, context, loop, others)
        tracker = StageTracker(world, IDLE_HORIZON_S)
        cycle_fallen: list[tuple[int, list[str], Scene, str]] = []
        judged = {"scene": world.object_poses()}

        def judge() -> Scene:  # the loop's fallen rule, per cycle, with the tracker's cycle
            now = world.object_poses()
            cycle = max(tracker.marks) if tracker.marks else 0
            target = tracker.targets.get(cycle, "")
            counted = {v for _c, victims, _s, _t in cycle_fallen for v in victims}  # the loop counts a fall once
            new = [v for v in fallen_objects(judged["scene"], now, exclude=target) if v not in counted]
            released = any(stage == "release" for stage, _ in tracker.marks.get(cycle, []))
            if (target and not released and target not in counted and target in judged["scene"].names
                    and target not in now.names):
                new.append(target)  # not delivered, yet gone from the table: it fell off
            if new and cycle:
                cycle_fallen.append((cycle, new, now, target))
            judged["scene"] = now
            return now

        planner = InProcessPlanner(dataclasses.replace(context, pick_screen=audit))
        result = clear_table(make_observer(world, observe, seed), BulletBackend(world), planner, "od",
                             feedback=tracker, judge=judge)
        negatives = []
        for cycle, victims, end, target in cycle_fallen:
            idle = tracker.idle.get(cycle, [])
            negatives += [{"cycle": cycle, "target": target, "victim": v, "first_motion":
                           tracker.first_motion(cycle, v, end), "falls_anyway": v in idle} for v in victims]
    finally:
        world.close()
    return {"scene": spec.key, "picked": len(result.picked), "fallen": list(result.fallen),
            "aborted": list(result.aborted), "rejections": audit.rejections, "fell_unpredicted": negatives}


def summary(scenes: list[dict]) -> dict:
    rejections = [r for s in scenes for r in s["rejections"]]
    negatives = [n for s in scenes for n in s["fell_unpredicted"]]
    return {"scenes": len(scenes), "picked": sum(s["picked"] for s in scenes),
            "fallen": sum(len(s["fallen"]) for s in scenes), "left": sum(len(s["aborted"]) for s in scenes),
            "rejections": dict(Counter(r["verdict"] for r in rejections)),
            "rejections_total": len(rejections),
            "true_rejection_motions": dict(Counter(m for r in rejections if r["verdict"] == "true"
                                                   for v, m in r["first_motion"].items()
                                                   if v not in r["fallen_idle"])),
            "fell_unpredicted": len(negatives),
            "fell_unpredicted_anyway": sum(n["falls_anyway"] for n in negatives),
            "fell_unpredicted_motions": dict(Counter(n["first_motion"] for n in negatives if not n["falls_anyway"]))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="fall_prediction_audit", description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", type=int, nargs="+", default=[5, 6])
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--indices", type=int, nargs="+", help="random scene numbers (instead of 1..--scenes)")
    ap.add_argument("--scene-dir", type=Path)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--observe", choices=("ground_truth", "perception"), default="ground_truth")
    ap.add_argument("--json", type=Path, help="write every scene's record and the summary here")
    ap.add_argument("--also", nargs="+", default=[], metavar="DT:ITERATIONS",
                    help="predict each rejected pick again with these step / solver settings, e.g. 0.0041667:100")
    args = ap.parse_args(argv)
    context = PlannerContext.create()
    screen = FallScreen(BulletFallPredictor(context.catalogue))
    others = {}
    for spec_text in args.also:
        dt, iterations = spec_text.split(":")
        params = dataclasses.replace(FallPredictorParams(), time_step_s=float(dt), solver_iterations=int(iterations))
        others[f"dt {float(dt):g} s, {int(iterations)} it"] = FallScreen(BulletFallPredictor(context.catalogue, params))
    if args.scene_dir is not None:
        files = sorted(args.scene_dir.glob("*.txt"), key=lambda f: int(f.stem) if f.stem.isdigit() else 0)
        specs = [SceneSpec(0, i + 1, f.resolve()) for i, f in enumerate(files[: args.scenes])]
    else:
        specs = [SceneSpec(n, i) for n in args.objects for i in (args.indices or range(1, args.scenes + 1))]
    scenes = []
    for spec in specs:
        record = audit_scene(spec, context, screen, args.seed, args.observe, others)
        scenes.append(record)
        print(f"{spec.key}: picked {record['picked']}, fallen {record['fallen']}, rejections "
              f"{[(r['target'], r['verdict'], r['other_settings']) for r in record['rejections']]}, unpredicted falls "
              f"{[(n['victim'], n['first_motion'], n['falls_anyway']) for n in record['fell_unpredicted']]}",
              file=sys.stderr, flush=True)
    result = {"scenes": scenes, "summary": summary(scenes)}
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=1))
    print(json.dumps(result["summary"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
