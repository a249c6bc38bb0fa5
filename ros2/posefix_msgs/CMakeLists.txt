cmake_minimum_required(VERSION 3.8)
project(posefix_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

# msg/Alignment.msg is also the definition the posefix binary embeds and writes into the
# Schema record of its output's /posefix/alignment channel (src/codec/ros2/schema.rs includes
# this very file), so the type built here and the one in the logs cannot differ.
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Alignment.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
