"""Bags against rclpy: type hashes as publishers announce them, payloads through rclpy's deserialiser."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.ros


def test_typestore_hashes_equal_the_hashes_rclpy_publishers_announce(client_node):
    from od_grasp_planner.bag_types import TOPICS, load_typestore
    from od_grasp_planner.ros.bag_qos import message_class, profile_from_offered

    store = load_typestore()
    checked = 0
    for k, spec in enumerate(TOPICS.values()):
        if spec.msgtype.startswith("tf2_msgs/"):
            continue  # no tf2_msgs Python package among the PyPI wheels
        topic = f"/test_bag_hash_{k}"
        pub = client_node.create_publisher(message_class(spec.msgtype), topic, profile_from_offered([spec.qos]))
        info = client_node.get_publishers_info_by_topic(topic)
        assert str(info[0].topic_type_hash) == store.hash_rihs01(spec.msgtype), spec.msgtype
        client_node.destroy_publisher(pub)
        checked += 1
    assert checked >= 6


def test_captured_messages_deserialise_into_the_real_classes_and_match_sim_node_layout(tmp_path, catalogue):
    from geometry_msgs.msg import TransformStamped
    from rclpy.serialization import deserialize_message, serialize_message

    from od_grasp_planner import bag_types as bt
    from od_grasp_planner.bag_files import open_bag
    from od_grasp_planner.ros import msg_conversions as mc
    from od_grasp_planner.ros.bag_qos import message_class
    from od_grasp_planner.scene_files import parse_scene_text
    from od_grasp_sim.capture_sources import SceneSource
    from od_grasp_sim.scene_capture import capture_bag, settle_source
    from od_perception.ros.cloud_reading import read_xyz

    scene = parse_scene_text("leshi 0.62 0.05 0.1 0 0 0 1\nmofang 0.7 -0.06 0.045 0 0 0 1\n", catalogue)
    source = SceneSource("test/1", scene=scene)
    capture_bag([source], tmp_path / "bag", catalogue, "sqlite3")
    world = settle_source(source, catalogue)
    settled = world.object_poses()
    world.close()

    seen = set()
    with open_bag(tmp_path / "bag") as bag:
        for topic, _, data in bag.messages():
            seen.add(topic)
            if topic == bt.TF_STATIC_TOPIC:  # decoded by rosbags; each transform through rclpy
                tf = bag.decode(topic, data)
                stamped = deserialize_message(bt.serialize(tf.transforms[0], "geometry_msgs/msg/TransformStamped"),
                                              TransformStamped)
                assert (stamped.header.frame_id, stamped.child_frame_id) == ("world", "camera_optical")
                assert stamped.transform.translation.z == pytest.approx(0.85)
                continue
            msg = deserialize_message(data, message_class(bag.topics[topic].msgtype))
            if topic == bt.CLOUD_TOPIC:
                points = read_xyz(msg)
                assert len(points) > 10000
                assert msg == mc.points_to_cloud(points, msg.header.stamp)  # sim_node's layout, field for field
            elif topic == bt.GROUND_TRUTH_TOPIC:
                assert msg == mc.scene_to_msg(settled, catalogue, msg.header.stamp)
            elif topic == bt.JOINT_STATES_TOPIC:
                assert np.allclose(mc.arm_positions_from_joint_state(msg), [0.0, -0.52, 1.13, 0.0, 0.52, 0.0],
                                   atol=1e-3)
            elif topic == bt.SCENE_TOPIC:
                assert msg.data == "test/1"
            # rclpy re-serialises to bytes that decode to the same message (never compare raw bytes)
            assert deserialize_message(serialize_message(msg), type(msg)) == msg
    assert seen == {bt.TF_STATIC_TOPIC, bt.CLOUD_TOPIC, bt.GROUND_TRUTH_TOPIC, bt.JOINT_STATES_TOPIC, bt.SCENE_TOPIC}
