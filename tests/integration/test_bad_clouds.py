"""One bad cloud must not clear a full table (issue 13): an all-NaN PointCloud2 injected as a
clear-table goal starts made perception publish no objects, and the goal succeeded "table
cleared: 0 picked, 0 fallen" with all 3 objects still there. The executor now re-observes an
implausible observation (observation_plausibility.py) before believing it; perception_node marks
such a cloud NO_VALID_POINTS on /od/objects (its status field), which the executor re-observes."""

from __future__ import annotations

import threading
from types import SimpleNamespace

import numpy as np
import pytest

from tests.integration.graphs import perceived_overrides, start_graph

pytestmark = [pytest.mark.ros, pytest.mark.integration, pytest.mark.slow]


@pytest.fixture(scope="module")
def graph(tmp_path_factory, ros_domain_id):
    # Sparse periodic clouds (one per 4 s): the injected cloud is the first the goal sees. After the
    # injected cloud, perception_node has been seen to get sim_node's next periodic clouds only 11 s
    # (a passing CI run) and more than 15 s (a failing one) later; not diagnosed. The re-observation
    # therefore waits up to 40 s here instead of the 15 s of perceived_overrides.
    overrides = perceived_overrides(0.25)
    overrides["executor_node"]["observe_timeout_s"] = 40.0
    yield from start_graph(tmp_path_factory, ros_domain_id, "bad_cloud_logs", overrides,
                           enable=("perception_node",))


def test_one_all_nan_cloud_does_not_clear_a_full_table(graph, client_node):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import PointCloud2

    from od_grasp_planner.ros import msg_conversions as mc
    from od_grasp_planner.ros.demo import clear_table_goal, reset_scene
    from od_interfaces_py.msg import ObjectPoseArray

    client = SimpleNamespace(node=client_node)
    reply = reset_scene(client, 3, 2, graph=graph)
    assert reply.success, reply.message
    names = sorted(o.name for o in reply.objects.objects)
    seen = threading.Event()
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    client_node.create_subscription(
        ObjectPoseArray, "/od/objects", lambda m: seen.set() if sorted(o.name for o in m.objects) == names else None,
        latched)
    assert seen.wait(60.0), "perception never reported the dropped objects"

    cloud_pub = client_node.create_publisher(PointCloud2, "/camera/depth/points", qos_profile_sensor_data)
    injected = threading.Event()

    def on_feedback(msg) -> None:
        if not injected.is_set():  # the goal's first feedback: it is about to observe
            injected.set()
            nan = np.full((1000, 3), np.nan)
            cloud_pub.publish(mc.points_to_cloud(nan, client_node.get_clock().now().to_msg()))

    accepted, _, result = clear_table_goal(client, "od", 1, on_feedback, graph, timeout_s=180.0)
    assert accepted and injected.is_set()
    log = graph.processes["executor_node"].log_tail(200)
    assert "table cleared" not in result.message, f"{result.message}\n{log}"
    assert len(result.picked) == 1 and "max_picks" in result.message, f"{result.message}\n{log}"
    # Re-observed because of the status on /od/objects (NO_VALID_POINTS), not only because it was empty.
    assert "implausible observation (the cloud could not be perceived (NO_VALID_POINTS" in log, log
