cmake_minimum_required(VERSION 3.8)
project(findshape_interfaces)

# A standard rosidl package: `colcon build` with a full ROS 2 install. With pip-only ROS 2
# wheels, `make setup` builds it (scripts/build_interfaces.py).
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(action_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Kind.msg"
  "msg/Reading.msg"
  "msg/Episode.msg"
  "msg/FleetStatus.msg"
  "action/Collect.action"
  DEPENDENCIES action_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
