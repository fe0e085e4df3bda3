<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>od_perception</name>
  <version>0.1.0</version>
  <description>Object ids and poses from a depth point cloud (table removal, clustering, model identification, global registration + ICP) and the perception node.</description>
  <maintainer email="od-grasp@example.com">od-grasp developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>od_interfaces_py</exec_depend>
  <exec_depend>od_grasp_planner</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-open3d</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
