cmake_minimum_required(VERSION 3.16)
project(hoigpt_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(shape_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/HandPose.msg"
  "msg/ObjectPose.msg"
  "msg/HOIFrame.msg"
  "msg/HOISequence.msg"
  "msg/ObjectSpec.msg"
  "msg/VerificationCheck.msg"
  "msg/VerificationReport.msg"
  "msg/ObjectInfo.msg"
  "msg/RobotHandInfo.msg"
  "srv/CaptionHOI.srv"
  "srv/ListObjects.srv"
  "srv/ListRobotHands.srv"
  "action/GenerateHOI.action"
  "action/CompleteHOI.action"
  "action/ExecuteHOI.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs shape_msgs trajectory_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
