"""ament_python package od_perception (colcon build in a full ROS 2 install; pip install -e here)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "od_perception"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*.yaml")),
        ("share/" + PACKAGE + "/hook", ["hook/executables_path.dsv"]),
        ("share/" + PACKAGE + "/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="od-grasp developers",
    maintainer_email="od-grasp@example.com",
    description="Object ids and poses from a depth point cloud (table removal, clustering, model identification, global registration + ICP) and the perception node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "perception_node = od_perception.ros.perception_node:main",
        ],
    },
)
