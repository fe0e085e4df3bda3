"""Launch sim_node alone (full ROS 2 Jazzy install): ros2 launch od_grasp_sim sim.launch.py time_scale:=5.0

Not runnable in the pip-wheel environment (launch / launch_ros are not on PyPI); there, use
od-bringup, which starts the same node with the same config/sim_node.yaml.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    config = os.path.join(get_package_share_directory("od_grasp_sim"), "config", "sim_node.yaml")
    args = [
        DeclareLaunchArgument("time_scale", default_value="5.0", description="simulated s per wall-clock s"),
        DeclareLaunchArgument("seed", default_value="0", description="world seed"),
        DeclareLaunchArgument("num_objects", default_value="0", description="objects dropped at start-up (0..6)"),
        DeclareLaunchArgument("use_gui", default_value="false", description="pybullet GUI (needs a display)"),
    ]
    overrides = {
        "time_scale": ParameterValue(LaunchConfiguration("time_scale"), value_type=float),
        "seed": ParameterValue(LaunchConfiguration("seed"), value_type=int),
        "num_objects": ParameterValue(LaunchConfiguration("num_objects"), value_type=int),
        "gui": ParameterValue(LaunchConfiguration("use_gui"), value_type=bool),
    }
    node = Node(package="od_grasp_sim", executable="sim_node", name="sim_node", output="screen",
                parameters=[config, overrides])
    return LaunchDescription([*args, node])
