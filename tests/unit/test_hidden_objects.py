"""od_grasp_sim.hidden_objects: visible fractions from the renderer, and argument errors."""

import numpy as np
import pytest

from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_planner.scene_files import TABLE_TOP_Z, Scene, SceneObject
from od_grasp_sim.bullet_world import BulletWorld
from od_grasp_sim.hidden_objects import main, visible_fractions
from od_grasp_sim.sim_config import load_sim_config


def _standing(cat, name, x, y):
    return SceneObject(name, np.array([x, y, TABLE_TOP_Z + cat.get(name).half_extents[2], 0, 0, 0, 1.0]))


def test_an_object_behind_a_tall_can_is_hidden_in_the_first_camera_and_seen_by_the_second():
    cat = load_catalogue()
    config = load_sim_config()
    with BulletWorld(cat, gui=False, with_robot=False) as world:
        world.load_scene(Scene([_standing(cat, "leshi", 0.62, 0.0), _standing(cat, "mofang", 0.69, 0.0),
                                _standing(cat, "wangwang", 0.60, 0.14)]))
        first = visible_fractions(world, config.make_camera(), ["leshi", "mofang", "wangwang"])
        second = visible_fractions(world, config.make_second_camera(), ["leshi", "mofang", "wangwang"])
        poses = world.object_poses()
    assert first[1] < 0.05 and first[0] > 0.95 and first[2] > 0.95
    assert second[1] > 0.9
    assert np.allclose(poses.objects[1].pose[:3], [0.69, 0.0, TABLE_TOP_Z + 0.03], atol=1e-6)  # restored


@pytest.mark.parametrize("argv", [["--scenes", "0"], ["--objects", "1"], ["--hidden-fraction", "0"]])
def test_bad_arguments_exit_2(argv, capsys):
    assert main(argv) == 2
    assert "hidden_objects" in capsys.readouterr().err
