"""od-perception-eval: perception accuracy and speed on random scenes against ground truth.

For each of K scenes (one seeded rng for all): drop N objects in the pybullet simulator
(od_grasp_sim.scene_generation.generate_scene) and capture its depth camera (the camera of
od_grasp_sim's config/sim.yaml, or ``--sim-config``: the Kinect v1 model by default; ``--camera-model
ideal`` for the noiseless rendering; seeded with ``--seed``), or, with
``--renderer synthetic``, place N objects at rest without overlap and ray cast them
(od_perception.synthetic_clouds). Then run estimate_objects and compare:

- visible objects: ground-truth objects with at least ``--min-visible-points`` cloud points;
- identified: visible objects reported under their own name within ``--match-distance-m``;
- false ids: reported catalogue objects absent from the scene or farther than that from their true
  pose; "unknown" counts the obstacle boxes and the fitted primitives (clusters left unidentified);
- position error (mm) = |t_est - t_true|; rotation error (deg) modulo the object's symmetry
  (symmetry.rotation_error_modulo_symmetry), over the correctly named objects in the scene;
- time_s: wall time of estimate_objects per scene (cpu_time_s: its process CPU time; with a
  second view, of both runs when on_doubt fused after the first);
  estimate_objects runs open3d on one thread (determinism), and the CLI sets OMP_NUM_THREADS=1
  for the rest (numpy's BLAS) unless it is set.

``--second-view always|on_doubt`` also captures sim.yaml's ``second_camera`` and fuses its cloud
with the first (od_perception.view_fusion; on_doubt only when od_perception.second_view names a
reason in the first view's result). "Visible" stays defined by the first view, so the figures
compare with single-view runs; ``hidden_in_first_view`` counts the objects with fewer points there,
``hidden_found`` those of them identified.

The JSON summary names the camera (``camera``: model, geometry and, for kinect_v1, the error
model's parameters). Exit status 0, or 2 for bad arguments.

It lives in od_grasp_sim, the package above od_perception: it needs the simulator and the
perception core, and od_perception imports nothing of the simulator.
"""

from __future__ import annotations

import os

# Threads cost more than they give on the small problems here when the two cores are shared
# (measured: 0.35 s instead of 0.50 s median per scene under load); set before numpy loads.
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import sys  # noqa: E402
from collections.abc import Iterator  # noqa: E402

import numpy as np  # noqa: E402

from od_grasp_planner.cli_output import quiet_on_broken_pipe
from od_grasp_planner.object_catalogue import Catalogue, is_primitive_name, load_catalogue  # noqa: E402
from od_grasp_planner.scene_files import Scene  # noqa: E402
from od_grasp_planner.transforms import pose_to_matrix  # noqa: E402
from od_grasp_sim.bullet_world import BulletWorld  # noqa: E402
from od_grasp_sim.scene_generation import generate_scene  # noqa: E402
from od_grasp_sim.sim_config import load_sim_config  # noqa: E402
from od_perception.perception_params import PerceptionParams, load_perception_params  # noqa: E402
from od_perception.pose_estimation import PerceptionResult  # noqa: E402
from od_perception.second_view import perceive_views  # noqa: E402
from od_perception.symmetry import rotation_error_modulo_symmetry  # noqa: E402
from od_perception.synthetic_clouds import CameraSpec, random_table_scene, render_scene  # noqa: E402
from od_perception.view_fusion import CameraView  # noqa: E402

LOG = logging.getLogger("od_grasp_sim.perception_eval")


def _synthetic_frames(catalogue: Catalogue, args: argparse.Namespace, rng: np.random.Generator,
                      camera_info: dict) -> Iterator[tuple]:
    camera = CameraSpec(noise_std_m=args.noise_std_m)
    camera_info.update({"model": "synthetic_gaussian" if args.noise_std_m > 0 else "synthetic_ideal",
                        "params": dataclasses.asdict(camera)})
    for k in range(args.scenes):
        scene = random_table_scene(catalogue, args.objects, rng)
        cloud = render_scene(scene, catalogue, camera, seed=args.seed * 1000 + k)
        yield scene, cloud.points_world, cloud.visible_point_counts(), cloud.camera_position, []


def _bullet_frames(catalogue: Catalogue, args: argparse.Namespace, rng: np.random.Generator,
                   camera_info: dict) -> Iterator[tuple]:
    config = load_sim_config(args.sim_config)
    model = {"model": args.camera_model} if args.camera_model else {}
    camera = config.make_camera(seed=args.seed, **model)
    camera_info.update(_camera_description(camera))
    second = config.make_second_camera(seed=args.seed, **model) if args.second_view != "off" else None
    if second is not None:
        camera_info["second_camera"] = {"eye": second.params.eye, "target": second.params.target,
                                        "up": second.params.up, "seed": second.params.seed}
    world = BulletWorld(catalogue, gui=False, seed=args.seed, with_robot=False)
    try:
        for _ in range(args.scenes):
            scene = generate_scene(world, args.objects, rng)
            frame = camera.capture(world.client)
            ids = np.asarray(frame.point_body_ids)
            counts = np.array([int(np.sum(ids == world.object_body(o.name))) for o in scene.objects])
            views = [second_view(second, second.capture(world.client))] if second is not None else []
            yield scene, np.asarray(frame.points_world, dtype=float), counts, frame.world_from_camera[:3, 3], views
    finally:
        world.close()


def second_view(camera, frame) -> CameraView:
    """The perception view of a simulated camera's frame (world-frame points, its camera and
    projector centres; a fixed camera, so its pose is never stale)."""
    return CameraView(np.asarray(frame.points_world, dtype=float), frame.world_from_camera[:3, 3].copy(),
                      camera.projector_position_m, name="second camera")


def _camera_description(camera) -> dict:
    """The simulated camera's model, geometry and (for kinect_v1) error-model parameters."""
    out = {"model": camera.params.model, "params": dataclasses.asdict(camera.params)}
    if camera.params.model == "kinect_v1":
        out["noise"] = dataclasses.asdict(camera.noise)
    return out


def _errors(catalogue: Catalogue, scene: Scene, result: PerceptionResult, visible: np.ndarray,
            args: argparse.Namespace) -> dict:
    truth = {o.name: o for o in scene.objects}
    seen = {o.name for o, n in zip(scene.objects, visible, strict=True) if n >= args.min_visible_points}
    out = {"objects": len(seen), "identified": 0, "false_ids": 0, "fitted": 0, "pos_mm": [], "rot_deg": [],
           "missed": []}
    reported = set()
    for est in result.objects:
        if is_primitive_name(est.name):  # a fitted primitive: a cluster left unidentified, as before
            out["fitted"] += 1
            continue
        if est.name not in truth:
            out["false_ids"] += 1
            continue
        true_pose = truth[est.name].pose
        pos_mm = 1000.0 * float(np.linalg.norm(est.pose[:3] - true_pose[:3]))
        rot = rotation_error_modulo_symmetry(
            catalogue.get(est.name), pose_to_matrix(est.pose)[:3, :3], pose_to_matrix(true_pose)[:3, :3]
        )
        out["pos_mm"].append(pos_mm)
        out["rot_deg"].append(rot)
        if pos_mm > 1000.0 * args.match_distance_m:
            out["false_ids"] += 1
        else:
            reported.add(est.name)
    out["identified"] = len(seen & reported)
    out["missed"] = sorted(seen - reported)
    out["hidden"] = sorted(set(truth) - seen)  # fewer than --min-visible-points points in the first view
    out["hidden_found"] = sorted((set(truth) - seen) & reported)
    return out


def _stats(values: list[float]) -> dict:
    if not values:
        return {"median": None, "p95": None}
    return {"median": round(float(np.median(values)), 3), "p95": round(float(np.percentile(values, 95)), 3)}


def run_eval(args: argparse.Namespace, params: PerceptionParams) -> dict:
    """Evaluate perception over ``args.scenes`` scenes; the summary dictionary (see module docstring)."""
    catalogue = load_catalogue()
    rng = np.random.default_rng(args.seed)
    frames = _bullet_frames if args.renderer == "bullet" else _synthetic_frames
    totals = {"objects": 0, "identified": 0, "false_ids": 0, "unknown": 0}
    pos, rot, times, cpu_times, per_scene, camera_info = [], [], [], [], [], {}
    fused_scenes = hidden = hidden_found = 0
    for k, (scene, points, visible, camera, views) in enumerate(frames(catalogue, args, rng, camera_info)):
        result, reasons, cpu = perceive_views(points, catalogue, params, args.seed, camera, views,
                                              args.second_view)
        cpu_times.append(cpu)
        fused_scenes += bool(views) and (args.second_view == "always" or bool(reasons))
        e = _errors(catalogue, scene, result, visible, args)
        hidden += len(e["hidden"])
        hidden_found += len(e["hidden_found"])
        for key in ("objects", "identified", "false_ids"):
            totals[key] += e[key]
        totals["unknown"] += len(result.unknown) + e["fitted"]  # obstacle boxes and fitted primitives
        pos += e["pos_mm"]
        rot += e["rot_deg"]
        times.append(result.time_s)
        per_scene.append({"scene": k, "missed": e["missed"], "false_ids": e["false_ids"],
                          "unknown": len(result.unknown) + e["fitted"], "warnings": result.warnings,
                          "hidden": e["hidden"], "hidden_found": e["hidden_found"], "second_view_reasons": reasons})
    return {
        "renderer": args.renderer,
        "camera": camera_info,
        "seed": args.seed,
        "objects_per_scene": args.objects,
        "scenes": len(times),
        **totals,
        "identified_fraction": round(totals["identified"] / totals["objects"], 4) if totals["objects"] else None,
        "position_error_mm": _stats(pos),
        "rotation_error_deg": _stats(rot),
        "time_s": _stats(times),
        "cpu_time_s": _stats(cpu_times),
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
        "second_view": args.second_view,
        "second_view_fused_scenes": fused_scenes,
        "hidden_in_first_view": hidden,
        "hidden_found": hidden_found,
        "per_scene": per_scene,
    }


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="od-perception-eval", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=10, help="number of random scenes (default 10)")
    ap.add_argument("--seed", type=int, default=0, help="rng seed (default 0)")
    ap.add_argument("--objects", type=int, default=6, help="objects per scene, 1..6 (default 6)")
    ap.add_argument("--renderer", choices=("bullet", "synthetic"), default="bullet",
                    help="pybullet simulator (default) or the open3d ray caster")
    ap.add_argument("--camera-model", choices=("kinect_v1", "ideal"), default=None,
                    help="simulated camera model (default: the one in the sim config, kinect_v1)")
    ap.add_argument("--sim-config", default=None,
                    help="sim YAML of the camera (default: od_grasp_sim config/sim.yaml)")
    ap.add_argument("--noise-std-m", type=float, default=0.0,
                    help="Gaussian depth noise of the synthetic renderer, metres (the simulator's camera: its model)")
    ap.add_argument("--min-visible-points", type=int, default=50, help="an object with fewer points is hidden")
    ap.add_argument("--match-distance-m", type=float, default=0.03, help="farther estimates are false ids")
    ap.add_argument("--params", default=None, help="perception YAML (default: config/perception.yaml)")
    ap.add_argument("--second-view", choices=("off", "always", "on_doubt"), default="off",
                    help="fuse sim.yaml's second_camera: never (default), always, or when the first view's"
                         " result leaves a doubt (od_perception.second_view); simulator only")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    return ap


@quiet_on_broken_pipe
def main(argv: list[str] | None = None) -> int:
    """Entry point of od-perception-eval."""
    args = _parser().parse_args(argv)
    problems = []
    if args.scenes < 1:
        problems.append("--scenes must be at least 1")
    if not 1 <= args.objects <= 6:
        problems.append("--objects must be within 1..6")
    if args.noise_std_m < 0:
        problems.append("--noise-std-m must not be negative")
    if args.second_view != "off" and args.renderer != "bullet":
        problems.append("--second-view needs --renderer bullet (the simulator's second camera)")
    if args.noise_std_m > 0 and args.renderer == "bullet":
        problems.append("--noise-std-m is for --renderer synthetic; the simulator's camera noise is its model"
                        " (--camera-model, sim.yaml)")
    if problems:
        print("od-perception-eval: " + "; ".join(problems), file=sys.stderr)
        return 2
    try:
        params = load_perception_params(args.params)
    except ValueError as exc:
        print(f"od-perception-eval: {exc}", file=sys.stderr)
        return 2
    summary = run_eval(args, params)
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    ident = summary["identified_fraction"]
    print(f"camera {summary['camera'].get('model')}, renderer {summary['renderer']}, {summary['scenes']} scenes"
          f" x {args.objects} objects, seed {args.seed}")
    print(f"visible objects {summary['objects']}, identified {summary['identified']}"
          f" ({100 * ident:.1f} %)" if ident is not None else "visible objects 0")
    print(f"false ids {summary['false_ids']}, unknown clusters {summary['unknown']}")
    print(f"second view {args.second_view}: fused on {summary['second_view_fused_scenes']} scenes; objects hidden"
          f" in the first view (< {args.min_visible_points} points) {summary['hidden_in_first_view']},"
          f" found {summary['hidden_found']}")
    for key, unit in (("position_error_mm", "mm"), ("rotation_error_deg", "deg"), ("time_s", "s")):
        s = summary[key]
        print(f"{key}: median {s['median']} {unit}, p95 {s['p95']} {unit}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
