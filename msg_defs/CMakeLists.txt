cmake_minimum_required(VERSION 3.16)
project(redundant_imu_fdi_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/IsolationEvent.msg"
  "msg/FdiHealth.msg"
  "msg/FdiCalibration.msg"
  DEPENDENCIES std_msgs builtin_interfaces
)

# The ros-jazzy-* wheels from PyPI were built under /opt/python/cp311-cp311 and that
# prefix is baked into the exported *__rosidl_generator_py targets' include
# directories. In such a prefix (no /opt/python), point them at this Python and NumPy.
# In a normal Jazzy install the paths exist and nothing is changed.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
get_directory_property(_imported IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  if(_target MATCHES "__rosidl_generator_py$")
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(_dirs)
      set(_fixed "")
      set(_changed FALSE)
      foreach(_dir IN LISTS _dirs)
        if(NOT EXISTS "${_dir}")
          set(_changed TRUE)
        else()
          list(APPEND _fixed "${_dir}")
        endif()
      endforeach()
      if(_changed)
        list(APPEND _fixed ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
        set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
      endif()
    endif()
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
