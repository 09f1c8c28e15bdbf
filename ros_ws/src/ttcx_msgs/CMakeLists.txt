cmake_minimum_required(VERSION 3.8)
project(ttcx_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

set(msg_files
  "msg/CameraObservation.msg"
  "msg/LinkState.msg"
  "msg/LinkForecast.msg"
  "msg/CameraAction.msg"
  "msg/CameraState.msg"
  "msg/RouteRecommendation.msg"
  "msg/Incident.msg"
  "msg/LinkSpec.msg"
  "msg/NodeSpec.msg"
  "msg/OrientationSpec.msg"
  "msg/CameraSpec.msg"
  "msg/NetworkDescription.msg"
)
set(srv_files
  "srv/SetTilt.srv"
  "srv/PlanRoute.srv"
  "srv/InjectIncident.srv"
  "srv/GetNetwork.srv"
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${msg_files}
  ${srv_files}
  DEPENDENCIES std_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
