cmake_minimum_required(VERSION 3.16)
project(orni_msgs)

# Interfaces of the orni SIL stack.  Builds unchanged in a colcon workspace on a
# full ROS 2 install (Jazzy/Kilted) and, through tools/bootstrap.py, with the
# ROS 2 Kilted wheels from PyPI into the project venv.

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

set(orni_msgs_INTERFACES
  msg/FailureState.msg
  msg/State.msg
  msg/TailCommand.msg
  msg/PilotCommand.msg
  msg/ControllerStatus.msg
  srv/SetFailure.srv
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${orni_msgs_INTERFACES}
  DEPENDENCIES std_msgs geometry_msgs
)

# --- PyPI-wheel include-path fix ---------------------------------------------
# The <pkg>::<pkg>__rosidl_generator_py targets imported from the PyPI wheels
# (std_msgs, builtin_interfaces, service_msgs, ...) carry the wheel builder's
# Python include dir /opt/python/cp311-cp311/include/python3.11, which does not
# exist here, and CMake fails at generate time.  Replace such entries with the
# local Python3_INCLUDE_DIRS.  On a normal ROS 2 install no include dir lies
# under /opt/python/, so this loop changes nothing.
if(CMAKE_VERSION VERSION_GREATER_EQUAL 3.21)
  get_property(_orni_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(_t IN LISTS _orni_imported)
    get_target_property(_inc ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _inc)
      continue()
    endif()
    set(_fixed "")
    set(_changed FALSE)
    foreach(_d IN LISTS _inc)
      if(_d MATCHES "^/opt/python/")
        if(NOT Python3_INCLUDE_DIRS)
          find_package(Python3 REQUIRED COMPONENTS Interpreter Development)
        endif()
        list(APPEND _fixed ${Python3_INCLUDE_DIRS})
        set(_changed TRUE)
      else()
        list(APPEND _fixed "${_d}")
      endif()
    endforeach()
    if(_changed)
      list(REMOVE_DUPLICATES _fixed)
      set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
    endif()
  endforeach()
endif()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
