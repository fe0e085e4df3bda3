"""Graph benchmark: plan-service latency, and the node graph against the headless loop.

1. /od/plan_clear_table latency on a random N-object table (median and spread over ``--plan-calls``
   calls), next to the same plan_table call in process (the difference is the ROS overhead); then
   the same for whole-table plans (whole_table, sequence_planning.plan_sequence, half as many calls).
2. For each seed: the same random table (scene rng [seed, N, 0], as od-bench's scene index 0)
   cleared through the graph (/od/clear_table) and by the headless loop (clear_table over
   BulletBackend in this process); wall seconds per pick and whether picks and fallen agree.
   With --perception both observe through perception (perception_node and sim_node's depth
   cloud in the graph, the same estimate_objects on the same camera in process).
The sim runs as fast as the CPU allows in both (graph time_scale 1e6, headless time_scale 0).
Both plan with the same settings: OD's picks screened by the simulator's fall predictor
(--fall-prediction on, the graph's and od-bench's default) or not (off) in the graph and in process.

    python -m od_grasp_sim.ros.graph_benchmark --objects 6 --seeds 0 1 2 [--perception] [--plan-only]

It lives in od_grasp_sim because it runs the headless loop too (the planner package imports no sim).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np

from od_grasp_planner.ros.bringup import Bringup, add_common_arguments, config_from_args, parse_overrides
from od_grasp_planner.ros.demo import GraphClient, clear_table_goal, reset_scene, wait_future

FAST = 1.0e6


def plan_latency(client: GraphClient, method: str, calls: int, whole_table: bool = False) -> list[float]:
    from od_interfaces_py.srv import PlanClearTable

    plan = client.node.create_client(PlanClearTable, "/od/plan_clear_table")
    if not plan.wait_for_service(timeout_sec=10.0):
        raise RuntimeError("/od/plan_clear_table is not available")
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        reply = wait_future(plan.call_async(PlanClearTable.Request(method=method, whole_table=whole_table)), 60.0,
                            what="plan reply")
        times.append(time.perf_counter() - t0)
        if not reply.success:
            raise RuntimeError(f"planning failed: {reply.message}")
    return times


def wait_for_objects(client: GraphClient, topic: str, after, timeout_s: float = 30.0) -> None:
    """Wait until ``topic`` (latched ObjectPoseArray) has a message stamped at or after ``after``."""
    import threading

    from rclpy.time import Time

    from od_grasp_planner.ros.qos import LATCHED
    from od_interfaces_py.msg import ObjectPoseArray

    after_ns, seen = Time.from_msg(after).nanoseconds, threading.Event()

    def on_objects(msg) -> None:
        if Time.from_msg(msg.header.stamp).nanoseconds >= after_ns:
            seen.set()

    subscription = client.node.create_subscription(ObjectPoseArray, topic, on_objects, LATCHED)
    try:
        if not seen.wait(timeout_s):
            raise RuntimeError(f"no objects on {topic} within {timeout_s:.0f} s of the reset")
    finally:
        client.node.destroy_subscription(subscription)


def headless(objects: int, seed: int, method: str, context, observe: str = "ground_truth", perception_seed: int = 0):
    """(result, wall s) of the headless loop on the scene the sim node drops for (seed, objects),
    observing ground truth or the depth camera through perception (seeded as perception_node)."""
    from od_grasp_planner.clear_table import clear_table
    from od_grasp_planner.in_process_planner import InProcessPlanner
    from od_grasp_sim.benchmark import SceneSpec, make_observer, prepare_world
    from od_grasp_sim.execution import BulletBackend

    world, _ = prepare_world(SceneSpec(objects, 0), context.catalogue, seed)
    try:
        t0 = time.perf_counter()
        result = clear_table(make_observer(world, observe, perception_seed), BulletBackend(world),
                             InProcessPlanner(context), method)
        return result, time.perf_counter() - t0
    finally:
        world.close()


def in_process_plan(objects: int, seed: int, method: str, context, calls: int,
                    whole_table: bool = False) -> list[float]:
    from od_grasp_planner.pipeline import plan_table
    from od_grasp_planner.robot_description import HOME_JOINTS
    from od_grasp_planner.sequence_planning import plan_sequence
    from od_grasp_sim.benchmark import SceneSpec, prepare_world

    world, scene = prepare_world(SceneSpec(objects, 0), context.catalogue, seed)
    world.close()
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        (plan_sequence if whole_table else plan_table)(scene, method, HOME_JOINTS, context)
        times.append(time.perf_counter() - t0)
    return times


def _spread(values: list[float]) -> str:
    ms = [v * 1000 for v in values]
    return f"median {statistics.median(ms):.1f} ms (min {min(ms):.1f}, max {max(ms):.1f})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="graph_benchmark", description=__doc__.split("\n")[0])
    parser.add_argument("--objects", type=int, default=6)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--method", default="od", choices=("od", "gr"))
    parser.add_argument("--plan-calls", type=int, default=10)
    parser.add_argument("--fall-prediction", choices=("on", "off"), default="on",
                        help="screen OD's picks with the fall predictor, in the graph and in process alike")
    parser.add_argument("--plan-only", action="store_true", help="measure the plan services only (no clearing)")
    add_common_arguments(parser)
    args = parser.parse_args(argv)
    args.set.append(f"sim_node.time_scale={FAST}")
    args.set.append(f"planner_node.predict_falls={'true' if args.fall_prediction == 'on' else 'false'}")
    # --perception: the graph plans on /od/objects, the headless loop on the same perception code.
    observe = "perception" if args.perception else "ground_truth"
    perception_seed = int(parse_overrides(args.set).get("perception_node", {}).get("seed", 0))
    from od_grasp_planner.pipeline import PlannerContext

    context = PlannerContext.create()
    if args.fall_prediction == "on":  # the graph's planner_node screens with the same predictor (system.yaml)
        from od_grasp_sim.benchmark import fall_screen

        context.pick_screen = fall_screen(context.catalogue)
    domain = args.domain_id
    if domain is None:
        domain = int(os.environ.get("ROS_DOMAIN_ID", 1 + os.getpid() % 100))
    rows = []
    with Bringup(config_from_args(args), domain, args.log_dir) as graph:
        client = GraphClient(domain)
        try:
            reply = reset_scene(client, args.objects, args.seeds[0], graph=graph)
            wait_for_objects(client, "/od/objects" if args.perception else "/od/sim/ground_truth",
                             reply.objects.header.stamp)
            time.sleep(0.2)  # the planner's subscription gets the same message
            service = plan_latency(client, args.method, args.plan_calls)
            local = in_process_plan(args.objects, args.seeds[0], args.method, context, args.plan_calls)
            print(f"plan ({args.method}, {len(reply.objects.objects)} objects, seed {args.seeds[0]}): "
                  f"service {_spread(service)}; in process {_spread(local)}", flush=True)
            calls = max(1, args.plan_calls // 2)
            service = plan_latency(client, args.method, calls, whole_table=True)
            local = in_process_plan(args.objects, args.seeds[0], args.method, context, calls, whole_table=True)
            print(f"whole-table plan ({args.method}): service {_spread(service)}; in process {_spread(local)}",
                  flush=True)
            for seed in [] if args.plan_only else args.seeds:
                reset_scene(client, args.objects, seed, graph=graph)
                t0 = time.perf_counter()
                _, _, g = clear_table_goal(client, args.method, graph=graph)
                g_wall = time.perf_counter() - t0
                h, h_wall = headless(args.objects, seed, args.method, context, observe, perception_seed)
                rows.append((seed, list(g.picked), list(g.fallen), g_wall, list(h.picked), list(h.fallen), h_wall))
                same = list(g.picked) == list(h.picked) and sorted(g.fallen) == sorted(h.fallen)
                print(f"seed {seed}: graph picked {list(g.picked)} fallen {list(g.fallen)} in {g_wall:.1f} s "
                      f"({g_wall / max(1, len(g.picked)):.2f} s/pick); headless picked {list(h.picked)} fallen "
                      f"{list(h.fallen)} in {h_wall:.1f} s ({h_wall / max(1, len(h.picked)):.2f} s/pick); "
                      f"{'same' if same else 'DIFFERENT'}", flush=True)
        finally:
            client.close()
    if not rows:
        return 0
    g_per = [r[3] / max(1, len(r[1])) for r in rows]
    h_per = [r[6] / max(1, len(r[4])) for r in rows]
    agree = sum(r[1] == r[4] and sorted(r[2]) == sorted(r[5]) for r in rows)
    print(f"per pick: graph {np.mean(g_per):.2f} s, headless {np.mean(h_per):.2f} s (mean over {len(rows)} seeds); "
          f"same picks and fallen on {agree}/{len(rows)} seeds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
