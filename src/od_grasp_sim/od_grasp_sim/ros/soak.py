"""Soak: clear-table goals back to back through the node graph, each judged against ground truth.

    python -m od_grasp_sim.ros.soak --goals 200 --seed 0 [--perception] [--out soak.json]

Brings the graph up under od-bringup's supervision (killed nodes are restarted), then for each
goal: a random table (``--objects`` 2..4 by default, random seed), a random method (od / gr) and one
of: a plain goal; a goal cancelled at its second pick's approach; sim_node or planner_node killed
(SIGKILL) at its second pick's approach; (with --perception) an all-NaN cloud injected as the goal
starts and again at its second pick's approach. Every goal must get a result;
soak_checks.goal_problems compares it with the simulator's ground truth. Reports per goal (and,
with --out, one JSON line per goal in OUT.jsonl as it ends), then the totals: results received,
results matching ground truth, the memory (RSS) growth of every node process incarnation
(soak_memory.py: a restarted node is a new process), the time from each kill to its goal's
result, and the Fast DDS shared-memory files left in /dev/shm after the graph stopped (that no
live process holds and that were not there before the soak: the machine may be shared).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from od_grasp_planner.ros.bringup import Bringup, load_system_config, raise_keyboard_interrupt
from od_grasp_planner.ros.demo import GraphClient, wait_future
from od_grasp_planner.ros.graph_supervision import GraphSupervision
from od_grasp_planner.ros.process_supervision import RUNNING, RestartPolicy, remove_stale_shm_files
from od_grasp_sim.soak_checks import goal_problems
from od_grasp_sim.soak_memory import MemoryLog, rss_kib

KINDS = ("plain", "cancel", "kill_sim", "kill_planner", "bad_cloud")
WEIGHTS = {"plain": 0.55, "cancel": 0.15, "kill_sim": 0.075, "kill_planner": 0.075, "bad_cloud": 0.15}
KILLED = {"kill_sim": "sim_node", "kill_planner": "planner_node"}
GOAL_TIMEOUT_S = 300.0


@dataclass
class GoalOutcome:
    index: int
    kind: str
    method: str
    objects: int
    seed: int
    initial: list[str] = field(default_factory=list)
    status: str = ""
    message: str = ""
    picked: list[str] = field(default_factory=list)
    fallen: list[str] = field(default_factory=list)
    trials: int = 0
    error_code: int = 0
    event_done: bool = False
    wall_s: float = 0.0
    event_to_result_s: float | None = None  # from the (last) cancel, kill or bad cloud to the result
    problems: list[str] = field(default_factory=list)
    rss_kib: dict[str, list[int | None]] = field(default_factory=dict)  # node -> [pid, VmRSS] after the goal


def stale_shm_files() -> list[str]:
    """Fast DDS shared-memory files whose owner is gone (what a crash leaves behind; the files of
    live participants, of this machine's other graphs too, are not counted)."""
    from od_grasp_planner.ros import process_supervision as ps

    return sorted(p.name for p in ps.stale_shm_files())


class Soak:
    def __init__(self, graph: Bringup, client: GraphClient, perception: bool):
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import PointCloud2

        from od_grasp_planner.ros.ros_backend import LATCHED
        from od_interfaces_py.msg import ObjectPoseArray

        self.graph, self.client, self.perception = graph, client, perception
        self.supervision = GraphSupervision(graph, RestartPolicy(max_restarts=10_000), out=sys.stderr)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._supervise, daemon=True)
        self._truth = None
        client.node.create_subscription(ObjectPoseArray, "/od/sim/ground_truth", self._on_truth, LATCHED)
        self.cloud_pub = client.node.create_publisher(PointCloud2, "/camera/depth/points", qos_profile_sensor_data)
        from od_grasp_planner.ros.action_client import SafeActionClient
        from od_interfaces_py.action import ClearTable
        from od_interfaces_py.srv import ResetScene

        # One client each for the whole soak: destroying clients the executor may still be serving
        # left the soak's own executor unable to complete any future (seen after goal 28 of 60).
        self.action = SafeActionClient(client.node, ClearTable, "/od/clear_table")
        self.reset_client = client.node.create_client(ResetScene, "/od/sim/reset_scene")

    def _supervise(self) -> None:
        while not self._stop.is_set():
            self.supervision.step()
            time.sleep(0.2)

    def _on_truth(self, msg) -> None:
        self._truth = (msg, time.monotonic())

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=120)

    def reset(self, objects: int, seed: int) -> list[str]:
        """Reset until it succeeds (a restarted node may take a while to be served); object names."""
        from od_interfaces_py.srv import ResetScene

        future = None

        deadline = time.monotonic() + 180.0
        last = "no reply"
        while True:
            try:
                if self.reset_client.wait_for_service(timeout_sec=10.0):
                    future = self.reset_client.call_async(ResetScene.Request(num_objects=objects, seed=seed))
                    reply = wait_future(future, 30.0)
                    if reply.success:
                        return sorted(o.name for o in reply.objects.objects)
                    last = reply.message
                    if reply.error_code == ResetScene.Response.OBJECTS_OFF_TABLE:
                        seed += 1_000_003
            except RuntimeError as exc:
                last = str(exc)
                self.reset_client.remove_pending_request(future)
            if time.monotonic() > deadline:
                raise RuntimeError(f"the simulator did not accept a reset for 180 s (last: {last})")
            time.sleep(1.0)

    def run_goal(self, outcome: GoalOutcome) -> GoalOutcome:
        from action_msgs.msg import GoalStatus

        from od_interfaces_py.action import ClearTable

        try:
            outcome.initial = self.reset(outcome.objects, outcome.seed)
        except RuntimeError as exc:
            outcome.status, outcome.problems = "NO RESET", [str(exc)]
            return outcome
        killed = KILLED.get(outcome.kind)
        restarts_before = self.supervision.supervisor.health[killed].restarts if killed else 0
        handle_box: list = []

        event_at: list[float] = []
        clouds: list[float] = []

        def on_feedback(msg) -> None:
            stage = msg.feedback.stage
            if outcome.event_done:
                return
            if outcome.kind == "bad_cloud" and not clouds:
                clouds.append(time.monotonic())
                self._inject_nan_cloud()  # as the goal starts
                return
            if not (stage == "approach" and msg.feedback.picked_count >= min(1, len(outcome.initial) - 1)):
                return  # cancel, kill and the second cloud at the second pick's approach (the first pick is kept)
            if outcome.kind == "bad_cloud":
                self._inject_nan_cloud()
            elif outcome.kind == "cancel" and handle_box:
                handle_box[0].cancel_goal_async()
            elif killed:
                os.kill(self.graph.processes[killed].pid, signal.SIGKILL)
            else:
                return
            outcome.event_done = True
            event_at.append(time.monotonic())

        action = self.action
        t0 = time.monotonic()
        try:
            if not action.wait_for_server(timeout_sec=30.0):
                raise RuntimeError("/od/clear_table is not available")
            handle = wait_future(action.send_goal_async(ClearTable.Goal(method=outcome.method),
                                                        feedback_callback=on_feedback), 30.0, what="goal response")
            handle_box.append(handle)
            if not handle.accepted:
                outcome.status, outcome.problems = "REJECTED", ["the goal was rejected"]
                return outcome
            result = wait_future(handle.get_result_async(), GOAL_TIMEOUT_S, what="clear-table result")
        except RuntimeError as exc:
            outcome.status, outcome.problems = "NO RESULT", [f"no result: {exc}"]
            return outcome
        outcome.wall_s = time.monotonic() - t0
        if event_at:
            outcome.event_to_result_s = round(time.monotonic() - event_at[0], 2)
        names = {GoalStatus.STATUS_SUCCEEDED: "SUCCEEDED", GoalStatus.STATUS_ABORTED: "ABORTED",
                 GoalStatus.STATUS_CANCELED: "CANCELED"}
        outcome.status = names.get(result.status, str(result.status))
        r = result.result
        outcome.message, outcome.picked, outcome.fallen = r.message, list(r.picked), list(r.fallen)
        outcome.trials, outcome.error_code = int(r.trials), int(r.error_code)
        if killed and outcome.event_done:
            self._await_restart(killed, restarts_before)
        on_table = None if outcome.kind == "kill_sim" and outcome.event_done else self._ground_truth_after()
        complete = outcome.status in ("SUCCEEDED", "ABORTED") and not (killed and outcome.event_done)
        outcome.problems = goal_problems(outcome.initial, outcome.picked, outcome.fallen,
                                         outcome.status == "SUCCEEDED", on_table, complete)
        return outcome

    def _inject_nan_cloud(self) -> None:
        from od_grasp_planner.ros import msg_conversions as mc

        self.cloud_pub.publish(mc.points_to_cloud(np.full((1000, 3), np.nan),
                                                  self.client.node.get_clock().now().to_msg()))

    def _await_restart(self, name: str, restarts_before: int, timeout_s: float = 120.0) -> None:
        deadline = time.monotonic() + timeout_s
        health = self.supervision.supervisor.health[name]
        while not (health.state == RUNNING and health.restarts > restarts_before):
            if time.monotonic() > deadline:
                raise RuntimeError(f"{name} was not restarted within {timeout_s:.0f} s")
            time.sleep(0.2)

    def _ground_truth_after(self) -> list[str] | None:
        time.sleep(0.5)  # the observation published after the goal's last motion
        truth = self._truth
        return None if truth is None else sorted(o.name for o in truth[0].objects)

    def sample_memory(self, outcome: GoalOutcome, memory: MemoryLog) -> None:
        for name, proc in self.graph.processes.items():
            kib = rss_kib(proc.pid) if proc.pid is not None else None
            outcome.rss_kib[name] = [proc.pid, kib]
            memory.sample(name, proc.pid, kib)


def plan_goals(count: int, seed: int, perception: bool, allowed: tuple[str, ...] = KINDS,
               objects: tuple[int, int] = (2, 4)) -> list[GoalOutcome]:
    rng = np.random.default_rng(seed)
    kinds = [k for k in allowed if perception or k != "bad_cloud"]
    weights = np.array([WEIGHTS[k] for k in kinds])
    goals = []
    for k in range(count):
        kind = str(rng.choice(kinds, p=weights / weights.sum())) if k or "plain" not in kinds else "plain"
        method, count = str(rng.choice(["od", "gr"])), int(rng.integers(objects[0], objects[1] + 1))
        goals.append(GoalOutcome(k + 1, kind, method, count, int(rng.integers(0, 2**31 - 1))))
    return goals


def summarise(goals: list[GoalOutcome], memory: MemoryLog, leftovers: list[str], wall_s: float) -> dict:
    to_result = {}
    for kind in ("cancel", "kill_sim", "kill_planner", "bad_cloud"):
        times = sorted(g.event_to_result_s for g in goals if g.kind == kind and g.event_to_result_s is not None)
        if times:
            to_result[kind] = {"count": len(times), "median_s": times[len(times) // 2], "max_s": times[-1]}
    return {
        "goals": len(goals),
        "by_kind": {k: sum(g.kind == k for g in goals) for k in KINDS},
        "events_done": sum(g.event_done for g in goals),
        "results_received": sum(g.status not in ("NO RESULT", "NO RESET", "REJECTED", "") for g in goals),
        "matching_ground_truth": sum(not g.problems for g in goals),
        "statuses": {s: sum(g.status == s for g in goals) for s in sorted({g.status for g in goals})},
        "picked": sum(len(g.picked) for g in goals), "fallen": sum(len(g.fallen) for g in goals),
        "objects": sum(len(g.initial) for g in goals),
        "error_codes": {str(c): sum(g.error_code == c for g in goals) for c in sorted({g.error_code for g in goals})},
        "event_to_result": to_result,
        "rss_growth_percent": memory.growth_percent(), "rss_incarnations": memory.report(),
        "shm_files_left": leftovers, "wall_s": round(wall_s, 1),
        "failures": [asdict(g) for g in goals if g.problems],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="od-soak", description=__doc__.split("\n")[0])
    parser.add_argument("--goals", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--perception", action="store_true", help="plan on perception_node (bad clouds injected)")
    parser.add_argument("--time-scale", type=float, default=50.0)
    parser.add_argument("--cloud-rate-hz", type=float, default=1.0,
                        help="--perception: sim_node's periodic clouds besides those after each motion (a "
                             "re-observation waits for a newer capture)")
    parser.add_argument("--domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    parser.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS, help="goal kinds to draw from")
    parser.add_argument("--warmup", type=int, default=5,
                        help="goals of each node process before its memory baseline is taken")
    parser.add_argument("--objects", type=int, nargs=2, default=(2, 4), metavar=("MIN", "MAX"),
                        help="objects per random table")
    parser.add_argument("--out", help="write the summary and every goal as JSON here")
    parser.add_argument("--log-dir")
    args = parser.parse_args(argv)
    source = {"object_source": "perception"} if args.perception else {}
    clouds = {"cloud_rate_hz": args.cloud_rate_hz} if args.perception else {}
    overrides = {"sim_node": {"time_scale": args.time_scale, **clouds},
                 "planner_node": dict(source), "executor_node": {**source, "observe_timeout_s": 15.0}}
    config = load_system_config(overrides=overrides, enable=("perception_node",) if args.perception else ())
    goals = plan_goals(args.goals, args.seed, args.perception, tuple(args.kinds), tuple(args.objects))
    shm_before = set(stale_shm_files())
    t0 = time.monotonic()
    graph = Bringup(config, args.domain_id, args.log_dir)
    graph.start()
    client = GraphClient(graph.domain_id)
    soak = Soak(graph, client, args.perception)
    soak.start()
    memory = MemoryLog(args.warmup)
    lines = open(f"{args.out}.jsonl", "w") if args.out else None  # noqa: SIM115 - closed below
    # Ctrl-C or SIGTERM ends the soak with a summary of the goals run (rclpy's own SIGINT handler
    # swallowed Ctrl-C: a soak went on with its next goal).
    signal.signal(signal.SIGINT, raise_keyboard_interrupt)
    signal.signal(signal.SIGTERM, raise_keyboard_interrupt)
    planned, goals, interrupted = goals, [], False
    try:
        for goal in planned:
            soak.run_goal(goal)
            goals.append(goal)
            soak.sample_memory(goal, memory)
            if lines:
                lines.write(json.dumps(asdict(goal)) + "\n")
                lines.flush()
            print(f"goal {goal.index}/{len(planned)} {goal.kind:<12} {goal.method} {goal.objects} objects "
                  f"(seed {goal.seed}): {goal.status} in {goal.wall_s:.1f} s, picked {goal.picked}, fallen "
                  f"{goal.fallen}: {goal.message}" + (f"; PROBLEMS: {goal.problems}" if goal.problems else ""),
                  flush=True)
    except KeyboardInterrupt:
        interrupted = True  # the goal under way has no result and is not counted
        print(f"od-soak: interrupted after {len(goals)} goals; summarising them", flush=True)
    finally:
        if lines:
            lines.close()
        soak.stop()
        client.close()
        graph.stop()
    remove_stale_shm_files()
    leftovers = sorted(set(stale_shm_files()) - shm_before)
    summary = summarise(goals, memory, leftovers, time.monotonic() - t0)
    summary["warmup_goals"], summary["interrupted"] = args.warmup, interrupted
    summary["goals_detail"] = [asdict(g) for g in goals] if args.out else None
    if args.out:
        with open(args.out, "w") as f:
            json.dump(summary, f, indent=1)
    summary.pop("goals_detail")
    print(json.dumps(summary, indent=1))
    return 0 if summary["matching_ground_truth"] == len(planned) else 1


if __name__ == "__main__":
    raise SystemExit(main())
