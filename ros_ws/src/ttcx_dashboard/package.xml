<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ttcx_dashboard</name>
  <version>0.1.0</version>
  <description>TTC-X dashboard: the operator's live web page of the network (HTTP + server-sent events, JSON state, token-guarded operator actions).</description>
  <maintainer email="ttcx-dev@ttcx.org">TTC-X developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ttcx_msgs</exec_depend>
  <exec_depend>ttcx_core</exec_depend>
  <!-- the server is the standard library's http.server; the page is plain JavaScript and SVG -->
  <!-- optional Foxglove live connection: foxglove-sdk from PyPI (requirements/stack.txt) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
