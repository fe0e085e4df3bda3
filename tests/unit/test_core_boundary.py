"""The core knows nothing of ROS: no module outside a package's ros/ imports rclpy or the interfaces."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
FORBIDDEN = ("rclpy", "od_interfaces_py", "sensor_msgs", "geometry_msgs", "std_msgs", "visualization_msgs")


def _core_modules():
    for pkg in ("od_grasp_planner", "od_grasp_sim", "od_perception"):
        for path in sorted((SRC / pkg / pkg).rglob("*.py")):
            if "ros" not in path.relative_to(SRC / pkg / pkg).parts:
                yield path


@pytest.mark.parametrize("path", list(_core_modules()), ids=lambda p: p.name)
def test_core_module_has_no_ros_import(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
        for name in names:
            assert name.split(".")[0] not in FORBIDDEN, f"{path} imports {name}"


def test_planner_does_not_import_sim_or_perception():
    for path in (SRC / "od_grasp_planner" / "od_grasp_planner").rglob("*.py"):
        text = path.read_text()
        assert "od_grasp_sim" not in text and "od_perception" not in text, path
