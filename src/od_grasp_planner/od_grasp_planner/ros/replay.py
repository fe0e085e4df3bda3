"""od-replay: plan every scene of a bag through the replay graph (perception_node + planner_node).

    od-replay BAG [--method od|gr] [--json] [--rate R] [--domain-id N] [--timings]

Brings up perception_node and planner_node (``replay_graph``; no simulator, no executor), then
for each scene of the bag (the stretches opened by /od/scene; a bag without them is one scene
named after it): plays the stretch at its recorded timing (``--rate``), waits for perception's
/od/objects stamped with the stretch's last cloud (a best-effort cloud lost on the way is
published again, the same bytes, every ``RESEND_S``), and calls /od/plan_clear_table with those
objects and the replayed /joint_states. Prints one line per scene: with --json the plan in
exactly `od-plan --json`'s schema plus ``"scene": <label>``. Exit codes: 0, 2 for a bad bag
(one line naming it), 1 when the graph failed (no objects from perception within the deadline).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

from od_grasp_planner.bag_files import Bag, BagError, open_bag, scene_marks
from od_grasp_planner.bag_types import CLOUD_TOPIC, JOINT_STATES_TOPIC, OBJECTS_TOPIC, stamp_to_ns
from od_grasp_planner.cli_output import quiet_on_broken_pipe

RESEND_S = 1.5
OBJECTS_TIMEOUT_S = 60.0
PLAN_TIMEOUT_S = 30.0


def scene_stretches(bag: Bag) -> list[tuple[str, int, int | None]]:
    """(label, start ns, stop ns or None for the bag's end) of each scene."""
    marks = scene_marks(bag) or [(bag.path.name, bag.start_ns)]
    return [(label, start, marks[k + 1][1] if k + 1 < len(marks) else None) for k, (label, start) in enumerate(marks)]


class ReplayClient:
    """The in-process side of od-replay: the player, an /od/objects listener and the plan client."""

    def __init__(self, node, bag: Bag, rate: float):
        from od_grasp_planner.ros.bag_player import BagPlayer
        from od_grasp_planner.ros.planner_node import LATCHED
        from od_interfaces_py.msg import ObjectPoseArray
        from od_interfaces_py.srv import PlanClearTable

        self.node, self.bag = node, bag
        self.player = BagPlayer(node, bag, rate=rate)
        self._objects: dict[int, object] = {}
        self._cond = threading.Condition()
        node.create_subscription(ObjectPoseArray, OBJECTS_TOPIC, self._on_objects, LATCHED)
        self.client = node.create_client(PlanClearTable, "/od/plan_clear_table")
        self._request_type = PlanClearTable.Request

    def _on_objects(self, msg) -> None:
        with self._cond:
            self._objects[stamp_to_ns(msg.header.stamp)] = msg
            self._cond.notify_all()

    def _wait_objects(self, stamps: set[int], timeout_s: float):
        with self._cond:
            self._cond.wait_for(lambda: any(s in self._objects for s in stamps), timeout_s)
            found = [self._objects[s] for s in sorted(stamps) if s in self._objects]
        return found[-1] if found else None

    def objects_for(self, start: int, stop: int | None, cloud_stamp_ns: int | None = None):
        """Play the stretch; return perception's objects for its last cloud (or the cloud stamped
        ``cloud_stamp_ns``), resending that cloud while none arrive; None at the deadline."""
        clouds = [(stamp_to_ns(self.bag.decode(CLOUD_TOPIC, d).header.stamp), d)
                  for _, _, d in self.bag.messages([CLOUD_TOPIC], start, stop)]
        if cloud_stamp_ns is not None:
            clouds = [c for c in clouds if c[0] == cloud_stamp_ns]
        if not clouds:
            raise BagError(f"{self.bag.path}: the stretch from {start} ns has no cloud on {CLOUD_TOPIC}"
                           + (f" stamped {cloud_stamp_ns}" if cloud_stamp_ns is not None else ""))
        stamp, data = clouds[-1]
        self.player.play(start, stop)
        deadline = time.monotonic() + OBJECTS_TIMEOUT_S
        while time.monotonic() < deadline:
            found = self._wait_objects({stamp}, RESEND_S)
            if found is not None:
                return found
            self.player.publishers[CLOUD_TOPIC].publish(data)
        return None

    def plan(self, objects, method: str, attempts: int = 3):
        """The planner's response for ``objects`` (None when no answer came to any attempt).

        A request is sent again when no answer arrives within PLAN_TIMEOUT_S: on a loaded machine a
        client can be discovered by the server only after its first request went out."""
        if not self.client.wait_for_service(timeout_sec=PLAN_TIMEOUT_S):
            return None
        request = self._request_type(method=method, use_given_objects=True, objects=objects)
        for _ in range(attempts):
            future = self.client.call_async(request)
            deadline = time.monotonic() + PLAN_TIMEOUT_S
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.005)
            if future.done():
                return future.result()
            self.client.remove_pending_request(future)
        return None


def plan_json(response, objects_msg, label: str) -> dict:
    """`od-plan --json`'s document for a PlanClearTable response, plus ``scene``."""
    from dataclasses import replace

    from od_grasp_planner.ros import msg_conversions as mc
    from od_grasp_planner.ros import plan_conversions as pc

    plan = replace(pc.msg_to_plan(response.plan), reason=response.message)
    doc = plan.to_json_dict(mc.msg_to_scene(objects_msg))
    doc["scene"] = label
    return doc


def _summary_line(doc: dict) -> str:
    grasp = doc["grasp"]["object"] if doc["grasp"] else "none"
    return (f"{doc['scene']}: {len(doc['objects'])} objects ({', '.join(o['name'] for o in doc['objects'])}); "
            f"order {' -> '.join(doc['order']) or '-'}; first grasp {grasp}; {doc['reason']}")


def _interrupt_all(graph) -> None:
    """SIGINT every node at once (Bringup.stop then waits for each in turn, escalating if needed)."""
    for proc in graph.processes.values():
        if proc.is_running():
            try:
                os.killpg(proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass


def _run(args, bag: Bag) -> int:
    import rclpy
    from rclpy.executors import MultiThreadedExecutor

    from od_grasp_planner.ros.bringup import Bringup, BringupError
    from od_grasp_planner.ros.large_data_transport import use_large_data_profile
    from od_grasp_planner.ros.replay_graph import replay_system_config

    # Before any participant of this process exists (Fast DDS reads the file once); the nodes inherit it.
    use_large_data_profile()
    config = replay_system_config(args.bag, with_player=False)
    domain = args.domain_id if args.domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "0"))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    t0 = time.perf_counter()
    # The client's participant first, so that discovery runs while the nodes start (the shared-memory
    # clean-up of the bring-up keeps a live participant's files).
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node(f"od_replay_{os.getpid()}", context=context)
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    graph, phases = None, {}
    try:
        client = ReplayClient(node, bag, args.rate)
        try:
            graph = Bringup(config, domain)
            graph.start()
        except BringupError as exc:
            print(f"od-replay: {exc}", file=sys.stderr)
            return 1
        phases["bring-up"] = time.perf_counter() - t0
        # The planner's start joints come from the replayed /joint_states: its subscription must match first.
        client.player.wait_for_subscribers([CLOUD_TOPIC, JOINT_STATES_TOPIC], 30.0)
        phases["discovery"] = time.perf_counter() - t0 - sum(phases.values())
        for label, start, stop in scene_stretches(bag):
            t_scene = time.perf_counter()
            objects = client.objects_for(start, stop)
            phases["play + perception"] = phases.get("play + perception", 0.0) + time.perf_counter() - t_scene
            if objects is None:
                print(f"od-replay: {label}: no /od/objects from perception_node within {OBJECTS_TIMEOUT_S:.0f} s "
                      f"(log: {graph.log_dir})", file=sys.stderr)
                return 1
            t_plan = time.perf_counter()
            response = client.plan(objects, args.method)
            phases["plan"] = phases.get("plan", 0.0) + time.perf_counter() - t_plan
            if response is None:
                print(f"od-replay: {label}: /od/plan_clear_table gave no answer", file=sys.stderr)
                return 1
            doc = plan_json(response, objects, label)
            print(json.dumps(doc) if args.json else _summary_line(doc), flush=True)
        return 0
    finally:
        executor.shutdown(timeout_sec=2.0)
        thread.join(timeout=5.0)
        node.destroy_node()
        context.try_shutdown()
        t_stop = time.perf_counter()
        if graph is not None:
            _interrupt_all(graph)
            graph.stop()
        phases["shutdown"] = time.perf_counter() - t_stop
        if args.timings and graph is not None:
            print("od-replay: " + ", ".join(f"{k} {v:.2f} s" for k, v in phases.items())
                  + f"; total {time.perf_counter() - t0:.2f} s", file=sys.stderr)


@quiet_on_broken_pipe
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="od-replay", description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", help="a bag with clouds (od-bag capture or record)")
    parser.add_argument("--method", choices=("od", "gr"), default="od")
    parser.add_argument("--json", action="store_true", help="one od-plan --json document (+ scene) per line")
    parser.add_argument("--rate", type=float, default=1.0, help="playback rate of each scene's stretch")
    parser.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: environment or 0)")
    parser.add_argument("--timings", action="store_true", help="print the wall time of each phase to stderr")
    args = parser.parse_args(argv)
    try:
        bag = open_bag(Path(args.bag))
    except BagError as exc:
        print(f"od-replay: error: {exc}", file=sys.stderr)
        return 2
    try:
        from od_grasp_planner.ros.replay_graph import check_replayable

        check_replayable(bag)
        return _run(args, bag)
    except BagError as exc:
        print(f"od-replay: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    finally:
        bag.close()


if __name__ == "__main__":
    raise SystemExit(main())
