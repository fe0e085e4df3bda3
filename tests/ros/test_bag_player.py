"""The player in one process: recorded QoS, recorded order and timing, /clock in bag time."""

from __future__ import annotations

import threading

import pytest

pytestmark = pytest.mark.ros


def _wait(predicate, timeout_s: float) -> bool:
    import time

    deadline = time.monotonic() + timeout_s
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.01)
    return predicate()


def test_player_publishes_in_order_with_recorded_qos_and_clock(tmp_path, client_node, catalogue):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    from od_grasp_planner import bag_types as bt
    from od_grasp_planner.bag_files import BagWriter, open_bag
    from od_grasp_planner.ros.bag_player import BagPlayer

    t0 = 1_700_000_000_000_000_000
    with BagWriter(tmp_path / "bag") as writer:
        writer.add_topic(bt.SCENE_TOPIC)
        for k in range(3):
            writer.write_message(bt.SCENE_TOPIC, t0 + k * 200_000_000, bt.string_message(f"s{k}"))
    labels, clocks = [], []
    done = threading.Event()
    # Depth 10: a depth-1 queue kept only the newest label when the callback ran late (CI: ['s0', 's2']).
    latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

    def on_label(msg):
        labels.append(msg.data)
        if len(labels) == 3:
            done.set()

    client_node.create_subscription(String, bt.SCENE_TOPIC, on_label, latched)
    client_node.create_subscription(Clock, bt.CLOCK_TOPIC, lambda m: clocks.append(bt.stamp_to_ns(m.clock)),
                                    QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    with open_bag(tmp_path / "bag") as bag:
        player = BagPlayer(client_node, bag, clock=True)
        info = client_node.get_publishers_info_by_topic(bt.SCENE_TOPIC)
        assert info[0].qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert not player.wait_for_subscribers([bt.SCENE_TOPIC], 20.0)
        assert _wait(lambda: player.clock_pub.get_subscription_count() > 0, 20.0)
        stats = player.play()
    assert done.wait(20.0), labels
    assert labels == ["s0", "s1", "s2"]
    assert stats.count == 3 and stats.bag_ns == [t0, t0 + 200_000_000, t0 + 400_000_000]
    # Recorded timing kept: no message leaves before its schedule (a player that ignored the 0.2 s
    # intervals would be 0.2 and 0.4 s early). Lateness is not bounded here: it grows with the
    # machine's load (CI: 0.15 s), and the timing figures come from play_benchmark, not tests.
    assert all(e > -0.005 for e in stats.lateness_s()), stats.lateness_s()
    assert clocks and all(t0 <= c <= t0 + 400_000_000 for c in clocks)
