"""perception_node with a second camera: /camera2/depth/points is heard and fused (second_view
always), finds the object the first camera cannot see, and a stale or missing second cloud gives a
warning and the first view's result."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402

from od_grasp_planner.object_catalogue import load_catalogue  # noqa: E402
from od_grasp_planner.ros import msg_conversions as mc  # noqa: E402
from od_perception.ros.second_view_input import SECOND_CLOUD_TOPIC  # noqa: E402
from od_perception.synthetic_clouds import render_scene  # noqa: E402
from tests.unit.test_view_fusion import FIRST, SCENE, SECOND  # noqa: E402

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def clouds():
    cat = load_catalogue()
    # The node's second_camera_position_m is sim.yaml's second camera, SECOND's eye.
    return render_scene(SCENE, cat, FIRST, seed=1).points_world, render_scene(SCENE, cat, SECOND, seed=2).points_world


@pytest.fixture
def node(perception_node):
    return perception_node


def _stamp(sec: int) -> Time:
    return Time(sec=sec, nanosec=0)


def _names(node) -> list[str]:
    return sorted(o.name for o in node.published.pop().objects)


def test_the_second_cloud_arrives_on_its_topic_and_is_fused(node, client_node, clouds):
    first, second = clouds
    assert SECOND_CLOUD_TOPIC in [s.topic_name for s in node.subscriptions]
    pub = client_node.create_publisher(PointCloud2, SECOND_CLOUD_TOPIC, qos_profile_sensor_data)
    deadline = time.monotonic() + 30.0
    while node.second.view_for(_stamp(100), node.perception)[1] is not None and time.monotonic() < deadline:
        pub.publish(mc.points_to_cloud(second, _stamp(100)))
        time.sleep(0.5)
    assert node.second.view_for(_stamp(100), node.perception)[1] is None, "no second cloud heard in 30 s"

    node._process(mc.points_to_cloud(first, _stamp(100)))  # second_view off (default): the first view only
    assert _names(node) == ["leshi", "wangwang"]
    node.set_parameters([Parameter("second_view", value="always")])
    node._process(mc.points_to_cloud(first, _stamp(100)))
    assert _names(node) == ["leshi", "mofang", "wangwang"]
    assert node.warnings == []


def test_a_stale_or_missing_second_cloud_gives_a_warning_and_the_first_views_result(node, clouds):
    first, second = clouds
    node.set_parameters([Parameter("second_view", value="always")])
    node._process(mc.points_to_cloud(first, _stamp(100)))
    assert _names(node) == ["leshi", "wangwang"]
    assert any("no second view received" in w for w in node.warnings), node.warnings
    node.warnings.clear()
    node.second.on_cloud(mc.points_to_cloud(second, _stamp(95)))  # 5 s before the first: the table may differ
    node._process(mc.points_to_cloud(first, _stamp(100)))
    assert _names(node) == ["leshi", "wangwang"]
    assert any("stale cloud" in w and SECOND_CLOUD_TOPIC in w for w in node.warnings), node.warnings
    # The second cloud of the first one's capture is fused even when newer ones have arrived since.
    node.warnings.clear()
    for sec in (99, 100, 101, 102):
        node.second.on_cloud(mc.points_to_cloud(second if sec == 100 else np.zeros((0, 3)), _stamp(sec)))
    node._process(mc.points_to_cloud(first, _stamp(100)))
    assert _names(node) == ["leshi", "mofang", "wangwang"] and node.warnings == []
    assert dataclasses.asdict(node.perception)["max_view_offset_s"] == 0.5
    node.warnings.clear()
    node.set_parameters([Parameter("second_view", value="on_doubt")])  # nothing in doubt: no second view wanted
    node._process(mc.points_to_cloud(first, _stamp(100)))
    assert _names(node) == ["leshi", "wangwang"] and node.warnings == []


def test_sim_node_publishes_the_second_camera_on_its_topic_when_sim_yaml_enables_it(ros_context, client_node,
                                                                                     monkeypatch):
    from od_grasp_sim.ros import sim_node as sim_module
    from od_grasp_sim.sim_config import load_sim_config

    config = load_sim_config()
    assert not config.second_camera.enabled  # off by default: no /camera2 publisher
    enabled = dataclasses.replace(config, second_camera=dataclasses.replace(config.second_camera, enabled=True))
    monkeypatch.setattr(sim_module, "load_sim_config", lambda: enabled)
    sim = sim_module.SimNode()
    try:
        got = {}
        for topic in ("/camera/depth/points", SECOND_CLOUD_TOPIC):
            client_node.create_subscription(PointCloud2, topic, lambda m, t=topic: got.setdefault(t, m),
                                            qos_profile_sensor_data)
        deadline = time.monotonic() + 30.0
        while len(got) < 2 and time.monotonic() < deadline:
            sim._publish_cloud()
            time.sleep(0.5)
        assert len(got) == 2, f"heard only {sorted(got)} in 30 s"
        first, second = (got[t] for t in ("/camera/depth/points", SECOND_CLOUD_TOPIC))
        assert first.header.frame_id == second.header.frame_id == "world"
        assert first.header.stamp == second.header.stamp  # rendered in the same instant
        # Each camera sees more of the table top near it: the second one's table points lean towards
        # world -y (it stands at y = -0.6 m), the first one's are centred in y (it looks along x).
        a, b = (mc_read(m) for m in (first, second))
        assert abs(np.median(a[:, 1])) < 0.01 and np.median(b[:, 1]) < -0.02
    finally:
        sim.close()
        sim.destroy_node()


def mc_read(msg):
    from od_perception.ros.cloud_reading import read_xyz

    pts = read_xyz(msg)
    return pts[np.abs(pts[:, 2] - 0.02) < 0.01]  # the table top
