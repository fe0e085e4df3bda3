"""Random drop scenes: the paper's sampling, determinism per seed, settled objects on the table, od-scenes."""

from __future__ import annotations

import numpy as np
import pytest

from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_planner.scene_files import load_scene_file
from od_grasp_planner.transforms import quaternion_to_matrix
from od_grasp_sim.bullet_world import BulletWorld
from od_grasp_sim.scene_generation import DropParams, generate_scene, sample_drop_pose
from od_grasp_sim.scenes_cli import main


@pytest.fixture(scope="module")
def catalogue():
    return load_catalogue()


@pytest.fixture(scope="module")
def world(catalogue):
    w = BulletWorld(catalogue)
    yield w
    w.close()


def _poses(scene) -> np.ndarray:
    return np.array([o.pose for o in scene.objects])


def test_drop_pose_sampling_follows_the_paper():
    rng = np.random.default_rng(0)
    poses = np.array([sample_drop_pose("dingshuji", rng) for _ in range(2000)])
    offsets_cm = np.column_stack([poses[:, 0] - 0.65, poses[:, 1]]) * 100
    np.testing.assert_allclose(offsets_cm, np.round(offsets_cm), atol=1e-9)
    assert offsets_cm.min() == pytest.approx(-12) and offsets_cm.max() == pytest.approx(12)
    assert np.all(poses[:, 2] == 0.3)
    rot = quaternion_to_matrix(poses[:, 3:])
    on_side = np.abs(rot[:, 2, 2]) < 1e-9  # object z horizontal: rolled 90 degrees
    assert np.all(on_side | (np.abs(rot[:, 2, 2] - 1) < 1e-9))
    assert 0.48 < on_side.mean() < 0.56  # 13/25 = 0.52
    yaw = np.degrees(np.arctan2(rot[:, 1, 0], rot[:, 0, 0]))
    np.testing.assert_allclose(yaw / 15, np.round(yaw / 15), atol=1e-6)
    assert len(np.unique(np.round(yaw))) == 24


def test_only_dingshuji_is_laid_on_its_side():
    rng = np.random.default_rng(1)
    rot = quaternion_to_matrix(np.array([sample_drop_pose("mofang", rng)[3:] for _ in range(200)]))
    np.testing.assert_allclose(rot[:, 2, 2], 1.0, atol=1e-9)


def test_same_seed_gives_identical_scenes(world, catalogue):
    first = generate_scene(world, 4, np.random.default_rng(7))
    generate_scene(world, 3, np.random.default_rng(8))  # something else in between
    again = generate_scene(world, 4, np.random.default_rng(7))
    with BulletWorld(catalogue) as fresh:
        third = generate_scene(fresh, 4, np.random.default_rng(7))
    assert first.names == again.names == third.names
    np.testing.assert_allclose(_poses(again), _poses(first), atol=1e-9, rtol=0)
    np.testing.assert_allclose(_poses(third), _poses(first), atol=1e-9, rtol=0)


def test_different_seeds_give_different_scenes(world):
    a = generate_scene(world, 3, np.random.default_rng(1))
    b = generate_scene(world, 3, np.random.default_rng(2))
    assert a.names != b.names or np.abs(_poses(a) - _poses(b)).max() > 0.01


@pytest.mark.parametrize("n", [3, 6])
def test_generated_objects_are_settled_on_the_table(world, n):
    scene = generate_scene(world, n, np.random.default_rng(n))
    assert len(scene.objects) == n and len(set(scene.names)) == n
    xyz = _poses(scene)[:, :3]
    assert np.all((xyz[:, 0] >= 0.5) & (xyz[:, 0] <= 0.8) & (np.abs(xyz[:, 1]) <= 0.15))
    assert np.all(xyz[:, 2] > 0.02) and np.all(xyz[:, 2] < 0.3)
    assert world.max_object_speed()[0] < 0.01
    assert world._fence == []


def test_one_attempt_draws_shuffle_then_one_pose_per_object(world, catalogue):
    params = DropParams(keep_region=None, max_attempts=1)
    rng = np.random.default_rng(3)
    scene = generate_scene(world, 2, rng, params)
    replay = np.random.default_rng(3)
    names = [catalogue.names[i] for i in replay.permutation(len(catalogue))[:2]]
    for name in names:
        sample_drop_pose(name, replay)
    assert rng.bit_generator.state == replay.bit_generator.state
    assert set(scene.names) <= set(names)


def test_bad_object_count_raises(world):
    with pytest.raises(ValueError, match="between 1 and 6"):
        generate_scene(world, 7, np.random.default_rng(0))


def test_cli_writes_published_format(tmp_path, catalogue):
    assert main(["generate", "--objects", "3", "--count", "2", "--seed", "5", "--out", str(tmp_path)]) == 0
    files = sorted(tmp_path.glob("*.txt"))
    assert [f.name for f in files] == ["1.txt", "2.txt"]
    with BulletWorld(catalogue, with_robot=False) as w:
        rng = np.random.default_rng(5)  # one rng for the scenes in turn, as od-scenes generate draws them
        expected = [generate_scene(w, 3, rng) for _ in range(2)]
    for path, scene in zip(files, expected, strict=True):
        loaded = load_scene_file(path, catalogue)
        assert loaded.names == scene.names
        np.testing.assert_allclose(_poses(loaded), _poses(scene), atol=1e-5)


def test_cli_rejects_bad_arguments(tmp_path):
    assert main(["generate", "--objects", "9", "--count", "1", "--out", str(tmp_path)]) == 2
    assert main(["generate", "--objects", "3", "--count", "0", "--out", str(tmp_path)]) == 2


def test_default_generator_keeps_its_documented_distribution(catalogue):
    """The zhao2021 drops of od-bench's first 20 four-object scenes stay within the bounds the
    scene_generation docstring documents (measured with the 20 s rest check from the poses alone:
    7.5 % stacked, 7.5 % centre above 0.16 m, 0 % tilted, 5.3 % of cylinders lying, all within
    x 0.53..0.77, |y| <= 0.12; published sets 18 / 13.5 / 1.5 / 12.6 %); the catalogue-friction
    drops stack less (2.5 % of their first 10) and lay cylinders down far more often (28 %)."""
    from od_grasp_sim.benchmark import scene_rng
    from od_grasp_sim.scene_generation import drop_params_for
    from od_grasp_sim.scene_statistics import summarise_scenes

    def sample(generator: str, count: int) -> dict:
        with BulletWorld(catalogue, with_robot=False) as w:
            scenes = [generate_scene(w, 4, scene_rng(0, 4, i), drop_params_for(generator)) for i in range(1, count + 1)]
        return summarise_scenes(scenes, catalogue)

    ours = sample("zhao2021", 20)
    assert ours["objects"] == 80
    assert 0.5 <= ours["x_min"] and ours["x_max"] <= 0.78 and max(-ours["y_min"], ours["y_max"]) <= 0.14
    assert 0.63 <= ours["x_mean"] <= 0.67 and 0.06 <= ours["x_sd"] <= 0.085
    assert 0.05 <= ours["raised"] <= 0.16
    assert 0.04 <= ours["high"] <= 0.14
    assert ours["tilted"] <= 0.05 and ours["lying"] <= 0.12
    legacy = sample("catalogue-friction", 10)
    assert legacy["raised"] <= 0.05 < ours["raised"] and legacy["lying"] > 0.2


def test_unknown_generator_is_refused():
    from od_grasp_sim.scene_generation import drop_params_for

    with pytest.raises(ValueError, match="known: zhao2021"):
        drop_params_for("nope")
    with pytest.raises(ValueError, match="drop_friction"):
        DropParams(drop_friction=0.0)


def test_cli_compare_writes_table_and_plot(tmp_path, catalogue):
    ref = tmp_path / "ref" / "2"
    ref.mkdir(parents=True)
    with BulletWorld(catalogue, with_robot=False) as w:
        rng = np.random.default_rng(1)
        for k, scene in enumerate([generate_scene(w, 2, rng) for _ in range(2)], start=1):
            from od_grasp_planner.scene_files import save_scene_file

            save_scene_file(ref / f"{k}.txt", scene)
    out = tmp_path / "cmp"
    assert main(["compare", "--reference", str(tmp_path / "ref"), "--objects", "2", "--count", "2",
                 "--out", str(out)]) == 0
    table = (out / "scene_comparison.md").read_text()
    assert "| published | 2 | 2 | 4 |" in table and "| zhao2021 | 2 | 2 |" in table
    assert "| catalogue-friction | 2 |" in table
    assert (out / "scene_comparison.png").stat().st_size > 1000
    assert main(["compare", "--reference", str(tmp_path / "missing"), "--objects", "2", "--out", str(out)]) == 2


def test_accepted_piles_stay_at_rest_when_left_alone(catalogue):
    """od-bench's random-3 scene 4 of seed 0 loses a box within 1 s of the settle when nothing
    checks that the pile is at rest; with the rest check its drop is accepted only at rest."""
    from dataclasses import replace

    from od_grasp_planner.table_changes import fallen_objects
    from od_grasp_sim.benchmark import SceneSpec, prepare_world, scene_rng
    from od_grasp_sim.scene_generation import drop_params_for

    world, scene = prepare_world(SceneSpec(3, 4), catalogue, 0)
    with world:
        world.step(int(round(10.0 / world.time_step)))
        assert fallen_objects(scene, world.object_poses()) == []
        unchecked = replace(drop_params_for("zhao2021"), rest_check_s=None)
        before = generate_scene(world, 3, scene_rng(0, 3, 4), unchecked)
        world.step(int(round(10.0 / world.time_step)))
        assert fallen_objects(before, world.object_poses()) != []
    with pytest.raises(ValueError, match="rest_check_s"):
        DropParams(rest_check_s=0.0)
