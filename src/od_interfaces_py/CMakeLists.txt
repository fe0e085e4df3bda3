cmake_minimum_required(VERSION 3.16)
project(od_interfaces_py)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ObjectPose.msg"
  "msg/ObjectPoseArray.msg"
  "msg/UnknownObject.msg"
  "msg/GraspConfig.msg"
  "msg/ObstructionMatrix.msg"
  "msg/StageTimings.msg"
  "msg/PickStep.msg"
  "msg/GraspPlan.msg"
  "srv/PlanClearTable.srv"
  "srv/ResetScene.srv"
  "srv/PlanMotion.srv"
  "srv/LookAgain.srv"
  "action/ExecuteTrajectory.action"
  "action/GripperCommand.action"
  "action/ClearTable.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs trajectory_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
