"""Launch planner_node alone (full ROS 2 Jazzy install): ros2 launch od_grasp_planner planner.launch.py

Not runnable in the pip-wheel environment (no launch / launch_ros there): use od-bringup.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("od_grasp_planner"), "config", "planner_node.yaml")
    source = DeclareLaunchArgument("object_source", default_value="ground_truth",
                                   description="ground_truth (/od/sim/ground_truth) or perception (/od/objects)")
    node = Node(package="od_grasp_planner", executable="planner_node", name="planner_node", output="screen",
                parameters=[config, {"object_source": LaunchConfiguration("object_source")}])
    return LaunchDescription([source, node])
