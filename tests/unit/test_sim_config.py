"""sim.yaml: the committed file equals the dataclass defaults; overrides and every problem reported."""

from __future__ import annotations

import pytest

from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_sim.sim_config import SimConfig, SimConfigError, load_sim_config, parse_sim_config


def test_committed_file_equals_the_defaults():
    assert load_sim_config() == SimConfig()


def test_overrides_are_typed():
    config = parse_sim_config({"camera": {"width": 320, "height": 240, "eye": [1, 0, 1]},
                               "backend": {"finger_force_n": 20}, "drop": {"keep_region": None}})
    assert (config.camera.width, config.camera.height, config.camera.eye) == (320, 240, (1.0, 0.0, 1.0))
    assert config.backend.finger_force_n == 20.0 and isinstance(config.backend.finger_force_n, float)
    assert config.drop.keep_region is None
    assert config.world == SimConfig().world


def test_every_problem_is_listed():
    with pytest.raises(SimConfigError) as info:
        parse_sim_config({"camera": {"width": 640.5, "min_range_m": 5.0}, "backend": {"finger_force": 3},
                          "world": {"gui": "yes"}, "extra": {}}, "test.yaml")
    message = str(info.value)
    for fragment in ("camera.width", "backend.finger_force: unknown", "world.gui", "unknown section 'extra'"):
        assert fragment in message
    with pytest.raises(SimConfigError, match="min_range_m"):
        parse_sim_config({"camera": {"min_range_m": 5.0}})


def test_unreadable_file_raises(tmp_path):
    with pytest.raises(SimConfigError, match="cannot read"):
        load_sim_config(tmp_path / "missing.yaml")


def test_make_world_uses_the_world_parameters():
    config = parse_sim_config({"world": {"time_step_s": 0.002}})
    with config.make_world(load_catalogue(), with_robot=False) as world:
        assert world.time_step == 0.002 and world.robot is None
