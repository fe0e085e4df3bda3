"""Objects outside the catalogue (issue 18) cross the messages by name: ObjectPose.name is the
primitive name (shape and size), id 0; a planner-side Scene gets the same model back."""

import numpy as np
import pytest

pytest.importorskip("rclpy")

from od_grasp_planner.object_catalogue import load_catalogue  # noqa: E402
from od_grasp_planner.ros.msg_conversions import msg_to_scene, scene_to_msg  # noqa: E402
from od_grasp_planner.scene_files import Scene, SceneObject  # noqa: E402


def test_a_fitted_primitive_round_trips_through_object_pose_array():
    catalogue = load_catalogue()
    name = "unknown-p1-cylinder-81x110mm"
    scene = Scene([SceneObject("leshi", np.array([0.65, 0.0, 0.123, 0, 0, 0, 1.0])),
                   SceneObject(name, np.array([0.6, 0.1, 0.075, 0, 0, 0, 1.0]))])
    msg = scene_to_msg(scene, catalogue)
    assert [o.name for o in msg.objects] == ["leshi", name] and msg.objects[1].id == 0
    back = msg_to_scene(msg, catalogue)
    assert back.names == scene.names and np.allclose(back.get(name).pose, scene.get(name).pose)
    assert catalogue.get(back.names[1]).radius == 0.0405
