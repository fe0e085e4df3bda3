"""BulletWorld: table and objects, settling, ground truth, snapshots, independent clients, published scenes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from od_grasp_planner.scene_files import Scene, SceneObject, load_scene_file
from od_grasp_sim.bullet_world import ROLLING_FRICTION, SPINNING_FRICTION, BulletWorld

SCENES = Path(__file__).resolve().parents[2].parent / "shared" / "scenes" / "zhao2021"
UPRIGHT = [0.0, 0.0, 0.0, 1.0]


def test_object_comes_to_rest_on_the_table_top(world, catalogue):
    world.add_object("mofang", [0.65, 0.0, 0.2, *UPRIGHT])
    result = world.settle(max_s=2.0)
    assert result.settled and result.elapsed_s < 2.0
    half = catalogue.get("mofang").half_extents[2]
    assert world.object_pose("mofang")[2] == pytest.approx(0.02 + half, abs=1e-3)


def test_object_off_the_table_falls_to_the_floor_and_leaves_the_scene(world):
    world.add_object("wangwang", [0.0, 1.0, 0.2, *UPRIGHT])
    world.settle(max_s=2.0)
    assert world.object_pose("wangwang")[2] == pytest.approx(0.045, abs=1e-3)  # floor at z = 0
    assert world.object_poses().names == []
    assert world.object_poses(on_table_only=False).names == ["wangwang"]


def test_object_on_the_floor_beside_the_table_is_not_on_the_table(world):
    world.add_object("leshi", [0.9, 0.0, 0.103, *UPRIGHT])  # standing on the floor, 5 cm from the edge
    world.add_object("mofang", [0.8, 0.0, 0.05, *UPRIGHT])  # on the table
    world.settle()
    assert world.object_poses().names == ["mofang"]


def test_friction_parameters_on_objects_and_table(world, catalogue):
    body = world.add_object("leshi", [0.65, 0.0, 0.13, *UPRIGHT])
    for b, mu in ((body, catalogue.get("leshi").friction), (world.table_id, 1.0)):
        info = p.getDynamicsInfo(b, -1, physicsClientId=world.client)
        assert info[1] == pytest.approx(mu)
        assert info[6] == pytest.approx(ROLLING_FRICTION) and info[7] == pytest.approx(SPINNING_FRICTION)
    assert p.getDynamicsInfo(body, -1, physicsClientId=world.client)[0] == pytest.approx(0.1)


def test_load_scene_replaces_objects_and_reports_poses(world):
    world.add_object("mofang", [0.6, 0.0, 0.05, *UPRIGHT])
    scene = Scene([SceneObject("weiquan", np.array([0.6, 0.1, 0.0875, *UPRIGHT])),
                   SceneObject("binggan", np.array([0.7, -0.1, 0.1025, *UPRIGHT]))])
    world.load_scene(scene)
    poses = world.object_poses()
    assert poses.names == ["weiquan", "binggan"]
    for obj in scene.objects:
        np.testing.assert_allclose(poses.get(obj.name).pose, obj.pose, atol=1e-9)


def test_bad_objects_raise(world):
    with pytest.raises(ValueError, match="unknown object"):
        world.add_object("teapot", [0.6, 0, 0.1, *UPRIGHT])
    world.add_object("mofang", [0.6, 0, 0.1, *UPRIGHT])
    with pytest.raises(ValueError, match="already"):
        world.add_object("mofang", [0.6, 0, 0.1, *UPRIGHT])
    with pytest.raises(ValueError, match="7 finite"):
        world.add_object("leshi", [0.6, 0, 0.1])
    with pytest.raises(KeyError):
        world.remove_object("leshi")
    world.remove_object("mofang")
    assert world.object_names == []


def test_joint_positions_round_trip_and_hold_under_gravity(world):
    q = np.array([0.3, -0.2, 0.4, 0.5, -0.6, 0.7])
    world.set_joint_positions(q)
    np.testing.assert_allclose(world.joint_positions(), q, atol=1e-12)
    world.step(240)
    np.testing.assert_allclose(world.joint_positions(), q, atol=2e-3)
    with pytest.raises(ValueError, match="6 finite"):
        world.set_joint_positions(np.zeros(5))


def test_worlds_have_independent_clients(catalogue):
    a, b = BulletWorld(catalogue, with_robot=False), BulletWorld(catalogue, with_robot=False)
    try:
        assert a.client != b.client
        a.add_object("mofang", [0.65, 0.0, 0.3, *UPRIGHT])
        b.add_object("mofang", [0.65, 0.0, 0.3, *UPRIGHT])
        a.step(60)
        assert a.object_pose("mofang")[2] < 0.29
        assert b.object_pose("mofang")[2] == pytest.approx(0.3)
    finally:
        a.close()
        b.close()
    a.close()  # idempotent


def test_fence_keeps_a_sliding_object_in(world):
    world.add_fence()
    world.add_object("mofang", [0.65, 0.0, 0.05, *UPRIGHT])
    p.resetBaseVelocity(world.object_body("mofang"), [3.0, 0.0, 0.0], physicsClientId=world.client)
    world.step(240)
    assert world.object_pose("mofang")[0] < 0.65 + 0.16
    world.remove_fence()
    p.resetBaseVelocity(world.object_body("mofang"), [3.0, 0.0, 0.0], physicsClientId=world.client)
    world.step(240)
    assert world.object_pose("mofang")[0] > 0.85


def test_world_without_robot_refuses_joint_commands(catalogue):
    with BulletWorld(catalogue, with_robot=False) as w, pytest.raises(ValueError, match="with_robot"):
        w.joint_positions()


@pytest.mark.parametrize("n, k", [(3, 1), (3, 22), (3, 33), (4, 2), (4, 20), (4, 49)])
def test_published_scenes_stay_put_after_loading(world, catalogue, n, k):
    path = SCENES / str(n) / f"{k}.txt"
    if not path.is_file():
        pytest.skip(f"published scenes not available ({path} is absent)")
    scene = load_scene_file(path, catalogue)
    world.load_scene(scene)
    world.settle(max_s=2.0)
    world.step(int(1.0 / world.time_step))  # and another second
    after = world.object_poses()
    assert after.names == scene.names
    for obj in scene.objects:
        assert np.linalg.norm(after.get(obj.name).pose[:3] - obj.pose[:3]) < 0.005
