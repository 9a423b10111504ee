cmake_minimum_required(VERSION 3.16)
# The directory is probe_msgs_py; the ROS package (and so the type names) is probe_msgs.
project(probe_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)
# Actions (action/*.action) depend on action_msgs (GoalInfo, GoalStatus) and
# unique_identifier_msgs, both from the ROS 2 wheels.
find_package(action_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

# The ROS 2 wheels from PyPI export CMake targets whose INTERFACE_INCLUDE_DIRECTORIES name
# the machine they were built on (/opt/python/...); CMake's generate step rejects imported
# targets listing include directories that do not exist. Drop such entries. On a normal ROS
# install every listed directory exists, so this changes nothing there.
function(probe_msgs_drop_missing_include_dirs)
  # The IMPORTED_TARGETS directory property needs CMake 3.21; older CMake is a system
  # ROS install, where the problem does not arise.
  if(CMAKE_VERSION VERSION_LESS 3.21)
    return()
  endif()
  get_property(_targets DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(_target IN LISTS _targets)
    get_target_property(_incs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _incs)
      continue()
    endif()
    set(_kept "")
    set(_changed FALSE)
    foreach(_inc IN LISTS _incs)
      # Keep generator expressions untouched; drop only plain paths that do not exist.
      if(_inc MATCHES "^\\$<" OR EXISTS "${_inc}")
        list(APPEND _kept "${_inc}")
      else()
        set(_changed TRUE)
      endif()
    endforeach()
    if(_changed)
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
    endif()
  endforeach()
endfunction()

# Every interface file in msg/, srv/ and action/ (sorted, so the generated code is reproducible).
# CONFIGURE_DEPENDS re-runs CMake when a file is added or removed.
file(GLOB _interface_files RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" CONFIGURE_DEPENDS
  "${CMAKE_CURRENT_SOURCE_DIR}/msg/*.msg" "${CMAKE_CURRENT_SOURCE_DIR}/srv/*.srv"
  "${CMAKE_CURRENT_SOURCE_DIR}/action/*.action")
list(SORT _interface_files)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${_interface_files}
  DEPENDENCIES geometry_msgs std_msgs action_msgs trajectory_msgs
)

probe_msgs_drop_missing_include_dirs()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
