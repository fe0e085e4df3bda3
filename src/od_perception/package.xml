<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>od_perception</name>
  <version>0.1.0</version>
  <description>Object ids and poses from a depth point cloud (table removal, clustering, model identification, global registration + ICP) and the perception node.</description>
  <maintainer email="od-grasp@example.com">od-grasp developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every package this one imports (tests/unit/test_package_files.py checks it against the code).
       Python libraries use rosdep keys of ros/rosdistro rosdep/python.yaml: python3-* keys are
       Ubuntu 24.04 / Debian packages, *-pip keys install from PyPI through rosdep (no apt package
       for Jazzy's Ubuntu 24.04). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>od_interfaces_py</exec_depend>
  <exec_depend>od_grasp_planner</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <!-- launch/*.launch.py (ros2 launch) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- pip key: python3-open3d has no Ubuntu 24.04 package (rosdep maps it to null on noble) -->
  <exec_depend>python3-open3d-pip</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
