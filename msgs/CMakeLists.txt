cmake_minimum_required(VERSION 3.16)
project(rollover_interfaces)

if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/FootShape.msg"
  "msg/BipedParams.msg"
  "msg/GaitResult.msg"
  "msg/GaitEvent.msg"
  "msg/WalkerEnergy.msg"
  "srv/FindGait.srv"
  "action/RunSweep.action"
  DEPENDENCIES builtin_interfaces std_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
