"""Timing benchmark of the robot half of the planner: IK, collision checks, configuration planning.

Run: ``python -m od_grasp_planner.robot_benchmark [--scenes DIR] [--sets 3 4] [--limit 50]``.
Figures (wall clock, this process, one core; IK and collision as the best of 3 runs since the
cores are shared): IK microseconds per call on poses of random joint samples; CollisionModel.is_valid
microseconds per call on random configurations in a published scene; plan_configuration seconds per
successful grasp (wall median and 90th percentile, and both on process CPU time) and trials, with
synthetic candidates per object: tip at the object centre, approach pointing away from the robot
base, pitched 0, 30, 45 and 60 degrees down, fingers closing horizontally, opening = largest
object extent + 2 cm (capped at the 0.14 m stroke). Targets (issue 15): configuration planning
<= 10 ms median and <= 30 ms p90 per successful grasp, printed as met / not met.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from od_grasp_planner.collision_model import CollisionModel
from od_grasp_planner.configuration_planning import ConfigurationParams, plan_configuration
from od_grasp_planner.core_benchmark import verdict
from od_grasp_planner.kinematics import forward_kinematics, inverse_kinematics
from od_grasp_planner.object_catalogue import Catalogue, load_catalogue
from od_grasp_planner.plan_types import GraspCandidate
from od_grasp_planner.robot_description import HOME_JOINTS, JOINT_LOWER, JOINT_UPPER, MAX_OPENING_M
from od_grasp_planner.scene_files import Scene, SceneObject, load_scene_file

DEFAULT_SCENES = Path(__file__).resolve().parents[3].parent / "shared" / "scenes" / "zhao2021"
PITCHES_RAD = tuple(math.radians(d) for d in (0.0, 30.0, 45.0, 60.0))


def outward_grasps(
    obj: SceneObject, catalogue: Catalogue, pitches_rad: tuple[float, ...] = PITCHES_RAD
) -> list[GraspCandidate]:
    """Synthetic grasps at the object centre pointing away from the robot, one per pitch (radians down)."""
    model = catalogue.get(obj.name)
    centre = np.asarray(obj.pose[:3], dtype=float)
    outward = np.array([centre[0], centre[1], 0.0])
    outward /= max(np.linalg.norm(outward), 1e-9)
    closing = np.cross([0.0, 0.0, 1.0], outward)
    opening = min(MAX_OPENING_M, 2.0 * max(model.half_extents) + 0.02)
    grasps = []
    for k, pitch in enumerate(pitches_rad):
        approach = math.cos(pitch) * outward + math.sin(pitch) * np.array([0.0, 0.0, -1.0])
        t = np.eye(4)
        t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = approach, closing, np.cross(approach, closing), centre
        grasps.append(GraspCandidate(obj.name, k, t, opening))
    return grasps


def _best_of(fn, repeats: int, setup=None) -> float:
    """Smallest wall-clock duration of ``repeats`` runs of fn() (robust to other load on shared cores),
    each after ``setup()`` (untimed) when given."""
    best = math.inf
    for _ in range(repeats):
        if setup is not None:
            setup()
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def benchmark_ik(count: int = 2000, seed: int = 0, repeats: int = 3) -> float:
    """Microseconds per inverse_kinematics call on tip poses of random joint samples (best of repeats)."""
    poses = forward_kinematics(np.random.default_rng(seed).uniform(JOINT_LOWER, JOINT_UPPER, (count, 6)))
    return _best_of(lambda: [inverse_kinematics(pose) for pose in poses], repeats) / count * 1e6


def benchmark_collision(
    model: CollisionModel, count: int = 5000, seed: int = 0, repeats: int = 3
) -> tuple[float, float]:
    """(microseconds per is_valid call (best of repeats), valid fraction) on random joint configurations.

    The model remembers every state it has checked until its scene changes, so each run starts
    from a fresh set_scene of the same scene: these are real checks, not look-ups."""
    qs = np.random.default_rng(seed).uniform(JOINT_LOWER, JOINT_UPPER, (count, 6))
    valid = sum(model.is_valid(q) for q in qs)

    def forget() -> None:
        model.set_scene(model.scene)

    return _best_of(lambda: [model.is_valid(q) for q in qs], repeats, forget) / count * 1e6, valid / count


def benchmark_configuration(
    scenes: list[Scene], model: CollisionModel, catalogue: Catalogue, params: ConfigurationParams
) -> dict[str, float]:
    """Plan one grasp per object of every scene (its synthetic grasps in order) from HOME_JOINTS."""
    times, cpu, trials, failures, rrt = [], [], [], 0, 0
    for scene in scenes:
        model.set_scene(scene)
        for obj in scene.objects:
            c0 = time.process_time()
            result = plan_configuration(outward_grasps(obj, catalogue), HOME_JOINTS, model, params)
            if result.success:
                times.append(result.time_s)
                cpu.append(time.process_time() - c0)
                trials.append(result.trials)
                rrt += len(result.path_to_pregrasp) > 2
            else:
                failures += 1
    return {
        "objects": float(len(times) + failures),
        "successes": float(len(times)),
        "via_rrtconnect": float(rrt),
        "median_s": float(np.median(times)) if times else math.nan,
        "p90_s": float(np.percentile(times, 90)) if times else math.nan,
        "median_cpu_s": float(np.median(cpu)) if cpu else math.nan,
        "p90_cpu_s": float(np.percentile(cpu, 90)) if cpu else math.nan,
        "mean_trials": float(np.mean(trials)) if trials else math.nan,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=Path, default=DEFAULT_SCENES, help="directory with <N>/<k>.txt scene files")
    parser.add_argument("--sets", type=int, nargs="+", default=[3, 4], help="object counts N to load")
    parser.add_argument("--limit", type=int, default=50, help="scenes per set")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    catalogue = load_catalogue()
    scenes = [
        load_scene_file(path, catalogue)
        for n in args.sets
        for path in sorted((args.scenes / str(n)).glob("*.txt"), key=lambda p: int(p.stem))[: args.limit]
    ]
    if not scenes:
        parser.error(f"no scene files under {args.scenes}/{{{','.join(map(str, args.sets))}}}")
    model = CollisionModel(catalogue)
    model.set_scene(scenes[0])
    print(f"inverse_kinematics: {benchmark_ik(seed=args.seed):.1f} us per call")
    us, valid = benchmark_collision(model, seed=args.seed)
    print(f"is_valid ({len(scenes[0].objects)} objects + table): {us:.1f} us per call ({valid:.0%} of random q valid)")
    stats = benchmark_configuration(scenes, model, catalogue, ConfigurationParams(seed=args.seed))
    print(
        f"plan_configuration over {len(scenes)} scenes: {stats['successes']:.0f}/{stats['objects']:.0f} objects "
        f"grasped, median {stats['median_s'] * 1000:.1f} ms (CPU {stats['median_cpu_s'] * 1000:.1f} ms), "
        f"p90 {stats['p90_s'] * 1000:.1f} ms (CPU {stats['p90_cpu_s'] * 1000:.1f} ms) per successful grasp, "
        f"{stats['mean_trials']:.2f} trials per success, "
        f"{stats['via_rrtconnect']:.0f} paths needed RRTConnect"
    )
    print(f"  median {verdict(stats['median_s'] * 1000, 10.0)}; p90 {verdict(stats['p90_s'] * 1000, 30.0)} "
          f"(on CPU time, less sensitive to other load: median {verdict(stats['median_cpu_s'] * 1000, 10.0)}; "
          f"p90 {verdict(stats['p90_cpu_s'] * 1000, 30.0)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
