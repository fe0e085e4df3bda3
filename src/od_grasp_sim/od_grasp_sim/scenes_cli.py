"""od-scenes: generate random drop scenes and write them in the published scene file format.

``od-scenes generate --objects N --count K --seed S --out DIR`` writes DIR/1.txt .. DIR/K.txt
(``name x y z qx qy qz qw`` per line, world frame, metres). Scene k is the k-th scene drawn from one
``np.random.default_rng(S)`` in one headless world, so the same arguments give the same files.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

from od_grasp_planner.object_catalogue import CatalogueError, load_catalogue
from od_grasp_planner.scene_files import save_scene_file
from od_grasp_sim.bullet_world import BulletWorld
from od_grasp_sim.scene_generation import generate_scene

logger = logging.getLogger("od_scenes")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="od-scenes", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    gen = sub.add_parser("generate", help="drop N random objects K times and write DIR/1.txt .. K.txt")
    gen.add_argument("--objects", type=int, required=True, help="objects per scene (1..6)")
    gen.add_argument("--count", type=int, required=True, help="number of scenes")
    gen.add_argument("--seed", type=int, default=0, help="seed of the scene rng")
    gen.add_argument("--out", type=Path, required=True, help="output directory (created)")
    gen.add_argument("--catalogue", type=Path, default=None, help="objects.yaml (default: the planner's)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit code (0 ok, 2 bad arguments or catalogue)."""
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    args = _parser().parse_args(argv)
    try:
        catalogue = load_catalogue(args.catalogue)
    except CatalogueError as exc:
        logger.error("%s", exc)
        return 2
    if not 1 <= args.objects <= len(catalogue):
        logger.error("--objects must be between 1 and %d, got %d", len(catalogue), args.objects)
        return 2
    if args.count < 1:
        logger.error("--count must be at least 1, got %d", args.count)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    start = time.perf_counter()
    with BulletWorld(catalogue, with_robot=False, seed=args.seed) as world:
        for k in range(1, args.count + 1):
            scene = generate_scene(world, args.objects, rng)
            save_scene_file(args.out / f"{k}.txt", scene)
            logger.info("%s: %d objects", args.out / f"{k}.txt", len(scene.objects))
    logger.info("wrote %d scenes in %.1f s", args.count, time.perf_counter() - start)
    return 0


if __name__ == "__main__":
    sys.exit(main())
