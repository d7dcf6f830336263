cmake_minimum_required(VERSION 3.16)
project(difftransfer_interfaces)

if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(action_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ActionSequence.msg"
  "msg/HopRequest.msg"
  "msg/HopResult.msg"
  "msg/PathHop.msg"
  "msg/TransferPath.msg"
  "msg/TransferSummary.msg"
  "srv/Rollout.srv"
  "srv/RolloutBatch.srv"
  "srv/RolloutGrad.srv"
  "srv/TransferStep.srv"
  "srv/TransferSteps.srv"
  "srv/TransferToDelta.srv"
  "action/Transfer.action"
  "action/TransferMany.action"
  DEPENDENCIES std_msgs builtin_interfaces action_msgs geometry_msgs
)

# The PyPI wheels' <pkg>__rosidl_generator_py imported targets carry the include
# directories of the wheel builder's Python (/opt/python/cp3XX-...), which do not exist
# here. Repoint them at this interpreter's Python and NumPy headers.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
get_property(_dti_imported_targets DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_dti_target IN LISTS _dti_imported_targets)
  if(_dti_target MATCHES "__rosidl_generator_py$")
    set_target_properties(${_dti_target} PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
