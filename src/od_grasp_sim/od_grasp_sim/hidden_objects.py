"""Objects hidden from the first camera: how many a fused second view finds (issue 18).

``python -m od_grasp_sim.hidden_objects --scenes 150 --seed 0 [--objects 6] [--hidden-fraction 0.25]
[--rest-check] [--json]``

Random piles are dropped (scene_generation.generate_scene; without the 20 s rest check unless
``--rest-check``: nothing is picked here, so a pile that would topple later does not matter, and a
drop is 4x faster). In each pile, every object's visible fraction in the first camera is

    f = (pixels of the object in the rendered scene) / (its pixels rendered alone at the same pose),

both from sim.yaml's first camera before its error model (pybullet segmentation). An object with
f < ``--hidden-fraction`` is hidden in the first view. Piles without a hidden object are counted and
skipped; the others are captured by both cameras of sim.yaml (``camera`` and ``second_camera``, the
Kinect v1 model unless ``--camera-model``) and perceived three ways: the first view alone, both
views always fused, and fused on doubt (od_perception.second_view). A hidden object is found when it
is reported under its own name within ``--match-distance-m`` of its true position. Reported per way:
hidden objects found, all objects of those piles identified, false ids (a name not in the pile or
farther than that), and CPU seconds per pile (median). Exit status 0, or 2 for bad arguments.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import pybullet as p  # noqa: E402

from od_grasp_planner.object_catalogue import load_catalogue  # noqa: E402
from od_grasp_sim.bullet_world import BulletWorld  # noqa: E402
from od_grasp_sim.perception_eval_cli import second_view  # noqa: E402
from od_grasp_sim.scene_generation import DropParams, generate_scene  # noqa: E402
from od_grasp_sim.sim_config import load_sim_config  # noqa: E402
from od_perception.perception_params import load_perception_params  # noqa: E402
from od_perception.second_view import perceive_views  # noqa: E402

WAYS = ("off", "always", "on_doubt")
_AWAY = (10.0, 10.0, 10.0)  # metres: where the other objects wait while one is rendered alone


def visible_fractions(world: BulletWorld, camera, names: list[str]) -> np.ndarray:
    """(n,) visible fraction of each named object in ``camera``'s ideal render (module docstring)."""
    seg = camera.render(world.client).segmentation
    bodies = [world.object_body(n) for n in names]
    poses = [p.getBasePositionAndOrientation(b, physicsClientId=world.client) for b in bodies]
    out = np.zeros(len(bodies))
    for i, body in enumerate(bodies):
        for j, other in enumerate(bodies):
            if j != i:
                p.resetBasePositionAndOrientation(other, np.add(_AWAY, j), (0, 0, 0, 1), physicsClientId=world.client)
        alone = int(np.sum(camera.render(world.client).segmentation == body))
        for j, other in enumerate(bodies):
            if j != i:
                p.resetBasePositionAndOrientation(other, *poses[j], physicsClientId=world.client)
        out[i] = np.sum(seg == body) / alone if alone else 1.0
    return out


def _found(result, scene, match_m: float) -> tuple[set[str], int]:
    """Names reported within ``match_m`` of their true position, and the number of false ids."""
    truth = {o.name: o.pose[:3] for o in scene.objects}
    found, false_ids = set(), 0
    for est in result.objects:
        if est.name.startswith("unknown-"):
            continue
        if est.name in truth and np.linalg.norm(est.pose[:3] - truth[est.name]) <= match_m:
            found.add(est.name)
        else:
            false_ids += 1
    return found, false_ids


def run(args: argparse.Namespace) -> dict:
    """Drop, filter, capture and perceive (module docstring); the summary dictionary."""
    catalogue = load_catalogue()
    params = load_perception_params(args.params)
    config = load_sim_config(args.sim_config)
    model = {"model": args.camera_model} if args.camera_model else {}
    first, second = config.make_camera(seed=args.seed, **model), config.make_second_camera(seed=args.seed, **model)
    drop = DropParams() if args.rest_check else DropParams(rest_check_s=None)
    rng = np.random.default_rng(args.seed)
    totals = {w: {"hidden_found": 0, "identified": 0, "false_ids": 0, "cpu_s": [], "fused": 0} for w in WAYS}
    piles, per_pile, hidden_total, objects_total = 0, [], 0, 0
    world = BulletWorld(catalogue, gui=False, seed=args.seed, with_robot=False)
    try:
        for k in range(args.scenes):
            scene = generate_scene(world, args.objects, rng, drop)
            names = [o.name for o in scene.objects]
            fraction = visible_fractions(world, first, names)
            hidden = {n for n, f in zip(names, fraction, strict=True) if f < args.hidden_fraction}
            if not hidden:
                continue
            piles += 1
            hidden_total += len(hidden)
            objects_total += len(names)
            frame = first.capture(world.client)
            views = [second_view(second, second.capture(world.client))]
            row = {"scene": k, "hidden": {n: round(float(f), 3) for n, f in zip(names, fraction, strict=True)
                                          if n in hidden}}
            for way in WAYS:
                result, reasons, cpu = perceive_views(np.asarray(frame.points_world, dtype=float), catalogue, params,
                                                args.seed, frame.world_from_camera[:3, 3], views, way)
                found, false_ids = _found(result, scene, args.match_distance_m)
                t = totals[way]
                t["hidden_found"] += len(found & hidden)
                t["identified"] += len(found)
                t["false_ids"] += false_ids
                t["cpu_s"].append(cpu)
                t["fused"] += way == "always" or bool(reasons)
                row[way] = {"found_hidden": sorted(found & hidden), "false_ids": false_ids, "reasons": reasons}
            per_pile.append(row)
    finally:
        world.close()
    ways = {w: {**{k: v for k, v in t.items() if k != "cpu_s"},
                "cpu_s_median": round(float(np.median(t["cpu_s"])), 3) if t["cpu_s"] else None}
            for w, t in totals.items()}
    return {"scenes_dropped": args.scenes, "objects_per_scene": args.objects, "seed": args.seed,
            "hidden_fraction": args.hidden_fraction, "rest_check": args.rest_check,
            "camera_model": first.params.model, "first_camera_eye": first.params.eye,
            "second_camera_eye": second.params.eye, "piles_with_hidden": piles, "objects_in_those_piles": objects_total,
            "hidden_in_first_view": hidden_total, "ways": ways, "per_pile": per_pile}


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m od_grasp_sim.hidden_objects", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=150, help="piles to drop (default 150)")
    ap.add_argument("--seed", type=int, default=0, help="rng seed of the drops and the cameras (default 0)")
    ap.add_argument("--objects", type=int, default=6, help="objects per pile, 2..6 (default 6)")
    ap.add_argument("--hidden-fraction", type=float, default=0.25,
                    help="an object with a smaller visible fraction in the first camera is hidden (default 0.25)")
    ap.add_argument("--rest-check", action="store_true", help="drop with the 20 s rest check (od-bench's piles)")
    ap.add_argument("--camera-model", choices=("kinect_v1", "ideal"), default=None,
                    help="camera model of both cameras (default: sim.yaml's)")
    ap.add_argument("--match-distance-m", type=float, default=0.03, help="farther estimates are false ids")
    ap.add_argument("--sim-config", default=None, help="sim YAML of the cameras (default: config/sim.yaml)")
    ap.add_argument("--params", default=None, help="perception YAML (default: config/perception.yaml)")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON (with every pile)")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    args = _parser().parse_args(argv)
    if args.scenes < 1 or not 2 <= args.objects <= 6 or not 0 < args.hidden_fraction <= 1:
        print("hidden_objects: need --scenes >= 1, --objects within 2..6 and --hidden-fraction within (0, 1]",
              file=sys.stderr)
        return 2
    start = time.perf_counter()
    summary = run(args)
    summary["wall_s"] = round(time.perf_counter() - start, 1)
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(f"{summary['scenes_dropped']} piles of {args.objects} dropped (seed {args.seed}); "
          f"{summary['piles_with_hidden']} with an object under {args.hidden_fraction:.0%} visible in the first"
          " camera: "
          f"{summary['hidden_in_first_view']} hidden objects of {summary['objects_in_those_piles']}")
    for way, t in summary["ways"].items():
        print(f"  {way:>8}: hidden found {t['hidden_found']}/{summary['hidden_in_first_view']}, identified "
              f"{t['identified']}/{summary['objects_in_those_piles']}, false ids {t['false_ids']}, fused on "
              f"{t['fused']} piles, CPU {t['cpu_s_median']} s median per pile")
    return 0


if __name__ == "__main__":
    sys.exit(main())
