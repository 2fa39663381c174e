# ROS 2 interface package swan_msgs: `colcon build --packages-select swan_msgs` in a ROS 2
# workspace that contains this folder, so ros2 bag, ros2 topic and rviz can load the types.
# The Rust crate in this same folder is built by cargo and ignores this file.
cmake_minimum_required(VERSION 3.8)
project(swan_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/EpisodeEvent.msg"
  "msg/EpisodeMetrics.msg"
  "msg/PlannerStatus.msg"
  "msg/PlannerWeights.msg"
  "msg/PolyPiece.msg"
  "msg/PolyTrajectory.msg"
  DEPENDENCIES builtin_interfaces geometry_msgs std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
