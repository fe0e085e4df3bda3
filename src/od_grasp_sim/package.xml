<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>od_grasp_sim</name>
  <version>0.1.0</version>
  <description>pybullet IRB 120 + Robotiq 2F-140 simulation standing in for hardware, scene generation, and the headless OD-vs-GR benchmark.</description>
  <maintainer email="od-grasp@example.com">od-grasp developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>od_interfaces_py</exec_depend>
  <exec_depend>od_grasp_planner</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
