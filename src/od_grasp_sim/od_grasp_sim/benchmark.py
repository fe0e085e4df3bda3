"""One benchmark run: a scene (random drop or published file) cleared headless by OD or GR.

The same code path as the executor node: ``od_grasp_planner.clear_table.clear_table`` over a
robot backend, here the in-process pybullet ``BulletBackend`` with ground-truth (or perceived)
observations. Random scenes are drawn from a generator seeded by (seed, N, scene index), so OD and
GR clear identical tables and a rerun reproduces every result.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from od_grasp_planner.clear_table import ClearTableParams, clear_table
from od_grasp_planner.failure_taxonomy import LeftReason, diagnose_left
from od_grasp_planner.fall_screening import FallScreen
from od_grasp_planner.in_process_planner import InProcessPlanner
from od_grasp_planner.object_catalogue import Catalogue
from od_grasp_planner.outcomes import ErrorCode
from od_grasp_planner.pipeline import PlannerContext
from od_grasp_planner.plan_types import TablePlan
from od_grasp_planner.robot_description import HOME_JOINTS
from od_grasp_planner.scene_files import Scene, format_scene, load_scene_file
from od_grasp_sim.bullet_world import BulletWorld
from od_grasp_sim.execution import BulletBackend
from od_grasp_sim.fall_predictor import BulletFallPredictor
from od_grasp_sim.scene_generation import DEFAULT_GENERATOR, drop_params_for, generate_scene
from od_grasp_sim.unknown_objects import GroundTruthJudge, UnknownTally

OBSERVE_MODES = ("ground_truth", "perception", "perception_two_views", "perception_on_doubt")
_SCREENS: dict[int, FallScreen] = {}  # one private prediction world per catalogue, per process


@dataclass(frozen=True)
class SceneSpec:
    """Where a run's table comes from: a published file, or a random drop (N objects, index) of a
    named generator (scene_generation.GENERATORS)."""

    objects: int
    index: int
    path: Path | None = None
    generator: str = DEFAULT_GENERATOR
    unknown_objects: int = 0  # test primitives outside the catalogue added to a random drop

    @property
    def key(self) -> str:
        if self.path:
            return str(self.path)
        kind = "random" if self.generator == DEFAULT_GENERATOR else f"random-{self.generator}"
        extra = f"-u{self.unknown_objects}" if self.unknown_objects else ""
        return f"{kind}-{self.objects}{extra}-{self.index}"


def scene_rng(seed: int, n_objects: int, index: int) -> np.random.Generator:
    """The generator for one random scene: independent of run order and of the method."""
    return np.random.default_rng([seed, n_objects, index])


def prepare_world(spec: SceneSpec, catalogue: Catalogue, seed: int) -> tuple[BulletWorld, Scene]:
    """A world with the robot at home and the scene's objects settled; returns it and the poses."""
    world = BulletWorld(catalogue, seed=seed)
    world.set_joint_positions(HOME_JOINTS)
    if spec.path is not None:
        world.load_scene(load_scene_file(spec.path, catalogue))
        world.settle(max_s=2.0)
        scene = world.object_poses()
    else:
        scene = generate_scene(world, spec.objects, scene_rng(seed, spec.objects, spec.index),
                               drop_params_for(spec.generator), unknown_objects=spec.unknown_objects)
    return world, scene


def make_observer(world: BulletWorld, mode: str, seed: int, fit_primitives: bool = False):
    """observe() -> Scene from ground truth, or from the simulated depth camera + perception
    (``fit_primitives``: unknown clusters fitted as objects, for tables with objects outside the
    catalogue; off by default, as in config/perception.yaml). ``perception_on_doubt``: the second
    camera fused when the first view leaves a doubt (od_perception.second_view), and the observer
    has ``look_again()``, the fused look the loop asks for before it stops with objects left."""
    if mode == "ground_truth":
        return world.object_poses
    if mode not in OBSERVE_MODES[1:]:
        raise ValueError(f"unknown observation mode {mode!r}; expected one of {OBSERVE_MODES}")
    from od_grasp_sim.perception_eval_cli import second_view
    from od_grasp_sim.sim_config import load_sim_config
    from od_perception.perception_params import PerceptionParams
    from od_perception.second_view import perceive_views

    params = PerceptionParams(unknown_fit_primitives=fit_primitives)
    config = load_sim_config()
    camera = config.make_camera()  # config/sim.yaml's camera (Kinect v1 model by default)
    # perception_two_views / _on_doubt: sim.yaml's second_camera too, fused with the first (issue 18)
    second = config.make_second_camera() if mode != "perception" else None
    policy = {"perception": "off", "perception_two_views": "always"}.get(mode, "on_doubt")
    robot_ids = (world.robot.body_id,) if world.robot is not None else ()

    def perceive(objects_left: bool = False) -> Scene:
        frame = camera.capture(world.client, exclude_body_ids=robot_ids)
        views = [second_view(second, second.capture(world.client, robot_ids))] if second is not None else ()
        return perceive_views(frame.points_world, world.catalogue, params, seed, None, views, policy,
                              objects_left=objects_left)[0].to_scene()

    def observe() -> Scene:
        return perceive()

    if mode == "perception_on_doubt":
        def look_again() -> Scene:
            scene = perceive(objects_left=True)
            observe.looks.append(len(scene.objects))  # objects seen by each look, for the record
            return scene

        observe.look_again, observe.looks = look_again, []
    return observe


class PlanRecorder(InProcessPlanner):
    """The in-process planner, keeping the last planning call's inputs and plan: what the loop saw
    when it gave up (the failure taxonomy recomputes the stages from them)."""

    def __init__(self, context: PlannerContext) -> None:
        super().__init__(context)
        self.scene: Scene | None = None
        self.start_q: np.ndarray | None = None
        self.excluded: set[tuple[str, int]] = set()
        self.plan: TablePlan | None = None
        self.success: bool | None = None  # of the last planning call

    def _record(self, plan: TablePlan, scene: Scene, start_q: np.ndarray, excluded_grasps) -> TablePlan:
        self.scene, self.start_q, self.excluded = scene, np.array(start_q, dtype=float), set(excluded_grasps)
        self.plan, self.success = plan, bool(plan.success)
        return plan

    def plan_table(self, scene: Scene, method: str, start_q: np.ndarray, excluded_grasps=frozenset()) -> TablePlan:
        return self._record(super().plan_table(scene, method, start_q, excluded_grasps), scene, start_q,
                            excluded_grasps)

    def plan_sequence(self, scene: Scene, method: str, start_q: np.ndarray, excluded_grasps=frozenset()) -> TablePlan:
        return self._record(super().plan_sequence(scene, method, start_q, excluded_grasps), scene, start_q,
                            excluded_grasps)

    def diagnose(self, context: PlannerContext, method: str, left: list[str]) -> list[dict]:
        """The failure taxonomy of the objects ``left`` (failure_taxonomy.diagnose_left on the last
        planning call), or LOOP_STOPPED when that call succeeded (cycle limit, robot fault);
        FALL_PREDICTED (the funnel kept) when the fall screen refused every feasible pick."""
        if not left:
            return []
        if self.scene is None or self.success is not False:
            return [{"name": n, "code": LeftReason.LOOP_STOPPED.value, "counts": {}, "dense": {},
                     "dense_reaches": None} for n in left]
        diagnoses = [d.to_json() for d in diagnose_left(self.scene, self.start_q, context, method, self.excluded)]
        if self.plan is not None and self.plan.code == ErrorCode.FALL_PREDICTED:  # risk-aware abort (fall screen)
            for d in diagnoses:
                d["code"] = LeftReason.FALL_PREDICTED.value
        return diagnoses

    def left_record(self) -> dict:
        """The last planning call's scene, start joints (rad) and excluded grasps, for runs.jsonl."""
        if self.scene is None:
            return {}
        return {"scene": format_scene(self.scene), "start_joints": [float(v) for v in self.start_q],
                "excluded": sorted([name, int(k)] for name, k in self.excluded),
                "plan_success": bool(self.success), "plan_reason": self.plan.reason if self.plan else ""}


def run_scene(
    spec: SceneSpec,
    method: str,
    context: PlannerContext,
    seed: int = 0,
    observe_mode: str = "ground_truth",
    params: ClearTableParams | None = None,
    object_padding_m: float = 0.0,
    fall_prediction: bool = True,
) -> dict:
    """Clear one table; returns the per-scene record of results.json. ``object_padding_m``: the
    collision model's margin around scene objects (see CollisionModel). ``fall_prediction``: OD's
    picks are screened by a BulletFallPredictor (its own pybullet world; GR never is)."""
    t0 = time.perf_counter()
    screen = fall_screen(context.catalogue) if fall_prediction else None
    recorder = PlanRecorder(replace(context.with_margins(object_padding_m), pick_screen=screen))
    screened = (screen.predictions, screen.time_s, screen.predict_s) if screen else (0, 0.0, 0.0)
    world, scene = prepare_world(spec, context.catalogue, seed)
    try:
        backend = BulletBackend(world)
        fit = spec.unknown_objects > 0  # tables with objects outside the catalogue: fit unknown clusters
        observe = make_observer(world, observe_mode, seed, fit_primitives=fit)
        observer = UnknownTally(observe, scene)
        # Fallen objects are judged on ground truth in either mode (a physical outcome).
        result = clear_table(observer, backend, recorder, method, params,
                             judge=GroundTruthJudge(world.object_poses, observer),
                             look_again=getattr(observe, "look_again", None))
        unknown = observer.record(world.object_poses(), result.fallen)
    finally:
        world.close()
    t_left = time.perf_counter()
    left = recorder.diagnose(recorder.context, method, list(result.aborted))
    t = result.planning_timings_s
    rejected = [r.describe() for plan in result.plans for r in plan.rejected]
    last = result.plans[-1] if result.plans else None
    return {
        "scene": spec.key,
        "method": method,
        "objects": spec.objects,
        "observe": observe_mode,
        "total_objects": len(scene.objects),
        "picked": len(result.picked),
        "fallen": len(result.fallen),
        "aborted": len(result.aborted),
        "failed_grasps": result.failed_grasps,
        "trials": result.trials,
        "unreachable": result.unreachable,
        "cleared": bool(result.success),
        "looked_again": list(getattr(observe, "looks", [])),
        "timings_s": {k: float(t.get(k, 0.0)) for k in ("candidates", "obstruction", "order", "configuration")},
        "execution_s": float(result.execution_time_s),
        "wall_s": t_left - t0,
        "picked_names": list(result.picked),
        "fallen_names": list(result.fallen),
        "aborted_names": list(result.aborted),
        "message": result.message,
        "fall_prediction": bool(fall_prediction and method == "od"),
        "predictions": (screen.predictions - screened[0]) if screen else 0,
        "prediction_s": (screen.time_s - screened[1]) if screen else 0.0,
        "predictor_s": (screen.predict_s - screened[2]) if screen else 0.0,
        "rejected_picks": rejected,
        "fall_aborted": bool(last is not None and not last.success and last.rejected),
        "initial_scene": format_scene(scene),
        "generator": spec.generator if spec.path is None else "",
        "left_state": recorder.left_record() if result.aborted else {},
        "left": left,
        "taxonomy_s": time.perf_counter() - t_left,
        "unknown": unknown,
    }


def fall_screen(catalogue: Catalogue) -> FallScreen:
    """This process's fall screen (a BulletFallPredictor on its own client), built once."""
    if id(catalogue) not in _SCREENS:
        _SCREENS[id(catalogue)] = FallScreen(BulletFallPredictor(catalogue))
    return _SCREENS[id(catalogue)]
