"""Parameter specs: descriptors with ranges, validation at start-up and on set (one in-process node)."""

from __future__ import annotations

import pytest

pytest.importorskip("rclpy")

from od_grasp_planner.resources import package_data_path  # noqa: E402
from od_grasp_planner.ros.parameters import NodeParameters, ParamSpec  # noqa: E402

pytestmark = pytest.mark.ros

SPECS = (
    ParamSpec("time_scale", 1.0, "speed-up", (0.05, 1000.0)),
    ParamSpec("count", 2, "objects", (0, 6)),
    ParamSpec("source", "ground_truth", "where from", choices=("ground_truth", "perception")),
    ParamSpec("seed", 0, "seed", (0, 100), read_only=True),
    ParamSpec("gui", False, "window"),
)


def test_check_reasons():
    ts, count, source, _, gui = SPECS
    assert ts.check(2.0) is None and ts.check(3) is None  # an int is fine for a float parameter
    assert "outside [0.05, 1000.0]" in ts.check(0.0)
    assert "must be finite" in ts.check(float("nan"))
    assert "must be a int" in count.check(1.5)
    assert "not one of ground_truth, perception" in source.check("camera")
    assert "must be a bool" in gui.check(1)


def test_descriptors_carry_ranges_and_choices():
    d = SPECS[0].descriptor()
    assert d.floating_point_range[0].from_value == 0.05 and d.floating_point_range[0].to_value == 1000.0
    assert SPECS[1].descriptor().integer_range[0].to_value == 6
    assert "perception" in SPECS[2].descriptor().additional_constraints
    assert SPECS[3].descriptor().read_only


def test_values_validation_and_rejection(ros_context):
    from rclpy.parameter import Parameter

    node = ros_context.create_node("param_test", parameter_overrides=[Parameter("count", value=5)])
    try:
        params = NodeParameters(node, SPECS)
        assert params.count == 5 and params["time_scale"] == 1.0 and params.source == "ground_truth"
        ok = node.set_parameters([Parameter("time_scale", value=20.0)])[0]
        assert ok.successful and params.time_scale == 20.0
        for name, value in (("time_scale", -1.0), ("source", "camera"), ("count", 9)):
            result = node.set_parameters([Parameter(name, value=value)])[0]
            assert not result.successful and result.reason, (name, value)
        assert params.time_scale == 20.0 and params.source == "ground_truth" and params.count == 5
        assert not node.set_parameters([Parameter("seed", value=3)])[0].successful
    finally:
        node.destroy_node()


def test_bad_start_up_values_raise_with_every_reason(ros_context):
    from rclpy.parameter import Parameter

    node = ros_context.create_node("param_bad", parameter_overrides=[
        Parameter("time_scale", value=5000.0), Parameter("source", value="camera")])
    try:
        with pytest.raises(ValueError) as info:
            NodeParameters(node, SPECS)
        assert "time_scale" in str(info.value) and "source" in str(info.value)
    finally:
        node.destroy_node()


def test_package_config_files_exist_and_name_their_node():
    import yaml

    for package, node in (("od_grasp_sim", "sim_node"), ("od_grasp_planner", "planner_node"),
                          ("od_grasp_planner", "executor_node")):
        path = package_data_path(package, "config", f"{node}.yaml")  # FileNotFoundError when missing
        doc = yaml.safe_load(path.read_text())
        assert list(doc) == [node] and "ros__parameters" in doc[node]


@pytest.mark.parametrize("package, node, module", [
    ("od_grasp_sim", "sim_node", "od_grasp_sim.ros.sim_node"),
    ("od_grasp_planner", "planner_node", "od_grasp_planner.ros.planner_node"),
    ("od_grasp_planner", "executor_node", "od_grasp_planner.ros.executor_node"),
])
def test_config_values_are_declared_and_valid(package, node, module):
    import importlib

    import yaml

    specs = {s.name: s for s in importlib.import_module(module).PARAMS}
    values = yaml.safe_load(package_data_path(package, "config", f"{node}.yaml").read_text())[node]["ros__parameters"]
    assert set(values) <= set(specs), f"undeclared parameters in {node}.yaml: {set(values) - set(specs)}"
    for name, value in values.items():
        assert specs[name].check(value) is None, specs[name].check(value)
        assert type(value) is type(specs[name].default), f"{name}: write {specs[name].default!r}-typed values"


def test_an_integer_for_a_float_parameter_is_accepted_as_float(ros_context):
    from rclpy.parameter import Parameter

    node = ros_context.create_node("param_int", parameter_overrides=[Parameter("time_scale", value=20)])
    try:
        params = NodeParameters(node, SPECS)
        assert params.time_scale == 20.0 and isinstance(params.time_scale, float)
        assert node.set_parameters([Parameter("time_scale", value=30)])[0].successful and params.time_scale == 30.0
        assert not node.set_parameters([Parameter("time_scale", value="fast")])[0].successful
    finally:
        node.destroy_node()
