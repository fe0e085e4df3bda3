# od-grasp in a full ROS 2 Jazzy install: colcon build, ros2 run, ros2 launch.
# Build from the repository root:   docker build -f docker/Dockerfile -t od-grasp .
# Not built or run in the development environment of this repository (no Docker daemon and no ROS
# apt repository there); see docker/README.md.
FROM ros:jazzy

ENV DEBIAN_FRONTEND=noninteractive \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_BREAK_SYSTEM_PACKAGES=1 \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

# ROS message packages the nodes use (jazzy apt names), pip for the pure-Python core's wheels,
# libusb for open3d, and the Python launch machinery (launch_ros ships with ros-jazzy-ros-base).
RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-pip python3-numpy python3-scipy python3-yaml python3-pytest \
        ros-jazzy-visualization-msgs ros-jazzy-trajectory-msgs ros-jazzy-sensor-msgs ros-jazzy-std-srvs \
        libusb-1.0-0 \
    && rm -rf /var/lib/apt/lists/*

# Simulation, collision checking, motion planning and perception wheels (same pins as requirements/base.txt;
# numpy and scipy come from Ubuntu 24.04 to match the ROS Python 3.12 build).
RUN pip3 install --no-cache-dir pybullet==3.2.7 python-fcl==0.7.0.11 ompl==2.0.1 open3d-cpu==0.20.0 rosbags==0.11.9

WORKDIR /ws
COPY src/ /ws/src/
RUN . /opt/ros/jazzy/setup.sh \
    && colcon build --symlink-install --event-handlers console_direct+ \
    && echo ". /opt/ros/jazzy/setup.bash && . /ws/install/setup.bash" >> /root/.bashrc

COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "launch", "od_grasp_planner", "system.launch.py", "num_objects:=6", "seed:=0"]
