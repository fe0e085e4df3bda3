"""The ROS package files a full install (colcon, ros2 launch) relies on are well formed."""

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
PACKAGES = ("od_interfaces_py", "od_grasp_planner", "od_grasp_sim", "od_perception")


@pytest.mark.parametrize("package", PACKAGES)
def test_package_xml_is_format_3_and_names_the_package(package):
    root = ET.parse(SRC / package / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == package
    build_type = root.find("export/build_type").text
    assert build_type == ("ament_cmake" if package == "od_interfaces_py" else "ament_python")


@pytest.mark.parametrize("package", PACKAGES[1:])
def test_python_package_has_marker_launch_and_config(package):
    assert (SRC / package / "resource" / package).is_file()
    launch_files = sorted((SRC / package / "launch").glob("*.launch.py"))
    assert launch_files, f"{package} ships no launch file"
    for path in launch_files:
        tree = ast.parse(path.read_text())
        assert any(isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description" for n in tree.body), path
    assert sorted((SRC / package / "config").glob("*.yaml")), f"{package} ships no config"
