# lowthrust_interfaces: the action and services of the lowthrust optimiser node.
# 3.21: IMPORTED_TARGETS as a directory property (the include-directory filter below).
cmake_minimum_required(VERSION 3.21)
project(lowthrust_interfaces NONE)
enable_language(C CXX)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "action/OptimiseTransfer.action"
  "srv/PlanTransfer.srv"
  "srv/ValidateTransfer.srv"
  DEPENDENCIES trajectory_msgs action_msgs
)

# The PyPI wheels of the message packages export imported targets whose
# INTERFACE_INCLUDE_DIRECTORIES name directories of the machine the wheels were built on;
# CMake refuses an imported target that includes a non-existent path. Keep only the
# entries that exist here (and generator expressions, resolved later). A no-op with the
# Debian packages of a real ROS 2 install, whose paths all exist.
get_property(imported_targets DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(target IN LISTS imported_targets)
  get_target_property(includes ${target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT includes)
    continue()
  endif()
  set(existing "")
  foreach(directory IN LISTS includes)
    if(directory MATCHES "^\\$<" OR EXISTS "${directory}")
      list(APPEND existing "${directory}")
    endif()
  endforeach()
  set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${existing}")
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
