"""od-bag: scenes to rosbag2 bags, and bags inspected, played, recorded and recovered.

    od-bag capture (--scene FILE | --scene-dir DIR [--scenes K] | --objects N --seed S [--count K])
                   --out BAG [--storage mcap|sqlite3]
    od-bag info BAG
    od-bag play BAG [--rate R] [--loop] [--topics T ...] [--clock]
    od-bag record --out BAG [--topics T ...] [--duration S] [--storage mcap|sqlite3]
    od-bag reindex BAG [--out BAG2]

Bad input (missing, empty, truncated or corrupt bag, unknown type or topic, an existing output,
a scene file with an error) prints one line naming the file (and topic or line) and exits 2;
nothing half-written is left looking like a finished bag. This command sits in od_grasp_sim
because capture needs the simulator; play and record are od_grasp_planner.ros.bag_commands.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from od_grasp_planner.bag_files import STORAGES, BagError, check_new_bag, open_bag
from od_grasp_planner.cli_output import quiet_on_broken_pipe
from od_grasp_planner.object_catalogue import CatalogueError, load_catalogue
from od_grasp_planner.scene_files import SceneFormatError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="od-bag", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("capture", help="settle scenes in the simulator and write what the robot sees")
    src = c.add_mutually_exclusive_group(required=True)
    src.add_argument("--scene", help="one scene file ('name x y z qx qy qz qw' per line)")
    src.add_argument("--scene-dir", help="a directory of scene files (*.txt, subdirectories included)")
    src.add_argument("--objects", type=int, help="random drops of N objects (as sim_node's reset_scene)")
    c.add_argument("--scenes", type=int, help="with --scene-dir: only the first K files")
    c.add_argument("--seed", type=int, default=0, help="with --objects: seed of the first drop (then +1, +2 ...)")
    c.add_argument("--count", type=int, default=1, help="with --objects: number of drops")
    c.add_argument("--out", required=True, help="bag directory to create (refused if it exists)")
    c.add_argument("--storage", choices=STORAGES, default="mcap")
    i = sub.add_parser("info", help="what ros2 bag info prints, with QoS and scenes")
    i.add_argument("bag")
    pl = sub.add_parser("play", help="publish the bag's messages with their recorded timing and QoS")
    pl.add_argument("bag")
    pl.add_argument("--rate", type=float, default=1.0)
    pl.add_argument("--loop", action="store_true")
    pl.add_argument("--topics", nargs="+", help="play only these topics")
    pl.add_argument("--clock", action="store_true", help="publish /clock (rosgraph_msgs/Clock) in bag time")
    r = sub.add_parser("record", help="record topics of the live graph")
    r.add_argument("--out", required=True)
    r.add_argument("--topics", nargs="+", help="topics (default: the graph's state topics)")
    r.add_argument("--duration", type=float, help="stop after S seconds (default: Ctrl-C)")
    r.add_argument("--storage", choices=STORAGES, default="mcap")
    x = sub.add_parser("reindex", help="write a finished copy of an unfinished (killed) or damaged bag")
    x.add_argument("bag")
    x.add_argument("--out", help="new bag (default: BAG without .partial, or BAG.reindexed)")
    return p


def _capture(args) -> int:
    from od_grasp_sim.capture_sources import random_sources, scene_files_in, sources_from_files

    check_new_bag(Path(args.out))
    catalogue = load_catalogue()
    if args.scene:
        sources = sources_from_files([Path(args.scene)], catalogue)
    elif args.scene_dir:
        root = Path(args.scene_dir)
        if not root.is_dir():
            raise BagError(f"{root}: no such scene directory")
        files = scene_files_in(root)[: args.scenes] if args.scenes is not None else scene_files_in(root)
        if not files:
            raise BagError(f"{root}: no scene files (*.txt)")
        sources = sources_from_files(files, catalogue, root)
    else:
        if not 1 <= args.objects <= len(catalogue) or args.count < 1 or args.seed < 0:
            raise BagError(f"--objects must be 1..{len(catalogue)}, --count >= 1, --seed >= 0")
        sources = random_sources(args.objects, args.seed, args.count)
    from od_grasp_sim.scene_capture import capture_bag  # loads pybullet

    summary = capture_bag(sources, args.out, catalogue, args.storage)
    print(f"od-bag: captured {len(summary.labels)} scenes ({sum(summary.objects_per_scene)} objects on the tables) "
          f"into {summary.path} in {summary.wall_s:.1f} s", flush=True)
    return 0


def _info(args) -> int:
    from od_grasp_planner.bag_info import info_lines

    with open_bag(args.bag, require_known_types=False) as bag:
        print("\n".join(info_lines(bag)))
    return 0


def _reindex(args) -> int:
    from od_grasp_planner.bag_recovery import reindex

    source = Path(args.bag.rstrip("/"))
    if args.out:
        out = Path(args.out)
    elif source.name.endswith(".partial"):
        out = source.with_name(source.name[: -len(".partial")])
    else:
        out = source.with_name(source.name + ".reindexed")
    with reindex(source, out) as bag:
        print(f"od-bag: wrote {out}: {bag.message_count} messages on {len(bag.topics)} topics", flush=True)
    return 0


@quiet_on_broken_pipe
def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        if args.command == "capture":
            return _capture(args)
        if args.command == "info":
            return _info(args)
        if args.command == "reindex":
            return _reindex(args)
    except (BagError, SceneFormatError, CatalogueError) as exc:
        print(f"od-bag: error: {exc}", file=sys.stderr)
        return 2
    from od_grasp_planner.ros import bag_commands

    if args.command == "play":
        return bag_commands.play(args.bag, args.rate, args.loop, args.topics, args.clock)
    return bag_commands.record(args.out, args.topics, args.duration, args.storage)


if __name__ == "__main__":
    sys.exit(main())
