"""ament_python package od_grasp_sim (colcon build in a full ROS 2 install; pip install -e here)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "od_grasp_sim"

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
        ("share/" + PACKAGE + "/assets", glob("assets/*")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="od-grasp developers",
    maintainer_email="od-grasp@example.com",
    description="pybullet IRB 120 + Robotiq 2F-140 simulation standing in for hardware, scene generation, and the headless OD-vs-GR benchmark.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "od-scenes = od_grasp_sim.scenes_cli:main",
            "od-bench = od_grasp_sim.benchmark_cli:main",
            "od-perception-eval = od_grasp_sim.perception_eval_cli:main",
            "od-bag = od_grasp_sim.bag_cli:main",
            "sim_node = od_grasp_sim.ros.sim_node:main",
        ],
    },
)
