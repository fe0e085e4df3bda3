"""Launch perception_node alone (full ROS 2 Jazzy install): ros2 launch od_perception perception.launch.py

Not runnable in the pip-wheel environment (launch / launch_ros are not on PyPI); there, use
od-bringup --perception, which starts the same node with the same config/perception.yaml.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("od_perception"), "config", "perception.yaml")
    args = [DeclareLaunchArgument("mode", default_value="continuous", description="continuous or on_demand")]
    node = Node(package="od_perception", executable="perception_node", name="perception_node", output="screen",
                parameters=[config, {"mode": LaunchConfiguration("mode")}])
    return LaunchDescription([*args, node])
