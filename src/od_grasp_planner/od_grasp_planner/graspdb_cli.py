"""od-graspdb: build (or read from the cache) the grasp database and print per-object coverage.

Prints one line per catalogue object: number of grasps, how many are side / top / tilted
approaches (object frame, see grasp_database), and the quality range. Exit code 0 on success,
2 on a bad catalogue or parameter file, 1 when some object has no grasp at all.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from od_grasp_planner.cli_output import quiet_on_broken_pipe
from od_grasp_planner.grasp_database import (
    APPROACH_CLASSES,
    GraspDatabase,
    default_cache_dir,
    load_grasp_database_params,
)
from od_grasp_planner.object_catalogue import CatalogueError, load_catalogue


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="od-graspdb", description=__doc__.splitlines()[0])
    p.add_argument("--catalogue", help="objects YAML (default: the package's config/objects.yaml)")
    p.add_argument("--params", help="grasp database YAML (default: the package's config/grasp_database.yaml)")
    p.add_argument("--cache-dir", help=f"npz cache directory (default: $OD_GRASP_CACHE or {default_cache_dir()})")
    return p


@quiet_on_broken_pipe
def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        catalogue = load_catalogue(args.catalogue)
        params = load_grasp_database_params(args.params)
    except (CatalogueError, ValueError) as exc:
        print(f"od-graspdb: {exc}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    database = GraspDatabase.load(catalogue, params, cache_dir=args.cache_dir)
    elapsed = time.perf_counter() - start
    header = f"{'object':<12}{'grasps':>8}" + "".join(f"{c:>8}" for c in APPROACH_CLASSES) + f"{'quality':>16}"
    print(header)
    empty = []
    for name in database.names:
        grasps = database.for_object(name)
        counts = grasps.class_counts()
        quality = f"{np.min(grasps.quality):.2f}..{np.max(grasps.quality):.2f}" if len(grasps) else "-"
        print(f"{name:<12}{len(grasps):>8}" + "".join(f"{counts[c]:>8}" for c in APPROACH_CLASSES) + f"{quality:>16}")
        if len(grasps) == 0:
            empty.append(name)
    print(f"{len(database)} objects, {sum(len(database.for_object(n)) for n in database.names)} grasps, "
          f"loaded in {elapsed:.2f} s (cache: {args.cache_dir or default_cache_dir()})")
    if empty:
        print(f"od-graspdb: no grasps for {', '.join(empty)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
