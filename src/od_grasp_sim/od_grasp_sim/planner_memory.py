"""planner_node's memory question without the node: the planning core's resident set over many calls.

``plan_table`` (OD with the fall screen on the pybullet predictor, as planner_node is configured in
system.yaml) is called on the scene files of the given folders in turn, the heap trimmed after each
call as planner_node does (``trim_heap_after_plan``). Prints VmRSS (MiB) every ``--every`` calls
and the growth from call ``--warmup`` to the last, percent:

    python -m od_grasp_sim.planner_memory --calls 400 ../shared/scenes/zhao2021/3 ../shared/scenes/zhao2021/4
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from od_grasp_planner.fall_screening import FallScreen
from od_grasp_planner.heap_trim import trim_heap
from od_grasp_planner.pipeline import PlannerContext, plan_table
from od_grasp_planner.robot_description import HOME_JOINTS
from od_grasp_planner.scene_files import load_scene_file
from od_grasp_sim.fall_predictor import BulletFallPredictor
from od_grasp_sim.soak_memory import rss_kib


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m od_grasp_sim.planner_memory", description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path, help="folders of scene files (*.txt)")
    ap.add_argument("--calls", type=int, default=400)
    ap.add_argument("--warmup", type=int, default=50, help="growth is measured from this call")
    ap.add_argument("--every", type=int, default=50)
    ap.add_argument("--method", choices=("od", "gr"), default="od")
    args = ap.parse_args(argv)
    files = sorted(f for folder in args.folders for f in folder.glob("*.txt"))
    if not files or args.calls < 1 or not 0 < args.warmup <= args.calls:
        print("planner_memory: no scene files, or --calls / --warmup out of range", file=sys.stderr)
        return 2
    context = PlannerContext.create()
    context.pick_screen = FallScreen(BulletFallPredictor(context.catalogue))
    scenes = [load_scene_file(f, context.catalogue) for f in files]
    t0, base = time.perf_counter(), None
    for k in range(1, args.calls + 1):
        plan_table(scenes[(k - 1) % len(scenes)], args.method, HOME_JOINTS, context)
        trim_heap()
        if k == args.warmup:
            base = rss_kib_self()
        if k % args.every == 0 or k == args.calls:
            print(f"{k} calls: RSS {rss_kib_self() / 1024:.1f} MiB ({time.perf_counter() - t0:.0f} s)", flush=True)
    last = rss_kib_self()
    print(f"growth from call {args.warmup} to {args.calls}: {100.0 * (last - base) / base:+.1f} %")
    return 0


def rss_kib_self() -> int:
    return rss_kib(os.getpid()) or 0


if __name__ == "__main__":
    raise SystemExit(main())
