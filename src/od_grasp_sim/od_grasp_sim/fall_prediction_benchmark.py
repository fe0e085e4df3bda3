"""Fall prediction against full-fidelity execution: speed and wrong predictions, per setting.

The clear-table loop runs with the prediction off (every pick is executed in the robot's world,
BulletBackend at 1/240 s and 100 solver iterations); before each pick is executed, every
predictor setting asked for predicts that same pick from the same observation (its own private
world). The pick's real outcome is the authors' fallen rule between the observation before the
cycle and the one after it (ground truth), the target excluded. Printed per setting: ms per
prediction (median, p90), and the confusion of predicted and real falls over all picks.

    python -m od_grasp_sim.fall_prediction_benchmark --objects 5 6 --scenes 10 --seed 0
    python -m od_grasp_sim.fall_prediction_benchmark --scene-dir ../shared/scenes/zhao2021/4 --scenes 20 \\
        --settle 0.25 0.5 1.0

It lives in od_grasp_sim because it needs the robot's world and the predictor (the planner
imports neither).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from od_grasp_planner.clear_table import clear_table
from od_grasp_planner.fall_screening import FallScreen
from od_grasp_planner.in_process_planner import InProcessPlanner
from od_grasp_planner.pipeline import PlannerContext
from od_grasp_planner.scene_files import Scene
from od_grasp_planner.table_changes import fallen_objects
from od_grasp_sim.benchmark import SceneSpec, make_observer, prepare_world
from od_grasp_sim.execution import BackendConfig, BulletBackend
from od_grasp_sim.fall_predictor import BulletFallPredictor, FallPredictorParams


class _CpuTimed:
    """A FallPredictor proxy adding the CPU seconds of each prediction (time.process_time: on a
    shared machine wall time also counts the other processes' turns)."""

    def __init__(self, predictor):
        self.predictor, self.last_cpu_s = predictor, 0.0

    def predict(self, scene, target_name, motions):
        t0 = time.process_time()
        result = self.predictor.predict(scene, target_name, motions)
        self.last_cpu_s = time.process_time() - t0
        return result


class _Recorder(InProcessPlanner):
    """The loop's planner, planning without the screen, then asking every screen about the
    planned pick; the real outcome of pick k is filled in when plan k + 1 (or the end) sees the
    table again."""

    def __init__(self, context: PlannerContext, screens: dict[str, FallScreen], judge):
        super().__init__(dataclasses.replace(context, pick_screen=None))
        self.screens, self.judge = screens, judge
        self.picks: list[dict] = []
        self._open: tuple[Scene, str] | None = None

    def plan_table(self, scene, method, start_q, excluded_grasps=frozenset()):
        self.close_pick()
        plan = super().plan_table(scene, method, start_q, excluded_grasps)
        if not plan.success:
            return plan
        c, context = plan.candidate, self.context
        record = {"target": c.object_name, "grasp": c.grasp_id, "predicted": {}}
        for label, screen in self.screens.items():
            before, cpu0 = screen.time_s, time.process_time()
            p = screen(scene, c, plan.pick.motions["pregrasp"].positions, plan.pick.motions["approach"].positions,
                       context.collision_model, context.params.configuration, context.params.motion)
            record["predicted"][label] = {"fallen": list(p.fallen), "outcome": p.outcome.name,
                                          "ms": 1000 * (screen.time_s - before), "predict_ms": 1000 * p.time_s,
                                          "cpu_ms": 1000 * (time.process_time() - cpu0),
                                          "predict_cpu_ms": 1000 * screen.predictor.last_cpu_s,
                                          "sim_s": p.sim_time_s,
                                          "disturbed_by": {n: k.name for n, k in p.disturbed_by.items()}}
        self.picks.append(record)
        self._open = (self.judge(), c.object_name)
        return plan

    def close_pick(self) -> None:
        if self._open is None:
            return
        before, target = self._open
        after = self.judge()
        self.picks[-1]["fallen"] = fallen_objects(before, after, exclude=target)
        self._open = None


def _settings(args: argparse.Namespace) -> dict[str, FallPredictorParams]:
    base = FallPredictorParams()
    if args.full_fidelity:
        base = dataclasses.replace(base, backend=BackendConfig())
    out = {}
    for settle in args.settle:
        for dt in args.time_step:
            for it in args.iterations:
                label = f"settle {settle:g} s, dt 1/{round(1 / dt)}, {it} it"
                out[label] = dataclasses.replace(base, settle_s=settle, time_step_s=dt, solver_iterations=it)
    return out


def run(args: argparse.Namespace) -> dict:
    context = PlannerContext.create()
    screens = {label: FallScreen(_CpuTimed(BulletFallPredictor(context.catalogue, params)))
               for label, params in _settings(args).items()}
    if args.scene_dir is not None:
        files = sorted(args.scene_dir.glob("*.txt"), key=lambda f: int(f.stem) if f.stem.isdigit() else 0)
        specs = [SceneSpec(0, i + 1, f.resolve()) for i, f in enumerate(files[: args.scenes])]
    else:
        indices = args.indices or range(1, args.scenes + 1)
        specs = [SceneSpec(n, i) for n in args.objects for i in indices]
    picks, runs = [], []
    for spec in specs:
        world, _scene = prepare_world(spec, context.catalogue, args.seed)
        try:
            recorder = _Recorder(context, screens, world.object_poses)
            t0 = time.perf_counter()
            result = clear_table(make_observer(world, args.observe, args.seed), BulletBackend(world), recorder, "od",
                                 judge=world.object_poses)
            recorder.close_pick()
            runs.append({"scene": spec.key, "objects": spec.objects, "picked": len(result.picked),
                         "fallen": list(result.fallen), "aborted": len(result.aborted), "trials": result.trials,
                         "wall_s": time.perf_counter() - t0})
        finally:
            world.close()
        for pick in recorder.picks:
            pick["scene"] = spec.key
        picks += recorder.picks
        print(f"{spec.key}: {len(recorder.picks)} picks, fallen {[p['fallen'] for p in recorder.picks if p['fallen']]}",
              file=sys.stderr, flush=True)
    return {"runs": runs, "picks": picks, "summary": {label: _summary(picks, label) for label in screens}}


def _summary(picks: list[dict], label: str) -> dict:
    ms = [p["predicted"][label]["ms"] for p in picks]
    physics = [p["predicted"][label]["predict_ms"] for p in picks]
    cpu = [p["predicted"][label]["predict_cpu_ms"] for p in picks]
    real = [bool(p["fallen"]) for p in picks]
    said = [bool(p["predicted"][label]["fallen"]) for p in picks]
    pairs = list(zip(said, real, strict=True))
    return {
        "picks": len(picks),
        "ms_median": statistics.median(ms) if ms else 0.0,
        "ms_p90": float(np.percentile(ms, 90)) if ms else 0.0,
        "predictor_ms_median": statistics.median(physics) if ms else 0.0,
        "predictor_ms_p90": float(np.percentile(physics, 90)) if ms else 0.0,
        "predictor_cpu_ms_median": statistics.median(cpu) if ms else 0.0,
        "predictor_cpu_ms_p90": float(np.percentile(cpu, 90)) if ms else 0.0,
        "fell_predicted": sum(s and r for s, r in pairs),
        "fell_missed": sum(r and not s for s, r in pairs),
        "false_alarm": sum(s and not r for s, r in pairs),
        "safe_agreed": sum(not s and not r for s, r in pairs),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="fall_prediction_benchmark", description=__doc__.split("\n\n")[0])
    p.add_argument("--objects", type=int, nargs="+", default=[5, 6])
    p.add_argument("--scenes", type=int, default=10)
    p.add_argument("--indices", type=int, nargs="+", help="random scene numbers (instead of 1..--scenes)")
    p.add_argument("--scene-dir", type=Path)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--observe", choices=("ground_truth", "perception"), default="ground_truth")
    p.add_argument("--settle", type=float, nargs="+", default=[FallPredictorParams().settle_s],
                   help="settle after the pick, at most, s (one predictor per value)")
    p.add_argument("--time-step", type=float, nargs="+", default=[FallPredictorParams().time_step_s])
    p.add_argument("--iterations", type=int, nargs="+", default=[FallPredictorParams().solver_iterations])
    p.add_argument("--full-fidelity", action="store_true", help="the robot world's gripper settings")
    p.add_argument("--json", type=Path, help="write every pick's record here")
    args = p.parse_args(argv)
    result = run(args)
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=1))
    for label, s in result["summary"].items():
        print(f"{label}: {s['picks']} picks; with stage planning {s['ms_median']:.1f} ms median, "
              f"{s['ms_p90']:.1f} ms p90; predictor alone {s['predictor_ms_median']:.1f} / "
              f"{s['predictor_ms_p90']:.1f} ms wall, {s['predictor_cpu_ms_median']:.1f} / "
              f"{s['predictor_cpu_ms_p90']:.1f} ms CPU | "
              f"fell: {s['fell_predicted']} predicted, {s['fell_missed']} missed | "
              f"false alarms {s['false_alarm']} | safe agreed {s['safe_agreed']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
