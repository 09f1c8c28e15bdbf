<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ttcx_core</name>
  <version>0.1.0</version>
  <description>TTC-X base: the network model, names and QoS kinds, boundary validation, health counters, the security guard, ground-plane geometry, tilt checks and run metrics (pure Python); its ROS side (ttcx_core.ros: QoS profiles, NodeHealth, the main wrapper, network messages) and the network server.</description>
  <maintainer email="ttcx-dev@ttcx.org">TTC-X developers</maintainer>
  <license>Apache-2.0</license>

  <!-- ttcx_core.ros only; the pure modules need numpy and yaml -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>ttcx_msgs</exec_depend>
  <!-- the one data lookup: packages that ship scenarios (resource type ttcx_scenarios) -->
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
