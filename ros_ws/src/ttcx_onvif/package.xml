<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ttcx_onvif</name>
  <version>0.1.0</version>
  <description>TTC-X ONVIF adapter: real PTZ cameras behind the set-tilt service (presets per orientation, capability check, move timeout, dwell, down detection).</description>
  <maintainer email="ttcx-dev@ttcx.org">TTC-X developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>ttcx_msgs</exec_depend>
  <exec_depend>ttcx_core</exec_depend>
  <!-- onvif-zeep (PyPI; requirements/stack.txt): the ONVIF client -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
