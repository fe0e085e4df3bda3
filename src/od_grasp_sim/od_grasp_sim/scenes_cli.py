"""od-scenes: generate random drop scenes in the published scene file format; compare their distribution.

``od-scenes generate --objects N --count K --seed S [--generator G] [--unknown-objects U] --out DIR``
writes DIR/1.txt .. DIR/K.txt (``name x y z qx qy qz qw`` per line, world frame, metres); with U > 0
each scene also holds U test primitives outside the catalogue (scene_generation.UNKNOWN_TEST_OBJECTS,
named by shape, size and mass: ``unknown-t5-cylinder-80x110mm-250g``). Scene k is the k-th scene drawn
from one ``np.random.default_rng(S)`` in one headless world, so the same arguments give the same files.

``od-scenes compare --reference DIR --objects 3 4 --count K --seed S --out OUT`` compares the
published scenes in DIR/N/*.txt with the first K random scenes od-bench runs for each generator
(od-bench's per-scene seeds): OUT/scene_comparison.md (table, scene_statistics.py) and
OUT/scene_comparison.png (x, y histograms and pose fractions).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

from od_grasp_planner.cli_output import quiet_on_broken_pipe
from od_grasp_planner.object_catalogue import CatalogueError, load_catalogue
from od_grasp_planner.scene_files import load_scene_file, save_scene_file
from od_grasp_sim.bullet_world import BulletWorld
from od_grasp_sim.scene_generation import (
    DEFAULT_GENERATOR,
    GENERATORS,
    UNKNOWN_TEST_OBJECTS,
    drop_params_for,
    generate_scene,
)
from od_grasp_sim.scene_statistics import comparison_table, summarise_scenes, write_comparison_plot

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
    gen.add_argument("--generator", choices=list(GENERATORS), default=DEFAULT_GENERATOR,
                     help=f"drop procedure (default {DEFAULT_GENERATOR}; see scene_generation.py)")
    gen.add_argument("--unknown-objects", type=int, default=0, metavar="U",
                     help="also drop U test primitives outside the catalogue (0..6, default 0)")
    cmp = sub.add_parser("compare", help="published scenes against our random drops: table and plot")
    cmp.add_argument("--reference", type=Path, required=True, help="folder with N/1.txt .. (published scenes)")
    cmp.add_argument("--objects", type=int, nargs="+", default=[3, 4], help="N values to compare")
    cmp.add_argument("--count", type=int, default=50, help="random scenes per N and generator")
    cmp.add_argument("--seed", type=int, default=0, help="od-bench's --seed")
    cmp.add_argument("--out", type=Path, required=True, help="output directory (created)")
    cmp.add_argument("--catalogue", type=Path, default=None, help="objects.yaml (default: the planner's)")
    return parser


@quiet_on_broken_pipe
def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit code (0 ok, 2 bad arguments or catalogue)."""
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    args = _parser().parse_args(argv)
    try:
        catalogue = load_catalogue(args.catalogue)
    except CatalogueError as exc:
        logger.error("%s", exc)
        return 2
    if args.command == "compare":
        return _compare(args, catalogue)
    if not 1 <= args.objects <= len(catalogue):
        logger.error("--objects must be between 1 and %d, got %d", len(catalogue), args.objects)
        return 2
    if args.count < 1:
        logger.error("--count must be at least 1, got %d", args.count)
        return 2
    if not 0 <= args.unknown_objects <= len(UNKNOWN_TEST_OBJECTS):
        logger.error("--unknown-objects must be between 0 and %d, got %d", len(UNKNOWN_TEST_OBJECTS),
                     args.unknown_objects)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    params = drop_params_for(args.generator)
    start = time.perf_counter()
    with BulletWorld(catalogue, with_robot=False, seed=args.seed) as world:
        for k in range(1, args.count + 1):
            scene = generate_scene(world, args.objects, rng, params, unknown_objects=args.unknown_objects)
            save_scene_file(args.out / f"{k}.txt", scene)
            logger.info("%s: %d objects", args.out / f"{k}.txt", len(scene.objects))
    logger.info("wrote %d scenes in %.1f s", args.count, time.perf_counter() - start)
    return 0


def _compare(args: argparse.Namespace, catalogue) -> int:
    from od_grasp_sim.benchmark import scene_rng

    if args.count < 1 or any(not 1 <= n <= len(catalogue) for n in args.objects):
        logger.error("--count must be >= 1 and --objects within 1..%d", len(catalogue))
        return 2
    sets = []
    for n in args.objects:
        files = sorted((args.reference / str(n)).glob("*.txt"), key=lambda f: (len(f.stem), f.stem))
        if not files:
            logger.error("no published scenes in %s", args.reference / str(n))
            return 2
        sets.append(("published", n, [load_scene_file(f, catalogue) for f in files]))
        for name in GENERATORS:
            with BulletWorld(catalogue, with_robot=False, seed=args.seed) as world:
                scenes = [generate_scene(world, n, scene_rng(args.seed, n, i), drop_params_for(name))
                          for i in range(1, args.count + 1)]
            sets.append((name, n, scenes))
    args.out.mkdir(parents=True, exist_ok=True)
    table = comparison_table([(label, n, summarise_scenes(scenes, catalogue)) for label, n, scenes in sets])
    (args.out / "scene_comparison.md").write_text(table)
    write_comparison_plot(sets, catalogue, args.out / "scene_comparison.png")
    logger.info("%s", table)
    logger.info("wrote %s and %s", args.out / "scene_comparison.md", args.out / "scene_comparison.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
