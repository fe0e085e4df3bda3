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


# --- package.xml against the code -----------------------------------------------------------------
# Top-level module -> the package.xml key that provides it. ROS packages go by their own name; the
# Python libraries by their rosdep key in ros/rosdistro rosdep/python.yaml (checked at rosdistro
# 8468e88, 2026-08): python3-* resolve to Ubuntu 24.04 packages for Jazzy, *-pip to PyPI through
# rosdep (pybullet has no apt package; python3-open3d maps to null on noble).
ROSDEP_KEYS = {
    "numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib", "pybullet": "python3-pybullet-pip", "open3d": "python3-open3d-pip",
    "fcl": "python-fcl-pip", "rosbags": "python3-rosbags-pip",
}
ROS_PACKAGES = {
    "rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "std_srvs", "geometry_msgs", "sensor_msgs",
    "trajectory_msgs", "visualization_msgs", "diagnostic_msgs", "action_msgs", "rosgraph_msgs", "ament_index_python",
    "launch", "launch_ros", *PACKAGES,
}
# Imported but with no rosdep key: the package.xml says so in a comment, pip installs it.
NO_ROSDEP_KEY = {"ompl"}


def _imports(path: Path) -> dict[str, bool]:
    """Top-level modules imported by a file (absolute imports), each with True if any import of it
    sits at module level (False: only inside functions)."""
    found: dict[str, bool] = {}

    def visit(node: ast.AST, in_function: bool) -> None:
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        for name in names:
            top = name.split(".")[0]
            found[top] = found.get(top, False) or not in_function
        inner = in_function or isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
        for child in ast.iter_child_nodes(node):
            visit(child, inner)

    visit(ast.parse(path.read_text()), False)
    return found


def _package_imports(package: str) -> dict[str, bool]:
    files = [*(SRC / package / package).rglob("*.py"), *(SRC / package / "launch").glob("*.launch.py")]
    assert files
    merged: dict[str, bool] = {}
    for path in files:
        for name, eager in _imports(path).items():
            merged[name] = merged.get(name, False) or eager
    return merged


def _declared(package: str) -> set[str]:
    root = ET.parse(SRC / package / "package.xml").getroot()
    return {e.text.strip() for e in root if e.tag in ("depend", "exec_depend", "build_export_depend")}


@pytest.mark.parametrize("package", PACKAGES[1:])
def test_package_xml_declares_exactly_what_the_package_imports(package):
    import sys

    needed, unknown = set(), set()
    for name in _package_imports(package):
        if name in sys.stdlib_module_names or name == package or name in NO_ROSDEP_KEY:
            continue
        if name in ROS_PACKAGES:
            needed.add(name)
        elif name in ROSDEP_KEYS:
            needed.add(ROSDEP_KEYS[name])
        else:
            unknown.add(name)
    assert not unknown, f"{package} imports {sorted(unknown)}: add a rosdep key to ROSDEP_KEYS and package.xml"
    declared = _declared(package)
    assert needed - declared == set(), f"imported but not in {package}/package.xml"
    assert declared - needed == set(), f"in {package}/package.xml but never imported"


def test_the_dependency_graph_of_our_packages_has_no_cycle():
    ours = {p: _declared(p) & set(PACKAGES) for p in PACKAGES}
    assert "od_grasp_planner" in ours["od_grasp_sim"] and "od_grasp_planner" in ours["od_perception"]
    assert not ours["od_grasp_planner"] & {"od_grasp_sim", "od_perception"}, "the planner imports neither"
    done: list[str] = []
    while len(done) < len(ours):
        ready = [p for p, deps in ours.items() if p not in done and deps <= set(done)]
        assert ready, f"cycle among {sorted(set(ours) - set(done))}"
        done += ready


def test_interface_package_depends_on_what_its_fields_use():
    import re

    root = SRC / "od_interfaces_py"
    files = [*root.glob("msg/*.msg"), *root.glob("srv/*.srv"), *root.glob("action/*.action")]
    used = {m.group(1) for f in files for m in re.finditer(r"^\s*([a-z_]+)/\w+", f.read_text(), re.M)}
    if any(f.suffix == ".action" for f in files):
        used.add("action_msgs")
    xml = ET.parse(root / "package.xml").getroot()
    assert {e.text for e in xml.findall("depend")} == used
    cmake = (root / "CMakeLists.txt").read_text()
    dependencies = re.search(r"DEPENDENCIES ([\w ]+)\n", cmake).group(1).split()
    assert set(dependencies) == used
    found = set(re.findall(r"find_package\((\w+) REQUIRED\)", cmake)) - {"ament_cmake", "rosidl_default_generators"}
    assert found == used
    listed = set(re.findall(r'"((?:msg|srv|action)/\w+\.\w+)"', cmake))
    assert listed == {str(f.relative_to(root)) for f in files}, "every interface file is generated"


def test_versions_agree_across_package_xml_setup_py_and_readme():
    versions = {}
    for package in PACKAGES:
        versions[package] = ET.parse(SRC / package / "package.xml").getroot().findtext("version")
        setup = SRC / package / "setup.py"
        if setup.exists():
            calls = [n for n in ast.walk(ast.parse(setup.read_text())) if isinstance(n, ast.keyword)]
            assert [ast.literal_eval(k.value) for k in calls if k.arg == "version"] == [versions[package]], package
    assert len(set(versions.values())) == 1, versions
    readme = (SRC.parent / "README.md").read_text()
    assert f"version {versions['od_grasp_planner']}" in readme, "README names the packages' version"
