#!/bin/bash
# Source ROS 2 Jazzy and the od-grasp workspace, then run the command (default: the system launch).
set -e
source /opt/ros/jazzy/setup.bash
source /ws/install/setup.bash
exec "$@"
