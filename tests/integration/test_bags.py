"""Bags through the graph: capture -> info -> replay on published scenes, the replay bring-up, a
live recording replayed, a killed recorder."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tests.conftest import published_scene_files

pytestmark = [pytest.mark.ros, pytest.mark.integration, pytest.mark.slow]


def _call(client, request, timeout_s: float = 30.0, attempts: int = 4):
    """A service reply, sending the request again when none comes within ``timeout_s`` (on a loaded
    machine a new client can be discovered by the server only after its first request)."""
    import time

    assert client.wait_for_service(timeout_sec=60.0), client.srv_name
    for _ in range(attempts):
        future = client.call_async(request)
        deadline = time.monotonic() + timeout_s
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        if future.done():
            return future.result()
        client.remove_pending_request(future)
    return None


def _env(domain_id: int) -> dict[str, str]:
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain_id))


@pytest.fixture(scope="module")
def published_bag(tmp_path_factory):
    """Two published 4-object scenes captured into one MCAP bag by the od-bag command."""
    files = published_scene_files(4)[:2]
    scenes = tmp_path_factory.mktemp("scenes") / "4"
    scenes.mkdir()
    for f in files:
        (scenes / f.name).write_text(f.read_text())
    bag = tmp_path_factory.mktemp("bags") / "published"
    proc = subprocess.run([sys.executable, "-m", "od_grasp_sim.bag_cli", "capture", "--scene-dir", str(scenes),
                           "--out", str(bag)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return bag, files


def test_capture_info_replay_round_trip_agrees_with_od_plan(published_bag, ros_domain_id):
    bag, files = published_bag
    info = subprocess.run([sys.executable, "-m", "od_grasp_sim.bag_cli", "info", str(bag)],
                          capture_output=True, text=True, timeout=60)
    assert info.returncode == 0, info.stderr
    assert "Scenes:            2" in info.stdout
    assert "4/1 at +0.000 s" in info.stdout and "4/2 at +0.500 s" in info.stdout
    replay = subprocess.run([sys.executable, "-m", "od_grasp_planner.ros.replay", str(bag), "--json"],
                            capture_output=True, text=True, timeout=240, env=_env(ros_domain_id))
    assert replay.returncode == 0, replay.stderr
    docs = [json.loads(line) for line in replay.stdout.splitlines()]
    assert [d["scene"] for d in docs] == ["4/1", "4/2"]
    for doc, scene_file in zip(docs, files, strict=True):
        plan = subprocess.run([sys.executable, "-m", "od_grasp_planner.planning_cli", str(scene_file), "--json"],
                              capture_output=True, text=True, timeout=120)
        expected = json.loads(plan.stdout)
        assert set(doc) == set(expected) | {"scene"}
        assert set(doc["grasp"]) == set(expected["grasp"]) and set(doc["timings_s"]) == set(expected["timings_s"])
        # Published scenes 4/1 and 4/2 are among those where perceived poses give od-plan's plan.
        assert sorted(o["name"] for o in doc["objects"]) == sorted(o["name"] for o in expected["objects"])
        assert doc["order"] == expected["order"] and doc["grasp"]["object"] == expected["grasp"]["object"]


def test_the_replay_bringup_plans_the_replayed_table(published_bag, ros_domain_id, client_node, tmp_path):
    import time

    from od_grasp_planner.bag_files import open_bag
    from od_grasp_planner.bag_types import GROUND_TRUTH_TOPIC
    from od_grasp_planner.ros.bringup import Bringup
    from od_grasp_planner.ros.replay_graph import PLAYER_NODE, replay_system_config
    from od_interfaces_py.srv import PlanClearTable

    bag, _ = published_bag
    with open_bag(bag) as b:
        truths = [{o.name for o in b.decode(t, d).objects} for t, _, d in b.messages([GROUND_TRUTH_TOPIC])]
    config = replay_system_config(bag)
    assert [n.name for n in config.nodes if n.enabled] == [PLAYER_NODE, "perception_node", "planner_node"]
    with Bringup(config, ros_domain_id, tmp_path) as graph:
        client = client_node.create_client(PlanClearTable, "/od/plan_clear_table")
        response, deadline = None, time.monotonic() + 180.0
        while time.monotonic() < deadline:  # the first /od/objects appears once perception has seen a cloud
            response = _call(client, PlanClearTable.Request(method="od"), attempts=2)
            if response is not None and response.success:
                break
        assert response is not None and response.success, response.message if response else "no answer"
        assert set(response.plan.order) in truths  # the looping player's table, one of the bag's scenes
        assert not graph.dead()


def _wait(predicate, timeout_s: float) -> bool:
    import time

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


def test_a_bag_recorded_from_the_live_graph_replays_into_a_fresh_graph_with_the_same_plan(
        ros_domain_id, client_node, tmp_path, monkeypatch, catalogue):
    import threading
    import time

    from rclpy.serialization import deserialize_message

    from od_grasp_planner.bag_files import open_bag
    from od_grasp_planner.bag_types import CLOUD_TOPIC, OBJECTS_TOPIC, PLAN_TOPIC, STATE_TOPICS, stamp_to_ns
    from od_grasp_planner.ros.bringup import Bringup, load_system_config
    from od_grasp_planner.ros.large_data_transport import ENV, PROFILE_XML
    from od_grasp_planner.ros.planner_node import LATCHED
    from od_grasp_planner.ros.process_supervision import NodeProcess, ros_environment
    from od_grasp_planner.ros.replay import ReplayClient
    from od_grasp_planner.ros.replay_graph import replay_system_config
    from od_interfaces_py.msg import GraspPlan, ObjectPoseArray
    from od_interfaces_py.srv import PlanClearTable, ResetScene

    # The live graph's clouds leave sim_node whole (see large_data_transport), so the recorder gets them all.
    profile = tmp_path / "fastdds.xml"
    profile.write_text(PROFILE_XML)
    monkeypatch.setenv(ENV, str(profile))
    live = load_system_config(overrides={"sim_node": {"time_scale": 50.0, "cloud_rate_hz": 2.0},
                                         "planner_node": {"object_source": "perception"}},
                              enable=("perception_node",))
    for node in live.nodes:
        node.enabled = node.enabled and node.name != "executor_node"
    bag = tmp_path / "recorded"
    seen: list[ObjectPoseArray] = []
    client_node.create_subscription(ObjectPoseArray, OBJECTS_TOPIC, seen.append, LATCHED)
    with Bringup(live, ros_domain_id, tmp_path / "live") as graph:
        recorder = NodeProcess("recorder", [sys.executable, "-m", "od_grasp_sim.bag_cli", "record", "--out", str(bag)],
                               ros_environment(ros_domain_id), tmp_path / "recorder.log")
        recorder.start()
        try:
            assert _wait(lambda: all(f"recording {t} " in recorder.log_tail(40) for t in STATE_TOPICS), 90), \
                recorder.log_tail(40)
            scene_text = "leshi 0.62 0.05 0.1 0 0 0 1\nmofang 0.7 -0.06 0.045 0 0 0 1\nbinggan 0.6 -0.08 0.03 0 0 0 1\n"
            reset = client_node.create_client(ResetScene, "/od/sim/reset_scene")
            reply = _call(reset, ResetScene.Request(scene_text=scene_text))
            assert reply is not None and reply.success, reply.message if reply else "no reply"
            after = stamp_to_ns(reply.objects.header.stamp)
            assert _wait(lambda: any(stamp_to_ns(m.header.stamp) > after and len(m.objects) == 3 for m in seen), 120)
            objects = next(m for m in reversed(seen) if stamp_to_ns(m.header.stamp) > after)
            client = client_node.create_client(PlanClearTable, "/od/plan_clear_table")
            live_plan = _call(client, PlanClearTable.Request(method="od", use_given_objects=True, objects=objects))
            assert live_plan is not None and live_plan.success, live_plan.message if live_plan else "no reply"
            assert not graph.dead()
            time.sleep(0.5)  # the latched plan is on its way to the recorder (reliable, matched long ago)
        finally:
            code = recorder.stop()  # never left running, whatever failed above
    assert code == 0, recorder.log_tail(20)
    assert "dropped 0" in recorder.log_tail(5) and "(dropped 1" not in recorder.log_tail(5)

    with open_bag(bag) as recorded:
        assert set(STATE_TOPICS) <= set(recorded.topics)
        plans = [deserialize_message(d, GraspPlan) for _, _, d in recorded.messages([PLAN_TOPIC])]
        assert plans and plans[-1].order == live_plan.plan.order
        clouds = [(t, stamp_to_ns(recorded.decode(CLOUD_TOPIC, d).header.stamp))
                  for _, t, d in recorded.messages([CLOUD_TOPIC])]
        stamp = stamp_to_ns(objects.header.stamp)
        cloud_time = next(t for t, s in clouds if s == stamp)  # the cloud the live plan's objects came from

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    monkeypatch.delenv(ENV)
    with Bringup(replay_system_config(bag, with_player=False), ros_domain_id, tmp_path / "replay"), \
            open_bag(bag) as recorded:
        node = rclpy.create_node(f"test_replayer_{os.getpid()}")
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        try:
            replay = ReplayClient(node, recorded, rate=1.0)
            assert not replay.player.wait_for_subscribers([CLOUD_TOPIC], 20.0)
            replayed_objects = replay.objects_for(cloud_time - 600_000_000, cloud_time + 1, stamp)
            assert replayed_objects is not None and replayed_objects.header.stamp == objects.header.stamp
            assert [o.name for o in replayed_objects.objects] == [o.name for o in objects.objects]
            replayed = replay.plan(replayed_objects, "od")
        finally:
            executor.shutdown(timeout_sec=2.0)
            spinner.join(timeout=5.0)
            node.destroy_node()
    assert replayed is not None and replayed.success, replayed.message if replayed else "no answer"
    assert replayed.plan.order == live_plan.plan.order
    assert replayed.plan.grasps[0].object_name == live_plan.plan.grasps[0].object_name
    assert replayed.plan.grasps[0].grasp_id == live_plan.plan.grasps[0].grasp_id


def test_a_recorder_killed_with_sigkill_leaves_a_bag_readable_to_its_last_flush(published_bag, ros_domain_id, tmp_path):
    import signal
    import time

    from od_grasp_planner.bag_files import open_bag, partial_path
    from od_grasp_planner.bag_recovery import reindex
    from od_grasp_planner.bag_types import CLOUD_TOPIC, JOINT_STATES_TOPIC, SCENE_TOPIC
    from od_grasp_planner.ros.process_supervision import NodeProcess, ros_environment

    source, _ = published_bag
    out = tmp_path / "killed"
    env = ros_environment(ros_domain_id)
    recorder = NodeProcess("recorder", [sys.executable, "-m", "od_grasp_sim.bag_cli", "record", "--out", str(out),
                                        "--topics", CLOUD_TOPIC, JOINT_STATES_TOPIC, SCENE_TOPIC],
                           env, tmp_path / "recorder.log")
    player = NodeProcess("player", [sys.executable, "-m", "od_grasp_sim.bag_cli", "play", str(source), "--loop"],
                         env, tmp_path / "player.log")
    recorder.start()
    try:
        player.start()
        assert _wait(lambda: all(f"recording {t} " in recorder.log_tail(20)
                                 for t in (CLOUD_TOPIC, JOINT_STATES_TOPIC, SCENE_TOPIC)), 30), recorder.log_tail(20)
        time.sleep(2.5)  # a few flush periods (0.5 s) of a playing loop
        recorder.popen.send_signal(signal.SIGKILL)
        recorder.popen.wait(10)
    finally:
        player.stop()
        recorder.stop()
    assert not out.exists() and partial_path(out).is_dir()
    with open_bag(partial_path(out)) as bag:
        assert not bag.finished and bag.topics[JOINT_STATES_TOPIC].count >= 5
        for topic, _, data in bag.messages():
            bag.decode(topic, data)  # every recovered message is whole
    with reindex(partial_path(out), out) as finished:
        assert finished.finished and finished.message_count > 0
