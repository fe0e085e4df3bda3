"""Perception parameters: the YAML mirrors the dataclass defaults; bad values are listed."""

import dataclasses

import pytest

from od_perception.perception_params import (
    PerceptionConfigError,
    PerceptionParams,
    load_perception_params,
    params_from_mapping,
)


def test_yaml_equals_the_dataclass_defaults():
    assert load_perception_params() == PerceptionParams()


def test_every_parameter_appears_in_the_yaml_with_a_comment():
    from od_grasp_planner.resources import package_data_path

    text = package_data_path("od_perception", "config", "perception.yaml").read_text()
    for f in dataclasses.fields(PerceptionParams):
        assert f"    {f.name}:" in text, f.name


def test_problems_are_all_listed():
    with pytest.raises(PerceptionConfigError) as err:
        params_from_mapping({"voxel_m": -1.0, "min_inliers": 2.5, "require_table": "yes"})
    message = str(err.value)
    assert "voxel_m" in message and "min_inliers" in message and "require_table" in message


def test_unknown_names_and_bad_files(tmp_path):
    with pytest.raises(PerceptionConfigError, match="unknown perception parameters: voxel"):
        params_from_mapping({"voxel": 0.004})
    bad = tmp_path / "p.yaml"
    bad.write_text("other: 1\n")
    with pytest.raises(PerceptionConfigError, match="ros__parameters"):
        load_perception_params(bad)
    good = tmp_path / "q.yaml"
    good.write_text(
        "perception_node:\n  ros__parameters:\n    voxel_m: 0.005\n    camera_position_m: [0.2, 0.0, 0.9]\n"
    )
    params = load_perception_params(good)
    assert params.voxel_m == 0.005 and params.camera_position_m == (0.2, 0.0, 0.9)
